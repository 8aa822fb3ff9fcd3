"""airtwin estimator: keyframes from a flight log, the iSAM2 fixed-lag / batch smoother (graph.smoother);
the fault monitor comes with issue 5. Importing this package does not import GTSAM."""


class EstimatorError(RuntimeError):
    """The estimator cannot go on (the message says where and why)."""

"""airtwin estimator: keyframes from a flight log, the iSAM2 fixed-lag / batch smoother and the fault
monitor (docs/architecture.md lists the modules). Importing this package does not import GTSAM."""
from airtwin.errors import EstimatorError

__all__ = ["EstimatorError"]

"""airtwin estimator: fixed-lag and batch smoothing, fault monitor. Not yet built: issues 4 and 5."""

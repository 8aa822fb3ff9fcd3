"""graph/keyframes.py helpers shared by the smoother and the paper's EKF."""
import numpy as np
import pytest

from graph.keyframes import Keyframe, start_fix
from sensors.flightlog import FlightLogError


def test_start_fix_needs_a_gps_fix_and_a_magnetometer():
    """Both navigation filters start from the first GPS fix and a magnetometer reading (TRIAD): without
    either, one clear error naming the filter."""
    bare = [Keyframe(t=0.1 * i, imu_index=i) for i in range(3)]
    with pytest.raises(FlightLogError, match="no GPS fix in the log: the EKF needs one"):
        start_fix(bare, "/log", "EKF")
    fix = Keyframe(t=0.2, imu_index=2, gps={"ned": np.zeros(3), "vel": np.zeros(3)})
    with pytest.raises(FlightLogError, match="no magnetometer stream"):
        start_fix(bare[:2] + [fix], "/log", "estimator")
    mag = Keyframe(t=0.3, imu_index=3, mag=np.array([2e4, 0.0, 4e4]))
    first, m = start_fix(bare[:2] + [fix, mag], "/log", "estimator")
    assert first is fix and m[2] == 4e4

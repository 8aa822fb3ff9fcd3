"""Rotation conventions and the local-frame geodesy."""
import math

import numpy as np
import pytest

from airtwin.dynamics.earth import WGS84_A, WGS84_E2, LocalFrame, earth_radii
from airtwin.dynamics.rotations import (
    dcm_from_quat,
    euler_from_quat,
    euler_to_dcm_array,
    quat_from_euler,
    quat_to_dcm_array,
)


def test_euler_quaternion_round_trip_and_dcm():
    rng = np.random.default_rng(0)
    for _ in range(50):
        r, p, y = rng.uniform(-3, 3), rng.uniform(-1.5, 1.5), rng.uniform(-3, 3)
        q = quat_from_euler(r, p, y)
        assert np.allclose(euler_from_quat(*q), (r, p, y), atol=1e-9)
        R = np.array(dcm_from_quat(*q)).reshape(3, 3)
        assert np.allclose(R @ R.T, np.eye(3), atol=1e-12)
        assert np.allclose(R, euler_to_dcm_array(np.array([r]), np.array([p]), np.array([y]))[0])
        assert np.allclose(R, quat_to_dcm_array(np.array([q]))[0])


def test_body_to_ned_convention():
    # yaw 90 deg: body x points east
    R = np.array(dcm_from_quat(*quat_from_euler(0.0, 0.0, math.pi / 2))).reshape(3, 3)
    assert np.allclose(R @ [1, 0, 0], [0, 1, 0], atol=1e-12)
    # pitch up 30 deg: body x points up (negative down)
    R = np.array(dcm_from_quat(*quat_from_euler(0.0, math.radians(30), 0.0))).reshape(3, 3)
    assert (R @ [1, 0, 0])[2] == pytest.approx(-0.5)


def test_earth_radii_known_values():
    rm, rn = earth_radii(0.0)
    assert rn == pytest.approx(WGS84_A)
    assert rm == pytest.approx(WGS84_A * (1 - WGS84_E2))
    rm, rn = earth_radii(math.pi / 2)
    assert rm == pytest.approx(rn)  # at the pole both equal a / sqrt(1 - e2)


def test_local_frame_round_trip_and_scale():
    fr = LocalFrame(math.radians(-37.9), math.radians(144.75), 500.0)
    n, e, d = np.array([1000.0, -5000.0]), np.array([2000.0, 300.0]), np.array([-100.0, 50.0])
    lat, lon, alt = fr.to_geodetic(n, e, d)
    nn, ee, dd = fr.to_ned(lat, lon, alt)
    assert np.allclose([nn, ee, dd], [n, e, d], atol=1e-9)
    # one arc-minute of latitude is about one nautical mile
    n1, _, _ = fr.to_ned(fr.lat0 + math.radians(1 / 60), fr.lon0, 500.0)
    assert n1 == pytest.approx(1852.0, rel=0.005)
    assert alt[0] == pytest.approx(600.0)

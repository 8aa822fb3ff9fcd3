"""Air-relative kinematics: the equations every air-data row, the outputs and the monitor share (numpy
only, no GTSAM).

Air-relative velocity at the CG, body FRD, from the navigation states (R: body -> NED; v: ground velocity
NED; w: wind NED) [m/s], and at a sensor at lever arm r [m] (body) with the body rate omega [rad/s]:

    u = R^T (v - w),   v_r = u + omega x r

With the Pose3 tangent [dtheta, dp] (R' = R Exp(dtheta)): du/dtheta = [u]x, du/dv = R^T, du/dw = -R^T
(position does not enter), so a row that gives D = de/du has the state Jacobians of
air_velocity_jacobians.

    TAS = |v_r|,   alpha = atan2(v_z, v_x),   beta = asin(v_y / TAS)
    qc = p [(1 + 0.2 M^2)^3.5 - 1],   M = TAS / sqrt(gamma R T)      (impact pressure, subsonic)
"""
from __future__ import annotations

import math

import numpy as np

from airtwin.dynamics.atmosphere import GAMMA_AIR, R_AIR


def cross(a, b) -> np.ndarray:
    """a x b for 3-vectors (np.cross costs ~40 us a call through its axis handling; this ~2 us)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def skew(a) -> np.ndarray:
    """[a]x, the matrix of a x (.) [units of a]."""
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def air_velocity(R: np.ndarray, v, w) -> np.ndarray:
    """u = R^T (v - w) [m/s]: the air-relative velocity at the CG, body."""
    return R.T @ (np.asarray(v, dtype=float) - np.asarray(w, dtype=float))


def air_velocity_jacobians(D: np.ndarray, u: np.ndarray, R: np.ndarray):
    """(de/dtheta, de/dv, de/dw) of rows with D = de/du (n x 3 each): D [u]x, D R^T, -D R^T."""
    Hv = D @ R.T
    return D @ skew(u), Hv, -Hv


def airspeed_angles(vr: np.ndarray):
    """(TAS [m/s], alpha [rad], beta [rad], J) with J = d(TAS, alpha, beta)/d v_r (3x3)."""
    x, y, z = vr
    # floors keep a standing-still state finite (the smoother gives such keyframes no air-data rows)
    V = max(math.sqrt(x * x + y * y + z * z), 1e-6)
    xz2 = max(x * x + z * z, 1e-12)
    alpha = math.atan2(z, x)
    s = y / V
    beta = math.asin(max(-1.0, min(1.0, s)))
    J = np.empty((3, 3))
    J[0] = vr / V
    J[1] = (-z / xz2, 0.0, x / xz2)
    # d asin(y/V) = (e_y / V - y v_r / V^3) / sqrt(1 - (y/V)^2), and sqrt(1 - (y/V)^2) = sqrt(xz2) / V
    J[2] = (np.array([0.0, 1.0, 0.0]) - y * vr / (V * V)) / math.sqrt(xz2)
    return V, alpha, beta, J


def impact_pressure_and_slope(V: float, p: float, T: float) -> tuple[float, float]:
    """qc [Pa] and d qc / d TAS [Pa/(m/s)] (compressible, subsonic)."""
    a = math.sqrt(GAMMA_AIR * R_AIR * T)
    M = V / a
    base = 1.0 + 0.2 * M * M
    return p * (base ** 3.5 - 1.0), p * 3.5 * base ** 2.5 * 0.4 * M / a

"""Air-data factors and the kinematics they share.

Air-relative velocity of a sensor at lever arm r (body FRD), from the navigation states:

    v_r = R^T (v - w) + omega x r          R: body -> NED (Pose3 rotation), v: ground velocity NED,
                                           w: wind NED, omega: body rate (bias-corrected gyro, an input)

With the Pose3 tangent [dtheta, dp] (R' = R Exp(dtheta)): d v_r / d dtheta = [R^T (v - w)]x,
d v_r / dv = R^T, d v_r / dw = -R^T (position does not enter).

    TAS = |v_r|,   alpha = atan2(v_z, v_x),   beta = asin(v_y / TAS)

Factors (keys X pose, V velocity, W wind):
  Pitot:  e = qc(TAS, p, T) - qc_meas  [Pa], qc = p [(1 + 0.2 M^2)^3.5 - 1], M = TAS / sqrt(gamma R T)
  vanes:  e = alpha(v_r) - alpha_meas, e = beta(v_r) - beta_meas  [rad]
Each takes any gtsam noise model, robust ones included (Huber, Cauchy, Tukey, ...: see robust()).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import gtsam
import numpy as np

from airtwin.dynamics.atmosphere import GAMMA_AIR, R_AIR

from airtwin.factors.custom import checked_factor


def cross(a, b) -> np.ndarray:
    """a x b for 3-vectors (np.cross costs ~40 us a call through its axis handling; this ~2 us)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def skew(a) -> np.ndarray:
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def air_velocity(R: np.ndarray, v: np.ndarray, w: np.ndarray, omega=None, r=None):
    """(v_r (3,), dv_r/dtheta, dv_r/dv, dv_r/dw) at a sensor at lever arm r [m] (body)."""
    Rt = R.T
    u = Rt @ (np.asarray(v, dtype=float) - np.asarray(w, dtype=float))
    vr = u if r is None else u + cross(omega, r)
    return vr, skew(u), Rt, -Rt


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


def _states(values, kx, kv, kw):
    pose = values.atPose3(kx)
    return pose.rotation().matrix(), values.atVector(kv), values.atVector(kw)


@dataclass(frozen=True)
class PitotMeasurement:
    """qc [Pa], static pressure p [Pa] and static temperature T [K] used to predict it, body rate
    omega [rad/s] and the probe's lever arm [m] (body)."""

    qc: float
    p: float
    T: float
    omega: tuple[float, float, float] = (0.0, 0.0, 0.0)
    lever_arm: tuple[float, float, float] = (0.0, 0.0, 0.0)


def pitot_error(R, v, w, m: PitotMeasurement):
    """e = qc(TAS) - qc_meas [Pa] and its Jacobians (1x3 each) wrt dtheta, v, w."""
    vr, Jt, Jv, Jw = air_velocity(R, v, w, np.asarray(m.omega), np.asarray(m.lever_arm))
    V = float(np.linalg.norm(vr))
    qc, slope = impact_pressure_and_slope(V, m.p, m.T)
    dV = (vr / V)[None, :]
    return np.array([qc - m.qc]), slope * dV @ Jt, slope * dV @ Jv, slope * dV @ Jw


def pitot_factor(kx: int, kv: int, kw: int, m: PitotMeasurement, noise) -> gtsam.CustomFactor:
    def fn(values, jac):
        R, v, w = _states(values, kx, kv, kw)
        e, Jt, Jv, Jw = pitot_error(R, v, w, m)
        return e, ([np.hstack([Jt, np.zeros((1, 3))]), Jv, Jw] if jac else [])
    return checked_factor(noise, [kx, kv, kw], [6, 3, 3], fn)


@dataclass(frozen=True)
class VaneMeasurement:
    """A flow-angle reading [rad] (alpha or beta), the body rate [rad/s], the vane lever arm [m] and the
    position-error gain k (alpha_vane = (1 + k) alpha)."""

    angle: float
    omega: tuple[float, float, float] = (0.0, 0.0, 0.0)
    lever_arm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gain: float = 0.0


def vane_error(R, v, w, m: VaneMeasurement, which: str):
    vr, Jt, Jv, Jw = air_velocity(R, v, w, np.asarray(m.omega), np.asarray(m.lever_arm))
    V, alpha, beta, J = airspeed_angles(vr)
    i = {"alpha": 1, "beta": 2}[which]
    k = 1.0 + m.gain
    row = k * J[i][None, :]
    return np.array([k * (alpha, beta)[i - 1] - m.angle]), row @ Jt, row @ Jv, row @ Jw


def vane_factor(kx: int, kv: int, kw: int, m: VaneMeasurement, which: str, noise) -> gtsam.CustomFactor:
    """Angle-of-attack (which='alpha') or sideslip (which='beta') vane factor."""
    if which not in ("alpha", "beta"):
        raise ValueError("which must be 'alpha' or 'beta'")

    def fn(values, jac):
        R, v, w = _states(values, kx, kv, kw)
        e, Jt, Jv, Jw = vane_error(R, v, w, m, which)
        return e, ([np.hstack([Jt, np.zeros((1, 3))]), Jv, Jw] if jac else [])
    return checked_factor(noise, [kx, kv, kw], [6, 3, 3], fn)


ROBUST = {"huber": gtsam.noiseModel.mEstimator.Huber, "cauchy": gtsam.noiseModel.mEstimator.Cauchy,
          "tukey": gtsam.noiseModel.mEstimator.Tukey, "gemanmcclure": gtsam.noiseModel.mEstimator.GemanMcClure,
          "dcs": gtsam.noiseModel.mEstimator.DCS, "welsch": gtsam.noiseModel.mEstimator.Welsch}


def robust(sigmas, kernel: str = "none", k: float = 1.345):
    """Diagonal noise of the given sigmas, wrapped in an m-estimator (kernel in ROBUST or 'none');
    k is the kernel's threshold in whitened units (sigmas)."""
    base = gtsam.noiseModel.Diagonal.Sigmas(np.atleast_1d(np.asarray(sigmas, dtype=float)))
    if kernel == "none":
        return base
    if kernel not in ROBUST:
        raise ValueError(f"robust kernel {kernel!r}: one of none, {', '.join(ROBUST)}")
    return gtsam.noiseModel.Robust.Create(ROBUST[kernel].Create(k), base)

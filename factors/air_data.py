"""Air-data rows and factors.

Every row that depends on the air-relative velocity u = R^T (v - w) (body, CG; factors.kinematics) gives
its error e and D = de/du; kinematics.air_velocity_jacobians turns D into the state Jacobians, one place
for every air-relative row. At a sensor at lever arm r [m], v_r = u + wr with wr = omega x r [m/s].

Rows (e, D = de/du):
  Pitot:  e = qc(|v_r|, p, T) - qc_meas  [Pa], qc = p [(1 + 0.2 M^2)^3.5 - 1], M = TAS / sqrt(gamma R T)
  vanes:  e = (1 + k) alpha(v_r) - alpha_meas, e = (1 + k) beta(v_r) - beta_meas  [rad], k: position error

The factors (keys X pose, V velocity, W wind) take any gtsam noise model, robust ones included (Huber,
Cauchy, Tukey, ...: see robust()); the smoother stacks the same rows in factors.keyframe.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import gtsam
import numpy as np

from airtwin.factors import ROBUST_KERNELS
from airtwin.factors.custom import checked_factor
from airtwin.factors.kinematics import (
    air_velocity,
    air_velocity_jacobians,
    airspeed_angles,
    cross,
    impact_pressure_and_slope,
)

# ------------------------------------------------------------------ rows: error and de/du

def pitot_row(u: np.ndarray, wr: np.ndarray, qc: float, p: float, T: float) -> tuple[float, np.ndarray]:
    """e = qc(|u + wr|, p, T) - qc [Pa] and de/du (3,) [Pa/(m/s)]; wr = omega x r [m/s] at the probe,
    p: static pressure [Pa], T: static temperature [K]."""
    vr = u + wr
    Va = math.sqrt(vr @ vr)
    q_pred, slope = impact_pressure_and_slope(Va, p, T)
    return q_pred - qc, (slope / Va) * vr


def vane_row(u: np.ndarray, wr: np.ndarray, angle: float, k: float, which: str) -> tuple[float, np.ndarray]:
    """e = k angle(u + wr) - angle [rad] and de/du (3,) [rad/(m/s)] of the alpha (which='alpha') or beta
    vane; k = 1 + position-error gain [-], wr = omega x r [m/s] at the vane."""
    Va, alpha, beta, J = airspeed_angles(u + wr)
    if which == "alpha":
        return k * alpha - angle, k * J[1]
    return k * beta - angle, k * J[2]


# ------------------------------------------------------------------ standalone factors

def _pose_velocity_wind(values, kx, kv, kw):
    pose = values.atPose3(kx)
    return pose.rotation().matrix(), values.atVector(kv), values.atVector(kw)


def _air_row_factor(kx: int, kv: int, kw: int, noise, row) -> gtsam.CustomFactor:
    """A factor of one air-relative row: row(u) -> (e, de/du)."""
    def fn(values, jac):
        R, v, w = _pose_velocity_wind(values, kx, kv, kw)
        u = air_velocity(R, v, w)
        e, D = row(u)
        if not jac:
            return np.array([e]), []
        Ht, Hv, Hw = air_velocity_jacobians(D[None, :], u, R)
        return np.array([e]), [np.hstack([Ht, np.zeros((1, 3))]), Hv, Hw]
    return checked_factor(noise, [kx, kv, kw], [6, 3, 3], fn)


@dataclass(frozen=True)
class PitotMeasurement:
    """qc [Pa], static pressure p [Pa] and static temperature T [K] used to predict it, body rate
    omega [rad/s] and the probe's lever arm [m] (body)."""

    qc: float
    p: float
    T: float
    omega: tuple[float, float, float] = (0.0, 0.0, 0.0)
    lever_arm: tuple[float, float, float] = (0.0, 0.0, 0.0)


def pitot_factor(kx: int, kv: int, kw: int, m: PitotMeasurement, noise) -> gtsam.CustomFactor:
    """Pitot factor (pitot_row) on pose, velocity and wind."""
    wr = cross(np.asarray(m.omega), np.asarray(m.lever_arm))
    return _air_row_factor(kx, kv, kw, noise, lambda u: pitot_row(u, wr, m.qc, m.p, m.T))


@dataclass(frozen=True)
class VaneMeasurement:
    """A flow-angle reading [rad] (alpha or beta), the body rate [rad/s], the vane lever arm [m] and the
    position-error gain k (alpha_vane = (1 + k) alpha)."""

    angle: float
    omega: tuple[float, float, float] = (0.0, 0.0, 0.0)
    lever_arm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gain: float = 0.0


def vane_factor(kx: int, kv: int, kw: int, m: VaneMeasurement, which: str, noise) -> gtsam.CustomFactor:
    """Angle-of-attack (which='alpha') or sideslip (which='beta') vane factor (vane_row)."""
    if which not in ("alpha", "beta"):
        raise ValueError("which must be 'alpha' or 'beta'")
    wr = cross(np.asarray(m.omega), np.asarray(m.lever_arm))
    k = 1.0 + m.gain
    return _air_row_factor(kx, kv, kw, noise, lambda u: vane_row(u, wr, m.angle, k, which))


#: the m-estimators by name (airtwin.factors.ROBUST_KERNELS)
ROBUST = {name: getattr(gtsam.noiseModel.mEstimator, cls) for name, cls in ROBUST_KERNELS.items()}


def robust(sigmas, kernel: str = "none", k: float = 1.345):
    """Diagonal noise of the given sigmas, wrapped in an m-estimator (kernel in ROBUST or 'none');
    k is the kernel's threshold in whitened units (sigmas)."""
    base = gtsam.noiseModel.Diagonal.Sigmas(np.atleast_1d(np.asarray(sigmas, dtype=float)))
    if kernel == "none":
        return base
    return gtsam.noiseModel.Robust.Create(m_estimator(kernel, k), base)


def m_estimator(kernel: str, k: float):
    """The gtsam m-estimator named kernel (one of ROBUST) with threshold k [sigmas]."""
    if kernel not in ROBUST:
        raise ValueError(f"robust kernel {kernel!r}: one of none, {', '.join(ROBUST)}")
    return ROBUST[kernel].Create(k)

"""The smoother's stacked keyframe factor: every per-keyframe measurement in one factor.

One Python callback per keyframe is the cost lever of GTSAM's CustomFactor, so the smoother stacks a
keyframe's rows (Pitot probes, vanes, the twin's force and moment, GPS position, magnetometer, barometer)
into one factor on the keyframe's keys

    X pose, V velocity, W wind and mean wind (Vector6, factors.wind), B IMU bias, Z height biases
    [barometer, GPS] (Vector2), M hard iron / field strength, C the twin's corrections

Each row is the function its own factor uses (factors.air_data, factors.twin, factors.navigation), with
its own sigma. Every air-relative row takes the same u = R^T (v - w) and gives de/du; their Jacobians
come from air_velocity_jacobians once. The robust kernel acts on the air-data rows only (Pitot, vanes):
IRLS weights sqrt(w(e / sigma)) applied inside the callback, so the twin, barometer and magnetometer rows
keep their Gaussian weight.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence, Union

import gtsam
import numpy as np
from gtsam.symbol_shorthand import B, C, M, V, W, X, Z

from airtwin.factors.air_data import pitot_row, vane_row
from airtwin.factors.custom import checked_factor
from airtwin.factors.kinematics import air_velocity, air_velocity_jacobians
from airtwin.factors.navigation import baro_row, gps_row, mag_row
from airtwin.factors.twin import ImuSample, TwinModel, twin_rows


class _OneValue:
    """A row of one value, sigma its 1-sigma."""

    @property
    def sigmas(self) -> tuple:
        return (self.sigma,)


class _ThreeValues:
    """A row of three values, sigma their 1-sigmas."""

    @property
    def sigmas(self) -> tuple:
        return tuple(self.sigma)


@dataclass(frozen=True)
class PitotRow(_OneValue):
    """One probe's impact pressure qc [Pa] with the static pressure p [Pa] and temperature T [K] that
    predict it, wr = omega x r at the probe [m/s]; sigma [Pa]."""

    qc: float
    p: float
    T: float
    wr: np.ndarray
    sigma: float


@dataclass(frozen=True)
class VaneRow(_OneValue):
    """A vane's angle [rad], which ('alpha' or 'beta'), k = 1 + position-error gain [-], wr = omega x r at
    the vane [m/s]; sigma [rad]."""

    angle: float
    which: str
    k: float
    wr: np.ndarray
    sigma: float


@dataclass(frozen=True)
class TwinRow:
    """The twin's force rows [m/s^2] (sigma_force) and, with sigma_moment, its moment rows [rad/s^2] at
    the keyframe's IMU sample."""

    sample: ImuSample
    sigma_force: tuple[float, float, float]
    sigma_moment: tuple[float, float, float] | None = None

    @property
    def sigmas(self):
        return tuple(self.sigma_force) + (tuple(self.sigma_moment) if self.sigma_moment is not None else ())


@dataclass(frozen=True)
class GpsRow(_ThreeValues):
    """The antenna's position NED [m] at lever arm arm [m] (body); sigma [m] (3)."""

    ned: np.ndarray
    arm: np.ndarray
    sigma: tuple[float, float, float]


@dataclass(frozen=True)
class MagRow(_ThreeValues):
    """The body field [nT] (3,); sigma [nT] (3)."""

    field: np.ndarray
    sigma: tuple[float, float, float]


@dataclass(frozen=True)
class BaroRow(_OneValue):
    """The static port's pressure altitude [m]; sigma [m]."""

    h: float
    sigma: float


Row = Union[PitotRow, VaneRow, TwinRow, GpsRow, MagRow, BaroRow]


def keyframe_keys(k: int) -> tuple[int, ...]:
    """The keyframe factor's keys, in its order: X, V, W, B, Z, M, C of keyframe k."""
    return X(k), V(k), W(k), B(k), Z(k), M(k), C(k)


def keyframe_factor(keys: Sequence[int], rows: Sequence[Row], twin: TwinModel, alt0: float, m_ned: np.ndarray,
                    mag_scale: float, kernel=None, corrections=None) -> gtsam.CustomFactor:
    """One factor of rows on keys (X, V, W, B, Z, M, C: keyframe_keys), each row with its own sigmas;
    alt0: the NED origin's altitude [m], m_ned: the reference field NED [nT], mag_scale: its strength [nT]
    (M holds hard iron / mag_scale), kernel: a gtsam m-estimator for the Pitot and vane rows (None: none),
    corrections: the twin's corrections held as constants (n_corr,), the factor then without the C key
    (None: C a variable)."""
    kx, kv, kw, kb, kz, km, kc = keys
    n_corr = twin.n_corr
    held = None if corrections is None else np.asarray(corrections, dtype=float)
    sig = np.concatenate([r.sigmas for r in rows])
    noise = gtsam.noiseModel.Diagonal.Sigmas(sig)
    n_rows = len(sig)
    air, other, robust_rows, i = [], [], [], 0
    for r in rows:
        if isinstance(r, (PitotRow, VaneRow)):
            robust_rows.append(i)
        (air if isinstance(r, (PitotRow, VaneRow, TwinRow)) else other).append((i, r))
        i += len(r.sigmas)
    robust_rows = np.array(robust_rows, dtype=int)
    if not len(robust_rows):
        kernel = None

    def fn(values, jac):
        pose = values.atPose3(kx)
        R, v, w = pose.rotation().matrix(), values.atVector(kv), values.atVector(kw)[:3]
        u = air_velocity(R, v, w)
        e = np.empty(n_rows)
        D = np.zeros((n_rows, 3))   # de/du of the air-relative rows
        Hx, Hb, Hz = np.zeros((n_rows, 6)), np.zeros((n_rows, 6)), np.zeros((n_rows, 2))
        Hm, Hc = np.zeros((n_rows, 3)), np.zeros((n_rows, n_corr))
        for i, r in air:
            if isinstance(r, PitotRow):
                e[i], D[i] = pitot_row(u, r.wr, r.qc, r.p, r.T)
            elif isinstance(r, VaneRow):
                e[i], D[i] = vane_row(u, r.wr, r.angle, r.k, r.which)
            else:
                tw = twin_rows(twin, u, r.sample, values.atVector(kc) if held is None else held,
                               values.atConstantBias(kb).accelerometer())
                n = 6 if r.sigma_moment is not None else 3
                e[i:i + n] = tw.e[:n]
                D[i:i + n] = tw.D[:n]
                Hb[i:i + 3, :3] = np.eye(3)
                Hc[i:i + n] = tw.Jc[:n]
        for i, r in other:
            if isinstance(r, BaroRow):
                ei, Jx, Jz = baro_row(pose, values.atVector(kz)[0], r.h, alt0)
                e[i] = ei[0]; Hx[i] = Jx[0]; Hz[i, 0] = Jz[0, 0]
            elif isinstance(r, GpsRow):
                ei, Jx, Jg = gps_row(pose, values.atVector(kz)[1], r.ned, r.arm)
                e[i:i + 3] = ei; Hx[i:i + 3] = Jx; Hz[i:i + 3, 1] = Jg
            else:
                ei, Jt, Jh = mag_row(R, mag_scale * values.atVector(km), r.field, m_ned)
                e[i:i + 3] = ei; Hx[i:i + 3, :3] = Jt; Hm[i:i + 3] = Jh * mag_scale
        scale = None
        if kernel is not None:
            z = e[robust_rows] / sig[robust_rows]
            scale = np.sqrt(np.array([kernel.weight(float(x)) for x in z]))
            e[robust_rows] *= scale
        if not jac:
            return e, []
        Ht, Hv, Hw = air_velocity_jacobians(D, u, R)
        Hx[:, :3] += Ht
        Hs = [Hx, Hv, np.hstack([Hw, np.zeros((n_rows, 3))]), Hb, Hz, Hm, Hc]  # the mean wind enters no row
        if held is not None:
            Hs.pop()
        if scale is not None:
            for H in Hs:
                H[robust_rows] *= scale[:, None]
        return e, Hs
    free = held is None
    return checked_factor(noise, [kx, kv, kw, kb, kz, km] + [kc] * free, [6, 3, 6, 6, 2, 3] + [n_corr] * free, fn)

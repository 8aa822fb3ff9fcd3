"""The estimator's outputs: one row of estimate.csv per keyframe (columns and units: OUTPUT_UNITS in
sensors.formats.flightlog, docs/flight-log.md), the Estimate that holds them, and the rows' growing store.
No GTSAM: the paper's EKF (airtwin.baselines.ekf) writes the same rows.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from airtwin.factors.kinematics import air_velocity, air_velocity_jacobians, airspeed_angles
from airtwin.sensors.formats.flightlog import OUTPUT_UNITS

OUTPUT_COLUMNS = tuple(OUTPUT_UNITS)


@dataclass
class Estimate:
    """The estimate of a log: columns (OUTPUT_COLUMNS -> arrays, one value per keyframe), info (counters,
    timings), and the fault monitor of the run (events, health), if any."""

    columns: dict[str, np.ndarray]
    info: dict = field(default_factory=dict)
    monitor: object | None = None       # graph.monitor.Monitor


class OutputRows:
    """The output rows, one float array grown by doubling (a streaming run does not know its length; a
    tuple of Python floats per keyframe held 1.3 kB: 70 MB an hour)."""

    def __init__(self, capacity: int = 16):
        self.data = np.full((max(capacity, 16), len(OUTPUT_COLUMNS)), np.nan)
        self.n = 0

    def set(self, k: int, row) -> None:
        """Row k (None: leave it NaN, but count it)."""
        if k >= len(self.data):
            grown = np.full((2 * len(self.data), self.data.shape[1]), np.nan)
            grown[:len(self.data)] = self.data
            self.data = grown
        if row is not None:
            self.data[k] = row
        self.n = max(self.n, k + 1)

    def row(self, k: int) -> dict[str, float]:
        return dict(zip(OUTPUT_COLUMNS, self.data[k]))

    def estimate(self) -> Estimate:
        return estimate_of(self.data[:self.n])


def estimate_of(rows) -> Estimate:
    """An Estimate of rows (one per keyframe, OUTPUT_COLUMNS wide)."""
    arr = np.array(rows, dtype=float)
    return Estimate({c: arr[:, i] for i, c in enumerate(OUTPUT_COLUMNS)})


def air_data_sigmas(R: np.ndarray, vel: np.ndarray, wind: np.ndarray, cov: np.ndarray) -> np.ndarray:
    """1-sigma of TAS [m/s], alpha, beta [rad] and wind north, east, down [m/s] (6,) from the joint
    covariance of pose (tangent [dtheta, dp]), velocity and wind (12x12, in that order)."""
    u = air_velocity(R, vel, wind)
    Ja = airspeed_angles(u)[3]
    Ht, Hv, Hw = air_velocity_jacobians(Ja, u, R)
    J = np.zeros((3, 12))
    J[:, 0:3] = Ht
    J[:, 6:9] = Hv
    J[:, 9:12] = Hw
    sig = np.empty(6)
    sig[:3] = np.sqrt(np.maximum(np.diag(J @ cov @ J.T), 0.0))
    sig[3:] = np.sqrt(np.maximum(np.diag(cov[9:12, 9:12]), 0.0))
    return sig


def output_row(t: float, state, sig: np.ndarray, frame, mag_scale: float, twin=None, sample=None) -> tuple:
    """One row of OUTPUT_COLUMNS at time t [s] from the navigation state (pose, velocity, IMU bias, wind,
    height biases, hard iron / mag_scale, twin corrections) and the sigmas of air_data_sigmas (NaN when
    not computed); frame: the log's LocalFrame. With the twin and its keyframe's ImuSample, the learned
    correction as what it changes there (cfx..cmz: exact, linear in the corrections), else 0."""
    pose, vel, bias, wind, z, h, c = state
    wind = np.asarray(wind)[:3]   # the wind state's mean wind (factors.wind) is not an output
    R = pose.rotation().matrix()
    tas, alpha, beta, _ = airspeed_angles(air_velocity(R, vel, wind))
    ypr = pose.rotation().ypr()
    p = pose.translation()
    lat, lon, alt = frame.to_geodetic(p[0], p[1], p[2])
    ba, bg = bias.accelerometer(), bias.gyroscope()
    dfm = np.zeros(6)
    if sample is not None and tas > 1.0:
        _, _, Jf, _, _, Jm = twin.evaluate(tas, alpha, beta, sample.omega, sample.controls, sample.rho,
                                           sample.alphadot, prop_speed=sample.prop_speed)
        dfm = np.concatenate([Jf @ c, Jm @ c])
    return (t, tas, sig[0], alpha, sig[1], beta, sig[2], wind[0], wind[1], wind[2], sig[3], sig[4], sig[5],
            math.degrees(lat), math.degrees(lon), float(alt), vel[0], vel[1], vel[2], ypr[2], ypr[1], ypr[0],
            p[0], p[1], p[2], ba[0], ba[1], ba[2], bg[0], bg[1], bg[2], z[0], *(h * mag_scale), *dfm, z[1])

"""Inertial measurement unit at a lever arm r from the CG (body FRD):

    f_imu = f_cg + omega' x r + omega x (omega x r)      specific force [m/s^2]
    g_imu = omega                                        angular rate [rad/s]

each axis through the channel chain (noise, random-walk bias, lag, sample-and-hold).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from airtwin.sensors.channel import ChannelConfig, Measured, measure


@dataclass(frozen=True)
class ImuConfig:
    accel: ChannelConfig = ChannelConfig()
    gyro: ChannelConfig = ChannelConfig()
    lever_arm: tuple[float, float, float] = (0.0, 0.0, 0.0)  # IMU position from the CG, body [m]

    def __post_init__(self):
        self.accel.check_axes(3, "accel"), self.gyro.check_axes(3, "gyro")
        if self.accel.sample_time != self.gyro.sample_time or self.accel.delay_samples != self.gyro.delay_samples:
            raise ValueError("accel and gyro must share sample_time and delay_samples (one imu.csv)")


def specific_force_at(truth: dict, r) -> np.ndarray:
    """f_cg + omega' x r + omega x (omega x r) (N, 3) [m/s^2]."""
    f = np.column_stack([truth["fx"], truth["fy"], truth["fz"]])
    w = np.column_stack([truth["p"], truth["q"], truth["r"]])
    wd = np.column_stack([truth["pdot"], truth["qdot"], truth["rdot"]])
    r = np.broadcast_to(np.asarray(r, dtype=float), w.shape)
    return f + np.cross(wd, r) + np.cross(w, np.cross(w, r))


def measure_imu(truth: dict, cfg: ImuConfig, rng) -> tuple[dict, Measured, Measured]:
    """imu.csv columns t, ax, ay, az, gx, gy, gz and the two channels' details."""
    t = truth["t"]
    acc = measure(t, specific_force_at(truth, cfg.lever_arm), cfg.accel, rng)
    gyr = measure(t, np.column_stack([truth["p"], truth["q"], truth["r"]]), cfg.gyro, rng)
    if len(acc.t) != len(gyr.t) or not np.allclose(acc.t, gyr.t):
        raise ValueError("imu: accelerometer and gyro must share sample time and delay")
    cols = {"t": acc.t, "ax": acc.y[:, 0], "ay": acc.y[:, 1], "az": acc.y[:, 2],
            "gx": gyr.y[:, 0], "gy": gyr.y[:, 1], "gz": gyr.y[:, 2]}
    return cols, acc, gyr

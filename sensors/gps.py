"""GPS receiver: antenna position and velocity, at a lever arm r from the CG.

    p_ant = p_cg + R r,    v_ant = v + R (omega x r)                           (NED, m and m/s)
    position error = b_p + n,  b_p' = b_v,  b_v a random walk (the paper's integrated random walk)
    velocity error = b + n (channel chain)

Samples at 4 Hz (0.25 s) with a one-sample delay by default; positions are written as geodetic
latitude/longitude [deg] and ellipsoid height [m] through the log's LocalFrame.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from airtwin.dynamics.rotations import quat_to_dcm_array
from airtwin.sensors.channel import ChannelConfig, decimation, measure


def _gps_pos_default():
    return ChannelConfig(noise_std=(1.0, 1.0, 2.0), sample_time=0.25, delay_samples=1)


def _gps_vel_default():
    return ChannelConfig(noise_std=(0.05, 0.05, 0.1), sample_time=0.25, delay_samples=1)


@dataclass(frozen=True)
class GpsConfig:
    position: ChannelConfig = field(default_factory=_gps_pos_default)  # NED metres; bias_rw drives b_v
    velocity: ChannelConfig = field(default_factory=_gps_vel_default)  # NED m/s
    lever_arm: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self):
        self.position.check_axes(3, "position"), self.velocity.check_axes(3, "velocity")
        if self.position.sample_time != self.velocity.sample_time or \
                self.position.delay_samples != self.velocity.delay_samples:
            raise ValueError("gps: position and velocity must share sample_time and delay_samples")


def measure_gps(truth: dict, frame, cfg: GpsConfig, rng) -> tuple[dict, dict]:
    """gps.csv columns t, lat, lon (deg), alt (m), vn, ve, vd (m/s); and the true errors (NED)."""
    t = truth["t"]
    R = quat_to_dcm_array(np.column_stack([truth["qw"], truth["qx"], truth["qy"], truth["qz"]]))
    r = np.asarray(cfg.lever_arm, dtype=float)
    w = np.column_stack([truth["p"], truth["q"], truth["r"]])
    pos = np.column_stack([truth["pn"], truth["pe"], truth["pd"]]) + R @ r
    vel = np.column_stack([truth["vn"], truth["ve"], truth["vd"]]) + np.einsum("nij,nj->ni", R, np.cross(w, r))
    pc = cfg.position
    # integrated random walk: pass white position noise and a zero-rw channel, then add b_p separately
    white = ChannelConfig(noise_std=pc.noise_std, bias=pc.bias, bandwidth=pc.bandwidth,
                          sample_time=pc.sample_time, delay_samples=pc.delay_samples)
    mp = measure(t, pos, white, rng)
    dt = float(t[1] - t[0]) if len(t) > 1 else pc.sample_time
    n = -(-len(t) // decimation(dt, pc.sample_time))  # samples before the delay drops any
    bv = np.cumsum(rng.standard_normal((n, 3)) * np.asarray(pc.bias_rw) * math.sqrt(pc.sample_time), axis=0)
    bp = np.cumsum(bv, axis=0) * pc.sample_time
    bp = bp[:max(n - pc.delay_samples, 0)] if pc.delay_samples else bp
    ned = mp.y + bp
    mv = measure(t, vel, cfg.velocity, rng)
    lat, lon, alt = frame.to_geodetic(ned[:, 0], ned[:, 1], ned[:, 2])
    cols = {"t": mp.t, "lat": np.degrees(lat), "lon": np.degrees(lon), "alt": alt,
            "vn": mv.y[:, 0], "ve": mv.y[:, 1], "vd": mv.y[:, 2]}
    return cols, {"position_bias": mp.bias + bp, "velocity_bias": mv.bias}


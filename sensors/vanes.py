"""Angle-of-attack and sideslip vanes at a lever arm r from the CG (a nose boom, say):

    v = v_r + omega x r,   alpha_v = (1 + k_up) atan2(v_z, v_x),   beta_v = (1 + k_side) asin(v_y / |v|)

v_r is the air-relative velocity at the CG (body); omega x r is the rotation-rate effect (a pitch rate
q at a boom of length x raises the local alpha by about -q x / V); k_up, k_side are position (upwash /
sidewash) errors, 0 by default. Outputs in rad.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from airtwin.sensors.channel import ChannelConfig


def _vane_default():
    return ChannelConfig(noise_std=0.0017, sample_time=0.02)


@dataclass(frozen=True)
class VanesConfig:
    alpha: ChannelConfig = field(default_factory=_vane_default)
    beta: ChannelConfig = field(default_factory=_vane_default)
    lever_arm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    upwash: float = 0.0     # k_up [-]
    sidewash: float = 0.0   # k_side [-]

    def __post_init__(self):
        self.alpha.check_axes(1, "alpha"), self.beta.check_axes(1, "beta")


def vane_angles(truth: dict, cfg: VanesConfig) -> tuple[np.ndarray, np.ndarray]:
    """(alpha_v, beta_v) [rad] the vanes see."""
    V, a, b = truth["tas"], truth["alpha"], truth["beta"]
    v = np.column_stack([V * np.cos(a) * np.cos(b), V * np.sin(b), V * np.sin(a) * np.cos(b)])
    w = np.column_stack([truth["p"], truth["q"], truth["r"]])
    v = v + np.cross(w, np.asarray(cfg.lever_arm, dtype=float))
    alpha = np.arctan2(v[:, 2], v[:, 0]) * (1.0 + cfg.upwash)
    beta = np.arcsin(np.clip(v[:, 1] / np.linalg.norm(v, axis=1), -1, 1)) * (1.0 + cfg.sidewash)
    return alpha, beta

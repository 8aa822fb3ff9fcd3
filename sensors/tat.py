"""Total air temperature probe (the paper's thermocouple):

    TAT = T (1 + r (gamma - 1)/2 M^2) = T (1 + 0.2 r M^2)     [K]

with recovery factor r (1 for an ideal probe). The paper's probe is slow: BW = 2 pi 0.1 rad/s.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from airtwin.sensors.channel import ChannelConfig


def _tat_default():
    return ChannelConfig(noise_std=0.1, bandwidth=2 * np.pi * 0.1, sample_time=0.02)


@dataclass(frozen=True)
class TatConfig:
    channel: ChannelConfig = field(default_factory=_tat_default)
    recovery: float = 1.0

    def __post_init__(self):
        self.channel.check_axes(1, "channel")


def total_air_temperature(truth: dict, recovery: float = 1.0) -> np.ndarray:
    return truth["temperature"] * (1.0 + 0.2 * recovery * truth["mach"] ** 2)

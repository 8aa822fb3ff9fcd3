"""Control position transducers (the paper's Honeywell linear position transducers): the surface
positions (rad, sign conventions of dynamics.aircraft) and the throttle (0..1)."""
from __future__ import annotations

from dataclasses import dataclass, field

from .channel import ChannelConfig

CONTROL_COLUMNS = ("elevator", "aileron", "rudder", "throttle", "flaps")


def _controls_default():
    return ChannelConfig(noise_std=0.0009, sample_time=0.02)


@dataclass(frozen=True)
class ControlsConfig:
    channel: ChannelConfig = field(default_factory=_controls_default)  # same noise on every channel

"""Control position transducers (the paper's Honeywell linear position transducers): the surface
positions (rad, sign conventions of dynamics.aircraft) and the throttle (0..1)."""
from __future__ import annotations

from dataclasses import dataclass, field

from airtwin.sensors.channel import ChannelConfig

CONTROL_COLUMNS = ("elevator", "aileron", "rudder", "throttle", "flaps")


def _controls_default():
    return ChannelConfig(noise_std=0.0009, sample_time=0.02)


@dataclass(frozen=True)
class ControlsConfig:
    channel: ChannelConfig = field(default_factory=_controls_default)  # one value, or one per column

    def __post_init__(self):
        self.channel.check_axes(len(CONTROL_COLUMNS), "channel")

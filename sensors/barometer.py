"""Static port and barometer: the static pressure at the static source.

    p_meas = p_static_line + b + n       [Pa]

p_static_line is the pressure in the static line: the true static pressure, or, with the static port
blocked, the pressure trapped at the blockage (sensors.faults). The same line feeds every Pitot's
differential transducer. Barometric altitude follows from dynamics.atmosphere.pressure_altitude.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from airtwin.sensors.channel import ChannelConfig


def _baro_default():
    return ChannelConfig(noise_std=3.0, sample_time=0.02)


@dataclass(frozen=True)
class BarometerConfig:
    channel: ChannelConfig = field(default_factory=_baro_default)  # Pa

    def __post_init__(self):
        self.channel.check_axes(1, "channel")

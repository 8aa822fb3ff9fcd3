"""Propeller tachometer (an engine monitor's RPM pickup, or an electric motor's ESC telemetry): each
propeller's rotational speed, one column per engine:

    y_i = omega_prop_i + noise          [rad/s]   (rpm x 2 pi / 60)

The propeller thrust model (dynamics.aircraft.Propulsion, kind "propeller") takes its thrust from these;
a flight model that does not give propeller speeds (the project's simulator) writes no engine stream.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from airtwin.sensors.channel import ChannelConfig

#: truth columns of the propellers' speeds [rad/s]: prop_speed_1 ... prop_speed_n (dynamics.jsbsim_engine)
TRUTH_PREFIX = "prop_speed_"


def _tachometer_default():
    # 1 rad/s = 9.5 rpm: an engine monitor's resolution is 10 rpm, ESC telemetry's a few rpm
    return ChannelConfig(noise_std=1.0, sample_time=0.02)


@dataclass(frozen=True)
class TachometerConfig:
    channel: ChannelConfig = field(default_factory=_tachometer_default)

    def __post_init__(self):
        self.channel.check_axes(1, "channel")


def truth_prop_speeds(truth: dict) -> list[str]:
    """The truth's propeller-speed columns in engine order ([] when the flight model has none)."""
    cols = [c for c in truth if c.startswith(TRUTH_PREFIX) and c[len(TRUTH_PREFIX):].isdigit()]
    return sorted(cols, key=lambda c: int(c[len(TRUTH_PREFIX):]))


def engine_columns(columns) -> list[str]:
    """The engine stream's propeller-speed columns in engine order: `prop_speed` (one engine), or
    `prop_speed_1` ... `prop_speed_n` sorted by number; other columns are not speeds."""
    cols = list(columns)
    if "prop_speed" in cols:
        return ["prop_speed"]
    return truth_prop_speeds(cols)


def stream_columns(n_engines: int) -> list[str]:
    """The engine stream's columns: prop_speed for one engine, prop_speed_1 ... n for several."""
    return ["prop_speed"] if n_engines == 1 else [f"prop_speed_{i + 1}" for i in range(n_engines)]

"""What an autopilot-log reader gives: a Source per sensor instance the file holds (boot times [us] and
columns already in the flight-log folder's names, SI units and frames), the RawLog of all of them, and
the options a log cannot say about itself; plus the unit and time conversions the readers share.
sensors.formats.ulog and sensors.formats.dataflash fill these, sensors.formats.conversion writes them.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass
class ConvertOptions:
    """What a log cannot say about itself.

    surface_throw: full-scale deflection of elevator, aileron, rudder [rad]: a normalised command of 1
        (PX4 actuator_controls, ArduPilot servo output at SERVOn_MAX) is this deflection; without it no
        controls stream is written (the twin then has no moments to work with).
    date: ISO 8601 UTC instant of the log's t = 0; overrides the GPS's time.
    aircraft: the aircraft name to record in meta.toml (the estimator's twin).
    sensors: a sensor preset (name or .toml, docs/sensors.md) describing the instruments: their lever
        arms, GPS delay, lags and noise go into meta.toml's [sensors] for the estimator; without it the
        estimator takes no lever arm, delay or lag.
    min_fix: lowest GPS fix type kept (3: 3-D fix).
    """

    surface_throw: tuple[float, float, float] | None = None
    date: str | None = None
    aircraft: str | None = None
    sensors: str | None = None
    min_fix: int = 3


@dataclass
class Source:
    """One sensor instance as the log holds it, in flight-log units (readers fill this).

    stream: the flight-log stream (imu, gps, mag, baro, pitot, vanes, tat, controls, engine);
    instance: the autopilot's instance number, or None for its selected/voted topic;
    origin: where in the file, e.g. "vehicle_air_data" or "BARO I=1"; t_us: boot time [us];
    columns: {flight-log column: array} without t; device_id: the driver's id (0: a phantom), if logged.
    """

    stream: str
    instance: int | None
    origin: str
    t_us: np.ndarray
    columns: dict[str, np.ndarray]
    device_id: int | None = None
    fields: dict[str, str] = field(default_factory=dict)   # flight-log column -> the file's field(s)
    skipped: dict[str, int] = field(default_factory=dict)  # reason -> rows left out (counted by clean)
    invalid: dict[str, np.ndarray] = field(default_factory=dict)  # reason -> rows the log marks invalid

    def drop(self, reason: str, mask) -> None:
        """Leave out the rows where mask is True (the log says they are not measurements), counted."""
        mask = np.asarray(mask, dtype=bool)
        if mask.any():
            self.invalid[reason] = self.invalid[reason] | mask if reason in self.invalid else mask


@dataclass
class RawLog:
    """What a reader returns: every source found, and what it could not use."""

    format: str                     # "px4-ulog" or "ardupilot-dataflash"
    path: Path
    firmware: str
    sources: list[Source]
    utc_minus_boot_us: float | None  # UTC [us since 1970] - boot time [us], from the GPS; None if unknown
    dropped: list[dict] = field(default_factory=list)   # {origin, reason}
    notes: list[str] = field(default_factory=list)
    primary: dict[str, int] = field(default_factory=dict)  # stream -> instance the autopilot used


def gps_time_to_utc_us(week: int, ms_of_week: float, leap_seconds: int = 18) -> float:
    """GPS week and milliseconds of week -> UTC [us since 1970] (GPS epoch 1980-01-06; 18 leap seconds
    since 2017-01-01)."""
    gps_epoch_us = 315964800.0e6
    return gps_epoch_us + (week * 604800.0 + ms_of_week * 1e-3 - leap_seconds) * 1e6


def controls_from_normalised(elev_up, roll_right, yaw_right, throttle, throw) -> dict[str, np.ndarray]:
    """The flight-log controls from normalised commands (+1 = full nose-up, right-roll, right-yaw
    authority; throttle 0..1) and the full-scale throw (elevator, aileron, rudder) [rad]. The signs are
    the format's: elevator > 0 trailing edge down (nose down), aileron > 0 rolls left, rudder > 0 yaws left."""
    te, ta, tr = throw
    n = len(throttle)
    return {"elevator": -te * np.asarray(elev_up, float), "aileron": -ta * np.asarray(roll_right, float),
            "rudder": -tr * np.asarray(yaw_right, float), "throttle": np.clip(np.asarray(throttle, float), 0.0, 1.0),
            "flaps": np.zeros(n)}


def rpm_to_rad_s(rpm) -> np.ndarray:
    return np.asarray(rpm, dtype=float) * (2.0 * math.pi / 60.0)

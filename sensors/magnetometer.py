"""Three-axis magnetometer: the World Magnetic Model field at the aircraft, rotated into the body.

    m_body = R^T m_ned(lat, lon, alt, date) + b_hard + n       [nT]

m_ned comes from WMM2025 (package pygeomag); the field changes by a few nT per km, so it is evaluated
once a second along the track and interpolated. A magnetometer disturbance fault adds a body-axis field.
"""
from __future__ import annotations

import datetime as _dt
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from pygeomag import GeoMag

from airtwin.dynamics.rotations import quat_to_dcm_array
from airtwin.sensors.channel import ChannelConfig, measure


def _mag_default():
    return ChannelConfig(noise_std=150.0, sample_time=0.02)


@dataclass(frozen=True)
class MagnetometerConfig:
    channel: ChannelConfig = field(default_factory=_mag_default)  # nT
    hard_iron: tuple[float, float, float] = (0.0, 0.0, 0.0)       # constant body-axis bias [nT]

    def __post_init__(self):
        self.channel.check_axes(3, "channel")


def decimal_year(iso_date: str, t: float = 0.0) -> float:
    """ISO 8601 UTC date plus t seconds -> decimal year (as the WMM takes it)."""
    d = _dt.datetime.fromisoformat(iso_date.replace("Z", "+00:00"))
    if d.tzinfo is None:
        d = d.replace(tzinfo=_dt.timezone.utc)
    d = d + _dt.timedelta(seconds=float(t))
    start = _dt.datetime(d.year, 1, 1, tzinfo=_dt.timezone.utc)
    end = _dt.datetime(d.year + 1, 1, 1, tzinfo=_dt.timezone.utc)
    return d.year + (d - start).total_seconds() / (end - start).total_seconds()


@lru_cache(maxsize=1)
def _geomag():
    return GeoMag()


def wmm_field_ned(lat_deg: float, lon_deg: float, alt_m: float, year: float) -> np.ndarray:
    """World Magnetic Model field (north, east, down) [nT] at a geodetic point (alt above ellipsoid, m)."""
    r = _geomag().calculate(glat=float(lat_deg), glon=float(lon_deg), alt=float(alt_m) / 1000.0,
                            time=float(year), allow_date_outside_lifespan=True)
    return np.array([r.x, r.y, r.z])


def field_along_track(truth: dict, date: str, every: float = 1.0) -> np.ndarray:
    """m_ned at every truth sample (N, 3) [nT], from WMM evaluations every `every` seconds."""
    t = truth["t"]
    tk = np.arange(t[0], t[-1] + every, every)
    lat = np.interp(tk, t, truth["lat"])
    lon = np.interp(tk, t, truth["lon"])
    alt = np.interp(tk, t, truth["alt"])
    year0 = decimal_year(date)
    seconds_per_year = 365.25 * 86400.0
    f = np.array([wmm_field_ned(a, o, h, year0 + tt / seconds_per_year) for a, o, h, tt in zip(lat, lon, alt, tk)])
    return np.column_stack([np.interp(t, tk, f[:, i]) for i in range(3)])


def measure_magnetometer(truth: dict, date: str, cfg: MagnetometerConfig, rng,
                         disturbance: np.ndarray | None = None) -> tuple[dict, object]:
    """mag.csv columns t, mx, my, mz [nT, body]; disturbance: extra body field per truth sample (N, 3)."""
    R = quat_to_dcm_array(np.column_stack([truth["qw"], truth["qx"], truth["qy"], truth["qz"]]))
    m_body = np.einsum("nji,nj->ni", R, field_along_track(truth, date)) + np.asarray(cfg.hard_iron)
    if disturbance is not None:
        m_body = m_body + disturbance
    m = measure(truth["t"], m_body, cfg.channel, rng)
    return {"t": m.t, "mx": m.y[:, 0], "my": m.y[:, 1], "mz": m.y[:, 2]}, m

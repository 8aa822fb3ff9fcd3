"""Earth model of the simulator and of every reader: flat Earth, constant gravity, WGS84 geodesy.

The local navigation frame is NED with its origin at (lat0, lon0, alt0). Geodetic coordinates map to it
by the equirectangular (curvilinear) projection at the origin, exactly invertible:

    n = (lat - lat0) (R_M + alt0),   e = (lon - lon0) (R_N + alt0) cos(lat0),   d = alt0 - alt

with R_M, R_N the WGS84 meridian and prime-vertical radii at lat0. Altitudes are heights above the WGS84
ellipsoid; the simulator takes the geoid as coincident with it, so ISA altitude = ellipsoid height.
Gravity is constant, g = G0 along +down (flat Earth: no curvature, no Earth rate, no transport rate).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from airtwin.dynamics.atmosphere import G0  # standard gravity [m/s^2], the one constant g of the flat Earth

WGS84_A = 6378137.0                 # semi-major axis [m]
WGS84_F = 1.0 / 298.257223563       # flattening
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)


def earth_radii(lat: float) -> tuple[float, float]:
    """(R_M, R_N): meridian and prime-vertical radii of curvature [m] at geodetic latitude lat [rad]."""
    s2 = math.sin(lat) ** 2
    w = math.sqrt(1.0 - WGS84_E2 * s2)
    return WGS84_A * (1.0 - WGS84_E2) / w ** 3, WGS84_A / w


@dataclass(frozen=True)
class LocalFrame:
    """Origin of the local NED frame: lat0, lon0 [rad], alt0 [m, ellipsoid]."""

    lat0: float
    lon0: float
    alt0: float

    def _scales(self) -> tuple[float, float]:
        rm, rn = earth_radii(self.lat0)
        return rm + self.alt0, (rn + self.alt0) * math.cos(self.lat0)

    def to_geodetic(self, n, e, d):
        """NED [m] -> (lat [rad], lon [rad], alt [m]); works on floats and numpy arrays."""
        sn, se = self._scales()
        return self.lat0 + np.asarray(n) / sn, self.lon0 + np.asarray(e) / se, self.alt0 - np.asarray(d)

    def to_ned(self, lat, lon, alt):
        """(lat [rad], lon [rad], alt [m]) -> NED [m]; inverse of to_geodetic."""
        sn, se = self._scales()
        return ((np.asarray(lat) - self.lat0) * sn, (np.asarray(lon) - self.lon0) * se,
                self.alt0 - np.asarray(alt))

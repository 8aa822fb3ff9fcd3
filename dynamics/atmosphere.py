"""International Standard Atmosphere (ICAO 1993), -5 km to 47 km geopotential, with a temperature offset.

Geometric altitude h [m] maps to geopotential altitude H = r h / (r + h), r = 6356766 m. In each layer
with base (H_b, T_b, p_b) and lapse rate L [K/m]:

    T = T_b + L (H - H_b)
    p = p_b (T / T_b)^(-g0 / (L R))          (L != 0)
    p = p_b exp(-g0 (H - H_b) / (R T_b))     (L == 0)

Layers: L = -6.5 K/km from the ground (T0 = 288.15 K, p0 = 101325 Pa; extended down to -5 km),
isothermal 11-20 km, +1.0 K/km 20-32 km, +2.8 K/km 32-47 km. Base pressures follow from p0 and the
laws above, so the profile is continuous by construction.

`Atmosphere.at` is the simulator's per-step call (pure Python floats); `Atmosphere.arrays` and
`pressure_altitude` are numpy-vectorised for post-processing and sensor models.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

R_AIR = 287.05287                      # specific gas constant of dry air [J/(kg K)]
GAMMA_AIR = 1.4                        # ratio of specific heats [-]
G0 = 9.80665                           # standard gravity [m/s^2]
P0 = 101325.0                          # sea-level pressure [Pa]
T0 = 288.15                            # sea-level temperature [K]
EARTH_RADIUS_GEOPOTENTIAL = 6356766.0  # Earth radius used for geopotential altitude [m]

ALT_MIN = -5000.0                      # validity range of geometric altitude [m]
ALT_MAX = 47000.0

# (H_base [m], lapse [K/m]); the first layer starts at H = 0 but also serves -5 km..0.
_LAYER_DEF = ((0.0, -6.5e-3), (11000.0, 0.0), (20000.0, 1.0e-3), (32000.0, 2.8e-3))


def _build_layers() -> tuple[tuple[float, float, float, float, float], ...]:
    """(H_b, T_b, p_b, L, -g0/(L R) or -g0/(R T_b)) per layer, integrated upwards from (T0, P0)."""
    layers = []
    tb, pb = T0, P0
    for i, (hb, lapse) in enumerate(_LAYER_DEF):
        k = -G0 / (lapse * R_AIR) if lapse != 0.0 else -G0 / (R_AIR * tb)
        layers.append((hb, tb, pb, lapse, k))
        if i + 1 < len(_LAYER_DEF):
            dh = _LAYER_DEF[i + 1][0] - hb
            t_top = tb + lapse * dh
            pb = pb * (t_top / tb) ** k if lapse != 0.0 else pb * math.exp(k * dh)
            tb = t_top
    return tuple(layers)


_LAYERS = _build_layers()
_H_BASES = np.array([layer[0] for layer in _LAYERS])
_T_ISA_MIN = 216.65                    # coldest ISA temperature in range (11-20 km) [K]


def geopotential_altitude(h):
    """H = r h / (r + h) [m] of geometric altitude h [m]; floats or arrays."""
    return EARTH_RADIUS_GEOPOTENTIAL * h / (EARTH_RADIUS_GEOPOTENTIAL + h)


def geometric_altitude(H):
    """h = r H / (r - H) [m] of geopotential altitude H [m]; inverse of geopotential_altitude."""
    return EARTH_RADIUS_GEOPOTENTIAL * H / (EARTH_RADIUS_GEOPOTENTIAL - H)


def _isa_scalar(alt: float) -> tuple[float, float]:
    """(p_ISA [Pa], T_ISA [K]) at geometric altitude alt [m]; pure Python."""
    if not ALT_MIN <= alt <= ALT_MAX:  # also rejects NaN
        raise ValueError(f"altitude {alt!r} m outside the ISA model range [{ALT_MIN}, {ALT_MAX}] m")
    H = EARTH_RADIUS_GEOPOTENTIAL * alt / (EARTH_RADIUS_GEOPOTENTIAL + alt)
    # Most flying is in the troposphere, so test the layers bottom-up.
    if H < 11000.0:
        hb, tb, pb, lapse, k = _LAYERS[0]
    elif H < 20000.0:
        hb, tb, pb, lapse, k = _LAYERS[1]
        return pb * math.exp(k * (H - hb)), tb
    elif H < 32000.0:
        hb, tb, pb, lapse, k = _LAYERS[2]
    else:
        hb, tb, pb, lapse, k = _LAYERS[3]
    t = tb + lapse * (H - hb)
    return pb * (t / tb) ** k, t


def _isa_arrays(alt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(p_ISA [Pa], T_ISA [K]) at geometric altitudes alt [m]; vectorised."""
    alt = np.asarray(alt, dtype=float)
    bad = ~((alt >= ALT_MIN) & (alt <= ALT_MAX))
    if np.any(bad):
        raise ValueError(f"altitude {alt[bad].flat[0]!r} m (and {int(bad.sum()) - 1} more) outside the "
                         f"ISA model range [{ALT_MIN}, {ALT_MAX}] m")
    H = np.asarray(geopotential_altitude(alt))
    idx = np.clip(np.searchsorted(_H_BASES, H, side="right") - 1, 0, len(_LAYERS) - 1)
    p = np.empty_like(H)
    t = np.empty_like(H)
    for i, (hb, tb, pb, lapse, k) in enumerate(_LAYERS):
        m = idx == i
        dh = H[m] - hb
        t[m] = tb + lapse * dh
        p[m] = pb * np.exp(k * dh) if lapse == 0.0 else pb * (t[m] / tb) ** k
    return p, t


_P_MIN = _isa_scalar(ALT_MAX)[0]
_P_MAX = _isa_scalar(ALT_MIN)[0]
_P_BASES = np.array([layer[2] for layer in _LAYERS])


def pressure_altitude(p):
    """Geometric altitude [m] at which the ISA pressure equals p [Pa]; inverse of the pressure law.

    Per layer: H = H_b + (T_b / L) ((p / p_b)^(1/k) - 1), k = -g0/(L R); isothermal: H = H_b + ln(p/p_b)/k;
    then h = r H / (r - H). Vectorised; returns a float for scalar input. Raises ValueError for NaN or
    pressures outside the model range (the ISA pressures at 47 km and -5 km).
    """
    p_arr = np.asarray(p, dtype=float)
    # A relative 1e-12 slack lets pressures computed at the range ends themselves round-trip.
    bad = ~((p_arr >= _P_MIN * (1.0 - 1e-12)) & (p_arr <= _P_MAX * (1.0 + 1e-12)))
    if np.any(bad):
        raise ValueError(f"pressure {p_arr[bad].flat[0]!r} Pa outside the ISA model range "
                         f"[{_P_MIN:.6g}, {_P_MAX:.6g}] Pa (altitude {ALT_MIN} to {ALT_MAX} m)")
    # Pressure falls with height: layer i holds p_b[i] >= p > p_b[i+1].
    idx = np.clip(np.searchsorted(-_P_BASES, -p_arr, side="right") - 1, 0, len(_LAYERS) - 1)
    H = np.empty_like(p_arr)
    for i, (hb, tb, pb, lapse, k) in enumerate(_LAYERS):
        m = idx == i
        ratio = p_arr[m] / pb
        H[m] = hb + np.log(ratio) / k if lapse == 0.0 else hb + tb / lapse * (ratio ** (1.0 / k) - 1.0)
    h = geometric_altitude(H)
    return float(h) if h.ndim == 0 else h


class AtmosphereState(NamedTuple):
    """Air properties as numpy arrays: rho [kg/m^3], p [Pa], T [K], a [m/s]."""

    rho: np.ndarray
    p: np.ndarray
    T: np.ndarray
    a: np.ndarray


@dataclass(frozen=True)
class Atmosphere:
    """ISA with a temperature offset delta_t [K] (an "ISA+dT" day).

    Convention: the pressure is the ISA pressure at the geopotential altitude, so pressure altitude equals
    altitude whatever delta_t; only temperature moves:

        p = p_ISA(H),  T = T_ISA(H) + delta_t,  rho = p / (R T),  a = sqrt(gamma R T)

    (A hydrostatically consistent hot day would also shift p aloft; we keep p fixed so that barometric
    altitude stays the truth altitude and delta_t acts on density and Mach only.)
    """

    delta_t: float = 0.0

    def __post_init__(self):
        if not math.isfinite(self.delta_t) or _T_ISA_MIN + self.delta_t <= 0.0:
            raise ValueError(f"delta_t must be finite and keep T > 0 K (T_ISA >= {_T_ISA_MIN} K); "
                             f"got {self.delta_t!r}")

    def at(self, alt: float) -> tuple[float, float, float, float]:
        """(rho [kg/m^3], p [Pa], T [K], a [m/s]) at geometric altitude alt [m]; pure-Python hot path.

        Raises ValueError for NaN or alt outside [-5000, 47000] m.
        """
        p, t = _isa_scalar(alt)
        t += self.delta_t
        return p / (R_AIR * t), p, t, math.sqrt(GAMMA_AIR * R_AIR * t)

    def arrays(self, alt: np.ndarray) -> AtmosphereState:
        """Vectorised `at`: AtmosphereState of arrays shaped like alt [m]."""
        p, t = _isa_arrays(alt)
        t = t + self.delta_t
        return AtmosphereState(*(np.asarray(x) for x in (p / (R_AIR * t), p, t, np.sqrt(GAMMA_AIR * R_AIR * t))))

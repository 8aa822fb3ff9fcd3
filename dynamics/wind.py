"""Wind: steady mean wind with shear, Dryden turbulence (MIL-F-8785C as in JSBSim), discrete 1-cos gusts.

Every wind vector here is the air-mass velocity in NED [m/s], i.e. where the air moves TO. Input files
give meteorological directions (where the wind comes FROM); `wind_from` converts.

Per-step calls (`MeanWind.ned`, `DrydenTurbulence.step/ned`, `Gust.ned`, `WindField.step/ned`) are pure
Python floats with `math`: they run 100 times per simulated second.
"""
from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import dataclass
from typing import Sequence

import numpy as np

FT = 0.3048                   # m per ft
KT = 1852.0 / 3600.0          # m/s per kt

INTENSITIES = ("none", "light", "moderate", "severe")
SHEAR_MODELS = ("none", "power", "table")


def wind_from(speed: float, from_dir: float) -> tuple[float, float]:
    """(wn, we) [m/s] of a wind of `speed` [m/s] blowing FROM `from_dir` [rad, clockwise from north].

    wn = -speed cos(from_dir), we = -speed sin(from_dir): a wind from the west (3 pi/2) has we = +speed.
    """
    return -speed * math.cos(from_dir), -speed * math.sin(from_dir)


def _finite(name: str, value) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number, got {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return v


# --------------------------------------------------------------------------------------------------
# Mean wind


_MODE = {"none": 0, "power": 1, "table": 2}


@dataclass(frozen=True)
class MeanWind:
    """Steady wind, optionally varying with height above ground h [m] (shear).

    shear = "none":  (wn, we) = wind_from(speed, from_dir) at all heights.
    shear = "power": speed(h) = speed (max(h, 1) / ref_alt)^exponent, direction from_dir.
    shear = "table": wn, we interpolated linearly in h between rows (table_alt [m], table_speed [m/s],
                     table_from_dir [rad]) and held constant beyond the ends; speed/from_dir unused.
    Components are interpolated (not speed and direction) so that a veer through north is well behaved.
    """

    speed: float = 0.0
    from_dir: float = 0.0
    shear: str = "none"
    ref_alt: float = 10.0
    exponent: float = 1.0 / 7.0
    table_alt: tuple[float, ...] = ()
    table_speed: tuple[float, ...] = ()
    table_from_dir: tuple[float, ...] = ()

    def __post_init__(self):
        # Hot-path data (_mode, _wn, _we, _dwn, _dwe) are plain instance attributes, not dataclass
        # fields, so they stay out of repr, ==, and dataclasses.asdict.
        s = object.__setattr__
        if self.shear not in _MODE:
            raise ValueError(f"shear must be one of {SHEAR_MODELS}, got {self.shear!r}")
        speed = _finite("speed", self.speed)
        if speed < 0.0:
            raise ValueError(f"speed must be >= 0 m/s, got {self.speed!r}")
        s(self, "speed", speed)
        s(self, "from_dir", _finite("from_dir", self.from_dir))
        s(self, "ref_alt", _finite("ref_alt", self.ref_alt))
        s(self, "exponent", _finite("exponent", self.exponent))
        if self.ref_alt <= 0.0:
            raise ValueError(f"ref_alt must be > 0 m, got {self.ref_alt!r}")
        names = ("table_alt", "table_speed", "table_from_dir")
        cols = []
        for name in names:
            raw = getattr(self, name)
            try:
                col = tuple(_finite(f"{name}[{i}]", v) for i, v in enumerate(raw))
            except TypeError:
                raise ValueError(f"{name} must be a sequence of numbers, got {raw!r}") from None
            s(self, name, col)
            cols.append(col)
        alt, spd, fdir = cols
        s(self, "_mode", _MODE[self.shear])
        s(self, "_dwn", ())
        s(self, "_dwe", ())

        if self.shear != "table":
            for name, col in zip(names, cols):
                if col:
                    raise ValueError(f"{name} is given but shear is {self.shear!r}; use shear='table'")
            wn, we = wind_from(self.speed, self.from_dir)
            s(self, "_wn", (wn,))
            s(self, "_we", (we,))
            return

        if len(spd) != len(alt):
            raise ValueError(f"table_speed has {len(spd)} rows but table_alt has {len(alt)}")
        if len(fdir) != len(alt):
            raise ValueError(f"table_from_dir has {len(fdir)} rows but table_alt has {len(alt)}")
        if len(alt) < 2:
            raise ValueError(f"table_alt needs at least 2 rows, got {len(alt)}")
        for i in range(len(alt) - 1):
            if not alt[i + 1] > alt[i]:
                raise ValueError(f"table_alt must be strictly increasing: table_alt[{i + 1}] = {alt[i + 1]} "
                                 f"<= table_alt[{i}] = {alt[i]}")
        for i, v in enumerate(spd):
            if v < 0.0:
                raise ValueError(f"table_speed[{i}] must be >= 0 m/s, got {v}")
        comps = [wind_from(v, d) for v, d in zip(spd, fdir)]
        wn = tuple(c[0] for c in comps)
        we = tuple(c[1] for c in comps)
        s(self, "_wn", wn)
        s(self, "_we", we)
        s(self, "_dwn", tuple((wn[i + 1] - wn[i]) / (alt[i + 1] - alt[i]) for i in range(len(alt) - 1)))
        s(self, "_dwe", tuple((we[i + 1] - we[i]) / (alt[i + 1] - alt[i]) for i in range(len(alt) - 1)))

    def _segment(self, h: float) -> int:
        """Table segment index holding h, -1 below the table, len-1 above; ValueError for NaN."""
        alt = self.table_alt
        if alt[0] < h < alt[-1]:
            return bisect_right(alt, h) - 1
        if h >= alt[-1]:
            return len(alt) - 1
        if h <= alt[0]:
            return -1
        raise ValueError(f"alt_agl must be a number, got {h!r}")

    def ned(self, alt_agl: float) -> tuple[float, float, float]:
        """(wn, we, wd) [m/s] of the mean wind at height alt_agl [m] above ground; wd = 0."""
        mode = self._mode
        if mode == 0:
            return self._wn[0], self._we[0], 0.0
        if mode == 1:
            if alt_agl > 1.0:
                h = alt_agl
            elif alt_agl <= 1.0:
                h = 1.0
            else:
                raise ValueError(f"alt_agl must be a number, got {alt_agl!r}")
            f = (h / self.ref_alt) ** self.exponent
            return self._wn[0] * f, self._we[0] * f, 0.0
        j = self._segment(alt_agl)
        if j < 0:
            return self._wn[0], self._we[0], 0.0
        wn, we = self._wn, self._we
        if j == len(wn) - 1:
            return wn[j], we[j], 0.0
        dh = alt_agl - self.table_alt[j]
        return wn[j] + self._dwn[j] * dh, we[j] + self._dwe[j] * dh, 0.0

    def gradient(self, alt_agl: float) -> tuple[float, float, float]:
        """(dwn/dh, dwe/dh, 0) [1/s]: change of the mean wind per metre of height h above ground.

        Power law: d/dh = exponent speed(h) / h for h > 1 m, 0 below (the law is clamped at 1 m).
        Table: slope of the segment holding h (the upper one at a breakpoint), 0 beyond the ends.
        """
        mode = self._mode
        if mode == 0:
            return 0.0, 0.0, 0.0
        if mode == 1:
            if not alt_agl > 1.0:
                if alt_agl <= 1.0:
                    return 0.0, 0.0, 0.0
                raise ValueError(f"alt_agl must be a number, got {alt_agl!r}")
            g = self.exponent * (alt_agl / self.ref_alt) ** self.exponent / alt_agl
            return self._wn[0] * g, self._we[0] * g, 0.0
        j = self._segment(alt_agl)
        if j < 0 or j == len(self._wn) - 1:
            return 0.0, 0.0, 0.0
        return self._dwn[j], self._dwe[j], 0.0


# --------------------------------------------------------------------------------------------------
# Dryden turbulence scales (MIL-F-8785C, as implemented in JSBSim FGWinds)

_W20_KT = {"none": 0.0, "light": 15.0, "moderate": 30.0, "severe": 45.0}  # wind at 20 ft [kt]
# High-altitude sigma [ft/s] vs altitude [ft] (MIL-F-8785C Fig. 7 exceedance curves: light 1e-2,
# moderate 1e-3, severe 1e-5).
_POE_ALT_FT = (500.0, 1750.0, 3750.0, 7500.0, 15000.0, 25000.0, 35000.0)
_POE_SIGMA_FTS = {
    "none": (0.0,) * 7,
    "light": (6.6, 6.9, 7.4, 6.7, 4.6, 2.7, 0.4),
    "moderate": (8.6, 9.6, 10.6, 10.1, 8.0, 6.6, 5.0),
    "severe": (15.6, 17.6, 23.0, 23.6, 22.1, 20.0, 16.0),
}
_H_MIN_FT = 10.0              # the low-altitude law has L_w = h: keep L > 0 on the ground
_L_HIGH_FT = 1750.0


def _check_intensity(intensity: str) -> None:
    if intensity not in _W20_KT:
        raise ValueError(f"turbulence intensity must be one of {INTENSITIES}, got {intensity!r}")


def _poe_sigma(h_ft: float, row: tuple[float, ...]) -> float:
    """Exceedance-table sigma [ft/s] at h_ft, linear in altitude, constant beyond the table."""
    if h_ft <= _POE_ALT_FT[0]:
        return row[0]
    if h_ft >= _POE_ALT_FT[-1]:
        return row[-1]
    j = bisect_right(_POE_ALT_FT, h_ft) - 1
    x0 = _POE_ALT_FT[j]
    return row[j] + (row[j + 1] - row[j]) * (h_ft - x0) / (_POE_ALT_FT[j + 1] - x0)


def _scales_si(h_m: float, w20_fts: float, row: tuple[float, ...], sig2000_fts: float):
    """(sigma_u, sigma_v, sigma_w [m/s], L_u, L_v, L_w [m]) at height h_m; see dryden_scales."""
    h = h_m / FT
    if h < _H_MIN_FT:
        h = _H_MIN_FT
    if h <= 1000.0:
        d = 0.177 + 0.000823 * h
        lu = h / d ** 1.2
        sw = 0.1 * w20_fts
        su = sw / d ** 0.4
        return su * FT, su * FT, sw * FT, lu * FT, lu * FT, h * FT
    if h >= 2000.0:
        s = _poe_sigma(h, row) * FT
        return s, s, s, _L_HIGH_FT * FT, _L_HIGH_FT * FT, _L_HIGH_FT * FT
    # At 1000 ft d = 0.177 + 0.823 = 1, so the low-altitude model gives L = 1000 ft and
    # sigma = 0.1 W20 for all three axes; blend linearly to the high-altitude values at 2000 ft.
    f = (h - 1000.0) / 1000.0
    s0 = 0.1 * w20_fts
    s = (s0 + f * (sig2000_fts - s0)) * FT
    L = (1000.0 + f * (_L_HIGH_FT - 1000.0)) * FT
    return s, s, s, L, L, L


def dryden_scales(alt_agl: float, intensity: str
                  ) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """((sigma_u, sigma_v, sigma_w) [m/s], (L_u, L_v, L_w) [m]) at height alt_agl [m] above ground.

    With h in ft (clamped to >= 10 ft) and W20 = 15/30/45 kt (light/moderate/severe):
      h <= 1000 ft:  L_w = h, L_u = L_v = h / (0.177 + 0.000823 h)^1.2,
                     sigma_w = 0.1 W20, sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4
      h >= 2000 ft:  L = 1750 ft, sigma from the MIL-F-8785C exceedance table (linear in h)
      in between:    linear in h between the values at 1000 ft and at 2000 ft.
    "none" gives zero sigmas (the scale lengths are still returned).
    """
    _check_intensity(intensity)
    h = float(alt_agl)
    if math.isnan(h):
        raise ValueError("alt_agl is NaN")
    row = _POE_SIGMA_FTS[intensity]
    su, sv, sw, lu, lv, lw = _scales_si(h, _W20_KT[intensity] * KT / FT, row, _poe_sigma(2000.0, row))
    return (su, sv, sw), (lu, lv, lw)


# --------------------------------------------------------------------------------------------------
# Dryden shaping filters

_SQRT2 = math.sqrt(2.0)
_C1 = math.sqrt(1.5)                 # output weights of the normalised second-order state (see below)
_C2 = 0.5 * (1.0 - math.sqrt(3.0))
_BLOCK = 4096                        # rows of 5 normals drawn per refill


def _second_order_step(x: float, x1: float, x2: float, n1: float, n2: float) -> tuple[float, float]:
    """One exact step of the v/w shaping filter's normalised states (see DrydenTurbulence.step).

    Q12, Q22 are built on expm1 so that small y loses little to cancellation: relative error ~ 6 eps / y^2,
    below 1e-6 for V dt / L > 1e-5 (cruise at 100 Hz is ~1e-3)."""
    e = math.exp(-x)
    y = 2.0 * x
    ey = e * e
    q11 = -math.expm1(-y)
    p2 = q11 - y * ey
    q12 = p2 / _SQRT2
    q22 = p2 - 0.5 * y * y * ey
    l11 = math.sqrt(q11)
    l21 = q12 / l11
    l22 = q22 - l21 * l21
    l22 = math.sqrt(l22) if l22 > 0.0 else 0.0
    return e * x1 + l11 * n1, e * (_SQRT2 * x * x1 + x2) + l21 * n1 + l22 * n2


class DrydenTurbulence:
    """Dryden gusts (u_g, v_g, w_g) [m/s] from white noise through the MIL-F-8785C shaping filters:

        H_u(s) = sigma_u sqrt(2 L_u/(pi V)) / (1 + T_u s),                        T = L / V
        H_v(s) = sigma_v sqrt(L_v/(pi V)) (1 + sqrt(3) T_v s) / (1 + T_v s)^2,    H_w likewise.

    (The sqrt(.../(pi V)) gains make each output variance sigma^2 for unit-spectral-density noise.)
    Each filter is realised as sigma times a unit-variance state-space process (the state stays in its
    stationary distribution when V or L change, so the variance is sigma^2 at every step, and a change
    of sigma with altitude scales the output smoothly). Autocorrelations: u: exp(-tau/T_u);
    v, w: exp(-tau/T) (1 - tau/(2 T)).

    Discretisation is exact for V, L held over the step (transition exp(A dt), noise covariance
    P - Phi P Phi^T), rather than Euler-Maruyama: at 100 Hz, V dt / L is ~1e-3 in cruise, but near the
    ground L_w -> 10 ft and V dt / L_w reaches ~0.2, where Euler would bias the variance by ~10 %.
    The state is drawn from the stationary distribution at construction, so there is no start-up
    transient; the output is zero until the first step() sets the scales.
    """

    __slots__ = ("intensity", "seed", "dt", "_off", "_rng", "_buf", "_i", "_w20", "_row", "_s2000",
                 "_xu", "_v1", "_v2", "_w1", "_w2", "_ug", "_vg", "_wg")

    def __init__(self, intensity: str, seed: int | None = None, dt: float = 0.01):
        _check_intensity(intensity)
        dt = _finite("dt", dt)
        if dt <= 0.0:
            raise ValueError(f"dt must be > 0 s, got {dt!r}")
        self.intensity = intensity
        self.seed = seed
        self.dt = dt
        self._off = intensity == "none"
        self._row = _POE_SIGMA_FTS[intensity]
        self._w20 = _W20_KT[intensity] * KT / FT
        self._s2000 = _poe_sigma(2000.0, self._row)
        self._ug = self._vg = self._wg = 0.0
        self._xu = self._v1 = self._v2 = self._w1 = self._w2 = 0.0
        self._rng = np.random.Generator(np.random.PCG64(seed))
        self._buf: list = []
        self._i = 0
        if self._off:
            return
        # Stationary start: x_u ~ N(0,1); (x1, x2) ~ N(0, [[1, r], [r, 1]]), r = 1/sqrt(2).
        n0, n1, n2, n3, n4 = self._next()
        self._xu = n0
        self._v1, self._v2 = n1, (n1 + n2) / _SQRT2
        self._w1, self._w2 = n3, (n3 + n4) / _SQRT2

    def _next(self) -> list:
        i = self._i
        if i >= len(self._buf):
            # .tolist() so the hot path indexes Python floats, not numpy scalars.
            self._buf = self._rng.standard_normal((_BLOCK, 5)).tolist()
            i = 0
        self._i = i + 1
        return self._buf[i]

    def step(self, alt_agl: float, V: float) -> None:
        """Advance the filters by dt at airspeed V [m/s] (clamped to >= 1) and height alt_agl [m].

        u (first order, unit variance, x = V dt / L_u):
            x_u <- e^-x x_u + sqrt(1 - e^-2x) n
        v, w (normalised states x1, x2 with x' = a [[-1, 0], [sqrt 2, -1]] x + ..., a = V / L):
            Phi = e^-x [[1, 0], [sqrt(2) x, 1]],  Q = P - Phi P Phi^T,  P = [[1, r], [r, 1]], r = 1/sqrt 2
            Q11 = 1 - e^-y,  Q12 = r (1 - e^-y (1 + y)),  Q22 = 1 - e^-y (1 + y + y^2/2),  y = 2x
            output = sqrt(3/2) x1 + (1 - sqrt 3)/2 x2  (realises (1 + sqrt3 T s)/(1 + T s)^2, unit variance)
        """
        if self._off:
            return
        if V < 1.0:
            V = 1.0
        su, sv, sw, lu, lv, lw = _scales_si(alt_agl, self._w20, self._row, self._s2000)
        n0, n1, n2, n3, n4 = self._next()
        vdt = V * self.dt
        exp, expm1, sqrt = math.exp, math.expm1, math.sqrt

        x = vdt / lu
        xu = exp(-x) * self._xu + sqrt(-expm1(-2.0 * x)) * n0
        self._xu = xu
        self._ug = su * xu

        self._v1, self._v2 = _second_order_step(vdt / lv, self._v1, self._v2, n1, n2)
        self._vg = sv * (_C1 * self._v1 + _C2 * self._v2)
        self._w1, self._w2 = _second_order_step(vdt / lw, self._w1, self._w2, n3, n4)
        self._wg = sw * (_C1 * self._w1 + _C2 * self._w2)

    def body_components(self) -> tuple[float, float, float]:
        """(u_g, v_g, w_g) [m/s]: current gusts along the turbulence axes (see ned)."""
        return self._ug, self._vg, self._wg

    def ned(self, psi: float) -> tuple[float, float, float]:
        """(wn, we, wd) [m/s]: gusts with u along the horizontal direction psi [rad], v to its right, w down.

        wn = u cos psi - v sin psi,  we = u sin psi + v cos psi,  wd = w.
        """
        if self._off:
            return 0.0, 0.0, 0.0
        c, s = math.cos(psi), math.sin(psi)
        u, v = self._ug, self._vg
        return u * c - v * s, u * s + v * c, self._wg


# --------------------------------------------------------------------------------------------------
# Discrete gust


@dataclass(frozen=True)
class Gust:
    """Discrete 1-cos gust in NED: v(t) = A/2 (1 - cos(2 pi (t - t_start)/duration)) on
    [t_start, t_start + duration], 0 elsewhere; peaks at A (amplitude [m/s]) at mid-duration."""

    t_start: float
    duration: float
    amplitude: tuple[float, float, float]

    def __post_init__(self):
        object.__setattr__(self, "t_start", _finite("t_start", self.t_start))
        duration = _finite("duration", self.duration)
        if duration <= 0.0:
            raise ValueError(f"duration must be > 0 s, got {self.duration!r}")
        object.__setattr__(self, "duration", duration)
        try:
            amp = tuple(_finite(f"amplitude[{i}]", a) for i, a in enumerate(self.amplitude))
        except TypeError:
            raise ValueError(f"amplitude must be 3 numbers (NED, m/s), got {self.amplitude!r}") from None
        if len(amp) != 3:
            raise ValueError(f"amplitude must be 3 numbers (NED, m/s), got {self.amplitude!r}")
        object.__setattr__(self, "amplitude", amp)

    def ned(self, t: float) -> tuple[float, float, float]:
        """(wn, we, wd) [m/s] of the gust at time t [s]."""
        tau = t - self.t_start
        if not 0.0 <= tau <= self.duration:
            return 0.0, 0.0, 0.0
        f = 0.5 * (1.0 - math.cos(2.0 * math.pi * tau / self.duration))
        a = self.amplitude
        return a[0] * f, a[1] * f, a[2] * f


# --------------------------------------------------------------------------------------------------
# Total wind


class WindField:
    """Mean wind + Dryden turbulence + discrete gusts, all NED air-mass velocity [m/s].

    Call step(alt_agl, V) once per simulator step (dt of the turbulence) and ned(t, alt_agl, psi) to read
    the wind at the current state (= mean.ned(alt_agl) + unsteady_ned(t, psi)).
    """

    __slots__ = ("mean", "turbulence", "gusts", "_turb")

    def __init__(self, mean: MeanWind, turbulence: DrydenTurbulence | None = None,
                 gusts: Sequence[Gust] = ()):
        if not isinstance(mean, MeanWind):
            raise TypeError(f"mean must be a MeanWind, got {type(mean).__name__}")
        if turbulence is not None and not isinstance(turbulence, DrydenTurbulence):
            raise TypeError(f"turbulence must be a DrydenTurbulence or None, "
                            f"got {type(turbulence).__name__}")
        gusts = tuple(gusts)
        for g in gusts:
            if not isinstance(g, Gust):
                raise TypeError(f"gusts must hold Gust objects, got {type(g).__name__}")
        self.mean = mean
        self.turbulence = turbulence
        self.gusts = gusts
        # "none" turbulence is skipped entirely on the hot path.
        self._turb = None if turbulence is None or turbulence.intensity == "none" else turbulence

    def step(self, alt_agl: float, V: float) -> None:
        """Advance the turbulence by its dt at height alt_agl [m] and airspeed V [m/s]."""
        if self._turb is not None:
            self._turb.step(alt_agl, V)

    def ned(self, t: float, alt_agl: float, psi: float) -> tuple[float, float, float]:
        """(wn, we, wd) [m/s] at time t [s], height alt_agl [m], turbulence axes along psi [rad]."""
        wn, we, wd = self.mean.ned(alt_agl)
        un, ue, ud = self.unsteady_ned(t, psi)
        return wn + un, we + ue, wd + ud

    def unsteady_ned(self, t: float, psi: float) -> tuple[float, float, float]:
        """(wn, we, wd) [m/s] of turbulence + gusts only: the part a simulator takes at a step's ends (and
        joins linearly across it) while it evaluates the mean wind (and its shear) at each stage."""
        wn = we = wd = 0.0
        if self._turb is not None:
            tn, te, td = self._turb.ned(psi)
            wn += tn
            we += te
            wd += td
        for g in self.gusts:
            gn, ge, gd = g.ned(t)
            wn += gn
            we += ge
            wd += gd
        return wn, we, wd

    def mean_gradient(self, alt_agl: float) -> tuple[float, float, float]:
        """(dwn/dh, dwe/dh, 0) [1/s] of the mean wind; see MeanWind.gradient."""
        return self.mean.gradient(alt_agl)

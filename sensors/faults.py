"""The fault library: air-data and aiding-sensor failures seen in service, modelled where the physics is.

Pneumatic faults change the pressure in a probe's lines (simulated at the truth rate); the transducer
then measures the wrong pressure honestly. Signal faults change an instrument's output samples.

| sensor                     | kind          | physics                                                         | magnitude, tau |
|----------------------------|---------------|-----------------------------------------------------------------|----------------|
| pitot, pitot_i             | bias          | output reads b m/s of TAS too fast (sudden bias, SB)            | b [m/s]        |
|                            | ramp          | b grows at rate k (slow ramp bias, SRB)                         | k [m/s^2]      |
|                            | drain_open    | ram port blocked, drain open: total line bleeds to static, qc->0 | -, tau [s] (3) |
|                            | trapped       | ram port and drain blocked: total pressure trapped; qc = p_t0 - p | -              |
|                            | partial       | partial blockage: qc line follows g qc with time constant tau    | g [-] (0.7), tau [s] (10) |
|                            | intermittent  | ice crystals: blocked (drain open) from t_start to t_end, clears | -, tau [s] (1) |
|                            | stuck         | output frozen at its last value                                 | -              |
|                            | erratic       | output noise of standard deviation s added                      | s [Pa] (100)   |
|                            | scale         | icing drift: output x (1 - k (t - t_start))                     | k [1/s] (0.005) |
| static                     | blocked       | static port blocked: static line trapped (barometer and every Pitot) | -          |
| alpha_vane, beta_vane      | stuck, bias, ramp | frozen / + b / + k (t - t_start)                            | b [rad], k [rad/s] |
| gps                        | outage        | no fixes                                                        | -              |
| mag                        | disturbance   | extra body-axis field                                           | vector [nT]    |

"pitot" means every probe at once (common mode); "pitot_2" one probe. After t_end a pneumatic fault clears
and the line recovers with a 1 s time constant; a signal fault simply stops.

Command-line form: SENSOR:KIND@T_START[-T_END][:key=value,...], e.g. ``pitot:trapped@120``,
``pitot_2:bias@60-90:magnitude=3``, ``mag:disturbance@30-40:vector=2000/0/0``.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

PNEUMATIC = {"drain_open", "trapped", "partial", "intermittent"}
KINDS = {
    "pitot": {"bias", "ramp", "drain_open", "trapped", "partial", "intermittent", "stuck", "erratic", "scale"},
    "static": {"blocked"},
    "alpha_vane": {"stuck", "bias", "ramp"},
    "beta_vane": {"stuck", "bias", "ramp"},
    "gps": {"outage"},
    "mag": {"disturbance"},
}
DEFAULT_MAGNITUDE = {"partial": 0.7, "erratic": 100.0, "scale": 0.005}
DEFAULT_TAU = {"drain_open": 3.0, "partial": 10.0, "intermittent": 1.0}
RECOVERY_TAU = 1.0     # a cleared line returns to the true pressure with this time constant [s]


@dataclass(frozen=True)
class Fault:
    """One injected fault: sensor, kind, start [s], end [s] (None: to the end), and its parameters."""

    sensor: str
    kind: str
    t_start: float
    t_end: float | None = None
    magnitude: float | None = None
    tau: float | None = None
    vector: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self):
        fam = family(self.sensor)
        if fam is None:
            raise ValueError(f"unknown sensor {self.sensor!r} (pitot, pitot_N, static, alpha_vane, beta_vane, "
                             "gps, mag)")
        if self.kind not in KINDS[fam]:
            raise ValueError(f"{self.sensor}: unknown fault kind {self.kind!r} (one of "
                             f"{', '.join(sorted(KINDS[fam]))})")
        if not math.isfinite(self.t_start) or self.t_start < 0:
            raise ValueError("t_start must be a finite time >= 0")
        if self.t_end is not None and not self.t_end > self.t_start:
            raise ValueError("t_end must be after t_start")
        if self.kind == "intermittent" and self.t_end is None:
            raise ValueError("an intermittent blockage needs t_end (when it clears)")
        if self.kind in ("bias", "ramp") and self.magnitude is None:
            raise ValueError(f"a {self.kind} fault needs a magnitude")
        if self.kind == "disturbance" and not any(self.vector):
            raise ValueError("a magnetometer disturbance needs a non-zero vector (nT)")
        if not all(math.isfinite(v) for v in (self.value, *self.vector)):
            raise ValueError("magnitude and vector must be finite numbers")
        if self.tau is not None and not self.tau > 0:
            raise ValueError("tau must be positive")
        uses = {"magnitude": self.kind in ("bias", "ramp", "partial", "erratic", "scale"),
                "tau": self.kind in ("drain_open", "partial", "intermittent"),
                "vector": self.kind == "disturbance"}
        given = {"magnitude": self.magnitude is not None, "tau": self.tau is not None, "vector": any(self.vector)}
        unused = [k for k in uses if given[k] and not uses[k]]
        if unused:
            article = "an" if self.kind[0] in "aeiou" else "a"
            raise ValueError(f"{article} {self.kind} fault takes no {' or '.join(unused)}")

    @property
    def value(self) -> float:
        return self.magnitude if self.magnitude is not None else DEFAULT_MAGNITUDE.get(self.kind, 0.0)

    @property
    def time_constant(self) -> float:
        return self.tau if self.tau is not None else DEFAULT_TAU.get(self.kind, 0.0)

    def active(self, t: np.ndarray) -> np.ndarray:
        end = math.inf if self.t_end is None else self.t_end
        return (t >= self.t_start) & (t < end)

    def applies_to(self, sensor: str) -> bool:
        """True if this fault hits `sensor` (pitot faults hit every pitot_i)."""
        return self.sensor == sensor or (self.sensor == "pitot" and sensor.startswith("pitot_"))

    def parameters(self) -> str:
        out = []
        if self.magnitude is not None:
            out.append(f"magnitude={self.magnitude!r}")
        if self.tau is not None:
            out.append(f"tau={self.tau!r}")
        if any(self.vector):
            out.append("vector=" + "/".join(repr(float(v)) for v in self.vector))
        return ";".join(out)


def family(sensor: str) -> str | None:
    if sensor in KINDS:
        return sensor
    if re.fullmatch(r"pitot_[1-8]", sensor):
        return "pitot"
    return None


_SPEC = re.compile(r"^(?P<sensor>[a-z_0-9]+):(?P<kind>[a-z_]+)@(?P<t0>[0-9.]+(?:[eE][+-]?[0-9]+)?)(-(?P<t1>[0-9.]+(?:[eE][+-]?[0-9]+)?))?"
                   r"(:(?P<params>.*))?$")


def parse_fault(spec: str) -> Fault:
    """Parse SENSOR:KIND@T_START[-T_END][:key=value,...]; ValueError says what is wrong."""
    m = _SPEC.match(spec.strip())
    if not m:
        raise ValueError(f"fault {spec!r}: expected SENSOR:KIND@T_START[-T_END][:key=value,...], "
                         "e.g. pitot:trapped@120 or pitot_2:bias@60-90:magnitude=3")
    kw: dict = {}
    if m["params"]:
        for item in m["params"].split(","):
            key, eq, val = item.partition("=")
            key = key.strip()
            if not eq or key not in ("magnitude", "tau", "vector"):
                raise ValueError(f"fault {spec!r}: parameter {item!r} is not magnitude=, tau= or vector=")
            try:
                kw[key] = tuple(float(v) for v in val.split("/")) if key == "vector" else float(val)
            except ValueError:
                raise ValueError(f"fault {spec!r}: {key} must be a number, got {val!r}") from None
            if key == "vector" and len(kw[key]) != 3:
                raise ValueError(f"fault {spec!r}: vector needs three components x/y/z (nT)")
    try:
        return Fault(m["sensor"], m["kind"], float(m["t0"]), float(m["t1"]) if m["t1"] else None, **kw)
    except ValueError as exc:
        raise ValueError(f"fault {spec!r}: {exc}") from None


# ------------------------------------------------------------------ pneumatic lines (truth rate)

def _relax(t: np.ndarray, target: np.ndarray, tau: np.ndarray, hold: np.ndarray, p0: float) -> np.ndarray:
    """p' = (target - p)/tau (exact per step); p frozen where hold; p = target where tau is NaN (a
    healthy line: it passes the pressure, the transducer's own lag is the only lag)."""
    out = np.empty_like(target)
    p = p0
    dt = np.diff(t, prepend=t[0])
    with np.errstate(invalid="ignore"):
        k = 1.0 - np.exp(-dt / tau)
    free = np.isnan(tau)
    for i in range(len(t)):
        if hold[i]:
            pass
        elif free[i]:
            p = target[i]
        else:
            p += (target[i] - p) * k[i]
        out[i] = p
    return out


def static_line(t: np.ndarray, p_static: np.ndarray, faults: list[Fault]) -> np.ndarray:
    """Pressure in the static line [Pa]: trapped while the static port is blocked."""
    hold = np.zeros(len(t), bool)
    tau = np.full(len(t), np.nan)  # NaN: healthy, passes the pressure
    for f in faults:
        if f.sensor == "static":
            hold |= f.active(t)
            if f.t_end is not None:
                tau[(t >= f.t_end) & (t < f.t_end + 5 * RECOVERY_TAU)] = RECOVERY_TAU
    if not hold.any():
        return p_static.copy()
    return _relax(t, p_static, tau, hold, float(p_static[0]))


def total_line(t: np.ndarray, p_total: np.ndarray, p_static_line: np.ndarray, qc_true: np.ndarray,
               faults: list[Fault]) -> np.ndarray:
    """Pressure in one probe's total-pressure line [Pa], with its pneumatic faults."""
    pf = [f for f in faults if f.kind in PNEUMATIC]
    if not pf:
        return p_total.copy()
    target = p_total.copy()
    tau = np.full(len(t), np.nan)
    hold = np.zeros(len(t), bool)
    for f in pf:
        on = f.active(t)
        if f.kind in ("drain_open", "intermittent"):
            target[on] = p_static_line[on]
            tau[on] = f.time_constant
        elif f.kind == "trapped":
            hold |= on
        elif f.kind == "partial":
            target[on] = p_static_line[on] + f.value * qc_true[on]
            tau[on] = f.time_constant
        if f.t_end is not None:
            rec = (t >= f.t_end) & (t < f.t_end + 5 * RECOVERY_TAU)
            tau[rec] = np.fmax(tau[rec], RECOVERY_TAU)
    return _relax(t, target, tau, hold, float(p_total[0]))


# ------------------------------------------------------------------ signal faults (output samples)

def apply_signal_faults(t: np.ndarray, y: np.ndarray, faults: list[Fault], rng,
                        bias_to_signal=None) -> np.ndarray:
    """Signal faults on one channel's output samples y(t).

    bias_to_signal(b, mask) -> the output change of a bias of b (in the fault's unit, e.g. m/s of TAS) at
    the masked samples; None when the bias is in the output's own unit (vanes)."""
    y = np.array(y, dtype=float)
    for f in faults:
        on = f.active(t)
        if not on.any() or f.kind in PNEUMATIC:
            continue
        if f.kind in ("bias", "ramp"):
            b = np.full(on.sum(), f.value) if f.kind == "bias" else f.value * (t[on] - f.t_start)
            y[on] += bias_to_signal(b, on) if bias_to_signal is not None else b
        elif f.kind == "stuck":
            first = int(np.argmax(on))
            y[on] = y[first - 1] if first > 0 else y[first]
        elif f.kind == "erratic":
            y[on] += rng.standard_normal(on.sum()) * f.value
        elif f.kind == "scale":
            y[on] *= np.maximum(0.0, 1.0 - f.value * (t[on] - f.t_start))
    return y


# ------------------------------------------------------------------ the same, one sample at a time (airtwin live)

def _step(p, target: float, tau: float, hold: bool, dt: float):
    """One step of _relax: frozen while hold, the target where tau is NaN, else exact first order."""
    if p is None:
        return target
    if hold:
        return p
    if math.isnan(tau):
        return target
    return p + (target - p) * (1.0 - math.exp(-dt / tau)) if tau > 0 else target


class PneumaticLines:
    """static_line and total_line (one probe) stepped sample by sample, for readings made as a
    simulator streams its state (sensors.formats.xplane.Instruments): the same faults, the same relaxation."""

    def __init__(self, faults: list[Fault], probe: str = "pitot_1"):
        self.static = [f for f in faults if f.sensor == "static"]
        self.total = [f for f in faults if f.applies_to(probe) and f.kind in PNEUMATIC]
        self.ps = self.pt = self.t = None

    def step(self, t: float, p_static: float, qc_true: float) -> tuple[float, float]:
        """(static line, total line) pressures [Pa] at t [s] from the true static and impact pressure."""
        dt = 0.0 if self.t is None else t - self.t
        self.t = t
        hold, tau = False, math.nan
        for f in self.static:
            hold |= f.t_start <= t < (math.inf if f.t_end is None else f.t_end)
            if f.t_end is not None and f.t_end <= t < f.t_end + 5 * RECOVERY_TAU:
                tau = RECOVERY_TAU
        self.ps = _step(self.ps, p_static, tau, hold, dt)
        target, tau, hold = p_static + qc_true, math.nan, False
        for f in self.total:
            on = f.t_start <= t < (math.inf if f.t_end is None else f.t_end)
            if on and f.kind in ("drain_open", "intermittent"):
                target, tau = self.ps, f.time_constant
            elif on and f.kind == "trapped":
                hold = True
            elif on and f.kind == "partial":
                target, tau = self.ps + f.value * qc_true, f.time_constant
            if f.t_end is not None and f.t_end <= t < f.t_end + 5 * RECOVERY_TAU:
                tau = RECOVERY_TAU if math.isnan(tau) else max(tau, RECOVERY_TAU)
        self.pt = _step(self.pt, target, tau, hold, dt)
        return self.ps, self.pt


class SignalFaults:
    """apply_signal_faults one output sample at a time (stuck holds the last output before it began)."""

    def __init__(self, faults: list[Fault], rng):
        self.faults = [f for f in faults if f.kind not in PNEUMATIC]
        self.rng = rng
        self.prev = None
        self.held: dict[int, float] = {}

    def apply(self, t: float, y: float, bias_to_signal=None) -> float:
        """bias_to_signal(b) -> the output change of a bias b in the fault's unit (None: the output's)."""
        y = float(y)
        for i, f in enumerate(self.faults):
            if not (f.t_start <= t < (math.inf if f.t_end is None else f.t_end)):
                continue
            if f.kind in ("bias", "ramp"):
                b = f.value if f.kind == "bias" else f.value * (t - f.t_start)
                y += bias_to_signal(b) if bias_to_signal is not None else b
            elif f.kind == "stuck":
                y = self.held.setdefault(i, self.prev if self.prev is not None else y)
            elif f.kind == "erratic":
                y += float(self.rng.standard_normal()) * f.value
            elif f.kind == "scale":
                y *= max(0.0, 1.0 - f.value * (t - f.t_start))
        self.prev = y
        return y

"""Scenarios: the flight to simulate (aircraft, start, atmosphere, wind, turbulence, gusts, flight plan).

A scenario is a TOML file (documented in docs/scenarios.md) or a built-in name (the files in
dynamics/data/scenarios/). Angles are rad inside; files may give any angle field in degrees as
`<name>_deg`. Higher layers own extra top-level tables (e.g. sensors, faults): they pass their names in
`extra_sections` and get them back raw in `Scenario.extra`.
"""
from __future__ import annotations

import dataclasses
import datetime as _dt
import math
from dataclasses import dataclass, field
from pathlib import Path

from airtwin.dynamics.autopilot import AutopilotGains, Targets
from airtwin.dynamics.config import ConfigError, angle, build, load_toml, resolve_file
from airtwin.dynamics.wind import DrydenTurbulence, Gust, MeanWind, WindField

DATA_DIR = Path(__file__).parent / "data" / "scenarios"
EXCITATIONS = {"doublet": (1, -1), "3211": (3, -2, 1, -1)}  # pulse lengths (in units of `pulse`) and signs
AXES = ("elevator", "aileron", "rudder", "throttle")


@dataclass(frozen=True)
class Initial:
    lat: float = angle(math.radians(-37.9280))   # Point Cook, Victoria (RMIT's region)
    lon: float = angle(math.radians(144.7530))
    alt: float = 1000.0                            # [m] ellipsoid = MSL here
    tas: float = 53.64                             # [m/s]
    heading: float = angle(0.0)                    # [rad] true
    ground_alt: float = 0.0                        # terrain elevation [m]
    date: str = "2026-06-01T00:00:00Z"             # time origin, ISO 8601 UTC

    def __post_init__(self):
        if not -math.pi / 2 < self.lat < math.pi / 2:
            raise ValueError("initial.lat must be within (-90, 90) deg")
        if self.tas <= 0:
            raise ValueError("initial.tas must be positive")
        if self.alt <= self.ground_alt:
            raise ValueError("initial.alt must be above initial.ground_alt")
        try:
            _dt.datetime.fromisoformat(self.date.replace("Z", "+00:00"))
        except ValueError:
            raise ValueError(f"initial.date {self.date!r} is not an ISO 8601 date-time "
                             "(e.g. 2026-06-01T00:00:00Z)") from None


@dataclass(frozen=True)
class AtmosphereConfig:
    delta_t: float = 0.0  # ISA temperature offset [K]


@dataclass(frozen=True)
class WindConfig:
    """Mean wind: `speed` [m/s] from `from_dir` [rad]; shear "none" | "power" | "table" (see MeanWind)."""

    speed: float = 0.0
    from_dir: float = angle(0.0)
    shear: str = "none"
    ref_alt: float = 10.0
    exponent: float = 1.0 / 7.0
    table_alt: tuple[float, ...] = ()
    table_speed: tuple[float, ...] = ()
    table_from_dir: tuple[float, ...] = angle(())

    def __post_init__(self):
        self.mean_wind()  # MeanWind validates (table lengths, order, signs): fail at load, not mid-flight

    def mean_wind(self) -> MeanWind:
        return MeanWind(**dataclasses.asdict(self))


@dataclass(frozen=True)
class TurbulenceConfig:
    intensity: str = "none"  # none | light | moderate | severe (MIL-F-8785C Dryden)

    def __post_init__(self):
        if self.intensity not in ("none", "light", "moderate", "severe"):
            raise ValueError(f"intensity must be none, light, moderate or severe, "
                             f"got {self.intensity!r}")


@dataclass(frozen=True)
class GustConfig:
    t_start: float
    duration: float
    amplitude: tuple[float, float, float]  # NED [m/s]

    def __post_init__(self):
        Gust(self.t_start, self.duration, self.amplitude)  # validates duration > 0


@dataclass(frozen=True)
class Segment:
    """A flight-plan segment from time t [s]; targets it leaves out are held from before."""

    t: float
    label: str = ""
    heading: float | None = angle(None)    # [rad]
    alt: float | None = None               # target altitude [m]
    climb_rate: float | None = None        # vertical speed used to reach alt [m/s], > 0
    tas: float | None = None               # [m/s]
    bank: float | None = angle(None)       # hold this bank angle [rad] instead of a heading
    excitation: str = "none"               # none | doublet | 3211
    axis: str = "elevator"                 # elevator | aileron | rudder | throttle
    amplitude: float = angle(0.0)          # [rad] (throttle: fraction)
    pulse: float = 1.0                     # unit pulse length [s]

    def __post_init__(self):
        if self.excitation not in ("none", *EXCITATIONS):
            raise ValueError(f"excitation must be none, doublet or 3211, got {self.excitation!r}")
        if self.axis not in AXES:
            raise ValueError(f"axis must be one of {', '.join(AXES)}, got {self.axis!r}")
        if self.climb_rate is not None and self.climb_rate <= 0:
            raise ValueError("climb_rate must be positive (the sign follows the target altitude)")
        if self.pulse <= 0:
            raise ValueError("pulse must be positive")

    def excitation_value(self, t: float) -> float | None:
        """Additive surface command of this segment's excitation at time t, None when not exciting."""
        if self.excitation == "none":
            return None
        tau = t - self.t
        if tau < 0:
            return None
        edge = 0.0
        for n in EXCITATIONS[self.excitation]:
            edge += abs(n) * self.pulse
            if tau < edge:
                return self.amplitude if n > 0 else -self.amplitude
        return None


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str = ""
    aircraft: str = "navion-nelson"
    duration: float = 200.0      # [s]
    dt: float = 0.01             # integration step [s] (100 Hz or faster)
    seed: int = 0
    initial: Initial = Initial()
    atmosphere: AtmosphereConfig = AtmosphereConfig()
    wind: WindConfig = WindConfig()
    turbulence: TurbulenceConfig = TurbulenceConfig()
    gusts: tuple[GustConfig, ...] = ()
    plan: tuple[Segment, ...] = ()
    autopilot: AutopilotGains = AutopilotGains()
    source: str = field(default="", metadata={"internal": True})   # file it came from (set by the loader)
    extra: dict = field(default_factory=dict, metadata={"internal": True})  # higher layers' tables, raw

    def __post_init__(self):
        if self.duration <= 0:
            raise ValueError("duration must be positive")
        if self.seed < 0:
            raise ValueError(f"seed must be >= 0, got {self.seed}")
        if not 0 < self.dt <= 0.01:
            raise ValueError(f"dt must be in (0, 0.01] s (100 Hz or faster), got {self.dt}")
        ts = [s.t for s in self.plan]
        if any(b < a for a, b in zip(ts, ts[1:])):
            raise ValueError("plan segments must be in time order")
        for i, s in enumerate(self.plan):
            if not 0 <= s.t <= self.duration:
                raise ValueError(f"plan[{i}].t = {s.t} is outside [0, duration = {self.duration}]")

    def wind_field(self, seed_offset: int = 0) -> WindField:
        turb = None
        if self.turbulence.intensity != "none":
            turb = DrydenTurbulence(self.turbulence.intensity, self.seed + seed_offset, self.dt)
        gusts = tuple(Gust(g.t_start, g.duration, g.amplitude) for g in self.gusts)
        return WindField(self.wind.mean_wind(), turb, gusts)


class FlightPlan:
    """Walks the plan segments in time order and yields the autopilot targets."""

    def __init__(self, segments: tuple[Segment, ...]):
        self.segments = segments
        self.next = 0
        self.active_excitation: Segment | None = None
        self.bank: float | None = None

    def advance(self, t: float) -> tuple[Targets | None, float | None, tuple[str, float] | None]:
        """(new targets or None, bank hold or None, excitation (axis, value) or None) at time t."""
        targets = None
        while self.next < len(self.segments) and self.segments[self.next].t <= t + 1e-9:
            s = self.segments[self.next]
            self.next += 1
            targets = Targets(s.heading, s.alt, s.climb_rate, s.tas, s.bank)
            if s.heading is not None:
                self.bank = None
            if s.bank is not None:
                self.bank = s.bank
            if s.excitation != "none":
                self.active_excitation = s
        exc = None
        if self.active_excitation is not None:
            v = self.active_excitation.excitation_value(t)
            if v is None:
                self.active_excitation = None
            else:
                exc = (self.active_excitation.axis, v)
        return targets, self.bank, exc


def available_scenarios() -> list[str]:
    return sorted(p.stem for p in DATA_DIR.glob("*.toml"))


def load_scenario(name_or_path: str | Path, extra_sections: tuple[str, ...] = ()) -> Scenario:
    """Load a built-in scenario by name or a scenario TOML file; errors name the file and the field."""
    path = resolve_file(name_or_path, DATA_DIR, "scenario")
    data = load_toml(path)
    extra = {k: data.pop(k) for k in list(data) if k in extra_sections}
    for key in ("source", "extra"):
        if key in data:
            raise ConfigError(path.name, key, "unknown key (reserved)")
    data.setdefault("name", path.stem)
    ac = data.get("aircraft")
    if isinstance(ac, str) and ac.endswith(".toml") and not Path(ac).is_absolute():
        data["aircraft"] = str(path.parent / ac)  # a relative aircraft file is beside the scenario file
    sc = build(Scenario, data, path.name)
    return dataclasses.replace(sc, source=str(path), extra=extra)

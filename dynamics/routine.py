"""Routine flights: a seeded random flight plan and mean wind, for testing the estimator and its fault
monitor on flights nobody designed for them (no doublets or 3-2-1-1s: turns, climbs, descents and speed
changes as a pilot or an autopilot flies them).

    plan = routine_plan(seed=3, duration=300.0, initial=scenario.initial)
    wind = random_wind(seed=3, height=scenario.initial.alt - scenario.initial.ground_alt)

Both are pure functions of their seed (and arguments); the plan and the wind draw from streams of their
own (numpy SeedSequence [seed, tag]), apart from the turbulence's and the sensors' noise of the same seed.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from airtwin.dynamics.config import angle, require
from airtwin.dynamics.scenario import Initial, Segment, WindConfig

_PLAN, _WIND = 1, 2  # the random streams' tags


@dataclass(frozen=True)
class RoutineConfig:
    """What a routine plan may hold. Each leg starts with a heading change; some also change altitude or
    airspeed. SI units, rad."""

    leg_min: float = 40.0                          # leg length, drawn uniformly [s]
    leg_max: float = 120.0
    turn_min: float = angle(math.radians(30.0))    # heading change at a leg's start, either way [rad]
    turn_max: float = angle(math.radians(180.0))
    climb_probability: float = 0.5                 # a leg starts a climb or descent (once the last is done)
    climb_min: float = 50.0                        # altitude change [m]
    climb_max: float = 200.0
    rate_min: float = 1.0                          # vertical speed of a climb or descent [m/s]
    rate_max: float = 3.0
    band: float = 300.0                            # target altitudes within +-band of the start [m] ...
    min_height: float = 150.0                      # ... and at least this high above the ground [m]
    speed_probability: float = 0.25                # a leg sets a new airspeed target ...
    speed_range: float = 0.10                      # ... within +-this fraction of the start's [-]

    def __post_init__(self):
        for lo, hi in (("leg_min", "leg_max"), ("turn_min", "turn_max"), ("climb_min", "climb_max"),
                       ("rate_min", "rate_max")):
            require(0 < getattr(self, lo) <= getattr(self, hi), lo, getattr(self, lo), f"in (0, {hi}]")
        require(self.turn_max <= math.pi, "turn_max", self.turn_max, "<= pi")
        require(self.band >= self.climb_max, "band", self.band, ">= climb_max")
        for p in ("climb_probability", "speed_probability"):
            require(0 <= getattr(self, p) <= 1, p, getattr(self, p), "in [0, 1]")
        require(0 <= self.speed_range < 0.5, "speed_range", self.speed_range, "in [0, 0.5)")


def routine_plan(seed: int, duration: float, initial: Initial | None = None,
                 cfg: RoutineConfig | None = None) -> tuple[Segment, ...]:
    """A random routine flight plan of `duration` [s] from `initial` (its altitude, heading, airspeed;
    default Initial()): one Segment per leg, the first leg flown straight from t = 0 as trimmed."""
    initial, cfg = initial or Initial(), cfg or RoutineConfig()
    rng = np.random.default_rng([seed, _PLAN])
    lo = max(initial.alt - cfg.band, initial.ground_alt + cfg.min_height)
    hi = initial.alt + cfg.band
    heading, alt, t_level = initial.heading, initial.alt, 0.0   # t_level: the last climb's expected end [s]
    t = float(rng.uniform(cfg.leg_min, cfg.leg_max))
    plan = []
    while t < duration:
        turn = float(rng.uniform(cfg.turn_min, cfg.turn_max)) * float(rng.choice((-1.0, 1.0)))
        heading = (heading + turn) % (2.0 * math.pi)
        seg = {"heading": heading}
        climb, speed = rng.random(), rng.random()   # drawn every leg: one leg's choice does not shift the rest
        dz = float(rng.uniform(cfg.climb_min, cfg.climb_max)) * float(rng.choice((-1.0, 1.0)))
        rate = float(rng.uniform(cfg.rate_min, cfg.rate_max))
        tas = initial.tas * (1.0 + rng.uniform(-cfg.speed_range, cfg.speed_range))
        if climb < cfg.climb_probability and t >= t_level:
            target = _in_band(alt, dz, lo, hi)
            if target != alt:
                seg.update(alt=target, climb_rate=rate)
                t_level = t + abs(target - alt) / rate
                alt = target
        if speed < cfg.speed_probability:
            seg["tas"] = float(tas)
        plan.append(Segment(t=round(t, 3), label=_label(len(plan) + 1, seg), **seg))
        t += float(rng.uniform(cfg.leg_min, cfg.leg_max))
    return tuple(plan)


def _in_band(alt: float, dz: float, lo: float, hi: float) -> float:
    """alt + dz [m], or alt - dz if that leaves [lo, hi] (clipped to it if both do)."""
    for z in (alt + dz, alt - dz):
        if lo <= z <= hi:
            return z
    return min(max(alt + dz, lo), hi)


def _label(n: int, seg: dict) -> str:
    parts = [f"leg {n}: heading {math.degrees(seg['heading']):.0f} deg"]
    if "alt" in seg:
        parts.append(f"to {seg['alt']:.0f} m at {seg['climb_rate']:.1f} m/s")
    if "tas" in seg:
        parts.append(f"{seg['tas']:.1f} m/s")
    return ", ".join(parts)


@dataclass(frozen=True)
class RandomWindConfig:
    """What a random mean wind may be: its speed at the flight's start height, from any direction, with a
    power-law shear or a table that veers (or backs) with height. SI units, rad."""

    speed_min: float = 5.0                         # [m/s] at the start height
    speed_max: float = 15.0
    exponent_min: float = 0.10                     # power-law shear exponent [-]
    exponent_max: float = 0.25
    veer_min: float = angle(math.radians(10.0))    # table: the direction's turn from the ground to the start [rad]
    veer_max: float = angle(math.radians(45.0))
    ground_min: float = 0.4                        # table: the ground's speed as a fraction of the start's [-]
    ground_max: float = 0.8

    def __post_init__(self):
        for lo, hi in (("speed_min", "speed_max"), ("exponent_min", "exponent_max"), ("veer_min", "veer_max"),
                       ("ground_min", "ground_max")):
            require(0 <= getattr(self, lo) <= getattr(self, hi), lo, getattr(self, lo), f"in [0, {hi}]")


def random_wind(seed: int, height: float, cfg: RandomWindConfig | None = None) -> WindConfig:
    """A random mean wind: speed [m/s] at `height` [m above the ground] drawn in [speed_min, speed_max],
    from a uniform direction; shear either a power law referred to that height, or a table (the ground, half
    the height, the height, twice the height + 500 m) whose direction turns by veer either way from the
    ground up and whose speed grows from the ground's fraction to the power law's above."""
    cfg = cfg or RandomWindConfig()
    rng = np.random.default_rng([seed, _WIND])
    speed = float(rng.uniform(cfg.speed_min, cfg.speed_max))
    from_dir = float(rng.uniform(0.0, 2.0 * math.pi))
    exponent = float(rng.uniform(cfg.exponent_min, cfg.exponent_max))
    veer = float(rng.uniform(cfg.veer_min, cfg.veer_max)) * float(rng.choice((-1.0, 1.0)))
    ground = float(rng.uniform(cfg.ground_min, cfg.ground_max))
    h = max(float(height), 20.0)
    if rng.random() < 0.5:
        return WindConfig(speed=speed, from_dir=from_dir, shear="power", ref_alt=h, exponent=exponent)
    alts = (0.0, 0.5 * h, h, 2.0 * h + 500.0)
    frac = (ground, 0.5 * (1.0 + ground), 1.0, ((2.0 * h + 500.0) / h) ** exponent)
    turn = (-veer, -0.5 * veer, 0.0, 0.5 * veer)
    return WindConfig(speed=speed, from_dir=from_dir, shear="table", table_alt=alts,
                      table_speed=tuple(speed * f for f in frac),
                      table_from_dir=tuple((from_dir + d) % (2.0 * math.pi) for d in turn))

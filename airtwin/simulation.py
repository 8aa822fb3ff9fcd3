"""The simulate job: a scenario flown (airtwin's 6-DOF or JSBSim), its instruments measured with the
faults injected, and written as a flight-log folder with plots. The command line (`airtwin simulate`,
`airtwin demo`) is a thin layer over these.
"""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path

from airtwin.dynamics.scenario import load_scenario
from airtwin.dynamics.simulate import simulate
from airtwin.errors import ConfigError, JSBSimError
from airtwin.metrics import autopilot_tracking
from airtwin.sensors.formats.flightlog import write_flight
from airtwin.sensors.suite import measure_flight, scenario_sensors

SCENARIO_SECTIONS = ("sensors", "faults")  # scenario tables the sensors layer owns
PLOTS = ("flight.png", "sensors.png")


def fly(scenario: str, seed: int | None = None, duration: float | None = None, preset: str | None = None,
        fault_specs=(), engine: str = "airtwin", jsbsim_model: str | None = None, progress=None):
    """(flight, suite, faults) of a shipped scenario name or a scenario .toml: its seed and duration [s]
    replaced when given, preset: a sensor preset ("none": truth only; None: the scenario's), fault_specs:
    docs/faults.md syntax. The sensor tables and faults are checked before the flight is flown (ConfigError).
    engine "jsbsim" flies jsbsim_model (default c172p). progress(k, n) now and then."""
    sc = load_scenario(scenario, extra_sections=SCENARIO_SECTIONS)
    if seed is not None:
        if seed < 0:
            raise ConfigError("--seed", "", f"must be >= 0, got {seed}")
        sc = dataclasses.replace(sc, seed=seed)
    if duration is not None:
        if not (math.isfinite(duration) and duration > 0):
            raise ConfigError("--duration", "", f"must be a positive number of seconds, got {duration}")
        sc = dataclasses.replace(sc, duration=duration, plan=tuple(s for s in sc.plan if s.t <= duration))
    suite, faults = scenario_sensors(sc, None if preset == "none" else preset, tuple(fault_specs or ()))
    if preset == "none" and faults:
        raise ConfigError("--sensors none", "", f"{len(faults)} fault(s) given, but no sensors are simulated")
    if engine == "jsbsim":
        from airtwin.dynamics.jsbsim_engine import simulate_jsbsim  # JSBSim is optional: loaded when asked for
        try:
            return simulate_jsbsim(sc, jsbsim_model or "c172p", progress=progress), suite, faults
        except JSBSimError as exc:
            raise ConfigError(f"--engine jsbsim --aircraft {jsbsim_model or 'c172p'}", "", str(exc)) from None
    return simulate(sc, progress=progress), suite, faults


def measure(flight, preset: str | None, suite, faults):
    """The instruments' streams of the flight (None when preset is "none")."""
    if preset == "none":
        return None
    return measure_flight(flight, suite, faults, seed=flight.scenario.seed)


def write_simulation(out: str | Path, flight, data, plots: bool = True, command: str = "simulate",
                     titles: tuple[str | None, str | None] = (None, None)) -> tuple[Path, list[str]]:
    """The flight-log folder (truth, the sensor streams, faults.csv, meta.toml) and its plots (flight.png,
    sensors.png; titles: theirs, None for the default): (folder, the files written)."""
    from airtwin.plots import plot_flight, plot_sensors  # matplotlib: loaded when plots are drawn

    folder = write_flight(out, flight, data, command=command)
    written = ["truth.csv", "meta.toml"]
    for stale in PLOTS:  # plots of an earlier run in this folder
        (folder / stale).unlink(missing_ok=True)
    if data is not None:
        written[1:1] = [f"{n}.csv" for n in data.streams] + ["faults.csv"]
    if plots:
        plot_flight(flight, folder / "flight.png", title=titles[0])
        written.append("flight.png")
        if data is not None:
            plot_sensors(flight, data, folder / "sensors.png", title=titles[1])
            written.append("sensors.png")
    return folder, written


def flight_summary(flight) -> list[str]:
    """What the flight was and how the autopilot flew it (its tracking of the plan's targets)."""
    T = flight.truth["t"][-1]
    lines = [f"simulated {T:.0f} s of {flight.scenario.name} ({flight.aircraft.name}"
             + (f", {flight.info['engine']}" if flight.info.get("engine") else "") + f") in "
             f"{flight.wall_time:.1f} s: {T / max(flight.wall_time, 1e-9):.0f}x real time"]
    if not flight.commands:  # JSBSim's own autopilot: no targets recorded to score
        return lines
    m = autopilot_tracking(flight)
    if m["level_alt_error_max"] is not None:
        lines.append(f"  altitude hold (level flight): max error {m['level_alt_error_max']:.2f} m")
    if m["heading_error_max"] is not None:
        lines.append(f"  heading hold (after capture): max error {m['heading_error_max']:.2f} deg")
    for tn in m["turns"]:
        lines.append(f"  turn at {tn['t']:.0f} s ({tn['change_deg']:+.0f} deg): overshoot {tn['overshoot_pct']:.1f} %")
    for c in m["climbs"]:
        lines.append(f"  altitude change at {c['t']:.0f} s ({c['change_m']:+.0f} m): overshoot {c['overshoot_pct']:.1f} %")
    return lines

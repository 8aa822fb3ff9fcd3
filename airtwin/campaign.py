"""Evaluation campaigns: scenarios x turbulence x faults x magnitudes x seeds (x aircraft x twins), each run
simulated, measured, estimated with the fault monitor and scored against truth; in parallel on the local
cores or on a Dask cluster.

A campaign file (TOML):

    name = "sudden-bias"
    scenarios = ["survey-20min"]
    duration = 300.0                  # [s] flight length (plan cut to it); default: the scenario's
    turbulence = ["light", "moderate"]  # default: the scenario's
    seeds = [1, 2, 3]                 # turbulence, sensor noise and the twin's error, per run
    sensors = "realistic"
    pitot_count = 3                   # optional: redundant Pitots
    twin_error = true                 # the twin is the aircraft 10-20 % off (seeded); false: exact
    baselines = false                 # also run the paper's EKF and the PX4- and ArduPilot-style checks
    outage = 60.0                     # optional [s]: every air-data stream (Pitots, vanes) ends here
    fault_monitor = true              # false: the estimator without the fault monitor (outage studies)
    [[faults]]
    spec = "pitot:bias@120:magnitude={m}"   # sensors.faults syntax, {m} replaced by each magnitude
    magnitudes = [1.0, 3.0, 10.0]
    [[faults]]
    spec = "none"                     # fault-free runs: false alarms

A generalization set (aircraft, flights and instruments the monitor was not tuned on) adds, all optional:

    engine = "jsbsim"                 # "airtwin" (default: the project's 6-DOF) or "jsbsim"
    models = ["c182", "c172r"]        # JSBSim aircraft, a run dimension (column model); engine jsbsim only
    twins = ["prior:jsbsim-c172p-power", "identified", "none"]   # a run dimension (column twin)
    priors = {c172p = "jsbsim-c172x-power"}   # per JSBSim model, the prior of the twin "prior"
    identify_prior = "jsbsim-c172p-power"     # the identification's prior (default below)
    identify_duration = 300.0         # [s] the identification flight
    identify_scenario = "identification"   # that designed flight instead of a routine one
    plan = "random"                   # "scenario" (default) or a seeded routine plan (dynamics.routine)
    wind = "random"                   # "scenario" (default) or a seeded mean wind 5-15 m/s with shear
    sensor_table = false              # default true; false: meta.toml without its [sensors] tables
    prop_speed = false                # default true; false: no engine stream (propeller speeds)

Twins: "perturbed" (the flown aircraft 10-20 % off, seeded: twin_error = true), "exact" (the flown
aircraft: for JSBSim the engine's Aircraft, its mass, inertia and geometry with a textbook aerodynamic
prior, not JSBSim's tables), "prior:NAME" (an aircraft file by name or path, e.g. the shipped prior of
another aircraft of its class), "prior" (the model's entry in `priors`), "identified" (the twin airtwin
identify fits to another routine flight of the same aircraft: see identified_twin), "none" (the estimator
without a twin, EstimatorConfig(use_twin=False)). Without `twins`, twin_error decides between "perturbed"
and "exact". Without propeller speeds, a twin whose thrust needs them ("exact" and "perturbed"
of c172p, c172x, DHC6) takes the power-kind thrust of the engine's rated power instead; a prior that needs
them is refused. With plan = "random" every run flies dynamics.routine.routine_plan(seed) instead of the
scenario's plan (legs of 40-120 s, turns, climbs and descents, speed changes; no excitation inputs); wind
= "random" replaces the scenario's mean wind by dynamics.routine.random_wind(seed).

Scores per run (runs.csv): detection (the first "failed" event of an affected sensor at or after the
fault's start), its delay [s], the sensor named, false alarms (a "failed" of a sensor the fault does not
touch, or before the fault), the Pitot's own airspeed error at detection [m/s], TAS RMSE before the fault
and after detection [m/s], the largest |TAS error| after the fault [m/s], re-admissions, and twin_degraded:
the monitor's "degraded" events of the twin itself (sensor "twin"), which are neither detections nor false
alarms (those are failures of real sensors). summary.csv and summary.md aggregate by fault kind and
magnitude (and, when the campaign has them, by twin and by model): detection rate, median delay,
isolation correctness, false alarms per monitored flight hour (after each run's settle time; a failure
of an affected sensor more than FAULT_CLEAR_GRACE after its fault cleared counts as a false alarm, not a
detection), and for a fault that ends, the slowest re-admission after it cleared with the most
isolations + re-admissions of one sensor; with twins, a table per twin over every fault. runs/*.json
also keep each run's wall times [s]: simulate_s, estimate_s, identify_s (the identification's, training
flight included; identify_cached when it was read from OUT/identified/). In the run order the models and
twins vary fastest, so --limit N runs a balanced part.
With baselines = true, each run also runs the paper's navigation EKF (baselines.ekf) and, on its
navigation solution, the PX4-style and ArduPilot-style airspeed checks (baselines.autopilot_checks) on every
Pitot, scored the same way (px4_*, ardupilot_* columns; they do not check vanes or the static port), and
both navigation solutions against truth (airtwin_* and ekf_*). They run on the log alone: no twin.
With outage = T, every run loses all its air data (the Pitot and vane streams end at T; the faults must
be "none"): such a run is scored on its TAS, alpha and beta RMSE from T on (outage_* columns), and the
monitor's and the checks' alarms count as false only before T. With baselines too, the same outage is
flown by --no-twin (the kinematics alone) and by the synthetic airspeeds (baselines.synthetic_airspeed:
groundspeed minus airtwin's wind at T, the pitch and thrust tables from the twin's trims, on the EKF's
navigation), and runs/*.json keep a 1 Hz TAS error series of each for the report's plot.
"""
from __future__ import annotations

import csv
import dataclasses
import hashlib
import itertools
import json
import math
import os
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures import as_completed as done
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from tqdm import tqdm

from airtwin import __version__
from airtwin.baselines.autopilot_checks import airspeed_inputs, ardupilot_check, px4_validator
from airtwin.baselines.ekf import NavEkf
from airtwin.baselines.synthetic_airspeed import groundspeed_minus_wind, table_airspeeds
from airtwin.dynamics.aircraft import DATA_DIR as AIRCRAFT_DIR
from airtwin.dynamics.aircraft import Aircraft, Propulsion, load_aircraft
from airtwin.dynamics.config import ConfigError, build, load_toml, resolve_file
from airtwin.dynamics.routine import random_wind, routine_plan
from airtwin.dynamics.scenario import Scenario, load_scenario
from airtwin.dynamics.simulate import simulate
from airtwin.errors import AirtwinError, JSBSimError
from airtwin.graph.config import EstimatorConfig, MonitorConfig
from airtwin.graph.estimator import Estimator
from airtwin.graph.monitor import Monitor, pitot_sensor_name
from airtwin.identification import IdentifyConfig, write_aircraft
from airtwin.metrics import estimate_errors
from airtwin.sensors.faults import parse_fault
from airtwin.sensors.formats.flightlog import read_log, read_meta, write_flight, write_meta
from airtwin.sensors.pitot import tas_from_qc
from airtwin.sensors.suite import load_suite, measure_flight
from airtwin.twin_validation import identify_validated, without_air_data

FAULT_CLEAR_GRACE = 15.0  # [s] after a fault's end, a failure of the sensor it touched is a false alarm
TWIN_SENSOR = "twin"      # the monitor's events about the twin itself (event "degraded"): not a sensor's failure
REFERENCES = (TWIN_SENSOR, "kinematic")  # ... and about either reference
TWIN_KINDS = ("perturbed", "exact", "identified", "none", "prior")   # and "prior:NAME"
TRAINING_SEED_OFFSET = 1000     # a run of seed s has its twin identified on a flight of seed s + this
TRAINING_TURBULENCE = "light"   # the identification flight's turbulence (any run's: one flight per seed)

NAV_METRICS = ("vel_rmse", "att_rmse_deg", "alt_rmse")  # |v| error [m/s], roll/pitch/yaw [deg], altitude [m]
# airspeed sources scored through an air-data outage, and what each estimates
OUTAGE_SOURCES = {"airtwin": ("tas", "alpha", "beta"), "no_twin": ("tas", "alpha", "beta"),
                  "gs_minus_wind": ("tas",), "pitch_table": ("tas",), "thrust_table": ("tas",)}
OUTAGE_COLUMNS = tuple(f"outage_{src}_{q}_rmse" + ("" if q == "tas" else "_deg")
                       for src, qs in OUTAGE_SOURCES.items() for q in qs) + (
    # the truth's share inside airtwin's 2-sigma; ground speed less airtwin's wind frozen at the loss (on its
    # own navigation: no baseline needed); what the identified twin's validation predicted
    "outage_airtwin_tas_in_2sigma", "outage_airtwin_alpha_in_2sigma", "outage_airtwin_beta_in_2sigma",
    "outage_frozen_wind_tas_rmse", "twin_validation_tas_rmse", "twin_validation_alpha_rmse_deg",
    "twin_validation_beta_rmse_deg", "outage_airtwin_tas_rmse_validation_span", "twin_model_error_scale_max")
OUTAGE_KIND = "air_data:outage"
BASELINES = ("px4", "ardupilot")
RESULT_COLUMNS = ("run", "case", "scenario", "model", "turbulence", "seed", "twin", "twin_aircraft", "fault",
                  "kind", "magnitude", "t_fault", "flight_s", "monitored_s", "error",
                  "detected", "delay_s", "named", "isolation_correct", "false_alarms", "pitot_error_at_detection",
                  "tas_rmse_before", "tas_rmse_after_detection", "tas_max_error_after", "readmissions",
                  "readmit_delay_s", "transitions", "events", "twin_degraded", "numerical_failures") + tuple(
    f"{b}_{c}" for b in ("px4", "ardupilot") for c in ("detected", "delay_s", "false_alarms")) + tuple(
    f"{e}_{c}" for e in ("airtwin", "ekf") for c in NAV_METRICS) + OUTAGE_COLUMNS + ("outage_wind_gusts",)
# (wall time stays in runs/*.json: runs.csv is identical for the same seeds)
SUMMARY_COLUMNS = ("case", "model", "twin", "kind", "magnitude", "runs", "errors", "monitored_hours", "detected",
                   "median_delay_s", "max_delay_s", "isolation_correct", "false_alarms", "false_alarms_per_hour",
                   "twin_degraded", "median_pitot_error_at_detection", "tas_rmse_before", "tas_rmse_after_detection",
                   "tas_max_error_after", "max_readmit_delay_s", "max_transitions") + tuple(
    f"{b}_{c}" for b in BASELINES for c in ("detected", "median_delay_s", "false_alarms", "false_alarms_per_hour")
) + tuple(f"{e}_{m}" for e in ("airtwin", "ekf") for m in NAV_METRICS) + OUTAGE_COLUMNS
# the result keys a run copies from its spec
SPEC_KEYS = ("run", "case", "scenario", "model", "turbulence", "seed", "twin", "fault", "magnitude")


@dataclass(frozen=True)
class FaultCase:
    spec: str                                  # sensors.faults syntax with {m}, or "none"
    magnitudes: tuple[float, ...] = ()


@dataclass(frozen=True)
class Campaign:
    name: str
    scenarios: tuple[str, ...]
    seeds: tuple[int, ...]
    faults: tuple[FaultCase, ...]
    duration: float | None = None              # [s]
    turbulence: tuple[str, ...] = ()           # intensities; () = the scenario's
    sensors: str = "realistic"
    pitot_count: int | None = None
    twin_error: bool = True                    # without twins: "perturbed" (true) or "exact" (false)
    baselines: bool = False                    # also the paper's EKF and the autopilots' airspeed checks
    outage: float | None = None                # [s] all air data (Pitots, vanes) end here in every run
    monitor: dict[str, Any] = field(default_factory=dict)   # graph.config.MonitorConfig fields
    fault_monitor: bool = True                 # false: no fault monitor in the runs (its events none)
    engine: Literal["airtwin", "jsbsim"] = "airtwin"
    models: tuple[str, ...] = ()               # JSBSim aircraft (engine jsbsim), a run dimension
    twins: tuple[str, ...] = ()                # twin kinds (TWIN_KINDS, "prior:NAME"), a run dimension
    priors: dict[str, str] = field(default_factory=dict)   # JSBSim model -> aircraft file, the twin "prior"
    identify_prior: str | None = None          # the identification's prior; default: the run's prior twin's
    identify_duration: float = 300.0           # [s] the identification flight
    identify_scenario: str | None = None       # a designed identification flight (a scenario, as it is)
    plan: Literal["scenario", "random"] = "scenario"
    wind: Literal["scenario", "random"] = "scenario"
    sensor_table: bool = True                  # false: the log without meta.toml's [sensors] (as converted)
    prop_speed: bool = True                    # false: the log without its engine stream
    folder: str = field(default="", metadata={"internal": True})   # the file's folder (relative .toml paths)

    def twin_kinds(self) -> tuple[str, ...]:
        """The twins of every flight: `twins`, else twin_error's one."""
        return self.twins or ("perturbed" if self.twin_error else "exact",)

    def aircraft_file(self, name: str) -> str:
        """A shipped aircraft's name as it is; a relative .toml path from the campaign file's folder."""
        return str(Path(self.folder) / name) if name.endswith(".toml") and self.folder else name

    def prior_of(self, twin: str, model: str | None) -> str | None:
        """The aircraft file (name or path) a twin "prior:NAME" or "prior" stands for; None for the others."""
        if twin.startswith("prior:"):
            return self.aircraft_file(twin[len("prior:"):])
        return self.aircraft_file(self.priors[model]) if twin == "prior" else None

    def identification_prior(self, model: str | None) -> str | None:
        """The identification's prior: identify_prior, else the first prior twin's, else None (the flown
        aircraft itself)."""
        if self.identify_prior:
            return self.aircraft_file(self.identify_prior)
        return next((self.prior_of(t, model) for t in self.twin_kinds() if t.split(":")[0] == "prior"), None)

    def runs(self) -> list[dict]:
        """One dict per run, in a fixed order (ids are stable for the same file); the models and twins vary
        fastest, so that the first N runs (--limit) share them out evenly."""
        out = []
        turb = self.turbulence or (None,)
        for scen, tb, (case, fc), seed in itertools.product(self.scenarios, turb, enumerate(self.faults), self.seeds):
            mags = fc.magnitudes or (None,)
            for m, model, twin in itertools.product(mags, self.models or (None,), self.twin_kinds()):
                spec = fc.spec if m is None else fc.spec.replace("{m}", repr(float(m)))
                out.append({"case": case, "scenario": scen, "turbulence": tb, "seed": int(seed), "fault": spec,
                            "magnitude": m, "duration": self.duration, "sensors": self.sensors,
                            "pitot_count": self.pitot_count, "baselines": self.baselines, "outage": self.outage,
                            "monitor": dict(self.monitor), "fault_monitor": self.fault_monitor, "engine": self.engine, "model": model, "twin": twin,
                            "prior": self.prior_of(twin, model),
                            "identify_prior": self.identification_prior(model) if twin == "identified" else None,
                            "identify_duration": self.identify_duration,
                            "identify_scenario": self.identify_scenario if twin == "identified" else None,
                            "plan": self.plan, "wind": self.wind,
                            "sensor_table": self.sensor_table, "prop_speed": self.prop_speed})
        for i, r in enumerate(out):
            r["run"] = f"{i:04d}"
        return out


def load_campaign(path: str | Path) -> Campaign:
    """A campaign file, checked: unknown keys, wrong types and malformed fault specs name the field."""
    data = load_toml(path)
    if not data.get("faults"):
        raise ConfigError(str(path), "faults", "a campaign needs at least one [[faults]] table (spec = \"none\" "
                                                "for fault-free runs)")
    if "folder" in data:
        raise ConfigError(str(path), "folder", "unknown key (reserved)")
    camp = dataclasses.replace(build(Campaign, data, Path(path).name), folder=str(Path(path).resolve().parent))
    if camp.outage is not None:
        if not (math.isfinite(camp.outage) and camp.outage > 0):
            raise ConfigError(str(path), "outage", f"must be a time > 0 s, got {camp.outage}")
        if camp.duration is not None and camp.outage >= camp.duration - 30.0:
            raise ConfigError(str(path), "outage", f"{camp.outage:g} s leaves less than 30 s of outage in a "
                                                   f"{camp.duration:g} s flight")
        if any(fc.spec != "none" for fc in camp.faults):
            raise ConfigError(str(path), "faults", "with outage set, the faults must be \"none\" (the outage "
                                                   "is the fault; one at a time keeps the scores apart)")
    for i, fc in enumerate(camp.faults):
        for m in (fc.magnitudes or (None,)):
            spec = fc.spec if m is None else fc.spec.replace("{m}", repr(float(m)))
            if spec != "none":
                try:
                    parse_fault(spec)
                except ValueError as exc:
                    raise ConfigError(str(path), f"faults[{i}].spec", str(exc)) from None
    build(MonitorConfig, camp.monitor, str(path), "monitor")  # its unknown keys and ranges named now, not per run
    _check_engine(camp, str(path))
    _check_twins(camp, str(path), "twin_error" in data)
    return camp


def jsbsim_models() -> list[str] | None:
    """The aircraft installed with the jsbsim package (None when it is not installed)."""
    try:
        import jsbsim  # the jsbsim extra: only when a campaign asks for it
    except ImportError:
        return None
    root = Path(jsbsim.get_default_root_dir()) / "aircraft"
    return sorted(p.name for p in root.iterdir() if (p / f"{p.name}.xml").is_file())


def _check_engine(camp: Campaign, path: str) -> None:
    """engine and models: JSBSim installed, every model one of its aircraft, models only with it."""
    if camp.engine == "airtwin":
        if camp.models:
            raise ConfigError(path, "models", "JSBSim models need engine = \"jsbsim\" (the airtwin engine flies "
                                              "each scenario's own aircraft)")
        return
    if not camp.models:
        raise ConfigError(path, "models", "engine = \"jsbsim\" needs at least one JSBSim model, e.g. [\"c172p\"]")
    installed = jsbsim_models()
    if installed is None:
        raise ConfigError(path, "engine", "JSBSim is not installed: pip install 'airtwin[jsbsim]'")
    for i, m in enumerate(camp.models):
        if m not in installed:
            raise ConfigError(path, f"models[{i}]", f"JSBSim has no aircraft {m!r} (installed: {', '.join(installed)})")
    if len(set(camp.models)) != len(camp.models):
        raise ConfigError(path, "models", "a model is listed twice")


def _check_twins(camp: Campaign, path: str, twin_error_given: bool) -> None:
    """twins, priors, identify_prior: known kinds, loadable aircraft files, thrust models the log can feed."""
    if camp.twins and twin_error_given:
        raise ConfigError(path, "twin_error", "give twins or twin_error, not both (twin_error = true is "
                                              "twins = [\"perturbed\"], false is [\"exact\"])")
    if len(set(camp.twins)) != len(camp.twins):
        raise ConfigError(path, "twins", "a twin is listed twice")
    for i, t in enumerate(camp.twins):
        if t not in TWIN_KINDS and not (t.startswith("prior:") and len(t) > len("prior:")):
            raise ConfigError(path, f"twins[{i}]", f"{t!r} is not one of {', '.join(TWIN_KINDS)} or "
                                                   "prior:<aircraft name or .toml file>")
        if t == "prior":
            missing = [m for m in camp.models if m not in camp.priors]
            if camp.engine != "jsbsim" or missing:
                raise ConfigError(path, f"twins[{i}]", "the twin \"prior\" takes each JSBSim model's entry in "
                                  f"priors (missing: {', '.join(missing) or 'engine is not jsbsim'}); or give "
                                  "prior:<aircraft>")
        elif t.startswith("prior:"):
            _check_prior(camp.prior_of(t, None), path, f"twins[{i}]", camp.prop_speed)
    for m, name in camp.priors.items():
        if m not in camp.models:
            raise ConfigError(path, f"priors.{m}", f"not one of the models ({', '.join(camp.models) or 'none'})")
        _check_prior(camp.aircraft_file(name), path, f"priors.{m}", camp.prop_speed)
    if camp.identify_prior is not None:
        _check_prior(camp.aircraft_file(camp.identify_prior), path, "identify_prior", camp.prop_speed)
    if not camp.identify_duration >= 60.0:
        raise ConfigError(path, "identify_duration", f"must be at least 60 s, got {camp.identify_duration:g}")
    if camp.identify_scenario is not None:
        try:
            load_scenario(camp.identify_scenario)
        except ConfigError as exc:
            raise ConfigError(path, "identify_scenario", str(exc)) from None


def _check_prior(name: str, path: str, where: str, prop_speed: bool) -> None:
    try:
        ac = load_aircraft(name)
    except ConfigError as exc:
        raise ConfigError(path, where, str(exc)) from None
    if ac.propulsion.needs_prop_speed and not prop_speed:
        raise ConfigError(path, where, f"{name}'s thrust model needs the propellers' speeds, which prop_speed = "
                                       "false drops: take its power-kind prior (e.g. jsbsim-c172p-power)")


# ------------------------------------------------------------------ one run

def _affected(sensor: str, pitots: list[str]) -> set[str]:
    if sensor == "pitot":
        return set(pitots)
    if sensor == "static":
        return {"static"} | set(pitots)
    return {sensor}


def run_safe(spec: dict) -> dict:
    """run_one, with a failure recorded in the result (error) instead of ending the campaign."""
    try:
        return run_one(spec)
    except Exception as exc:  # noqa: BLE001 - one bad run must not cost the campaign
        return {**{k: spec.get(k) for k in SPEC_KEYS},
                "kind": spec["fault"].split("@")[0] if spec["fault"] != "none" else (
                    OUTAGE_KIND if spec.get("outage") is not None else "none"),
                "error": f"{type(exc).__name__}: {exc}".splitlines()[0], "detected": False, "false_alarms": 0,
                "twin_degraded": 0, "flight_s": 0.0, "monitored_s": 0.0, "event_list": []}


def run_scenario(spec: dict) -> Scenario:
    """The run's scenario: its seed, duration (plan cut to it), turbulence, and the routine plan and random
    wind where the spec asks for them (an identification flight's spec: training_spec)."""
    sc = load_scenario(spec["scenario"])
    sc = dataclasses.replace(sc, seed=spec["seed"])
    if spec["duration"]:
        d = float(spec["duration"])
        sc = dataclasses.replace(sc, duration=d, plan=tuple(s for s in sc.plan if s.t <= d))
    if spec.get("plan") == "random":
        sc = dataclasses.replace(sc, plan=routine_plan(sc.seed, sc.duration, sc.initial))
    if spec.get("wind") == "random":
        sc = dataclasses.replace(sc, wind=random_wind(sc.seed, sc.initial.alt - sc.initial.ground_alt))
    if spec["turbulence"]:
        sc = dataclasses.replace(sc, turbulence=dataclasses.replace(sc.turbulence, intensity=spec["turbulence"]))
    return sc


def fly(sc: Scenario, spec: dict):
    """The scenario flown by the run's engine: the project's simulator, or JSBSim's model (a model that
    cannot fly it raises JSBSimError, one line)."""
    if spec.get("engine", "airtwin") == "airtwin":
        return simulate(sc)
    from airtwin.dynamics import jsbsim_engine  # JSBSim is optional: loaded when a campaign asks for it

    # its surface gains are cached per model, measured at the first scenario flown: measured afresh (0.1 s),
    # so that a run does not depend on which run its process flew before
    jsbsim_engine._GAINS.clear()
    try:
        return jsbsim_engine.simulate_jsbsim(sc, spec["model"])
    except AirtwinError:
        raise
    except Exception as exc:  # noqa: BLE001 - JSBSim's own exceptions, for a model that cannot fly this
        raise JSBSimError(f"JSBSim {spec['model']} cannot fly {sc.name}: {type(exc).__name__}: "
                          f"{str(exc).strip()}") from None


def strip_log(folder: str | Path, sensor_table: bool = True, prop_speed: bool = True) -> Path:
    """Make a written flight-log folder look like a converted autopilot log: sensor_table false removes
    meta.toml's [sensors] table (so the estimator takes every instrument at the CG and ideal, no lever
    arms, vane gains, TAT recovery, channel lags or GPS delay: graph.rows.Installation.from_meta,
    graph.keyframes; identification measures the sensors' noise from the data); prop_speed false removes
    the engine stream (the propellers' speeds) and its entry in meta.toml. The truth stream stays (the
    estimator never reads it). Returns the folder."""
    folder = Path(folder)
    if sensor_table and prop_speed:
        return folder
    meta = read_meta(folder)
    if not sensor_table:
        meta.pop("sensors", None)
    if not prop_speed:
        meta.get("streams", {}).pop("engine", None)
        (folder / "engine.csv").unlink(missing_ok=True)
    write_meta(folder, meta)
    return folder


def measure_and_log(flight, spec: dict, faults: list):
    """(sensor data, flight log): the flight measured by the run's instruments and faults, through the
    flight-log folder as a user's log would come (write_flight, strip_log, read_log)."""
    suite = load_suite(spec["sensors"])
    if spec["pitot_count"]:
        suite = dataclasses.replace(suite, pitot=dataclasses.replace(suite.pitot, count=int(spec["pitot_count"])))
    data = measure_flight(flight, suite, faults, seed=spec["seed"])
    with tempfile.TemporaryDirectory() as tmp:
        write_flight(tmp, flight, data)
        log = read_log(strip_log(tmp, spec.get("sensor_table", True), spec.get("prop_speed", True)))
    return data, log


def loggable(aircraft: Aircraft, spec: dict) -> Aircraft:
    """The aircraft with a thrust model the run's log can feed: without propeller speeds, a propeller-kind
    thrust becomes the power kind of the JSBSim model's rated power (as its shipped -power prior)."""
    if spec.get("prop_speed", True) or not aircraft.propulsion.needs_prop_speed:
        return aircraft
    from airtwin.dynamics.jsbsim_engine import RATED_POWER

    if spec.get("model") not in RATED_POWER:
        raise JSBSimError(f"{aircraft.name}: its thrust needs the propellers' speeds and no rated power is known "
                          "for a power-kind one: give prop_speed = true or a power-kind prior twin")
    return dataclasses.replace(aircraft, propulsion=Propulsion(power_max=RATED_POWER[spec["model"]], efficiency=0.8))


def make_twin(spec: dict, flight, cache: str | Path | None = None) -> tuple[Aircraft, EstimatorConfig, dict]:
    """(twin aircraft, estimator settings, info) of the run's twin kind (module docstring); info: the twin's
    name (twin_aircraft) and, for "identified", the identification's timings."""
    kind, own = spec.get("twin", "perturbed"), loggable(flight.aircraft, spec)
    if kind == "perturbed":
        ac = own.perturbed(spec["seed"])
    elif kind in ("exact", "none"):
        ac = own   # "none": the estimator needs an aircraft object; without the twin it uses none of it
    elif kind == "identified":
        ac, info = identified_twin(spec, cache)
        return ac, EstimatorConfig(), info
    elif kind.split(":")[0] == "prior":
        ac = load_aircraft(spec["prior"])
        return ac, EstimatorConfig(), {"twin_aircraft": spec["prior"]}
    else:
        raise ConfigError("campaign run", "twin", f"unknown twin {kind!r}")
    cfg = EstimatorConfig(use_twin=False) if kind == "none" else EstimatorConfig()
    return ac, cfg, {"twin_aircraft": None if kind == "none" else ac.name}


def training_spec(spec: dict) -> dict:
    """The identification flight of a run, fault-free, of seed + TRAINING_SEED_OFFSET, identify_duration
    long, in TRAINING_TURBULENCE, with the run's aircraft and instruments: another routine flight (plan
    always random) of the run's scenario and wind mode; or, where the spec names an identify_scenario, that
    designed flight as it is (its plan and wind)."""
    keep = ("engine", "model", "scenario", "sensors", "pitot_count", "sensor_table", "prop_speed", "wind",
            "identify_prior")
    train = {**{k: spec.get(k) for k in keep}, "seed": spec["seed"] + TRAINING_SEED_OFFSET,
             "duration": spec.get("identify_duration", 300.0), "turbulence": TRAINING_TURBULENCE, "plan": "random",
             "version": __version__}
    if spec.get("identify_scenario"):
        train.update(scenario=spec["identify_scenario"], plan="scenario", wind="scenario")
    return train


def identified_twin(spec: dict, cache: str | Path | None = None) -> tuple[Aircraft, dict]:
    """(twin, info): the aircraft airtwin identify fits to the run's identification flight (training_spec),
    from the prior identify_prior (else the flown aircraft). Its aircraft file is kept in cache (a folder)
    under the training flight's model, seed and a hash of its whole spec, so the runs of one aircraft and
    seed share one identification; the twin is always the file read back, fresh or cached alike. info:
    twin_aircraft, identify_s (the identification's wall time, training flight included), identify_cached."""
    train = training_spec(spec)
    prior = train["identify_prior"]   # its file's text too: an edited prior is identified afresh
    text = resolve_file(prior, AIRCRAFT_DIR, "aircraft").read_text() if prior else ""
    key = hashlib.sha1(json.dumps([train, text], sort_keys=True, default=str).encode()).hexdigest()[:12]
    label = f"{train['model'] or Path(train['scenario']).stem}-seed{train['seed']}-{key}"
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(cache) if cache else Path(tmp)
        path, stats = folder / f"{label}.toml", folder / f"{label}.json"
        cached = path.exists() and stats.exists()
        if not cached:
            folder.mkdir(parents=True, exist_ok=True)
            times = _identify(train, path, label)
            part = stats.with_suffix(f".{os.getpid()}.part")
            part.write_text(json.dumps({**times, "spec": train}, indent=1) + "\n")
            os.replace(part, stats)
        twin = load_aircraft(path)
        times = {k: v for k, v in json.loads(stats.read_text()).items() if k != "spec"}
    return twin, {"twin_aircraft": f"identified:{label}", **times, "identify_cached": cached}


def _identify(train: dict, path: Path, label: str) -> dict:
    """Fly and log the identification flight, identify the twin, write its aircraft file at path (whole:
    runs in parallel may write the same); returns the wall times [s]: in all, the flight's, and the rest's
    (sensors, log folder, the estimator's pass without the twin, the fit)."""
    t0 = time.perf_counter()
    flight = fly(run_scenario(train), train)
    t1 = time.perf_counter()
    _, log = measure_and_log(flight, train, [])
    prior = load_aircraft(train["identify_prior"]) if train["identify_prior"] else loggable(flight.aircraft, train)
    ident, fits, _, _ = identify_validated([log], prior, IdentifyConfig())
    part = path.with_suffix(f".{os.getpid()}.part")
    write_aircraft(part, ident, fits, [f"{label} (the campaign's identification flight)"])
    os.replace(part, path)
    t2 = time.perf_counter()
    return {"identify_s": t2 - t0, "identify_simulate_s": t1 - t0, "identify_fit_s": t2 - t1}


@dataclass
class EventScores:
    """The monitor's events scored against a fault: failures of real sensors (failed), those inside the
    fault's window (in_fault), the detection (the first of an affected sensor), false alarms, re-admissions,
    and the twin's own degraded events (never a detection or a false alarm)."""

    failed: list
    in_fault: list
    detection: object | None
    false_alarms: int
    readmissions: int
    twin_degraded: int


def score_events(events: list, t_fault: float, t_clear: float, affected: set[str]) -> EventScores:
    """Score graph.monitor Events: a "failed" of an affected sensor in [t_fault, t_clear] [s] detects, any
    other "failed" is a false alarm; events of the twin itself (sensor "twin") count only as twin_degraded, those
    of the kinematic reference (sensor "kinematic") not at all."""
    sensors = [e for e in events if e.sensor not in REFERENCES]
    failed = [e for e in sensors if e.event == "failed"]
    in_fault = [e for e in failed if t_fault - 1e-9 <= e.t <= t_clear]
    return EventScores(
        failed, in_fault, next((e for e in in_fault if e.sensor in affected), None),
        sum(1 for e in failed if e.sensor not in affected or e.t < t_fault - 1e-9 or e.t > t_clear),
        sum(1 for e in sensors if e.event == "readmitted"),
        sum(1 for e in events if e.sensor == TWIN_SENSOR and e.event == "degraded"))


def run_one(spec: dict) -> dict:
    """Simulate, measure, estimate with the monitor, score. Pure function of spec (same spec, same result;
    spec["cache"], a folder for identified twins, only saves time)."""
    t_wall = time.perf_counter()
    flight = fly(run_scenario(spec), spec)
    t_sim = time.perf_counter() - t_wall
    faults = [] if spec["fault"] == "none" else [parse_fault(spec["fault"])]
    data, log = measure_and_log(flight, spec, faults)
    outage = spec.get("outage")
    if outage is not None:
        cut_air_data(log, outage)
    twin, cfg, twin_info = make_twin(spec, flight, spec.get("cache"))
    mon = Monitor(build(MonitorConfig, spec["monitor"], "campaign monitor settings"), cfg.keyframe_rate)
    t_est = time.perf_counter()
    est = Estimator(log, twin, cfg, monitor=mon if spec.get("fault_monitor", True) else None).run()
    t_est = time.perf_counter() - t_est

    tr = flight.truth
    c = est.columns
    k = np.clip(np.searchsorted(tr["t"], c["t"] - 1e-9), 0, len(tr["t"]) - 1)
    err = c["tas"] - tr["tas"][k]
    pitot_cols = [col for col in data.streams["pitot"] if col.startswith("qc")]
    pitots = [pitot_sensor_name(col) for col in pitot_cols]
    fault = faults[0] if faults else None
    t_fault = fault.t_start if fault else (outage if outage is not None else math.inf)
    affected = _affected(fault.sensor, pitots) if fault else set()
    if outage is not None:  # the lost sensors' alarms after the loss are not false; nothing is to detect
        affected = set(pitots) | {"alpha_vane", "beta_vane"}
    # a failure of an affected sensor long after the fault has cleared is a false alarm, not a detection
    t_clear = (fault.t_end + FAULT_CLEAR_GRACE) if fault is not None and fault.t_end is not None else math.inf
    scores = score_events(mon.events, t_fault, t_clear, affected)
    failed, in_fault, detection = scores.failed, scores.in_fault, scores.detection
    first_after = next(iter(in_fault), None)
    res = {k_: spec.get(k_) for k_ in SPEC_KEYS}
    res["error"] = None
    res.update(kind=(f"{fault.sensor}:{fault.kind}" if fault else (OUTAGE_KIND if outage is not None else "none")),
               t_fault=(t_fault if fault or outage is not None else None),
               flight_s=float(c["t"][-1] - c["t"][0]),
               # with an outage, the air-data sensors are monitored up to the loss only
               monitored_s=max(0.0, (float(c["t"][-1]) if outage is None else outage) - float(c["t"][0])
                               - mon.cfg.settle_time),
               detected=detection is not None,
               delay_s=(detection.t - t_fault) if detection else None,
               named=(detection.sensor if detection else None), false_alarms=scores.false_alarms,
               readmissions=scores.readmissions, events=len(mon.events), twin_degraded=scores.twin_degraded,
               numerical_failures=int(est.info.get("numerical_failures", 0)), **twin_info)
    if fault and fault.sensor == "static":
        # the static port lies to the Pitots too: naming it is what counts
        st = next((e for e in failed if e.sensor == "static" and e.t >= t_fault - 1e-9), None)
        res["isolation_correct"] = st is not None if detection else None
        res["named"] = "static" if st else res["named"]
    elif fault and fault.sensor == "pitot" and len(pitots) > 1:
        common = next((e for e in mon.events if e.event == "common_mode" and e.t >= t_fault - 1e-9), None)
        res["isolation_correct"] = common is not None
        res["named"] = "pitot (common mode)" if common else res["named"]
    else:  # the first sensor failed after the fault's start must be the faulty one
        res["isolation_correct"] = (first_after.sensor in affected) if detection else None
        if fault and fault.sensor.startswith("pitot_") and detection is not None:
            others = [e for e in failed if e.sensor.startswith("pitot") and e.sensor != fault.sensor
                      and t_fault - 1e-9 <= e.t <= detection.t + 5.0]
            res["isolation_correct"] = res["isolation_correct"] and not others
    # a fault that clears: how long after it the sensor was taken back, and how often its state changed
    # (one isolation and one re-admission is the clean answer; more is chattering)
    res["readmit_delay_s"], res["transitions"] = None, None
    if fault is not None and fault.t_end is not None and detection is not None:
        # per sensor the fault isolated: its last re-admission after the fault cleared (the slowest sensor
        # decides; None when one never came back) and its own isolations + re-admissions (the most of any)
        backs, counts = [], []
        for sensor in sorted({e.sensor for e in in_fault if e.sensor in affected}):
            mine = [e for e in mon.events if e.sensor == sensor and e.t >= t_fault - 1e-9
                    and e.event in ("isolated", "readmitted")]
            counts.append(len(mine))
            last = mine[-1] if mine else None
            backs.append((last.t - fault.t_end) if last is not None and last.event == "readmitted"
                         and last.t >= fault.t_end - 1e-9 else None)
        res["readmit_delay_s"] = None if any(b is None for b in backs) else max(backs)
        res["transitions"] = max(counts)
    # the Pitot's own airspeed error when the monitor said so (how far the instrument had gone)
    res["pitot_error_at_detection"] = None
    if detection is not None and detection.sensor.startswith("pitot"):
        p = data.streams["pitot"]
        col = pitot_cols[pitots.index(detection.sensor)]
        i = min(int(np.searchsorted(p["t"], detection.t)), len(p["t"]) - 1)
        j = min(int(np.searchsorted(tr["t"], p["t"][i])), len(tr["t"]) - 1)
        res["pitot_error_at_detection"] = float(tas_from_qc(p[col][i], tr["p_static"][j], tr["temperature"][j])
                                                - tr["tas"][j])
    settle = c["t"] >= c["t"][0] + mon.cfg.settle_time
    before = settle & (c["t"] < t_fault)
    res["tas_rmse_before"] = float(np.sqrt(np.mean(err[before] ** 2))) if before.any() else None
    t_det = detection.t if detection else None
    after_det = (c["t"] >= t_det) if t_det is not None else np.zeros_like(settle)
    res["tas_rmse_after_detection"] = float(np.sqrt(np.mean(err[after_det] ** 2))) if after_det.any() else None
    after = settle & (c["t"] >= t_fault) if fault else np.zeros_like(settle)
    res["tas_max_error_after"] = float(np.max(np.abs(err[after]))) if after.any() else None
    if outage is not None:
        res.update(_outage_scores({"airtwin": c}, tr, outage))
        res.update(_outage_honesty(c, tr, outage))
        for q in ("tas_rmse", "alpha_rmse_deg", "beta_rmse_deg"):
            res[f"twin_validation_{q}"] = twin.validation.get(q) if twin_info.get("twin_aircraft") else None
        # the validation predicts an outage as long as its replay: the flight's first as long, to set against it
        span = twin.validation.get("duration_s") if twin_info.get("twin_aircraft") else None
        res["outage_airtwin_tas_rmse_validation_span"] = (
            _span_rmse(c, tr, outage, span) if span else None)
        # the largest scale the flight's own rows put on the twin's model error (EstimatorConfig.
        # twin_model_error_from_flight; None: the twin states no yardstick)
        scale = est.info.get("twin_model_error_scale")
        res["twin_model_error_scale_max"] = max(scale) if scale else None
        res["outage_wind_gusts"] = est.info.get("wind_gust_outage")   # "flight" or "configured"
    if spec.get("baselines"):
        try:  # a baseline that fails must not cost airtwin's result for the run
            nav = NavEkf(log).run().columns
            res.update(_baselines(log, flight.truth, c, pitots, affected, t_fault, t_clear, mon.cfg.settle_time, nav))
            if outage is not None:
                more = _outage_baselines(log, tr, c, twin, outage, nav)
                res["outage_series"].update(more.pop("outage_series"))  # the same 1 Hz grid (truth's)
                res.update(more)
            res["baseline_error"] = None
        except Exception as exc:  # noqa: BLE001
            res["baseline_error"] = f"{type(exc).__name__}: {exc}".splitlines()[0]
    if outage is not None:  # a lost stream is plain to see: nothing to detect, for any checker
        for key in ("detected", "isolation_correct", "delay_s", "named", "tas_rmse_after_detection",
                    "pitot_error_at_detection") + tuple(f"{b}_{c_}" for b in BASELINES for c_ in ("detected", "delay_s")):
            if key in res:
                res[key] = None
    res.update(simulate_s=t_sim, estimate_s=t_est, wall_s=time.perf_counter() - t_wall)
    res["event_list"] = [(e.t, e.sensor, e.event, e.test) for e in mon.events]
    return res


def cut_air_data(log, t_loss: float) -> None:
    """All air data lost from t_loss [s]: the Pitot and vane streams end there (in place; twin_validation's
    without_air_data gives a copy)."""
    log.streams = without_air_data(log, t_loss).streams


def _errors_at(truth: dict, t: np.ndarray, values: np.ndarray, q: str) -> np.ndarray:
    k = np.clip(np.searchsorted(truth["t"], t - 1e-9), 0, len(truth["t"]) - 1)
    return np.asarray(values) - truth[q][k]


def _outage_scores(sources: dict, truth: dict, t_loss: float) -> dict:
    """RMSE from t_loss on of each source's TAS [m/s], alpha and beta [deg] (those it estimates), and a
    1 Hz series of its TAS error for the report (outage_series)."""
    out, series = {}, {}
    for src, est in sources.items():
        t = np.asarray(est["t"])
        sel = t >= t_loss
        for q in OUTAGE_SOURCES[src]:
            e = _errors_at(truth, t, est[q], q)[sel]
            e = e[np.isfinite(e)]
            r = float(np.sqrt(np.mean(e ** 2))) if len(e) else None
            out[f"outage_{src}_{q}_rmse" + ("" if q == "tas" else "_deg")] = (
                r if q == "tas" or r is None else math.degrees(r))
        grid = np.arange(math.ceil(truth["t"][0]), math.floor(truth["t"][-1]) + 1e-9, 1.0)
        e = _errors_at(truth, grid, np.interp(grid, t, est["tas"], left=np.nan, right=np.nan), "tas")
        series[src] = [None if not np.isfinite(x) else round(float(x), 4) for x in e]
        series["t"] = [float(x) for x in grid]
    out["outage_series"] = series
    return out


def _span_rmse(est: dict, truth: dict, t_loss: float, span: float) -> float | None:
    """TAS RMSE [m/s] of est over [t_loss, t_loss + span) [s]; None without keyframes there."""
    t = np.asarray(est["t"])
    sel = (t >= t_loss) & (t < t_loss + span)
    e = _errors_at(truth, t[sel], np.asarray(est["tas"])[sel], "tas")
    e = e[np.isfinite(e)]
    return float(np.sqrt(np.mean(e * e))) if len(e) else None


def _outage_honesty(est: dict, truth: dict, t_loss: float) -> dict:
    """From t_loss [s] on: the share of keyframes whose truth lies within airtwin's 2-sigma, per TAS, alpha,
    beta; and the TAS RMSE [m/s] of ground speed less airtwin's wind frozen at the loss (the fallback a
    twin must beat), on airtwin's own navigation."""
    t = np.asarray(est["t"])
    sel = t >= t_loss
    out = {}
    for q in ("tas", "alpha", "beta"):
        e = _errors_at(truth, t, est[q], q)[sel]
        s = np.asarray(est[q + "_sigma"])[sel]
        ok = np.isfinite(e) & np.isfinite(s)
        out[f"outage_airtwin_{q}_in_2sigma"] = float(np.mean(np.abs(e[ok]) <= 2 * s[ok])) if ok.any() else None
    i0 = max(int(np.searchsorted(t, t_loss)) - 1, 0)
    w = np.array([est["wn"][i0], est["we"][i0], est["wd"][i0]])
    gs = np.linalg.norm(np.column_stack([est["vn"], est["ve"], est["vd"]])[sel] - w, axis=1)
    e = _errors_at(truth, t[sel], gs, "tas")
    out["outage_frozen_wind_tas_rmse"] = float(np.sqrt(np.mean(e * e))) if len(e) else None
    return out


def _outage_baselines(log, truth: dict, airtwin_est: dict, twin, t_loss: float, nav: dict) -> dict:
    """The same outage flown by --no-twin and by the synthetic airspeeds (on the EKF's navigation nav;
    groundspeed minus airtwin's own wind at the loss)."""
    no_twin = Estimator(log, twin, EstimatorConfig(use_twin=False)).run().columns
    wind = np.column_stack([np.interp(nav["t"], airtwin_est["t"], airtwin_est[w]) for w in ("wn", "we")])
    sources = {"no_twin": no_twin, "gs_minus_wind": {"t": nav["t"], "tas": groundspeed_minus_wind(nav, wind, t_loss)}}
    for name, tas in table_airspeeds(log, nav, twin).items():
        sources[name] = {"t": nav["t"], "tas": tas}
    return _outage_scores(sources, truth, t_loss)


def _nav_metrics(est: dict, truth: dict, t_from: float) -> dict:
    err = estimate_errors(est, truth)
    sel = est["t"] >= t_from
    rms = lambda x: float(np.sqrt(np.mean(x[sel] ** 2)))
    return {"vel_rmse": rms(np.sqrt(err["vn"] ** 2 + err["ve"] ** 2 + err["vd"] ** 2)),
            "att_rmse_deg": float(np.degrees(rms(np.sqrt(err["roll"] ** 2 + err["pitch"] ** 2 + err["yaw"] ** 2)))),
            "alt_rmse": rms(err["alt"])}


def _baselines(log, truth, airtwin_est, pitots, affected, t_fault, t_clear, settle, nav) -> dict:
    """On the paper's EKF's navigation (nav), the PX4- and ArduPilot-style checks on every Pitot, scored
    as the monitor is; both navigation solutions against truth from the settle time on."""
    t0 = float(nav["t"][0]) + settle
    inp = airspeed_inputs(log, nav)
    out = {}
    runs = {"px4": [e for p in pitots for e in px4_validator(inp, p, t_start=t0)[0]],
            "ardupilot": ardupilot_check(inp, pitots, t_start=t0)[0]}
    for name in BASELINES:
        failed = sorted((e for e in runs[name] if e.event == "failed"), key=lambda e: e.t)
        det = next((e for e in failed if e.sensor in affected and t_fault - 1e-9 <= e.t <= t_clear), None)
        out[f"{name}_detected"] = det is not None
        out[f"{name}_delay_s"] = (det.t - t_fault) if det else None
        out[f"{name}_false_alarms"] = sum(1 for e in failed if e.sensor not in affected or e.t < t_fault - 1e-9
                                          or e.t > t_clear)
    for label, est in (("airtwin", airtwin_est), ("ekf", nav)):
        for k, v in _nav_metrics(est, truth, t0).items():
            out[f"{label}_{k}"] = v
    return out


# ------------------------------------------------------------------ running and summarising

def run_campaign(camp: Campaign, out: str | Path, jobs: int | None = None, scheduler: str | None = None,
                 progress: bool = True, limit: int | None = None) -> list[dict]:
    """Run every run of the campaign (locally on `jobs` processes, or on the Dask scheduler at `scheduler`),
    write runs.csv, runs/<id>.json, summary.csv and summary.md under out (and identified twins' aircraft files
    under out/identified/: delete it to identify afresh); return the results by run id."""
    out = Path(out)
    (out / "runs").mkdir(parents=True, exist_ok=True)
    specs = camp.runs()[:limit] if limit else camp.runs()
    if "identified" in camp.twin_kinds():  # the runs of one aircraft and seed share one identification
        specs = [dict(s, cache=str(out / "identified")) for s in specs]
    results = []
    bar = tqdm(total=len(specs), desc=f"campaign {camp.name}", unit="run", disable=not progress)
    if scheduler:
        from dask.distributed import Client, as_completed  # the cluster extra: only when asked for
        with Client(scheduler) as client:
            futures = client.map(run_safe, specs, pure=False)
            for fut in as_completed(futures):
                results.append(_done(fut.result(), out))
                bar.update(1)
    elif (jobs or os.cpu_count() or 1) == 1:
        for s in specs:
            results.append(_done(run_safe(s), out))
            bar.update(1)
    else:
        with ProcessPoolExecutor(max_workers=jobs or os.cpu_count()) as pool:
            futs = [pool.submit(run_safe, s) for s in specs]
            for fut in done(futs):
                results.append(_done(fut.result(), out))
                bar.update(1)
    bar.close()
    results.sort(key=lambda r: r["run"])
    with open(out / "runs.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(RESULT_COLUMNS)
        for r in results:
            w.writerow([_fmt(r.get(c)) for c in RESULT_COLUMNS])
    rows = summarise(results)
    with open(out / "summary.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(SUMMARY_COLUMNS)
        for row in rows:
            w.writerow([_fmt(row.get(c)) for c in SUMMARY_COLUMNS])
    (out / "summary.md").write_text(summary_markdown(camp, rows, results))
    return results


def _done(r: dict, out: Path) -> dict:
    """Each run's result is written as it completes (an interrupted campaign keeps what it ran)."""
    (out / "runs" / f"{r['run']}.json").write_text(json.dumps(r, indent=1, default=float) + "\n")
    return r


def _fmt(v):
    if v is None:
        return ""
    if isinstance(v, float):
        return f"{v:.4g}"
    return v


def _order(results: list[dict], key: str) -> dict:
    """Each value of a result key, numbered in the order the runs first have it."""
    out: dict = {}
    for r in results:
        out.setdefault(r.get(key), len(out))
    return out


def summarise(results: list[dict]) -> list[dict]:
    """One row per fault case, kind and magnitude, model and twin (one model or twin: the same rows as
    without them), ordered by case, magnitude, then model and twin as the runs list them."""
    groups: dict[tuple, list[dict]] = {}
    for r in results:
        groups.setdefault((r["case"], r["kind"], r["magnitude"], r.get("model"), r.get("twin")), []).append(r)
    models, twins = _order(results, "model"), _order(results, "twin")
    rows = []
    for (case, kind, mag, model, twin), rs in sorted(groups.items(), key=lambda kv: (
            kv[0][0], kv[0][2] or 0.0, models[kv[0][3]], twins[kv[0][4]])):
        # (case: two fault cases of one kind and magnitude, e.g. at different times, stay apart)
        errors = sum(1 for r in rs if r.get("error"))
        rs = [r for r in rs if not r.get("error")]
        if not rs:
            rows.append({"case": case, "model": model, "twin": twin, "kind": kind, "magnitude": mag, "runs": 0,
                         "errors": errors})
            continue
        hours = sum(r["monitored_s"] for r in rs) / 3600.0
        det = [r for r in rs if r["detected"]]
        delays = [r["delay_s"] for r in det]
        iso = [r["isolation_correct"] for r in det if r["isolation_correct"] is not None]
        after = [r["tas_rmse_after_detection"] for r in det if r["tas_rmse_after_detection"] is not None]
        mx = [r["tas_max_error_after"] for r in rs if r["tas_max_error_after"] is not None]
        pe = [abs(r["pitot_error_at_detection"]) for r in det if r["pitot_error_at_detection"] is not None]
        cleared = [r for r in rs if r.get("transitions")]  # a fault that ends, detected
        back = [r["readmit_delay_s"] for r in cleared]
        rows.append({"case": case, "model": model, "twin": twin, "kind": kind, "magnitude": mag, "runs": len(rs),
                     "errors": errors, "monitored_hours": hours,
                     "detected": len(det) / len(rs) if kind not in ("none", OUTAGE_KIND) else None,
                     "median_delay_s": float(np.median(delays)) if delays else None,
                     "max_delay_s": float(np.max(delays)) if delays else None,
                     "isolation_correct": float(np.mean(iso)) if iso else None,
                     "false_alarms": sum(r["false_alarms"] for r in rs),
                     "false_alarms_per_hour": sum(r["false_alarms"] for r in rs) / hours if hours else None,
                     "twin_degraded": sum(r.get("twin_degraded") or 0 for r in rs),
                     "median_pitot_error_at_detection": float(np.median(pe)) if pe else None,
                     "tas_rmse_before": float(np.median([r["tas_rmse_before"] for r in rs
                                                          if r["tas_rmse_before"] is not None] or [np.nan])),
                     "tas_rmse_after_detection": float(np.median(after)) if after else None,
                     "tas_max_error_after": float(np.max(mx)) if mx else None,
                     # a fault that clears: the slowest re-admission (inf: a run never took the sensor back,
                     # or took it back before the fault cleared and kept it)
                     "max_readmit_delay_s": (max(math.inf if b is None else b for b in back) if back else None),
                     "max_transitions": max(r["transitions"] for r in cleared) if cleared else None})
        if any("px4_detected" in r for r in rs):
            rows[-1].update(_baseline_summary(kind, rs))
        for col in OUTAGE_COLUMNS:  # median over the runs that have it
            v = [r[col] for r in rs if r.get(col) is not None]
            if v:
                rows[-1][col] = float(np.median(v))
    return rows


OUTAGE_LABELS = {"airtwin": "airtwin (twin + kinematics)", "no_twin": "--no-twin (kinematics only)",
                 "gs_minus_wind": "groundspeed minus the last wind (airtwin's at the loss)",
                 "pitch_table": "pitch table (the twin's trims)", "thrust_table": "thrust table (the twin's trims)"}


def outage_markdown(rows: list[dict]) -> list[str]:
    """The outage table: per case, each source's median RMSE from the loss on."""
    lines = []
    for r in rows:
        if r.get("outage_airtwin_tas_rmse") is None:
            continue
        who = ", ".join(str(r[k]) for k in ("model", "twin") if r.get(k))
        lines += ["", (f"All air data lost ({r['kind']}{', ' + who if who else ''}, {r['runs']} runs): RMSE from the "
                       "loss to the end, median over the runs:"), "",
                  "| airspeed source | TAS [m/s] | alpha [deg] | beta [deg] |", "|---|---|---|---|"]
        for src in OUTAGE_SOURCES:
            v = [r.get(f"outage_{src}_{q}_rmse" + ("" if q == "tas" else "_deg")) for q in ("tas", "alpha", "beta")]
            if v[0] is None:
                continue
            lines.append(f"| {OUTAGE_LABELS[src]} | " + " | ".join("-" if x is None else f"{x:.3f}" for x in v) + " |")
        cov = [r.get(f"outage_airtwin_{q}_in_2sigma") for q in ("tas", "alpha", "beta")]
        if cov[0] is not None:
            lines += ["", "airtwin's truth inside 2 sigma (TAS, alpha, beta): "
                      + ", ".join("-" if x is None else f"{x:.0%}" for x in cov)
                      + f"; ground speed less airtwin's wind frozen at the loss: TAS "
                      f"{r.get('outage_frozen_wind_tas_rmse') or float('nan'):.3f} m/s"]
        if r.get("twin_validation_tas_rmse") is not None:
            span = r.get("outage_airtwin_tas_rmse_validation_span")
            lines += ["", f"the identified twin's validation predicted TAS {r['twin_validation_tas_rmse']:.3f} m/s, "
                          f"alpha {r['twin_validation_alpha_rmse_deg']:.3f}, beta {r['twin_validation_beta_rmse_deg']:.3f} deg"
                          + ("" if span is None else f"; over as long an outage's start airtwin had TAS {span:.3f} m/s")]
        gs = r.get("outage_gs_minus_wind_tas_rmse")
        if gs is not None and r["outage_airtwin_tas_rmse"]:
            lines += ["", (f"airtwin's TAS error is {gs / r['outage_airtwin_tas_rmse']:.1f} x smaller than groundspeed "
                      "minus the last wind.")]
    return lines


def autopilots_check(kind: str) -> bool:
    """Do the autopilots' airspeed checks judge this fault kind at all? (Pitot and static faults: yes;
    vanes, GPS, magnetometer: no, so their misses there are not misses.)"""
    return kind == "none" or kind.startswith(("pitot", "static"))


def _baseline_summary(kind: str, rs: list[dict]) -> dict:
    """Per baseline: detection rate, median delay, false alarms per monitored hour (None where the
    autopilots do not check that sensor: vanes); both navigation solutions' median errors."""
    out = {}
    checked = autopilots_check(kind)
    rs = [r for r in rs if not r.get("baseline_error")]
    for b in BASELINES:
        det = [r for r in rs if r.get(f"{b}_detected")]
        out[f"{b}_detected"] = (len(det) / len(rs) if kind != "none" else None) if checked else None
        out[f"{b}_median_delay_s"] = float(np.median([r[f"{b}_delay_s"] for r in det])) if det and checked else None
        fa = sum(r.get(f"{b}_false_alarms") or 0 for r in rs)
        out[f"{b}_false_alarms"] = fa
        h = sum(r["monitored_s"] for r in rs) / 3600.0
        out[f"{b}_false_alarms_per_hour"] = fa / h if h else None
    for e in ("airtwin", "ekf"):
        for m in NAV_METRICS:
            v = [r[f"{e}_{m}"] for r in rs if r.get(f"{e}_{m}") is not None]
            out[f"{e}_{m}"] = float(np.median(v)) if v else None
    return out


def _fmt_cell(v, fmt="{:.2f}", pct=False) -> str:
    """A summary cell: "-" for nothing, "never" for inf, a percentage or the format."""
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    if v == math.inf:
        return "never"
    return f"{v * 100:.0f} %" if pct else fmt.format(v)


def _lead(camp: Campaign):
    """(header cells, row -> cells) of the columns that name a summary row: the fault kind and magnitude,
    and the model and twin when the campaign varies them."""
    names, keys = [], []
    if len(camp.models) > 1:
        names, keys = ["model"], ["model"]
    names += ["fault", "magnitude"]
    keys += ["kind", "magnitude"]
    if camp.twins:
        names, keys = names + ["twin"], keys + ["twin"]
    return names, lambda r: [_fmt_cell(r.get(k), "{:g}") if k == "magnitude" else str(r.get(k) or "-") for k in keys]


def _table(header: list[str], rows: list[list[str]]) -> list[str]:
    return ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)] + ["| " + " | ".join(r) + " |" for r in rows]


def _campaign_line(camp: Campaign, results: list[dict]) -> str:
    hours = sum(r["flight_s"] for r in results) / 3600.0
    monitored = sum(r["monitored_s"] for r in results) / 3600.0
    errors = sum(1 for r in results if r.get("error"))
    restarted = sum(1 for r in results if r.get("numerical_failures"))
    twins = (f"; twins {', '.join(camp.twins)}" if camp.twins else
             "; twin 10-20 % off (seeded per run)" if camp.twin_error else "; twin exact")
    return (f"{len(results)} runs ({errors} failed to run; {restarted} with a numerical failure of the smoother, "
            f"restarted), {hours:.2f} flight hours ({monitored:.2f} monitored, after each run's settle time); "
            + (f"JSBSim {', '.join(camp.models)}; " if camp.engine == "jsbsim" else "")
            + f"scenarios {', '.join(camp.scenarios)}"
            + ("; routine plans (seeded)" if camp.plan == "random" else "")
            + ("; random mean wind with shear (seeded)" if camp.wind == "random" else "")
            + f"; turbulence {', '.join(camp.turbulence) or 'as the scenario'}; seeds {list(camp.seeds)}; "
            f"sensors {camp.sensors}" + (f", {camp.pitot_count} Pitots" if camp.pitot_count else "")
            + ("" if camp.sensor_table else ", no sensor table (instruments taken at the CG, ideal)")
            + ("" if camp.prop_speed else ", no propeller speeds") + twins)


def twin_markdown(camp: Campaign, results: list[dict]) -> list[str]:
    """Per twin (and model, when several), over every fault: detection rate of the faulty runs, median
    delay, isolation correctness, false alarms and the twin's own degraded events per monitored hour, and
    the median TAS RMSE before the fault."""
    if not camp.twins:
        return []
    by_model = len(camp.models) > 1
    models, twins = _order(results, "model"), _order(results, "twin")
    groups: dict[tuple, list[dict]] = {}
    for r in results:
        groups.setdefault((r.get("model") if by_model else None, r.get("twin")), []).append(r)
    rows = []
    for (model, twin), rs in sorted(groups.items(), key=lambda kv: (models[kv[0][0]] if by_model else 0,
                                                                    twins[kv[0][1]])):
        ok = [r for r in rs if not r.get("error")]
        h = sum(r["monitored_s"] for r in ok) / 3600.0
        faulty = [r for r in ok if r["kind"] not in ("none", OUTAGE_KIND)]
        det = [r for r in faulty if r["detected"]]
        iso = [r["isolation_correct"] for r in det if r.get("isolation_correct") is not None]
        before = [r["tas_rmse_before"] for r in ok if r.get("tas_rmse_before") is not None]
        fa = sum(r["false_alarms"] for r in ok)
        dg = sum(r.get("twin_degraded") or 0 for r in ok)
        rows.append(([model] if by_model else []) + [
            twin, f"{len(ok)}" + (f" ({len(rs) - len(ok)} failed)" if len(rs) > len(ok) else ""), f"{h:.2f}",
            f"{_fmt_cell(len(det) / len(faulty) if faulty else None, pct=True)} of {len(faulty)}",
            _fmt_cell(float(np.median([r["delay_s"] for r in det])) if det else None),
            _fmt_cell(float(np.mean(iso)) if iso else None, pct=True),
            f"{_fmt_cell(fa / h if h else None)} ({fa})", f"{_fmt_cell(dg / h if h else None)} ({dg})",
            _fmt_cell(float(np.median(before)) if before else None, "{:.3f}")])
    header = (["model"] if by_model else []) + [
        "twin", "runs", "monitored h", "faulty runs detected", "median delay [s]", "isolation correct",
        "false alarms / monitored h", "twin degraded / monitored h", "TAS RMSE before the fault [m/s]"]
    return ["", "Per twin, over every fault:", ""] + _table(header, rows)


def summary_markdown(camp: Campaign, rows: list[dict], results: list[dict]) -> str:
    f = _fmt_cell
    names, lead = _lead(camp)
    lines = [f"# Campaign {camp.name}", "", _campaign_line(camp, results), ""]
    header = names + ["runs", "detected", "median delay [s]", "max delay [s]", "isolation correct",
                      "false alarms / monitored h", "Pitot error at detection [m/s]", "TAS RMSE after detection [m/s]",
                      "max TAS error after the fault [m/s]", "re-admitted after clearing, max [s] (transitions)"]
    cells = []
    for r in rows:
        if not r["runs"]:
            cells.append(lead(r) + [f"0 ({r['errors']} failed)"] + ["-"] * 9)
            continue
        cells.append(lead(r) + [
            f"{r['runs']}", f(r['detected'], pct=True), f(r['median_delay_s']), f(r['max_delay_s']),
            f(r['isolation_correct'], pct=True), f"{f(r['false_alarms_per_hour'])} ({r['false_alarms']})",
            f(r['median_pitot_error_at_detection']), f(r['tas_rmse_after_detection'], '{:.3f}'),
            f(r['tas_max_error_after']),
            f"{f(r['max_readmit_delay_s'], '{:.1f}')} ({r['max_transitions']})" if r["max_transitions"] is not None
            else "-"])
    lines += _table(header, cells)
    lines += twin_markdown(camp, results)
    checked = [r for r in rows if "px4_detected" in r]
    if checked:
        lines += ["", ("Beside the autopilots' airspeed checks on the same runs (PX4-style, ArduPilot-style: "
                  "airtwin/baselines/autopilot_checks.py; they check the Pitots only, on the log alone):"), ""]
        lines += _table(names + ["airtwin detected", "airtwin median delay [s]", "PX4 detected", "PX4 median delay [s]",
                                 "ArduPilot detected", "ArduPilot median delay [s]",
                                 "false alarms / h airtwin, PX4, ArduPilot"],
                        [lead(r) + [f(r['detected'], pct=True), f(r['median_delay_s']), f(r['px4_detected'], pct=True),
                                    f(r['px4_median_delay_s']), f(r['ardupilot_detected'], pct=True),
                                    f(r['ardupilot_median_delay_s']),
                                    (f"{f(r['false_alarms_per_hour'])}, {f(r['px4_false_alarms_per_hour'])}, "
                                    f"{f(r['ardupilot_false_alarms_per_hour'])}")] for r in checked])
        lines += ["", ("Navigation against truth, median over the runs (airtwin smoother; the paper's EKF, "
                  "airtwin/baselines/ekf.py):"), ""]
        lines += _table(names + ["velocity [m/s] airtwin, EKF", "attitude [deg] airtwin, EKF",
                                 "altitude [m] airtwin, EKF"],
                        [lead(r) + [f"{f(r[f'airtwin_{m}'], '{:.3f}')}, {f(r[f'ekf_{m}'], '{:.3f}')}"
                                    for m in NAV_METRICS] for r in checked])
    lines += outage_markdown(rows)
    for r in results:
        if r.get("error"):
            lines.append(f"\nrun {r['run']} ({r['fault']}, seed {r['seed']}"
                         + (f", {r['model']}" if r.get("model") else "") + (f", twin {r['twin']}" if camp.twins else "")
                         + f") failed: {r['error']}")
    return "\n".join(lines) + "\n"

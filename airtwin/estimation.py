"""The estimate job: a flight-log folder read, the estimator configured from its settings files and run,
with the fault monitor when asked for. `airtwin estimate` is a thin layer over estimate_log and
airtwin.outputs.write_estimate.
"""
from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

from airtwin.dynamics.aircraft import load_aircraft
from airtwin.dynamics.config import build, load_toml
from airtwin.errors import ConfigError, FlightLogError
from airtwin.graph.config import EstimatorConfig, MonitorConfig
from airtwin.graph.estimator import Estimator
from airtwin.graph.monitor import Monitor
from airtwin.graph.outputs import Estimate
from airtwin.sensors.formats.flightlog import FlightLog, read_log


class Estimation(NamedTuple):
    log: FlightLog
    estimate: Estimate
    config: EstimatorConfig
    notes: list[str]        # what a user should know about the settings (e.g. the monitor not run)


def estimator_settings(config: str | Path | None = None, mode: str | None = None, no_air_data: bool = False,
                       no_twin: bool = False) -> EstimatorConfig:
    """EstimatorConfig from a settings TOML (its fields; ConfigError names a bad one) and the options."""
    data = load_toml(config) if config else {}
    if mode:
        data["mode"] = mode
    if no_air_data:
        data["use_pitot"] = data["use_vanes"] = False
    if no_twin:
        data["use_twin"] = False
    return build(EstimatorConfig, data, Path(config).name if config else "estimator settings")


#: the aircraft an estimate without the twin carries (never evaluated: the twin's rows and channel are off)
NO_TWIN_PLACEHOLDER = "navion-nelson"


def estimate_log(logdir: str | Path, aircraft: str | None = None, config: str | Path | None = None,
                 mode: str | None = None, no_air_data: bool = False, no_twin: bool = False, t_end: float | None = None,
                 monitor: bool = False, monitor_config: str | Path | None = None, progress=None) -> Estimation:
    """Read a flight-log folder and run the estimator over it (up to t_end [s]); aircraft: the twin's name
    or .toml (default: the one meta.toml names), config / monitor_config: settings TOML files, monitor: with
    the fault monitor (online mode with covariances only; otherwise a note says so). FlightLogError for a
    log that cannot be read or has no IMU, ConfigError for a bad settings file or no aircraft to use."""
    log = read_log(logdir)
    if "imu" not in log.streams:
        raise FlightLogError(f"{logdir}: no imu.csv: the estimator needs the IMU (write sensors with "
                             "airtwin simulate --sensors ..., or convert a log)")
    name = aircraft or log.meta.get("aircraft", {}).get("name")
    mon, notes = None, []
    if no_twin and not aircraft:
        # the kinematics alone: no aircraft model enters (the estimator's twin is a placeholder it never uses)
        ac = load_aircraft(NO_TWIN_PLACEHOLDER)
    else:
        if not name:
            raise ConfigError(str(logdir), "aircraft", "the log does not name its aircraft: give --aircraft "
                                                       "(or --no-twin: the kinematics alone)")
        ac = load_aircraft(name)
    cfg = estimator_settings(config, mode, no_air_data, no_twin)
    if monitor and cfg.mode != "online":
        notes.append("the fault monitor runs in online mode only; batch mode fuses every sensor")
    elif monitor and not cfg.covariance:
        notes.append("the fault monitor needs covariance = true; every sensor is fused")
    elif monitor and not no_air_data:
        mdata = load_toml(monitor_config) if monitor_config else {}
        mon = Monitor(build(MonitorConfig, mdata, Path(monitor_config).name if monitor_config else "monitor settings"),
                      cfg.keyframe_rate)
    est = Estimator(log, ac, cfg, monitor=mon).run(progress=progress, t_end=t_end)
    return Estimation(log, est, cfg, notes)

"""The sensor suite: every instrument of the paper on one simulated flight, with faults.

`SensorSuite` is built from a preset (sensors/data/presets/paper.toml or realistic.toml) and the
scenario's `[sensors]` overrides; `measure_flight` turns a dynamics.simulate.Flight into the streams of
the flight-log folder (imu, gps, mag, baro, pitot, vanes, tat, controls) plus the fault truth.
Each instrument draws from its own random stream (numpy SeedSequence(seed).spawn), so the same seed
gives the same files, and switching one stream off leaves the others unchanged.
"""
from __future__ import annotations

import copy
import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from airtwin.dynamics.atmosphere import GAMMA_AIR, R_AIR
from airtwin.dynamics.config import ConfigError, build, load_toml, resolve_file
from airtwin.sensors.barometer import BarometerConfig
from airtwin.sensors.channel import decimation, measure
from airtwin.sensors.controls import CONTROL_COLUMNS, ControlsConfig
from airtwin.sensors.faults import Fault, apply_signal_faults, family, parse_fault, static_line, total_line
from airtwin.sensors.formats.flightlog import quantize
from airtwin.sensors.gps import GpsConfig, measure_gps
from airtwin.sensors.imu import ImuConfig, measure_imu
from airtwin.sensors.magnetometer import MagnetometerConfig, measure_magnetometer
from airtwin.sensors.pitot import PitotConfig, impact_pressure, probe_airspeed, true_impact_pressure
from airtwin.sensors.tachometer import TachometerConfig, stream_columns, truth_prop_speeds
from airtwin.sensors.tat import TatConfig, total_air_temperature
from airtwin.sensors.vanes import VanesConfig, vane_angles

PRESET_DIR = Path(__file__).parent / "data" / "presets"
STREAMS = ("imu", "gps", "mag", "baro", "pitot", "vanes", "tat", "controls", "engine")
# the Pitot faults' random streams sit after the first eight streams' (fixed when engine was added, so that
# every flight's noise stays what it was)
_FAULT_SPAWN = 8


@dataclass(frozen=True)
class SensorSuite:
    description: str = ""
    imu: ImuConfig = field(default_factory=ImuConfig)
    gps: GpsConfig = field(default_factory=GpsConfig)
    magnetometer: MagnetometerConfig = field(default_factory=MagnetometerConfig)
    barometer: BarometerConfig = field(default_factory=BarometerConfig)
    pitot: PitotConfig = field(default_factory=PitotConfig)
    vanes: VanesConfig = field(default_factory=VanesConfig)
    tat: TatConfig = field(default_factory=TatConfig)
    controls: ControlsConfig = field(default_factory=ControlsConfig)
    tachometer: TachometerConfig = field(default_factory=TachometerConfig)
    streams: tuple[str, ...] = STREAMS   # which streams to write
    preset: str = ""

    def __post_init__(self):
        bad = [s for s in self.streams if s not in STREAMS]
        if bad:
            raise ValueError(f"streams: unknown {', '.join(bad)} (known: {', '.join(STREAMS)})")

    def channels(self):
        """(label, ChannelConfig) of every channel, for checks."""
        return [("imu.accel", self.imu.accel), ("imu.gyro", self.imu.gyro), ("gps.position", self.gps.position),
                ("gps.velocity", self.gps.velocity), ("magnetometer.channel", self.magnetometer.channel),
                ("barometer.channel", self.barometer.channel), ("pitot.channel", self.pitot.channel),
                ("vanes.alpha", self.vanes.alpha), ("vanes.beta", self.vanes.beta), ("tat.channel", self.tat.channel),
                ("controls.channel", self.controls.channel), ("tachometer.channel", self.tachometer.channel)]


def _merge(base: dict, over: dict) -> dict:
    out = copy.deepcopy(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def load_suite(preset: str = "realistic", overrides: dict | None = None, source: str = "[sensors]") -> SensorSuite:
    """A preset by name or file, with a scenario's `[sensors]` table merged over it (key by key)."""
    overrides = dict(overrides or {})
    preset = overrides.pop("preset", preset)
    try:
        path = resolve_file(preset, PRESET_DIR, "sensor preset")
    except ConfigError as exc:
        raise ConfigError(source, "sensors.preset", f"{preset!r}: {str(exc).split(': ', 1)[-1]}") from None
    data = _merge(load_toml(path), overrides)
    data["preset"] = path.stem
    return build(SensorSuite, data, source if overrides else path.name, "sensors" if overrides else "")


def scenario_sensors(scenario, preset: str | None = None, fault_specs: tuple[str, ...] = ()):
    """(SensorSuite, faults) for a scenario: its `[sensors]` table over the preset (`preset` overrides the
    table's own), its `[[faults]]` tables plus faults given as command-line specs."""
    src = Path(scenario.source).name if scenario.source else scenario.name
    raw = scenario.extra.get("sensors", {})
    if not isinstance(raw, dict):
        raise ConfigError(src, "sensors", f"expected a table ([sensors]), got {raw!r}")
    if not isinstance(scenario.extra.get("faults", []), list):
        raise ConfigError(src, "faults", "expected an array of tables ([[faults]])")
    table = dict(raw)
    if preset is not None:
        table["preset"] = preset
    name = table.pop("preset", "realistic")
    if not isinstance(name, str):
        raise ConfigError(src, "sensors.preset", f"expected a preset name or file, got {name!r}")
    if scenario.source and isinstance(name, str) and name.endswith(".toml") and not Path(name).is_absolute():
        name = str(Path(scenario.source).parent / name)  # a relative preset file is beside the scenario
    suite = load_suite(name, table, src)
    for label, ch in suite.channels():
        try:
            decimation(scenario.dt, ch.sample_time)
        except ValueError as exc:
            raise ConfigError(src, f"sensors.{label}.sample_time", str(exc)) from None
    faults, where = [], []
    for i, ft in enumerate(scenario.extra.get("faults", [])):
        if not isinstance(ft, dict):
            raise ConfigError(src, f"faults[{i}]", "expected a table ([[faults]])")
        f = build(Fault, ft, src, f"faults[{i}]")
        if f.t_start <= scenario.duration:
            faults.append(f)
            where.append((src, f"faults[{i}]"))
        else:  # e.g. a flight shortened with --duration
            logging.getLogger("airtwin.sensors").warning("%s: faults[%d] starts at %g s, after the flight ends "
                                                         "(%g s): not injected", src, i, f.t_start, scenario.duration)
    for spec in fault_specs:
        try:
            faults.append(parse_fault(spec))
        except ValueError as exc:
            raise ConfigError("--fault", "", str(exc)) from None
        where.append(("--fault", spec))
        if faults[-1].t_start > scenario.duration:
            raise ConfigError("--fault", spec, f"starts at {faults[-1].t_start:g} s, after the flight ends "
                              f"({scenario.duration:g} s)")
    for f, (s_, w_) in zip(faults, where):
        stream = {"pitot": "pitot", "static": "baro", "alpha_vane": "vanes", "beta_vane": "vanes", "gps": "gps",
                  "mag": "mag"}[family(f.sensor)]
        if stream not in suite.streams and not (f.sensor == "static" and "pitot" in suite.streams):
            raise ConfigError(s_, w_, f"{f.sensor} fault, but the {stream} stream is switched off")
        if f.sensor.startswith("pitot_") and int(f.sensor[6:]) > suite.pitot.count:
            raise ConfigError(s_, w_, f"the suite has {suite.pitot.count} Pitot probe(s)")
    return suite, faults


@dataclass
class SensorData:
    streams: dict[str, dict[str, np.ndarray]]   # stream -> columns, quantized to the file's resolution
    faults: list[Fault]
    errors: dict[str, np.ndarray]               # true instrument errors (biases), for tests and metrics
    suite: SensorSuite | None = None
    seed: int = 0


def measure_flight(flight, suite: SensorSuite, faults: list[Fault] = (), seed: int = 0) -> SensorData:
    """All sensor streams of a simulated flight (truth at the simulation rate)."""
    tr = flight.truth
    t = tr["t"]
    faults = list(faults)
    for f in faults:
        if f.sensor.startswith("pitot_") and int(f.sensor[6:]) > suite.pitot.count:
            raise ConfigError("faults", f.sensor, f"the suite has {suite.pitot.count} Pitot probe(s)")
    rngs = dict(zip(STREAMS, (np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(len(STREAMS)))))
    out: dict[str, dict] = {}
    errors: dict[str, np.ndarray] = {}
    want = set(suite.streams)

    if "imu" in want:
        cols, acc, gyr = measure_imu(tr, suite.imu, rngs["imu"])
        out["imu"] = cols
        errors["accel_bias"], errors["gyro_bias"] = acc.bias, gyr.bias
    if "gps" in want:
        cols, err = measure_gps(tr, flight.frame, suite.gps, rngs["gps"])
        keep = np.ones(len(cols["t"]), bool)
        delay = suite.gps.position.delay_samples * suite.gps.position.sample_time
        for f in faults:
            if f.sensor == "gps":
                keep &= ~f.active(cols["t"] - delay)  # no fix is measured during the outage
        out["gps"] = {k: v[keep] for k, v in cols.items()}
        errors["gps_position_bias"] = err["position_bias"][keep]
    if "mag" in want:
        dist = np.zeros((len(t), 3))
        for f in faults:
            if f.sensor == "mag":
                dist[f.active(t)] += np.asarray(f.vector)
        cols, m = measure_magnetometer(tr, flight.scenario.initial.date, suite.magnetometer, rngs["mag"],
                                       dist if dist.any() else None)
        out["mag"] = cols
    # the pneumatics: one static line (static port) feeds the barometer and every Pitot transducer
    p_static_line = static_line(t, tr["p_static"], faults)
    if "baro" in want:
        m = measure(t, p_static_line, suite.barometer.channel, rngs["baro"])
        out["baro"] = {"t": m.t, "p": m.y}
        errors["baro_bias"] = m.bias
    if "pitot" in want:
        pc = suite.pitot
        qc_true = true_impact_pressure(tr, pc.lever_arm)
        p_total = tr["p_static"] + qc_true
        cols = {}
        names = ["qc"] if pc.count == 1 else [f"qc_{i + 1}" for i in range(pc.count)]
        v_probe = probe_airspeed(tr, pc.lever_arm)
        a_snd = np.sqrt(GAMMA_AIR * R_AIR * tr["temperature"])
        for i, name in enumerate(names):
            sensor = f"pitot_{i + 1}"
            mine = [f for f in faults if f.applies_to(sensor)]
            line = total_line(t, p_total, p_static_line, qc_true, mine)
            m = measure(t, line - p_static_line, pc.channel, rngs["pitot"])
            k = np.searchsorted(t, m.t)

            def bias_to_qc(b, mask, k=k):
                p, V, a = tr["p_static"][k][mask], v_probe[k][mask], a_snd[k][mask]
                return impact_pressure(p, (V + b) / a) - impact_pressure(p, V / a)

            cols.setdefault("t", m.t)
            cols[name] = apply_signal_faults(m.t, m.y, mine, np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(_FAULT_SPAWN, i))), bias_to_qc)
        out["pitot"] = cols
    if "vanes" in want:
        vc = suite.vanes
        alpha, beta = vane_angles(tr, vc)
        ma = measure(t, alpha, vc.alpha, rngs["vanes"])
        mb = measure(t, beta, vc.beta, rngs["vanes"])
        out["vanes"] = {"t": ma.t,
                        "alpha": apply_signal_faults(ma.t, ma.y, [f for f in faults if f.sensor == "alpha_vane"],
                                                     rngs["vanes"]),
                        "beta": apply_signal_faults(mb.t, mb.y, [f for f in faults if f.sensor == "beta_vane"],
                                                    rngs["vanes"])}
    if "tat" in want:
        m = measure(t, total_air_temperature(tr, suite.tat.recovery), suite.tat.channel, rngs["tat"])
        out["tat"] = {"t": m.t, "tat": m.y}
    if "controls" in want:
        u = np.column_stack([tr[c] for c in CONTROL_COLUMNS])
        m = measure(t, u, suite.controls.channel, rngs["controls"])
        out["controls"] = {"t": m.t, **{c: m.y[:, i] for i, c in enumerate(CONTROL_COLUMNS)}}
        out["controls"]["throttle"] = np.clip(out["controls"]["throttle"], 0.0, 1.0)
    props = truth_prop_speeds(tr)
    if "engine" in want and props:  # only flight models that give the propellers' speeds (JSBSim)
        m = measure(t, np.column_stack([tr[c] for c in props]), suite.tachometer.channel, rngs["engine"])
        # a tachometer reads no negative speed (an idle or stopped propeller plus noise)
        out["engine"] = {"t": m.t, **{c: np.maximum(m.y[:, i], 0.0) for i, c in enumerate(stream_columns(len(props)))}}
    out = {name: quantize(name, cols) for name, cols in out.items()}  # the instruments' resolution
    return SensorData(out, faults, errors, suite, seed)

"""The flight-log folder: the one interchange format between simulator, log readers and estimator.

A folder holds `meta.toml` and one CSV file per stream (truth, imu, gps, mag, baro, pitot, vanes, tat,
controls, engine), each with a header row of column names and `t` first: seconds from the log's origin,
strictly increasing; plus `faults.csv`, the truth of injected faults. Any stream may be absent. Units are
fixed per column (STREAM_UNITS, docs/flight-log.md): SI, angles in rad, except lat/lon in degrees.

Every column is written with a fixed number of decimals (its resolution, DECIMALS); `quantize` applies
the same rounding in memory, so write -> read returns exactly the quantized arrays.

The format is versioned by FORMAT_VERSION (major.minor): a minor version adds streams or columns; a
reader accepts the same major version and refuses another with a clear error.

Reading is strict about what would make numbers silently wrong and forgiving about what real loggers
produce: a missing column, a non-numeric field, time going backwards, a wrong unit (values far outside
the column's physical range) or a mid-file short row raise FlightLogError naming file, row and column;
rows with NaN/inf, repeated times (the first is kept) and a truncated last line (one without its
newline) are skipped, counted and reported.
"""
from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import tomli_w

from airtwin.dynamics.config import load_toml
from airtwin.dynamics.truth import TRUTH_COLUMNS
from airtwin.errors import FlightLogError
from airtwin.sensors.faults import Fault
from airtwin.sensors.tachometer import engine_columns, truth_prop_speeds

FORMAT_VERSION = "1.3"  # 1.2: the engine stream and truth's prop_speed_<i>; 1.3: instance streams <s>_<k>, [source]
log = logging.getLogger("airtwin.flightlog")


def _truth_units():
    return {k: u for k, (u, _) in TRUTH_COLUMNS.items()}


STREAM_UNITS: dict[str, dict[str, str]] = {
    "imu": {"t": "s", "ax": "m/s^2", "ay": "m/s^2", "az": "m/s^2", "gx": "rad/s", "gy": "rad/s", "gz": "rad/s"},
    "gps": {"t": "s", "lat": "deg", "lon": "deg", "alt": "m", "vn": "m/s", "ve": "m/s", "vd": "m/s"},
    "mag": {"t": "s", "mx": "nT", "my": "nT", "mz": "nT"},
    "baro": {"t": "s", "p": "Pa"},
    "pitot": {"t": "s", "qc": "Pa"},          # or qc_1 ... qc_n
    "vanes": {"t": "s", "alpha": "rad", "beta": "rad"},
    "tat": {"t": "s", "tat": "K"},
    "controls": {"t": "s", "elevator": "rad", "aileron": "rad", "rudder": "rad", "throttle": "-", "flaps": "rad"},
    "engine": {"t": "s", "prop_speed": "rad/s"},   # or prop_speed_1 ... prop_speed_n, one per engine
}
# outputs of the estimator (estimate.csv), not a log stream
OUTPUT_UNITS: dict[str, str] = {
    "t": "s", "tas": "m/s", "tas_sigma": "m/s", "alpha": "rad", "alpha_sigma": "rad", "beta": "rad",
    "beta_sigma": "rad", "wn": "m/s", "we": "m/s", "wd": "m/s", "wn_sigma": "m/s", "we_sigma": "m/s",
    "wd_sigma": "m/s", "lat": "deg", "lon": "deg", "alt": "m", "vn": "m/s", "ve": "m/s", "vd": "m/s",
    "roll": "rad", "pitch": "rad", "yaw": "rad", "pn": "m", "pe": "m", "pd": "m", "ba_x": "m/s^2",
    "ba_y": "m/s^2", "ba_z": "m/s^2", "bg_x": "rad/s", "bg_y": "rad/s", "bg_z": "rad/s", "baro_bias": "m", "hx": "nT", "hy": "nT", "hz": "nT",
    "cfx": "m/s^2", "cfy": "m/s^2", "cfz": "m/s^2", "cmx": "rad/s^2", "cmy": "rad/s^2", "cmz": "rad/s^2",
    "gps_height_bias": "m"}

# decimals written per column (the file's resolution)
_DECIMALS_BY_UNIT = {"s": 6, "deg": 10, "m": 4, "m/s": 6, "rad": 9, "-": 9, "rad/s": 9, "m/s^2": 7,
                     "rad/s^2": 7, "Pa": 3, "K": 4, "kg/m^3": 8, "N": 4, "nT": 2}
_DECIMALS_OVERRIDE = {("truth", "qw"): 12, ("truth", "qx"): 12, ("truth", "qy"): 12, ("truth", "qz"): 12,
                      ("gps", "alt"): 3, ("gps", "vn"): 4, ("gps", "ve"): 4, ("gps", "vd"): 4}

# physical ranges, to catch wrong units (hPa for Pa, deg for rad, deg C for K, gauss for nT ...)
_RANGES = {("baro", "p"): (1.0e4, 1.2e5, "Pa"), ("truth", "p_static"): (1.0e4, 1.2e5, "Pa"),
           ("tat", "tat"): (150.0, 400.0, "K"), ("truth", "temperature"): (150.0, 400.0, "K"),
           ("gps", "lat"): (-90.0, 90.0, "deg"), ("gps", "lon"): (-180.0, 360.0, "deg"),
           ("vanes", "alpha"): (-1.6, 1.6, "rad"), ("vanes", "beta"): (-1.6, 1.6, "rad"),
           ("imu", "gx"): (-35.0, 35.0, "rad/s"), ("imu", "gy"): (-35.0, 35.0, "rad/s"),
           ("imu", "gz"): (-35.0, 35.0, "rad/s")}
_PROP_SPEED_RANGE = (0.0, 2500.0, "rad/s")  # 24000 rpm: rpm written as rad/s is caught above small props' speeds


def base_stream(stream: str) -> str:
    """The sensor stream an instance stream belongs to: `baro_2` -> `baro` (format 1.3: the k-th instance
    of a sensor in a converted autopilot log, same columns and units as its base); other names unchanged."""
    base, _, k = stream.rpartition("_")
    return base if k.isdigit() and base in STREAM_UNITS else stream


def units(stream: str, column: str) -> str:
    """The unit of a column ('' when the format does not fix it)."""
    stream = base_stream(stream)
    table = _truth_units() if stream == "truth" else (OUTPUT_UNITS if stream == "estimate" else
                                                      STREAM_UNITS.get(stream, {}))
    if column in table:
        return table[column]
    if stream == "pitot" and column.startswith("qc_"):
        return "Pa"
    if stream in ("engine", "truth") and column.startswith("prop_speed_"):
        return "rad/s"
    return ""


def decimals(stream: str, column: str) -> int:
    stream = base_stream(stream)
    return _DECIMALS_OVERRIDE.get((stream, column), _DECIMALS_BY_UNIT.get(units(stream, column), 9))


def quantize(stream: str, columns: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Round each column to the resolution it is written with (so write -> read is exact)."""
    return {k: np.round(np.asarray(v, dtype=float), decimals(stream, k)) for k, v in columns.items()}


def write_stream(folder: str | Path, stream: str, columns: dict[str, np.ndarray], allow_nan: bool = False) -> Path:
    """Write `<stream>.csv` with the columns in the given order (`t` must come first). Only outputs
    (allow_nan, e.g. an estimate's unknown sigma) may hold NaN, written as `nan`."""
    names = list(columns)
    if not names or names[0] != "t":
        raise ValueError(f"{stream}: the first column must be 't', got {names[:1]}")
    data = np.column_stack([np.asarray(columns[n], dtype=float) for n in names])
    if np.any(np.isinf(data)) or (not allow_nan and np.any(np.isnan(data))):
        raise ValueError(f"{stream}: refusing to write NaN or infinity")
    path = Path(folder) / f"{stream}.csv"
    np.savetxt(path, data, delimiter=",", header=",".join(names), comments="",
               fmt=[f"%.{decimals(stream, n)}f" for n in names])
    return path


@dataclass
class StreamReport:
    """What reading one stream skipped, and why (counts and the first few row numbers)."""

    rows: int = 0
    skipped: dict[str, list[int]] = field(default_factory=dict)

    def skip(self, reason: str, row: int) -> None:
        self.skipped.setdefault(reason, []).append(row)

    @property
    def n_skipped(self) -> int:
        return sum(len(v) for v in self.skipped.values())

    def summary(self) -> str:
        parts = [f"{len(v)} {reason} (rows {', '.join(map(str, v[:5]))}{', ...' if len(v) > 5 else ''})"
                 for reason, v in self.skipped.items()]
        return f"{self.rows} rows read, skipped: " + "; ".join(parts) if parts else f"{self.rows} rows read"


def read_stream(folder: str | Path, stream: str, required: tuple[str, ...] = ("t",),
                report: StreamReport | None = None) -> dict[str, np.ndarray]:
    """Read `<stream>.csv` into {column: array} (see the module docstring for what is refused or skipped).

    Raises FlightLogError naming the file, row (1-based, header = row 1) and column of the first problem.
    """
    path = Path(folder) / f"{stream}.csv"
    rep = report if report is not None else StreamReport()
    if not path.exists():
        raise FlightLogError(f"{path}: stream '{stream}' not found")
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise FlightLogError(f"{path}: cannot read ({exc})") from None
    lines = text.split("\n")
    header = lines[0].strip()
    names = [h.strip() for h in header.split(",")] if header else []
    if not names or names[0] != "t":
        raise FlightLogError(f"{path}: row 1: header must start with 't', got {header[:60]!r}")
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise FlightLogError(f"{path}: row 1: column(s) {', '.join(dup)} appear twice")
    missing = [c for c in required if c not in names]
    if missing:
        raise FlightLogError(f"{path}: row 1: missing column(s) {', '.join(missing)}")
    body = lines[1:]
    truncated_tail = not text.endswith("\n")
    rows, rownums = [], []
    last = len(body) - 1
    while last >= 0 and not body[last].strip():
        last -= 1
    for i, line in enumerate(body[:last + 1], start=2):
        if not line.strip():
            continue
        if i - 2 == last and truncated_tail:
            # a writer that finished ends its last row with a newline: without one the row was cut off
            rep.skip("truncated last line", i)
            continue
        parts = line.split(",")
        if len(parts) != len(names):
            raise FlightLogError(f"{path}: row {i}: {len(parts)} fields, expected {len(names)}")
        try:
            vals = [float(p) for p in parts]
        except ValueError:
            bad = next(j for j, p in enumerate(parts) if not _is_float(p))
            raise FlightLogError(f"{path}: row {i}, column {names[bad]}: not a number: "
                                 f"{parts[bad].strip()!r}") from None
        if not all(math.isfinite(v) for v in vals):
            rep.skip("rows with NaN or inf", i)
            continue
        rows.append(vals)
        rownums.append(i)
    data = np.array(rows, dtype=float).reshape(-1, len(names))
    keep = np.ones(len(data), bool)
    if len(data) > 1:
        t = data[:, 0]
        dt = np.diff(t)
        back = np.flatnonzero(dt < 0)
        if len(back):
            k = int(back[0]) + 1
            raise FlightLogError(f"{path}: row {rownums[k]}, column t: time goes backwards "
                                 f"({t[k - 1]:.6f} -> {t[k]:.6f})")
        for k in np.flatnonzero(dt == 0) + 1:
            keep[k] = False
            rep.skip("repeated times", rownums[k])
    data = data[keep]
    rep.rows = len(data)
    cols = {n: data[:, j] for j, n in enumerate(names)}
    _check_units(path, stream, cols)
    if rep.n_skipped:
        log.warning("%s: %s", path, rep.summary())
    return cols


def _check_units(path: Path, stream: str, cols: dict[str, np.ndarray]) -> None:
    stream = base_stream(stream)
    speeds = engine_columns(cols) if stream == "engine" else ()
    for name, v in cols.items():
        rng = _PROP_SPEED_RANGE if name in speeds else _RANGES.get((stream, name))
        if rng is None or not len(v):
            continue
        lo, hi, unit = rng
        bad = (v < lo) | (v > hi)
        if bad.any():
            k = int(np.argmax(bad))
            raise FlightLogError(f"{path}: column {name}: {v[k]:g} is outside [{lo:g}, {hi:g}] {unit} "
                                 f"(wrong unit? this column is in {unit})")
    n = len(cols["t"])
    if stream == "imu" and {"ax", "ay", "az"} <= cols.keys() and n > 10:
        g = np.median(np.sqrt(cols["ax"] ** 2 + cols["ay"] ** 2 + cols["az"] ** 2))
        if not 5.0 < g < 20.0:
            raise FlightLogError(f"{path}: columns ax, ay, az: median specific force {g:.3g} is not about "
                                 "9.8 m/s^2 (wrong unit? this stream is in m/s^2; g x 9.80665, ft/s^2 x 0.3048)")
    if stream == "imu" and {"gx", "gy", "gz"} <= cols.keys() and n > 10:
        rms = np.sqrt(np.mean(cols["gx"] ** 2 + cols["gy"] ** 2 + cols["gz"] ** 2))
        if rms > 3.0:
            raise FlightLogError(f"{path}: columns gx, gy, gz: rms rate {rms:.3g} rad/s is not plausible for a "
                                 "flight (wrong unit? this stream is in rad/s, not deg/s)")
    if stream == "vanes" and "alpha" in cols and n > 10 and np.median(np.abs(cols["alpha"])) > 0.35:
        raise FlightLogError(f"{path}: column alpha: median |alpha| {np.median(np.abs(cols['alpha'])):.3g} is "
                             "more than 20 deg (wrong unit? this column is in rad)")
    if stream == "mag" and {"mx", "my", "mz"} <= cols.keys() and n > 10:
        b = np.median(np.sqrt(cols["mx"] ** 2 + cols["my"] ** 2 + cols["mz"] ** 2))
        if not 5.0e3 < b < 1.0e5:
            raise FlightLogError(f"{path}: columns mx, my, mz: median field {b:.3g} is not within 5000-100000 nT "
                                 "(wrong unit? gauss x 1e5 = nT, uT x 1e3 = nT)")


def _is_float(s: str) -> bool:
    try:
        float(s)
        return True
    except ValueError:
        return False


def write_meta(folder: str | Path, meta: dict) -> Path:
    """Write meta.toml; `format_version` is always set to FORMAT_VERSION."""
    path = Path(folder) / "meta.toml"
    body = {"format_version": FORMAT_VERSION, **{k: v for k, v in meta.items() if k != "format_version"}}
    with path.open("wb") as fh:
        tomli_w.dump(_plain(body), fh)
    return path


def read_meta(folder: str | Path) -> dict:
    """Read meta.toml and check the format's major version."""
    path = Path(folder) / "meta.toml"
    if not path.exists():
        raise FlightLogError(f"{path}: not found (is {folder} a flight-log folder?)")
    try:
        meta = load_toml(path)
    except ValueError as exc:
        raise FlightLogError(str(exc)) from None
    if "format_version" not in meta:
        raise FlightLogError(f"{path}: format_version missing (not a flight-log folder written by airtwin?)")
    version = str(meta["format_version"])
    if version.split(".")[0] != FORMAT_VERSION.split(".")[0]:
        raise FlightLogError(f"{path}: format_version {version!r} is not readable by this airtwin "
                             f"(reads {FORMAT_VERSION.split('.')[0]}.x)")
    return meta


def _plain(obj):
    """numpy scalars and tuples -> TOML-serialisable Python values; NaN is refused (inf is TOML's `inf`)."""
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items() if v is not None}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        if math.isnan(v):
            raise ValueError("meta.toml cannot hold NaN")
        return v
    if isinstance(obj, np.integer):
        return int(obj)
    return obj


# ------------------------------------------------------------------ faults.csv

FAULT_COLUMNS = ("sensor", "kind", "t_start", "t_end", "parameters")


def write_faults(folder: str | Path, faults) -> Path:
    """faults.csv: one row per injected fault; t_end empty when the fault lasts to the end."""
    path = Path(folder) / "faults.csv"
    with path.open("w") as fh:
        fh.write(",".join(FAULT_COLUMNS) + "\n")
        for f in faults:
            end = "" if f.t_end is None else f"{f.t_end:.6f}"
            fh.write(f"{f.sensor},{f.kind},{f.t_start:.6f},{end},{f.parameters()}\n")
    return path


def read_faults(folder: str | Path) -> list:
    """The faults of faults.csv as sensors.faults.Fault objects ([] when the file is absent)."""

    path = Path(folder) / "faults.csv"
    if not path.exists():
        return []
    lines = path.read_text().splitlines()
    if not lines or tuple(h.strip() for h in lines[0].split(",")) != FAULT_COLUMNS:
        raise FlightLogError(f"{path}: row 1: header must be {','.join(FAULT_COLUMNS)}")
    out = []
    for i, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        parts = line.split(",")
        if len(parts) != len(FAULT_COLUMNS):
            raise FlightLogError(f"{path}: row {i}: {len(parts)} fields, expected {len(FAULT_COLUMNS)}")
        try:
            kw = {}
            for item in filter(None, parts[4].split(";")):
                k, _, v = item.partition("=")
                if k not in ("magnitude", "tau", "vector"):
                    raise ValueError(f"unknown parameter {k!r}")
                kw[k] = tuple(float(x) for x in v.split("/")) if k == "vector" else float(v)
            out.append(Fault(parts[0], parts[1], float(parts[2]), float(parts[3]) if parts[3] else None, **kw))
        except (ValueError, TypeError) as exc:
            raise FlightLogError(f"{path}: row {i}: {exc}") from None
    return out


# ------------------------------------------------------------------ whole folders

def write_flight(folder: str | Path, flight, sensors=None, command: str = "simulate") -> Path:
    """Write a simulated flight (dynamics.simulate.Flight) and optionally its sensor streams
    (sensors.suite.SensorData) as a flight-log folder."""

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    for name in (*STREAM_UNITS, "faults"):  # a previous run's streams must not mix with this one's
        (folder / f"{name}.csv").unlink(missing_ok=True)
    for old in folder.glob("*_*.csv"):        # nor a converted log's instance streams
        if base_stream(old.stem) != old.stem:
            old.unlink()

    cols = [*TRUTH_COLUMNS, *truth_prop_speeds(flight.truth)]  # the propellers' speeds where the model gives them
    truth = quantize("truth", {k: flight.truth[k] for k in cols})
    write_stream(folder, "truth", truth)
    sc, fr = flight.scenario, flight.frame
    t = flight.truth["t"]
    streams = {"truth": {"file": "truth.csv", "rate": 1.0 / sc.dt, "rows": len(t),
                         "columns": cols, "units": [units("truth", c) for c in cols]}}
    meta = {
        "created_by": f"airtwin {command}",
        "origin": {"lat_deg": math.degrees(fr.lat0), "lon_deg": math.degrees(fr.lon0), "alt": fr.alt0,
                   "date": sc.initial.date, "ground_alt": sc.initial.ground_alt},
        "aircraft": {"name": flight.aircraft.name},
        "simulation": {"engine": getattr(flight, "info", {}).get("engine", "airtwin-6dof"), "scenario": sc.name, "scenario_file": sc.source,
                       "seed": sc.seed, "dt": sc.dt, "duration": float(t[-1]) if len(t) else 0.0,
                       "turbulence": sc.turbulence.intensity, "isa_delta_t": sc.atmosphere.delta_t,
                       "wind": dataclasses.asdict(sc.wind),  # angles in rad, as in the scenario dataclass
                       "gusts": [dataclasses.asdict(g) for g in sc.gusts]},
    }
    if sensors is not None:
        suite = sensors.suite
        for name, cols in sensors.streams.items():
            write_stream(folder, name, cols)
            tt = cols["t"]
            streams[name] = {"file": f"{name}.csv", "rows": len(tt),
                             "rate": round(float(1.0 / np.median(np.diff(tt))), 6) if len(tt) > 1 else 0.0,
                             "columns": list(cols), "units": [units(name, c) for c in cols]}
        write_faults(folder, sensors.faults)
        meta["sensors"] = {"preset": suite.preset, "seed": sensors.seed,
                           "lever_arms": {"imu": suite.imu.lever_arm, "gps": suite.gps.lever_arm,
                                          "pitot": suite.pitot.lever_arm, "vanes": suite.vanes.lever_arm},
                           "pitot_count": suite.pitot.count,
                           "config": dataclasses.asdict(suite)}
        meta["faults"] = {"file": "faults.csv", "count": len(sensors.faults)}
    meta["streams"] = streams
    write_meta(folder, meta)
    return folder


@dataclass
class FlightLog:
    """A flight-log folder read back: meta, streams present, fault truth, and what reading skipped."""

    folder: Path
    meta: dict
    streams: dict[str, dict[str, np.ndarray]]
    faults: list
    reports: dict[str, StreamReport]

    def stream(self, name: str) -> dict[str, np.ndarray]:
        if name not in self.streams:
            raise FlightLogError(f"{self.folder}: stream '{name}' is not in this log "
                                 f"(present: {', '.join(self.streams) or 'none'})")
        return self.streams[name]


def read_log(folder: str | Path, streams: tuple[str, ...] | None = None) -> FlightLog:
    """Read every stream present (or the named ones; a named stream that is missing is an error)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise FlightLogError(f"{folder}: not a folder")
    meta = read_meta(folder)
    names = streams or tuple(n for n in ("truth", *STREAM_UNITS) if (folder / f"{n}.csv").exists())
    out, reports = {}, {}
    for n in names:
        b = base_stream(n)
        required = tuple(c for c in (STREAM_UNITS.get(b) or {"t": "s"})
                         if not (b == "pitot" and c == "qc") and not (b == "engine" and c == "prop_speed"))
        reports[n] = StreamReport()
        out[n] = read_stream(folder, n, required, reports[n])
        if b == "engine" and not engine_columns(out[n]):
            raise FlightLogError(f"{folder / f'{n}.csv'}: row 1: no prop_speed column (prop_speed, or "
                                 "prop_speed_1 ... prop_speed_n for several engines) [rad/s]")
        if b == "gps" and "origin" in meta and "lat_deg" in meta["origin"] and len(out[n]["t"]):
            d = max(abs(np.median(out[n]["lat"]) - float(meta["origin"].get("lat_deg", np.median(out[n]["lat"])))),
                    abs(np.median(out[n]["lon"]) - float(meta["origin"].get("lon_deg", np.median(out[n]["lon"])))))
            if d > 2.0:
                raise FlightLogError(f"{folder / f'{n}.csv'}: columns lat, lon: the fixes are {d:.1f} deg from the "
                                     "log's origin in meta.toml (wrong unit? these columns are in degrees)")
        if b == "pitot" and not any(c == "qc" or c.startswith("qc_") for c in out[n]):
            raise FlightLogError(f"{folder / f'{n}.csv'}: row 1: needs a qc or qc_1 ... qc_n column")
    return FlightLog(folder, meta, out, read_faults(folder), reports)

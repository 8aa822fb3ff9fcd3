"""The flight-log folder: the one interchange format between simulator, log readers and estimator.

A folder holds `meta.toml` and one CSV file per stream (`truth.csv`, later `imu.csv`, `gps.csv`, ...),
each with a header row of column names and `t` first: seconds from the log's origin, strictly increasing.
Units are fixed per column (docs/flight-log.md): SI, angles in rad, except lat/lon in degrees.
The format is versioned by FORMAT_VERSION (major.minor); a reader accepts the same major version and
refuses another with a clear error.
"""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import tomli_w

from dynamics.config import load_toml

FORMAT_VERSION = "1.0"


class FlightLogError(ValueError):
    """A problem with a flight-log folder; the message names the file, and the row and column if any."""


def _fmt(name: str) -> str:
    if name == "t":
        return "%.6f"
    if name in ("lat", "lon"):
        return "%.10f"
    return "%.9g"


def write_stream(folder: str | Path, stream: str, columns: dict[str, np.ndarray]) -> Path:
    """Write `<stream>.csv` with the columns in the given order (`t` must come first)."""
    names = list(columns)
    if not names or names[0] != "t":
        raise ValueError(f"{stream}: the first column must be 't', got {names[:1]}")
    data = np.column_stack([np.asarray(columns[n], dtype=float) for n in names])
    path = Path(folder) / f"{stream}.csv"
    np.savetxt(path, data, delimiter=",", header=",".join(names), comments="",
               fmt=[_fmt(n) for n in names])
    return path


def read_stream(folder: str | Path, stream: str, required: tuple[str, ...] = ("t",)) -> dict[str, np.ndarray]:
    """Read `<stream>.csv` into {column: array}; checks header, numbers and time order.

    Raises FlightLogError naming the file, row (1-based, header = row 1) and column of the first problem.
    """
    path = Path(folder) / f"{stream}.csv"
    if not path.exists():
        raise FlightLogError(f"{path}: stream '{stream}' not found")
    with path.open() as fh:
        header = fh.readline().strip()
        names = [h.strip() for h in header.split(",")] if header else []
        if not names or names[0] != "t":
            raise FlightLogError(f"{path}: row 1: header must start with 't', got {header[:60]!r}")
        missing = [c for c in required if c not in names]
        if missing:
            raise FlightLogError(f"{path}: row 1: missing column(s) {', '.join(missing)}")
        rows = []
        for i, line in enumerate(fh, start=2):
            if not line.strip():
                continue
            parts = line.split(",")
            if len(parts) != len(names):
                raise FlightLogError(f"{path}: row {i}: {len(parts)} fields, expected {len(names)}"
                                     + (" (truncated last line?)" if not line.endswith("\n") else ""))
            try:
                rows.append([float(p) for p in parts])
            except ValueError:
                bad = next(j for j, p in enumerate(parts) if not _is_float(p))
                raise FlightLogError(f"{path}: row {i}, column {names[bad]}: not a number: "
                                     f"{parts[bad].strip()!r}") from None
    data = np.array(rows, dtype=float).reshape(-1, len(names))
    t = data[:, 0]
    if len(t) and not np.all(np.isfinite(t)):
        i = int(np.flatnonzero(~np.isfinite(t))[0])
        raise FlightLogError(f"{path}: row {i + 2}, column t: time is not finite")
    back = np.flatnonzero(np.diff(t) <= 0)
    if len(back):
        i = int(back[0]) + 1
        raise FlightLogError(f"{path}: row {i + 2}, column t: time does not increase "
                             f"({t[i - 1]:.6f} -> {t[i]:.6f})")
    return {n: data[:, j] for j, n in enumerate(names)}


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
    meta = load_toml(path)
    version = str(meta.get("format_version", ""))
    if version.split(".")[0] != FORMAT_VERSION.split(".")[0]:
        raise FlightLogError(f"{path}: format_version {version!r} is not readable by this airtwin "
                             f"(reads {FORMAT_VERSION.split('.')[0]}.x)")
    return meta


def _plain(obj):
    """numpy scalars and tuples -> TOML-serialisable Python values; NaN/inf are refused."""
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items() if v is not None}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        if not math.isfinite(v):
            raise ValueError("meta.toml cannot hold NaN or infinity")
        return v
    if isinstance(obj, np.integer):
        return int(obj)
    return obj


def write_flight(folder: str | Path, flight, command: str = "simulate") -> Path:
    """Write a simulated flight (dynamics.simulate.Flight) as a flight-log folder: truth.csv + meta.toml."""
    from dynamics.simulate import TRUTH_COLUMNS  # lower layer; imported here to keep readers light

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    write_stream(folder, "truth", {k: flight.truth[k] for k in TRUTH_COLUMNS})
    sc, fr = flight.scenario, flight.frame
    t = flight.truth["t"]
    meta = {
        "created_by": f"airtwin {command}",
        "origin": {"lat_deg": math.degrees(fr.lat0), "lon_deg": math.degrees(fr.lon0), "alt": fr.alt0,
                   "date": sc.initial.date, "ground_alt": sc.initial.ground_alt},
        "aircraft": {"name": flight.aircraft.name},
        "simulation": {"engine": "airtwin-6dof", "scenario": sc.name, "scenario_file": sc.source,
                       "seed": sc.seed, "dt": sc.dt, "duration": float(t[-1]) if len(t) else 0.0,
                       "turbulence": sc.turbulence.intensity, "isa_delta_t": sc.atmosphere.delta_t,
                       "wind": dataclasses.asdict(sc.wind),  # angles in rad, as in the scenario dataclass
                       "gusts": [dataclasses.asdict(g) for g in sc.gusts]},
        "streams": {"truth": {"file": "truth.csv", "rate": 1.0 / sc.dt, "rows": len(t),
                              "columns": list(TRUTH_COLUMNS),
                              "units": [u for u, _ in TRUTH_COLUMNS.values()]}},
    }
    write_meta(folder, meta)
    return folder

"""Autopilot logs (PX4 ULog, ArduPilot DataFlash) into flight-log folders: what both readers share.

A reader (sensors.formats.ulog, sensors.formats.dataflash) turns the file into `Source`s (sensors.formats.rawlog):
one per sensor instance the log holds, its samples' boot times [us] and its columns already in the flight-log
folder's names, SI units and frames (body FRD, NED). This module then, the same for both formats:

- drops phantom instances (a device id of 0, no finite sample, every value exactly 0), listed in meta;
- skips rows with NaN or infinity and rows whose time does not increase, counted per stream;
- aligns the time bases: t = (boot time - t0) / 1e6 [s], t0 the earliest sample kept in any stream, and
  origin.date = the UTC instant of t0 from the GPS's time (PX4 time_utc_usec, ArduPilot GWk/GMS);
- keeps several instances apart: the stream `<s>` is what the autopilot itself used (its selected or
  voted topic, else its primary, else the lowest instance); when a log holds two or more instances,
  each is written as `<s>_<k>` too, k = the autopilot's instance number + 1 (flight-log format 1.3).
  Pitot probes are the exception: with two or more, `pitot` holds them all as qc_1 ... qc_n (each
  probe's qc_k = its pitot_k), on the main probe's times, for the estimator's voting;
- writes the folder (sensors.formats.flightlog) with a [source] table saying where every stream came from.
"""
from __future__ import annotations

import dataclasses
import hashlib
import logging
from dataclasses import dataclass
from datetime import datetime, timedelta, timezone
from pathlib import Path

import numpy as np

from airtwin.sensors.formats import dataflash, ulog
from airtwin.sensors.formats.flightlog import (
    STREAM_UNITS,
    FlightLogError,
    base_stream,
    quantize,
    units,
    write_meta,
    write_stream,
)
from airtwin.sensors.formats.rawlog import ConvertOptions, RawLog, Source
from airtwin.sensors.suite import load_suite

log = logging.getLogger("airtwin.convert")

DEFAULT_DATE = "2026-01-01T00:00:00Z"  # when the log has no GPS time and none is given (the WMM's epoch)


@dataclass
class ConversionReport:
    folder: Path
    format: str
    streams: dict[str, dict]        # stream -> {origin, rows, rate, skipped}
    dropped: list[dict]
    notes: list[str]
    duration: float

    def lines(self) -> list[str]:
        out = [f"converted {self.format} log: {self.duration:.1f} s, {len(self.streams)} stream(s)"]
        for name, s in self.streams.items():
            sk = ", ".join(f"{n} {r}" for r, n in s["skipped"].items())
            out.append(f"  {name:10s} {s['rows']:7d} rows {s['rate']:7.1f} Hz  from {s['origin']}"
                       + (f"  (skipped: {sk})" if sk else ""))
        for d in self.dropped:
            out.append(f"  dropped {d['origin']}: {d['reason']}")
        out += [f"  note: {n}" for n in self.notes]
        return out


def phantom_reason(src: Source) -> str | None:
    """Why a source is a phantom instance (an unpopulated slot the logger writes anyway), or None."""
    if src.device_id is not None and src.device_id == 0:
        return "device_id 0 (no sensor in this slot)"
    if not len(src.t_us):
        return "no samples"
    vals = np.column_stack(list(src.columns.values())) if src.columns else np.zeros((len(src.t_us), 0))
    marked = np.zeros(len(src.t_us), bool)
    for mask in src.invalid.values():
        marked |= mask
    if marked.all():  # every row marked invalid by the log itself (a receiver that never had a fix)
        return "no valid row (" + ", ".join(f"{r}: {int(m.sum())}" for r, m in src.invalid.items()) + ")"
    finite = np.isfinite(vals).all(axis=1) & ~marked
    if not finite.any():
        return "no finite sample"
    # a real transducer's noise is never exactly 0 throughout; a stopped propeller or centred controls are
    if src.stream not in ("controls", "engine") and vals.size and np.all(vals[finite] == 0.0):
        return "every value exactly 0"
    return None


def clean(src: Source) -> Source:
    """Rows with NaN/inf and rows whose time does not increase left out, counted in src.skipped."""
    t = np.asarray(src.t_us, dtype=float)
    vals = np.column_stack([t, *src.columns.values()])
    marked = np.zeros(len(t), bool)
    for reason, mask in src.invalid.items():
        new = mask & ~marked
        if new.any():
            src.skipped[reason] = src.skipped.get(reason, 0) + int(new.sum())
        marked |= mask
    ok = np.isfinite(vals).all(axis=1) | marked
    ok_vals = ok.copy()
    if (~ok_vals).any():
        src.skipped["rows with NaN or inf"] = src.skipped.get("rows with NaN or inf", 0) + int((~ok_vals).sum())
    keep = np.flatnonzero(ok & ~marked)
    # keep a row only if its time exceeds every earlier kept row's (a clock step back drops the rows
    # until time passes the last kept sample again)
    tk = t[keep]
    run_max = np.maximum.accumulate(np.concatenate([[-np.inf], tk[:-1]])) if len(tk) else tk
    mono = tk > run_max
    same = ~mono & (tk == run_max)      # a topic published twice for one sample
    back = ~mono & ~same                # a clock that stepped back
    for reason, m in (("repeated times", same), ("time not increasing", back)):
        if m.any():
            src.skipped[reason] = src.skipped.get(reason, 0) + int(m.sum())
    keep = keep[mono]
    src.t_us = t[keep]
    src.columns = {k: np.asarray(v, dtype=float)[keep] for k, v in src.columns.items()}
    return src


def utc_iso(us_since_epoch: float) -> str | None:
    """ISO 8601 UTC of a time [us since 1970]; None outside 1990..2100 (a receiver's garbage time)."""
    if not (631152000e6 <= us_since_epoch <= 4102444800e6):
        return None
    d = datetime(1970, 1, 1, tzinfo=timezone.utc) + timedelta(microseconds=float(us_since_epoch))
    return d.strftime("%Y-%m-%dT%H:%M:%S.%fZ")


def _instance_name(stream: str, instance: int) -> str:
    return f"{stream}_{instance + 1}"


def assemble(raw: RawLog, options: ConvertOptions) -> tuple[dict[str, Source], list[dict]]:
    """{flight-log stream name: source} after dropping phantoms and cleaning; also the dropped list."""
    dropped = list(raw.dropped)
    kept: list[Source] = []
    for s in raw.sources:
        why = phantom_reason(s)
        if why is not None:
            dropped.append({"origin": s.origin, "reason": why})
            continue
        s = clean(s)
        if not len(s.t_us):
            dropped.append({"origin": s.origin, "reason": "no usable row"})
            continue
        kept.append(s)
    by_stream: dict[str, list[Source]] = {}
    for s in kept:
        by_stream.setdefault(s.stream, []).append(s)
    out: dict[str, Source] = {}
    for stream, group in by_stream.items():
        selected = [s for s in group if s.instance is None]
        inst = sorted((s for s in group if s.instance is not None), key=lambda s: s.instance)
        prim = raw.primary.get(stream)
        if selected:
            main = selected[0]
        else:
            main = next((s for s in inst if s.instance == prim), inst[0])
        out[stream] = main
        if len(inst) >= 2:
            for s in inst:
                name = _instance_name(stream, s.instance)
                if name in out:  # two sources claim one instance number: keep the first, say so
                    dropped.append({"origin": s.origin, "reason": f"{name} is already {out[name].origin}"})
                    continue
                out[name] = s
    pit = sorted((s for k, s in out.items() if k.startswith("pitot_")), key=lambda s: s.instance)
    if len(pit) >= 2:
        out["pitot"] = merged_probes(out["pitot"], pit)
    return out, dropped


def merged_probes(main: Source, probes: list[Source]) -> Source:
    """Several Pitot transducers as one stream qc_1 ... qc_n (k = instance + 1), on the main probe's times:
    the estimator and its fault monitor then weigh each probe (voting, common mode). Each probe is
    interpolated onto those times, never extrapolated, and not across a gap of more than 3 of its sample
    periods (such rows are skipped, counted)."""
    t = main.t_us
    cols, fields = {}, {"t": f"{main.origin} {main.fields.get('t', '')}".strip()}
    for p in probes:
        ti, v = p.t_us, p.columns["qc"]
        x = np.interp(t, ti, v, left=np.nan, right=np.nan)
        if len(ti) > 1:
            step = float(np.median(np.diff(ti)))
            j = np.clip(np.searchsorted(ti, t), 1, len(ti) - 1)
            x[(ti[j] - ti[j - 1]) > 3 * step] = np.nan
        name = f"qc_{p.instance + 1}"
        cols[name] = x
        fields[name] = p.origin + ("" if p is main else " (interpolated onto the main probe's times)")
    src = Source("pitot", main.instance, " + ".join(p.origin for p in probes), t.copy(), cols,
                 device_id=None, fields=fields, skipped=dict(main.skipped))
    return clean(src)


def convert_raw(raw: RawLog, folder: str | Path, options: ConvertOptions) -> ConversionReport:
    """Write a RawLog as a flight-log folder (see the module docstring)."""
    folder = Path(folder)
    streams, dropped = assemble(raw, options)
    if not streams:
        raise FlightLogError(f"{raw.path}: no sensor data the flight-log format holds (found: "
                             + (", ".join(d["origin"] for d in dropped) or "nothing") + ")")
    t0 = min(float(s.t_us[0]) for s in streams.values())
    t1 = max(float(s.t_us[-1]) for s in streams.values())
    notes = list(raw.notes)
    suite = None
    if options.sensors:  # checked before the folder is touched
        suite = load_suite(options.sensors, source="--sensors")
    date = options.date or (utc_iso(t0 + raw.utc_minus_boot_us) if raw.utc_minus_boot_us is not None else None)
    date_from = "option" if options.date else ("gps" if date else "default")
    if date is None:
        date = DEFAULT_DATE
        notes.append(f"no usable GPS time in the log: origin.date set to {DEFAULT_DATE} (give --date for the "
                     "magnetic model's epoch)")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise FlightLogError(f"{folder}: cannot write the output folder ({exc.strerror or exc})") from None
    try:
        for old in folder.glob("*.csv"):  # an earlier conversion's streams must not mix with this one's
            if base_stream(old.stem) in STREAM_UNITS or old.stem in ("truth", "faults"):
                old.unlink()
    except OSError as exc:
        raise FlightLogError(f"{folder}: cannot write the output folder ({exc.strerror or exc})") from None
    try:
        index, summary = {}, {}
        source_tab = {}
        for name in sorted(streams, key=_stream_order):
            s = streams[name]
            cols = {"t": (s.t_us - t0) * 1e-6, **s.columns}
            cols = quantize(name, cols)
            keep = np.concatenate([[True], np.diff(cols["t"]) > 0])  # 1 us resolution: equal times after rounding
            if (~keep).any():
                s.skipped["repeated times"] = s.skipped.get("repeated times", 0) + int((~keep).sum())
                cols = {k: v[keep] for k, v in cols.items()}
            write_stream(folder, name, cols)
            tt = cols["t"]
            rate = float(1.0 / np.median(np.diff(tt))) if len(tt) > 1 else 0.0
            index[name] = {"file": f"{name}.csv", "rows": len(tt), "rate": round(rate, 6), "columns": list(cols),
                           "units": [units(name, c) for c in cols]}
            source_tab[name] = {"origin": s.origin, **({"instance": s.instance} if s.instance is not None else {}),
                                **({"device_id": int(s.device_id)} if s.device_id is not None else {}),
                                "fields": dict(s.fields), "skipped": dict(s.skipped)}
            summary[name] = {"origin": s.origin, "rows": len(tt), "rate": rate, "skipped": dict(s.skipped)}
    except OSError as exc:
        raise FlightLogError(f"{folder}: cannot write the output folder ({exc.strerror or exc})") from None
    meta = {"created_by": "airtwin convert"}
    gps = streams.get("gps")
    if gps is not None:
        meta["origin"] = {"lat_deg": float(gps.columns["lat"][0]), "lon_deg": float(gps.columns["lon"][0]),
                          "alt": float(gps.columns["alt"][0]), "date": date}
    else:
        meta["origin"] = {"date": date}
        notes.append("no GPS fix in the log: no origin written (the estimator needs GPS)")
    if options.aircraft:
        meta["aircraft"] = {"name": options.aircraft}
    if suite is not None:
        pitot = streams.get("pitot")
        meta["sensors"] = {"preset": suite.preset,
                           "lever_arms": {"imu": suite.imu.lever_arm, "gps": suite.gps.lever_arm,
                                          "pitot": suite.pitot.lever_arm, "vanes": suite.vanes.lever_arm},
                           "pitot_count": len(pitot.columns) if pitot is not None else 0,
                           "config": dataclasses.asdict(suite)}
    meta["source"] = {"file": str(raw.path), "format": raw.format, "firmware": raw.firmware,
                      "sha256": _sha256(raw.path), "boot_time_t0_us": int(t0),
                      "date_from": date_from,
                      "streams": source_tab, "dropped": dropped, "notes": notes}
    meta["streams"] = index
    try:
        write_meta(folder, meta)
    except OSError as exc:
        raise FlightLogError(f"{folder}: cannot write the output folder ({exc.strerror or exc})") from None
    for n in notes:  # the report prints them; the log keeps them for library users
        log.info("%s: %s", raw.path, n)
    return ConversionReport(folder, raw.format, summary, dropped, notes, (t1 - t0) * 1e-6)


def _stream_order(name: str):
    base, _, k = name.rpartition("_")
    order = list(STREAM_UNITS)
    if k.isdigit() and base in order:
        return (order.index(base), int(k))
    return (order.index(name) if name in order else len(order), 0)


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def detect_format(path: str | Path) -> str:
    """"px4-ulog" or "ardupilot-dataflash" from the file's first bytes (not its name)."""
    p = Path(path)
    if not p.is_file():
        raise FlightLogError(f"{p}: no such file")
    try:
        with open(p, "rb") as f:
            head = f.read(7)
    except OSError as exc:
        raise FlightLogError(f"{p}: cannot read ({exc.strerror or exc})") from None
    if head[:7] == b"ULog\x01\x12\x35":
        return "px4-ulog"
    if head[:2] == b"\xa3\x95":
        return "ardupilot-dataflash"
    raise FlightLogError(f"{p}: neither a PX4 ULog (starts with 'ULog') nor an ArduPilot DataFlash log "
                         "(starts with 0xA3 0x95); telemetry .tlog files are not supported")


def read_autopilot_log(path: str | Path, options: ConvertOptions = ConvertOptions()) -> RawLog:
    fmt = detect_format(path)
    if fmt == "px4-ulog":
        return ulog.read_ulog(Path(path), options)
    return dataflash.read_dataflash(Path(path), options)


def convert(path: str | Path, folder: str | Path, options: ConvertOptions = ConvertOptions()) -> ConversionReport:
    """Convert a PX4 ULog or ArduPilot DataFlash file into a flight-log folder."""
    return convert_raw(read_autopilot_log(path, options), folder, options)

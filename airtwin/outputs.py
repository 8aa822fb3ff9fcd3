"""An estimate's output folder: estimate.csv (columns and units: docs/flight-log.md), metrics.json (the
run's counters, and its errors against truth when the log holds truth), health.csv and events.csv of the
fault monitor, and the plots. write_estimate returns what it wrote; the command line prints it.
"""
from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from airtwin.graph.config import EstimatorConfig
from airtwin.graph.outputs import Estimate
from airtwin.metrics import estimate_metrics
from airtwin.sensors.formats.flightlog import FlightLog, write_stream

#: truth columns the metrics need
TRUTH_NEEDED = ("t", "tas", "alpha", "beta", "wn", "we", "wd", "vn", "ve", "vd", "roll", "pitch", "yaw", "alt")


def json_safe(obj):
    """NaN and infinities become null (JSON has neither); numpy scalars become floats."""
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, float) or hasattr(obj, "dtype"):
        v = float(obj)
        return v if math.isfinite(v) else None
    return obj


def write_json(path: Path, obj) -> Path:
    """obj as indented JSON (NaN and infinities as null)."""
    path.write_text(json.dumps(json_safe(obj), indent=2, allow_nan=False) + "\n")
    return path


@dataclass
class EstimateOutputs:
    """What write_estimate wrote: the folder, the files, metrics.json's content (summary) and notes (what
    a user should know, e.g. no metrics because truth.csv lacks columns)."""

    folder: Path
    summary: dict
    keyframes: int
    written: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    def lines(self) -> list[str]:
        """The run in a few lines: speed, errors against truth, the monitor's events, the files."""
        s = self.summary
        span, wall = s["flight_seconds"], s["wall_seconds"]
        out = [f"estimated {span:.0f} s ({self.keyframes} keyframes, {s['mode']}) in {wall:.1f} s: "
               f"{span / max(wall, 1e-9):.1f}x real time; numerical failures {s.get('numerical_failures', 0)}"]
        m = s.get("metrics")
        if m is not None:
            out.append(f"  against truth from {m['t_from']:.0f} s: TAS RMSE {m['tas_rmse']:.3f} m/s, alpha "
                       f"{m['alpha_rmse_deg']:.3f} deg, beta {m['beta_rmse_deg']:.3f} deg, wind n/e/d "
                       f"{m['wn_rmse']:.2f}/{m['we_rmse']:.2f}/{m['wd_rmse']:.2f} m/s")
            if "tas_inside_2sigma" in m:
                out.append(f"  inside 2 sigma: TAS {m['tas_inside_2sigma'] * 100:.0f} %, alpha "
                           f"{m['alpha_inside_2sigma'] * 100:.0f} %, beta {m['beta_inside_2sigma'] * 100:.0f} %")
        if "events" in s:
            ev = s["events"]
            untested = s.get("monitor_untested_keyframes", 0)
            armed = s.get("monitor_armed_at", {})
            never = sorted(k for k, v in armed.items() if v is None)
            quiet = " (no sensor failed once armed)" if not untested else ""
            out.append(f"  fault monitor: {len(ev)} event(s)" + ("" if ev else quiet))
            if armed and len(never) < len(armed):  # before arming nothing was decided: say from when
                first = min(v for v in armed.values() if v is not None)
                out.append(f"  fault monitor: armed from {first:.1f} s" + (f"; never armed: {', '.join(never)} (its "
                           "reference did not show consistent statistics)" if never else ""))
            elif never:
                out.append(f"  fault monitor: no sensor armed ({', '.join(never)}): nothing was decided")
            if untested:  # "no event" must not read as "healthy" where nothing was tested
                why = ", ".join(f"{n} {r}" for r, n in s.get("monitor_untested_reasons", {}).items())
                out.append(f"  fault monitor: {untested} keyframe(s) with air data could not be tested ({why})")
            for e in ev[:12]:
                out.append(f"    {e['t']:8.2f} s  {e['sensor']:11s} {e['event']:10s} {e['test']}")
            if len(ev) > 12:
                out.append(f"    ... {len(ev) - 12} more in events.csv")
        out.append(f"wrote {self.folder}/: " + ", ".join(self.written))
        return out


def write_estimate(out: str | Path, log: FlightLog, est: Estimate, cfg: EstimatorConfig, wall: float,
                   title: str, plots: bool = True, overlays=None, events=()) -> EstimateOutputs:
    """estimate.csv, metrics.json (with metrics when the log holds truth), health.csv and events.csv (with a
    monitor), estimate.png and health.png (plots); wall: the run's wall time [s]; overlays, events: extra
    curves and marks for estimate.png (plots.plot_estimate; default events: the monitor's decisions)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    write_stream(out, "estimate", est.columns, allow_nan=True)
    c = est.columns
    span = float(c["t"][-1] - c["t"][0])
    summary = {"mode": cfg.mode, "keyframes": len(c["t"]), "flight_seconds": span, "wall_seconds": wall,
               "real_time_factor": span / wall if wall > 0 else None, **est.info}
    res = EstimateOutputs(out, summary, len(c["t"]), ["estimate.csv", "metrics.json"])
    truth = log.streams.get("truth")
    if truth is not None and not set(TRUTH_NEEDED) <= truth.keys():
        res.notes.append(f"truth.csv lacks {', '.join(sorted(set(TRUTH_NEEDED) - truth.keys()))}: no metrics")
        truth = None
    if est.monitor is not None:
        res.written += write_monitor(out, est.monitor)
        summary["events"] = [{"t": e.t, "sensor": e.sensor, "event": e.event, "test": e.test}
                             for e in est.monitor.events]
    if truth is not None:
        summary["metrics"] = estimate_metrics(c, truth, t_from=min(30.0, span / 4))
    write_json(out / "metrics.json", summary)
    if plots:
        from airtwin.plots import plot_estimate, plot_health  # matplotlib: loaded when plots are drawn

        if not events and est.monitor is not None:  # the monitor's decisions on the estimate's panels
            events = [(e.t, f"{e.sensor} {e.event}") for e in est.monitor.events
                      if e.event in ("isolated", "readmitted", "common_mode")][:8]
        plot_estimate(c, truth, out / "estimate.png", title=title, overlays=overlays, events=events)
        res.written.append("estimate.png")
        if est.monitor is not None and est.monitor.health:
            plot_health(est.monitor.health, est.monitor.events, out / "health.png",
                        title=f"{title}: fault monitor (shaded yellow suspect, red isolated)" if title else "",
                        readmit_fraction=est.monitor.cfg.readmit_fraction)
            res.written.append("health.png")
    return res


def write_monitor(out: Path, monitor) -> list[str]:
    """health.csv (t [s], sensor, test, statistic, threshold, state: one row per sensor and keyframe, the
    test nearest its threshold) and events.csv (t [s], sensor, event, test)."""
    with open(out / "health.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t", "sensor", "test", "statistic", "threshold", "state"])
        for t, sensor, test, value, thr, state in monitor.health:
            w.writerow([f"{t:.3f}", sensor, test, f"{value:.6g}", f"{thr:.6g}", state])
    with open(out / "events.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t", "sensor", "event", "test"])
        for e in monitor.events:
            w.writerow([f"{e.t:.3f}", e.sensor, e.event, e.test])
    return ["health.csv", "events.csv"]

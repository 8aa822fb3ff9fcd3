"""`airtwin report DIR`: a campaign folder (runs.csv, runs/*.json, summary.*) or an estimate folder
(estimate.csv, metrics.json, events.csv, ...) turned into report.md with PNG plots beside it, and
report.html: one static page with the same content (the plots embedded).

Campaign report: the summary tables (airtwin, and the autopilots' checks and the paper's EKF when the
campaign ran its baselines), detection timelines per run (time from the fault's start to each checker's
detection, misses marked), the airspeed error after detection, false alarms per hour; for a campaign
with an air-data outage, each airspeed source's error through it (airtwin, --no-twin, the synthetic
airspeeds).
Estimate report: the metrics against truth, the monitor's events, estimate.png and health.png.
"""
from __future__ import annotations

import base64
import csv
import html
import json
import re
import shutil
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

from airtwin.campaign import OUTAGE_KIND, OUTAGE_LABELS, autopilots_check  # noqa: E402
from airtwin.dynamics.config import ConfigError  # noqa: E402

CHECKERS = (("airtwin", "delay_s", "detected", "tab:blue"), ("PX4-style", "px4_delay_s", "px4_detected", "tab:orange"),
            ("ArduPilot-style", "ardupilot_delay_s", "ardupilot_detected", "tab:green"))


def write_report(folder: str | Path, out: str | Path | None = None) -> Path:
    """Write report.md, report.html and the plots into out (default: folder); returns report.md."""
    folder = Path(folder)
    out = Path(out) if out else folder
    if not folder.is_dir():
        raise ConfigError(str(folder), "", "not a folder")
    out.mkdir(parents=True, exist_ok=True)
    if (folder / "runs").is_dir() and (folder / "summary.md").exists():
        md = _campaign_report(folder, out)
    elif (folder / "estimate.csv").exists() and (folder / "metrics.json").exists():
        md = _estimate_report(folder, out)
    else:
        raise ConfigError(str(folder), "", "neither a campaign folder (runs/, summary.md: airtwin campaign) nor "
                                           "an estimate folder (estimate.csv, metrics.json: airtwin estimate)")
    path = out / "report.md"
    path.write_text(md)
    (out / "report.html").write_text(markdown_to_html(md, out))
    return path


# ------------------------------------------------------------------ campaign

def _load_runs(folder: Path) -> list[dict]:
    runs = []
    for f in sorted((folder / "runs").glob("*.json")):
        try:
            runs.append(json.loads(f.read_text()))
        except json.JSONDecodeError as exc:
            raise ConfigError(str(f), "", f"not a run result (truncated?): {exc}") from None
    if not runs:
        raise ConfigError(str(folder / "runs"), "", "no run results (runs/*.json)")
    return runs


def _case_label(r: dict) -> str:
    return r["kind"] + ("" if r.get("magnitude") is None else f" {r['magnitude']:g}")


def plot_timelines(runs: list[dict], path: Path) -> Path:
    """One row per faulty run, grouped by fault case: each checker's detection time after the fault's
    start (x, s); a miss is an open marker at the right edge."""
    faulty = [r for r in runs if r.get("t_fault") is not None and not r.get("error")]
    faulty.sort(key=lambda r: (r.get("case", 0), r.get("kind", ""), r.get("magnitude") or 0.0, r["run"]))
    have_baselines = any("px4_detected" in r for r in faulty)
    checkers = CHECKERS if have_baselines else CHECKERS[:1]
    delays = [r[c[1]] for r in faulty for c in checkers if r.get(c[1]) is not None]
    right = max(10.0, 1.15 * max(delays, default=1.0))
    fig, ax = plt.subplots(figsize=(11, 0.22 * len(faulty) + 1.8), constrained_layout=True)
    labels, prev = [], None
    for y, r in enumerate(faulty):
        for j, (name, dk, detk, colour) in enumerate(checkers):
            if name != "airtwin" and not autopilots_check(r["kind"]):
                continue  # the autopilots do not check vanes, GPS or magnetometer
            yy = y + (j - (len(checkers) - 1) / 2) * 0.22
            if r.get(detk):
                ax.plot([0, r[dk]], [yy, yy], color=colour, lw=1.2)
                ax.plot(r[dk], yy, "o", color=colour, ms=4)
            else:
                ax.plot(right, yy, "o", mfc="none", color=colour, ms=5)
        case = _case_label(r)
        labels.append(case if case != prev else "")
        if case != prev and y:
            ax.axhline(y - 0.5, color="0.8", lw=0.6)
        prev = case
    ax.set_yticks(range(len(faulty)), labels, fontsize=7)
    ax.invert_yaxis()
    ax.set_xlim(-0.2, right * 1.03)
    ax.set_xlabel("time from the fault's start to detection [s] (open marker at the right: missed)")
    ax.set_title("detection timelines, one row per run", fontsize=10)
    ax.grid(axis="x", alpha=0.3)
    handles = [Line2D([], [], color=c, marker="o", ms=4, label=n) for n, _, _, c in checkers]
    handles += [Line2D([], [], color="0.4", marker="o", mfc="none", ls="none", label="missed")]
    ax.legend(handles=handles, fontsize=7, loc="lower right", ncol=len(handles))
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def plot_accuracy(rows: list[dict], path: Path) -> Path:
    """Per fault case: airtwin's TAS RMSE after detection and its largest TAS error after the fault."""
    rows = [r for r in rows if r.get("runs") not in ("0", "", None) and r.get("kind") != "none"]
    labels = [r["kind"] + ("" if r.get("magnitude") in ("", None) else f" {float(r['magnitude']):g}") for r in rows]
    rmse = [_num(r.get("tas_rmse_after_detection")) for r in rows]
    mx = [_num(r.get("tas_max_error_after")) for r in rows]
    x = np.arange(len(rows))
    fig, ax = plt.subplots(figsize=(11, 3.8), constrained_layout=True)
    ax.bar(x - 0.2, rmse, 0.4, label="TAS RMSE after detection (median over runs)", color="tab:blue")
    ax.bar(x + 0.2, mx, 0.4, label="largest TAS error after the fault (any run)", color="tab:red", alpha=0.7)
    ax.set_xticks(x, labels, rotation=30, ha="right", fontsize=8)
    ax.set_ylabel("m/s")
    ax.set_title("airtwin's airspeed through the faults", fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(axis="y", alpha=0.3)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def plot_false_alarms(runs: list[dict], path: Path) -> Path:
    """False alarms per monitored flight hour, per checker, over every run."""
    hours = sum(r.get("monitored_s") or 0.0 for r in runs) / 3600.0
    have = any("px4_detected" in r for r in runs)
    names = [("airtwin", "false_alarms")] + ([("PX4-style", "px4_false_alarms"), ("ArduPilot-style",
                                                                                "ardupilot_false_alarms")] if have else [])
    vals = [sum(r.get(k) or 0 for r in runs) / hours if hours else 0.0 for _, k in names]
    fig, ax = plt.subplots(figsize=(6, 3.2), constrained_layout=True)
    ax.bar([n for n, _ in names], vals, color=[c[3] for c in CHECKERS[:len(names)]])
    for i, v in enumerate(vals):
        ax.annotate(f"{v:.2f}", (i, v), ha="center", va="bottom", fontsize=8)
    ax.set_ylabel("false alarms per flight hour")
    ax.set_title(f"false alarms over {hours:.2f} monitored hours", fontsize=10)
    ax.grid(axis="y", alpha=0.3)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


OUTAGE_COLOURS = {"airtwin": "tab:blue", "no_twin": "tab:purple", "gs_minus_wind": "tab:orange",
                  "pitch_table": "tab:green", "thrust_table": "tab:brown"}


def plot_outage(runs: list[dict], path: Path) -> Path:
    """All air data lost: TAS error against time [s] of airtwin, --no-twin and groundspeed minus the last
    wind in the run with the median airtwin error, the loss marked; beside it each source's TAS RMSE from the loss on, per run (dots) and median
    (bars)."""
    runs = [r for r in runs if r.get("outage_series") and not r.get("error")]
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(12, 4.2), width_ratios=[2.2, 1], constrained_layout=True)
    srcs = [s for s in OUTAGE_COLOURS if any(s in r["outage_series"] for r in runs)]
    # one run on the left (the one with the median airtwin error; six runs of five sources hide each other)
    order = sorted((r for r in runs if r.get("outage_airtwin_tas_rmse") is not None),
                   key=lambda r: (r["outage_airtwin_tas_rmse"], r["run"])) or runs
    shown = order[(len(order) - 1) // 2]
    ser = shown["outage_series"]
    t = np.asarray(ser["t"])
    after = t >= shown["t_fault"]
    lim = 1.0
    # the tables' errors (5-20 m/s) would flatten the rest: they are in the bars on the right
    for s in reversed([x for x in srcs if not x.endswith("_table")]):  # airtwin drawn last, on top
        if s not in ser:
            continue
        e = np.array([np.nan if x is None else x for x in ser[s]], dtype=float)
        if s == "gs_minus_wind":  # the wind frozen at the loss means nothing before it
            e[~after] = np.nan
        ax.plot(t, e, color=OUTAGE_COLOURS[s], lw=1.4 if s == "airtwin" else 0.8, label=OUTAGE_LABELS[s],
                ls="--" if s == "no_twin" else "-", alpha=1.0 if s == "airtwin" else 0.85)
        if np.isfinite(e[after]).any():
            lim = max(lim, float(np.nanmax(np.abs(e[after]))))
    ax.axvline(shown["t_fault"], color="k", ls="--", lw=0.8)
    ax.set_ylim(-1.1 * lim, 1.1 * lim)
    ax.set_xlabel("time [s] (dashed: all air data lost)")
    ax.set_ylabel("TAS error [m/s]")
    ax.set_title(f"TAS error through the outage: run {shown['run']} ({shown.get('scenario')}, "
                 f"{shown.get('turbulence') or 'its'} turbulence, seed {shown.get('seed')}; tables: right)",
                 fontsize=10)
    ax.grid(alpha=0.3)
    handles, labels = ax.get_legend_handles_labels()
    ax.legend(handles[::-1], labels[::-1], fontsize=7, loc="upper left", ncol=3)
    for i, s in enumerate(srcs):
        v = [r[f"outage_{s}_tas_rmse"] for r in runs if r.get(f"outage_{s}_tas_rmse") is not None]
        if v:
            m = float(np.median(v))
            bx.bar(i, m, color=OUTAGE_COLOURS[s], alpha=0.6)
            bx.plot([i] * len(v), v, "k.", ms=4)
            bx.annotate(f"{m:.2f}", (i, max(v) * 1.08), ha="center", va="bottom", fontsize=8)
    bx.set_xticks(range(len(srcs)), [OUTAGE_LABELS[s].split(" (")[0] for s in srcs], rotation=30, ha="right",
                  fontsize=8)
    bx.set_yscale("log")
    bx.set_ylabel("TAS RMSE from the loss [m/s] (log)")
    bx.set_title(f"{len(runs)} runs (dots), median (bars)", fontsize=10)
    bx.grid(axis="y", alpha=0.3, which="both")
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _num(v):
    try:
        return float(v)
    except (TypeError, ValueError):
        return np.nan


def _campaign_report(folder: Path, out: Path) -> str:
    runs = _load_runs(folder)
    with open(folder / "summary.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    summary = (folder / "summary.md").read_text().strip().splitlines()
    title = summary[0].lstrip("# ").strip() if summary and summary[0].startswith("#") else folder.name
    faulty = [r for r in runs if r.get("t_fault") is not None and r.get("kind") != OUTAGE_KIND]
    if faulty:
        plot_timelines(faulty, out / "timelines.png")
        plot_accuracy([r for r in rows if r.get("kind") != OUTAGE_KIND], out / "accuracy.png")
    plot_false_alarms(runs, out / "false_alarms.png")
    outage = [r for r in runs if r.get("outage_series")]
    if outage:
        plot_outage(outage, out / "outage.png")
    failed = [r for r in runs if r.get("error")]
    lines = [f"# Report: {title}", "", f"From `{folder}`: {len(runs)} runs"
             + (f", {len(failed)} of them failed to run" if failed else "") + ".", ""]
    lines += summary[1:]
    if faulty:
        lines += ["", "## Detection timelines", "",
                  "Each faulty run is a row; each checker's dot is its detection, so a shorter line is a faster "
                  "detection. An open marker at the right edge is a miss.", "", "![detection timelines](timelines.png)",
                  "", "## Airspeed through the faults", "", "![airspeed after detection](accuracy.png)", ""]
    if outage:
        lines += ["", "## Airspeed through an air-data outage", "",
                  "Every Pitot and vane stream ends at the dashed line. airtwin keeps estimating from the twin and "
                  "the kinematics, --no-twin from the kinematics alone; the synthetic airspeeds are what "
                  "autopilots fall back on (graph/synthetic_airspeed.py).", "",
                  "![airspeed through the outage](outage.png)", ""]
    lines += ["", "## False alarms", "", "![false alarms per hour](false_alarms.png)", ""]
    missed = {}
    for r in runs:
        for name, dk, detk, _ in CHECKERS:
            if r.get("t_fault") is not None and r.get("kind") != OUTAGE_KIND and detk in r and not r[detk] and (
                    name == "airtwin" or autopilots_check(r["kind"])):
                missed.setdefault(name, []).append(_case_label(r) + f" (seed {r['seed']}, {r.get('turbulence') or '-'})")
    if missed:
        lines += ["## Missed detections", ""]
        for name, cases in missed.items():
            lines.append(f"- {name}: {len(cases)}: " + "; ".join(sorted(set(cases))[:12]))
        lines.append("")
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------ estimate

def _estimate_report(folder: Path, out: Path) -> str:
    m = json.loads((folder / "metrics.json").read_text())
    lines = [f"# Report: estimate in `{folder}`", "",
             f"{m.get('mode', '?')} mode, {m.get('keyframes', '?')} keyframes over {m.get('flight_seconds', 0):.0f} s, "
             f"{m.get('real_time_factor') or 0:.1f}x real time.", ""]
    met = m.get("metrics")
    if met:
        lines += ["## Against truth", "", "| quantity | RMSE | inside 2 sigma |", "|---|---|---|"]
        for q, unit in (("tas", "m/s"), ("alpha", "deg"), ("beta", "deg"), ("wn", "m/s"), ("we", "m/s"), ("wd", "m/s")):
            key = f"{q}_rmse" + ("_deg" if unit == "deg" else "")
            cov = met.get(f"{q}_inside_2sigma")
            lines.append(f"| {q} | {met.get(key, float('nan')):.3f} {unit} | "
                         + (f"{cov * 100:.0f} % |" if cov is not None else "- |"))
        lines.append("")
    events = m.get("events")
    if events is not None:
        lines += ["## Fault monitor", "", f"{len(events)} event(s)." if events else "No event: no air-data sensor "
                  "failed once its channels had armed.", ""]
        if events:
            lines += ["| t [s] | sensor | event | test |", "|---|---|---|---|"]
            lines += [f"| {e['t']:.2f} | {e['sensor']} | {e['event']} | {e['test']} |" for e in events[:40]]
            lines.append("")
    for png, caption in (("estimate.png", "estimate against truth, with its 1-sigma band"),
                         ("health.png", "the fault monitor's view per sensor")):
        if (folder / png).exists():
            if out != folder:
                shutil.copy(folder / png, out / png)
            lines += [f"![{caption}]({png})", ""]
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------ HTML

def markdown_to_html(md: str, base: Path) -> str:
    """The subset of Markdown the reports write (headings, paragraphs, lists, tables, images, `code`) as
    one static page, images embedded as data URIs."""
    def inline(s):
        s = html.escape(s)
        return re.sub(r"`([^`]+)`", r"<code>\1</code>", s)

    body, i, lines = [], 0, md.splitlines()
    while i < len(lines):
        ln = lines[i]
        if ln.startswith("#"):
            n = len(ln) - len(ln.lstrip("#"))
            body.append(f"<h{n}>{inline(ln[n:].strip())}</h{n}>")
        elif ln.startswith("|"):
            rows = []
            while i < len(lines) and lines[i].startswith("|"):
                rows.append([c.strip() for c in lines[i].strip().strip("|").split("|")])
                i += 1
            body.append("<table><tr>" + "".join(f"<th>{inline(c)}</th>" for c in rows[0]) + "</tr>"
                        + "".join("<tr>" + "".join(f"<td>{inline(c)}</td>" for c in r) + "</tr>"
                                  for r in rows[2:]) + "</table>")
            continue
        elif (mm := re.match(r"!\[([^\]]*)\]\(([^)]+)\)", ln)):
            p = base / mm.group(2)
            src = ("data:image/png;base64," + base64.b64encode(p.read_bytes()).decode()) if p.exists() else mm.group(2)
            body.append(f'<figure><img src="{src}" alt="{html.escape(mm.group(1))}">'
                        f"<figcaption>{html.escape(mm.group(1))}</figcaption></figure>")
        elif ln.startswith("- "):
            items = []
            while i < len(lines) and lines[i].startswith("- "):
                items.append(f"<li>{inline(lines[i][2:])}</li>")
                i += 1
            body.append("<ul>" + "".join(items) + "</ul>")
            continue
        elif ln.strip():
            body.append(f"<p>{inline(ln)}</p>")
        i += 1
    style = ("body{font-family:sans-serif;max-width:1200px;margin:2em auto;padding:0 1em;color:#222}"
             "table{border-collapse:collapse;font-size:13px;margin:1em 0}td,th{border:1px solid #ccc;padding:3px 6px}"
             "th{background:#f2f2f2}img{max-width:100%}figcaption{font-size:12px;color:#555}code{background:#f4f4f4}")
    return (f"<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>airtwin report</title><style>{style}"
            f"</style></head><body>\n" + "\n".join(body) + "\n</body></html>\n")

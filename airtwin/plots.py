"""Plots a person looks at: the flight, its autopilot tracking, its wind. matplotlib, PNG."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from airtwin.dynamics.atmosphere import pressure_altitude  # noqa: E402
from airtwin.sensors.pitot import tas_from_qc  # noqa: E402


def _segments(ax, plan):
    for s in plan:
        if s.t > 0:
            ax.axvline(s.t, color="0.75", lw=0.8, ls="--", zorder=0)


def plot_flight(flight, path: str | Path, title: str | None = None) -> Path:
    """One page: ground track, altitude, heading, airspeed, attitude, flow angles, controls, wind."""
    tr, plan = flight.truth, flight.scenario.plan
    t = tr["t"]
    fig = plt.figure(figsize=(14, 10), constrained_layout=True)
    gs = fig.add_gridspec(4, 3)
    ax = fig.add_subplot(gs[0:2, 0])
    ax.plot(tr["pe"] / 1000, tr["pn"] / 1000, lw=1.5)
    ax.plot(tr["pe"][0] / 1000, tr["pn"][0] / 1000, "go", label="start")
    ax.plot(tr["pe"][-1] / 1000, tr["pn"][-1] / 1000, "rs", label="end")
    ax.set_xlabel("east [km]"); ax.set_ylabel("north [km]"); ax.set_title("ground track")
    ax.set_aspect("equal", adjustable="datalim"); ax.legend(loc="best", fontsize=8); ax.grid(alpha=0.3)

    def panel(pos, series, ylabel, ttl):
        a = fig.add_subplot(pos)
        for y, lab in series:
            a.plot(t, y, lw=1.1, label=lab)
        _segments(a, plan)
        a.set_ylabel(ylabel); a.set_title(ttl, fontsize=10); a.grid(alpha=0.3)
        if len(series) > 1:
            a.legend(fontsize=8, loc="best")
        return a

    d = np.degrees
    panel(gs[0, 1], [(tr["alt"], "altitude")], "m", "altitude")
    panel(gs[0, 2], [(d(np.unwrap(tr["yaw"])), "heading")], "deg", "heading")
    panel(gs[1, 1], [(tr["tas"], "TAS"), (np.hypot(tr["vn"], tr["ve"]), "ground speed")], "m/s", "speed")
    panel(gs[1, 2], [(-tr["vd"], "climb rate")], "m/s", "vertical speed")
    panel(gs[2, 0], [(d(tr["roll"]), "roll"), (d(tr["pitch"]), "pitch")], "deg", "attitude")
    panel(gs[2, 1], [(d(tr["alpha"]), "alpha"), (d(tr["beta"]), "beta")], "deg", "flow angles")
    panel(gs[2, 2], [(d(tr["p"]), "p"), (d(tr["q"]), "q"), (d(tr["r"]), "r")], "deg/s", "body rates")
    panel(gs[3, 0], [(d(tr["elevator"]), "elevator"), (d(tr["aileron"]), "aileron"),
                     (d(tr["rudder"]), "rudder")], "deg", "control surfaces")
    a = panel(gs[3, 1], [(tr["throttle"], "throttle")], "-", "throttle")
    a.set_xlabel("time [s]")
    a = panel(gs[3, 2], [(tr["wn"], "north"), (tr["we"], "east"), (tr["wd"], "down")], "m/s",
              "wind (air-mass velocity)")
    a.set_xlabel("time [s]")
    sc = flight.scenario
    fig.suptitle(title or f"{sc.name}: {flight.aircraft.name}, turbulence {sc.turbulence.intensity}, "
                 f"wind {sc.wind.speed:.1f} m/s", fontsize=13)
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_sensors(flight, data, path: str | Path, title: str | None = None) -> Path:
    """Measured against truth: airspeed from each Pitot, flow angles, barometric and GPS altitude, IMU,
    magnetometer; injected faults shaded."""

    tr, st = flight.truth, data.streams
    t = tr["t"]
    fig, axes = plt.subplots(3, 2, figsize=(14, 10), constrained_layout=True, sharex=True)

    def shade(ax):
        for f in data.faults:
            ax.axvspan(f.t_start, f.t_end if f.t_end is not None else t[-1], color="tab:red", alpha=0.08)

    ax = axes[0, 0]
    if "pitot" in st:
        p = st["pitot"]
        ps = np.interp(p["t"], t, tr["p_static"])
        ts = np.interp(p["t"], t, tr["temperature"])
        for name in [c for c in p if c.startswith("qc")]:
            ax.plot(p["t"], tas_from_qc(p[name], ps, ts), lw=0.8, label=f"TAS from {name}")
    ax.plot(t, tr["tas"], "k", lw=1.2, label="truth")
    ax.set_ylabel("m/s"); ax.set_title("true airspeed: Pitot (true p, T) vs truth")
    ax = axes[0, 1]
    if "vanes" in st:
        ax.plot(st["vanes"]["t"], np.degrees(st["vanes"]["alpha"]), lw=0.7, label="alpha vane")
        ax.plot(st["vanes"]["t"], np.degrees(st["vanes"]["beta"]), lw=0.7, label="beta vane")
    ax.plot(t, np.degrees(tr["alpha"]), "k", lw=1.0, label="alpha truth")
    ax.plot(t, np.degrees(tr["beta"]), "k--", lw=1.0, label="beta truth")
    ax.set_ylabel("deg"); ax.set_title("flow angles (vanes at their lever arm)")
    ax = axes[1, 0]
    if "baro" in st:
        ax.plot(st["baro"]["t"], pressure_altitude(st["baro"]["p"]), lw=0.8, label="barometric altitude")
    if "gps" in st:
        ax.plot(st["gps"]["t"], st["gps"]["alt"], ".", ms=2, label="GPS altitude")
    ax.plot(t, tr["alt"], "k", lw=1.2, label="truth")
    ax.set_ylabel("m"); ax.set_title("altitude")
    ax = axes[1, 1]
    if "gps" in st:
        g = st["gps"]
        ax.plot(g["t"], np.hypot(g["vn"], g["ve"]), ".", ms=2, label="GPS ground speed")
    ax.plot(t, np.hypot(tr["vn"], tr["ve"]), "k", lw=1.0, label="truth")
    ax.set_ylabel("m/s"); ax.set_title("ground speed")
    ax = axes[2, 0]
    if "imu" in st:
        ax.plot(st["imu"]["t"], st["imu"]["az"], lw=0.5, label="accelerometer z")
    ax.plot(t, tr["fz"], "k", lw=0.8, label="truth f_z (CG)")
    ax.set_ylabel("m/s^2"); ax.set_title("specific force, body z"); ax.set_xlabel("time [s]")
    ax = axes[2, 1]
    if "mag" in st:
        m = st["mag"]
        ax.plot(m["t"], np.sqrt(m["mx"] ** 2 + m["my"] ** 2 + m["mz"] ** 2), lw=0.5, label="|m| measured")
        ax.plot(m["t"], m["mx"], lw=0.5, label="m_x"); ax.plot(m["t"], m["my"], lw=0.5, label="m_y")
    ax.set_ylabel("nT"); ax.set_title("magnetometer (body)"); ax.set_xlabel("time [s]")
    for ax in axes.flat:
        shade(ax); ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7, loc="best")
    faults = ", ".join(f"{f.sensor}:{f.kind}@{f.t_start:g}" for f in data.faults) or "none"
    fig.suptitle(title or f"{flight.scenario.name}: sensors ({data.suite.preset}), faults: {faults} (shaded)",
                 fontsize=12)
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_estimate(est: dict, truth: dict | None, path: str | Path, title: str = "", events=(),
                  overlays: dict | None = None) -> Path:
    """TAS, alpha, beta and wind: estimate with its 1-sigma band, truth when known, and the errors.
    overlays: {column: (t, values, label)} drawn on that row in SI units and rad (e.g. a failing Pitot's
    own airspeed), with its error beside airtwin's."""
    overlays = overlays or {}
    t = est["t"]
    rows = [("tas", "TAS", "m/s", 1.0), ("alpha", "alpha", "deg", 180 / np.pi), ("beta", "beta", "deg", 180 / np.pi),
            ("wn", "wind north", "m/s", 1.0), ("we", "wind east", "m/s", 1.0), ("wd", "wind down", "m/s", 1.0)]
    fig, axes = plt.subplots(len(rows), 2 if truth is not None else 1, figsize=(14, 13), constrained_layout=True,
                             sharex=True, squeeze=False)
    if truth is not None:
        k = np.clip(np.searchsorted(truth["t"], t - 1e-9), 0, len(truth["t"]) - 1)
    for i, (c, name, unit, s) in enumerate(rows):
        ax = axes[i, 0]
        sig = est.get(f"{c}_sigma")
        if sig is not None:
            ax.fill_between(t, (est[c] - sig) * s, (est[c] + sig) * s, color="tab:blue", alpha=0.25, lw=0,
                            label="1 sigma")
        ax.plot(t, est[c] * s, color="tab:blue", lw=1.0, label="airtwin")
        if c in overlays:
            to, vo, lo = overlays[c]
            ax.plot(to, np.asarray(vo) * s, color="tab:red", lw=0.8, alpha=0.8, label=lo)
            if truth is not None:
                ko = np.clip(np.searchsorted(truth["t"], to - 1e-9), 0, len(truth["t"]) - 1)
                axes[i, 1].plot(to, (np.asarray(vo) - truth[c][ko]) * s, color="tab:gray", lw=0.7,
                                label=f"{lo} error")
        if truth is not None:
            ax.plot(truth["t"], truth[c] * s, "k", lw=0.7, alpha=0.8, label="truth")
            e = (est[c] - truth[c][k]) * s
            a2 = axes[i, 1]
            if sig is not None:
                a2.fill_between(t, -2 * sig * s, 2 * sig * s, color="tab:orange", alpha=0.2, lw=0, label="+-2 sigma")
            a2.plot(t, e, color="tab:blue", lw=0.8, label="airtwin error")
            if c in overlays:  # keep airtwin's error readable next to a sensor that is far off
                lim = max(4 * float(np.nanmax(np.abs(e))), 1e-6)
                a2.set_ylim(-lim, lim)
            a2.axhline(0, color="0.5", lw=0.5)
            a2.set_ylabel(unit); a2.set_title(f"{name} error", fontsize=10); a2.grid(alpha=0.3)
            a2.legend(fontsize=7, loc="upper right")
        ax.set_ylabel(unit); ax.set_title(name, fontsize=10); ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")
        for n, (tt, label) in enumerate(events):
            for a in axes[i]:
                a.axvline(tt, color="tab:purple", ls="--", lw=0.8)
            if i == 0:  # labels stacked down the panel, so neighbouring events stay readable
                axes[0, 0].annotate(label, (tt, 1.0), xycoords=("data", "axes fraction"), xytext=(3, -12 - 11 * n),
                                    textcoords="offset points", fontsize=8, color="tab:purple")
    for a in axes[-1]:
        a.set_xlabel("time [s]")
    fig.suptitle(title or "airtwin estimate", fontsize=12)
    path = Path(path)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


STATE_COLOUR = {"suspect": "gold", "isolated": "tab:red"}


def plot_health(health, events, path: str | Path, title: str = "", readmit_fraction: float | None = None) -> Path:
    """The fault monitor's view, one panel per sensor: the test nearest its threshold as statistic /
    threshold (log scale; 1 is an alarm), the sensor's state shaded (suspect, isolated), its events marked.
    health: rows (t [s], sensor, test, statistic, threshold, state) as graph.monitor.Monitor.health;
    events: graph.monitor.Event."""
    by: dict[str, list] = {}
    for t, sensor, _test, value, thr, state in health:
        by.setdefault(sensor, []).append((t, value / thr if thr > 0 else np.nan, state))
    sensors = sorted(by)
    fig, axes = plt.subplots(max(len(sensors), 1), 1, figsize=(13, 1.9 * max(len(sensors), 1) + 1.0),
                             sharex=True, squeeze=False, constrained_layout=True)
    for ax, s in zip(axes[:, 0], sensors):
        t = np.array([r[0] for r in by[s]])
        ratio = np.maximum(np.array([r[1] for r in by[s]]), 1e-4)
        state = [r[2] for r in by[s]]
        ax.semilogy(t, ratio, color="tab:blue", lw=0.7, label="largest statistic / threshold")
        ax.axhline(1.0, color="tab:red", lw=0.8, ls="--", label="alarm")
        if readmit_fraction is not None:
            ax.axhline(readmit_fraction, color="tab:green", lw=0.8, ls=":", label="quiet (re-admission)")
        i = 0
        while i < len(t):  # shade each spell of a non-healthy state
            j = i
            while j + 1 < len(t) and state[j + 1] == state[i]:
                j += 1
            if state[i] in STATE_COLOUR:
                ax.axvspan(t[i], t[min(j + 1, len(t) - 1)], color=STATE_COLOUR[state[i]], alpha=0.25, lw=0)
            i = j + 1
        for e in events:
            if e.sensor == s and e.event in ("failed", "readmitted"):
                ax.axvline(e.t, color="tab:purple", lw=0.8)
                ax.annotate(f"{e.event} ({e.test})" if e.test else e.event, (e.t, 0.92),
                            xycoords=("data", "axes fraction"), xytext=(3, 0), textcoords="offset points",
                            fontsize=7, color="tab:purple", va="top")
        ax.set_ylim(1e-3, max(10.0, float(np.nanmax(ratio)) * 2))
        ax.set_ylabel(s, fontsize=9)
        ax.grid(alpha=0.3, which="both")
    axes[0, 0].legend(fontsize=7, loc="upper left", ncol=3)
    axes[-1, 0].set_xlabel("time [s]")
    fig.suptitle(title or "fault monitor: shaded yellow suspect, red isolated", fontsize=11)
    path = Path(path)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def plot_fit(fits, path: str | Path) -> Path:
    """An identification's rows over time: measured (from the IMU and air data) against the identified
    model, one panel per row type, with its R^2 (airtwin.identification's Fit)."""
    out_path = Path(path)
    rows = [(fit, rn) for fit in fits for rn in fit.measured]
    fig, axes = plt.subplots(len(rows), 1, figsize=(11, 1.7 * len(rows) + 0.6), sharex=True, constrained_layout=True)
    for ax, (fit, rn) in zip(np.atleast_1d(axes), rows):
        ax.plot(fit.t, fit.measured[rn], ".", ms=1.5, color="0.5", label="from the IMU and air data")
        ax.plot(fit.t, fit.modelled[rn], "-", lw=0.8, color="tab:blue", label="identified model")
        ax.set_ylabel(rn, fontsize=8)
        ax.set_title(f"{rn}: R^2 = {fit.r2[rn]:.3f}", fontsize=8, loc="left")
        ax.grid(alpha=0.3)
    np.atleast_1d(axes)[0].legend(fontsize=7, loc="upper right")
    np.atleast_1d(axes)[-1].set_xlabel("time [s] (logs in sequence)")
    fig.savefig(out_path, dpi=90)
    plt.close(fig)
    return out_path

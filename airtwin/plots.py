"""Plots a person looks at: the flight, its autopilot tracking, its wind. matplotlib, PNG."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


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

"""Figures of merit computed against truth."""
from __future__ import annotations

import math

import numpy as np


def _wrap(a):
    return (a + np.pi) % (2 * np.pi) - np.pi


def autopilot_tracking(flight, capture_deg: float = 0.5) -> dict:
    """How well the autopilot flew the plan.

    level_alt_error_max [m]: max |alt - target| where the altitude reference is settled (within 0.5 m of
        the target: level flight, turns included).
    heading_error_max [deg]: max |heading - target| after each heading change is captured (error first
        below capture_deg).
    turn_overshoot_pct: per heading change, the largest excursion past the target over the change.
    climb_overshoot_pct: per altitude change, the largest excursion past the target over the change.
    """
    tr, cm = flight.truth, flight.commands
    t, alt, yaw = tr["t"], tr["alt"], tr["yaw"]
    level = np.abs(cm["alt_ref"] - cm["alt_target"]) < 0.5
    out = {"level_alt_error_max": float(np.max(np.abs(alt - cm["alt_target"])[level])) if level.any() else None}
    herr = _wrap(yaw - cm["heading_target"])
    hold = np.zeros_like(level)
    turns, climbs = [], []
    changes = np.flatnonzero(np.abs(_wrap(np.diff(cm["heading_target"]))) > 1e-9) + 1
    bounds = [0, *changes, len(t)]
    for a, b in zip(bounds, bounds[1:]):
        seg = np.abs(herr[a:b]) < math.radians(capture_deg)
        if seg.any():
            first = a + int(np.argmax(seg))
            hold[first:b] = True
        if a > 0:
            dpsi = _wrap(cm["heading_target"][a] - cm["heading_target"][a - 1])
            past = np.sign(dpsi) * herr[a:b]  # > 0 once the heading is beyond the target
            turns.append({"t": float(t[a]), "change_deg": math.degrees(dpsi),
                          "overshoot_pct": float(max(0.0, past.max()) / abs(dpsi) * 100)})
    out["heading_error_max"] = float(np.degrees(np.max(np.abs(herr[hold])))) if hold.any() else None
    achanges = np.flatnonzero(np.abs(np.diff(cm["alt_target"])) > 1e-9) + 1
    abounds = [*achanges, len(t)]
    for a, b in zip(abounds, abounds[1:]):
        dh = cm["alt_target"][a] - cm["alt_target"][a - 1]
        past = np.sign(dh) * (alt[a:b] - cm["alt_target"][a])
        climbs.append({"t": float(t[a]), "change_m": float(dh),
                       "overshoot_pct": float(max(0.0, past.max()) / abs(dh) * 100)})
    out["turns"], out["climbs"] = turns, climbs
    out["turn_overshoot_pct_max"] = max((x["overshoot_pct"] for x in turns), default=0.0)
    out["climb_overshoot_pct_max"] = max((x["overshoot_pct"] for x in climbs), default=0.0)
    return out


def _rmse(x):
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x ** 2))) if len(x) else float("nan")


def estimate_errors(est: dict, truth: dict) -> dict:
    """Estimate minus truth at the keyframes (truth sampled at the keyframe times), SI units and rad."""
    k = np.clip(np.searchsorted(truth["t"], est["t"] - 1e-9), 0, len(truth["t"]) - 1)
    err = {}
    for c in ("tas", "alpha", "beta", "wn", "we", "wd", "vn", "ve", "vd"):
        err[c] = est[c] - truth[c][k]
    for c in ("roll", "pitch", "yaw"):
        err[c] = _wrap(est[c] - truth[c][k])
    err["alt"] = est["alt"] - truth["alt"][k]
    return err


def estimate_metrics(est: dict, truth: dict, t_from: float = 0.0, t_to: float | None = None) -> dict:
    """RMSE per quantity and 2-sigma coverage over t_from <= t <= t_to (angles reported in deg)."""
    err = estimate_errors(est, truth)
    t = est["t"]
    sel = (t >= t_from) & (t <= (t[-1] if t_to is None else t_to))
    out = {"t_from": float(t_from), "t_to": float(t[sel][-1]) if sel.any() else None, "keyframes": int(sel.sum())}
    deg = {"alpha", "beta", "roll", "pitch", "yaw"}
    for c, e in err.items():
        r = _rmse(e[sel])
        out[f"{c}_rmse" + ("_deg" if c in deg else "")] = math.degrees(r) if c in deg else r
    for c in ("tas", "alpha", "beta", "wn", "we", "wd"):
        s = est.get(f"{c}_sigma")
        if s is not None and np.isfinite(s[sel]).any():
            ok = np.isfinite(s[sel])
            out[f"{c}_inside_2sigma"] = float(np.mean(np.abs(err[c][sel][ok]) <= 2 * s[sel][ok]))
    return out

"""Run a scenario: trim, then fly the flight plan with the autopilot, recording the truth at every step.

The truth is a dict of numpy arrays, one per column of TRUTH_COLUMNS (SI units, angles in rad, except
lat/lon in degrees as in every flight-log file). It is kinematically consistent by construction: the
sample at t_k holds the state x_k and the forces evaluated at x_k (the first RK4 stage of step k), so
vn/ve/vd = R (u, v, w) = air-relative velocity + wind, and f = R^T (dv/dt - g) exactly. Turbulence and
gusts run linearly across each step between their values at its ends (see Airframe.rk4_step).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from airtwin.dynamics.aircraft import Aircraft, load_aircraft
from airtwin.dynamics.atmosphere import Atmosphere
from airtwin.dynamics.autopilot import Autopilot
from airtwin.dynamics.config import ConfigError
from airtwin.dynamics.earth import LocalFrame
from airtwin.dynamics.eom import Airframe, DepartureError
from airtwin.dynamics.rotations import dcm_from_quat, euler_from_quat, quat_to_dcm_array
from airtwin.dynamics.scenario import FlightPlan, Scenario
from airtwin.dynamics.trim import TrimCondition, TrimError, trim
from airtwin.dynamics.truth import TRUTH_COLUMNS
from airtwin.errors import SimulationError


@dataclass
class Flight:
    scenario: Scenario
    aircraft: Aircraft
    frame: LocalFrame
    truth: dict[str, np.ndarray]
    trim: object
    wall_time: float = 0.0               # seconds spent simulating
    commands: dict[str, np.ndarray] = field(default_factory=dict)  # autopilot targets per sample
    info: dict = field(default_factory=dict)


def _check_envelope(t: float, air, alt_agl: float, v_trim: float) -> None:
    if alt_agl <= 0.0:
        raise SimulationError(f"t = {t:.2f} s: the aircraft hit the ground")
    if abs(air.alpha) > math.radians(20.0):
        raise SimulationError(f"t = {t:.2f} s: alpha {math.degrees(air.alpha):.1f} deg, stalled "
                              "(beyond the aerodynamic model's range)")
    if air.tas < 0.5 * v_trim or air.tas > 2.0 * v_trim:
        raise SimulationError(f"t = {t:.2f} s: airspeed {air.tas:.1f} m/s far outside the flight envelope")


def simulate(scenario: Scenario, aircraft: Aircraft | None = None, *, duration: float | None = None,
             progress=None) -> Flight:
    """Fly `scenario` (optionally for another `duration` [s]); `progress(k, n)` is called now and then."""
    src = scenario.source or scenario.name
    ac = aircraft or load_aircraft(scenario.aircraft)
    atm = Atmosphere(scenario.atmosphere.delta_t)
    ini = scenario.initial
    try:
        tr = trim(ac, TrimCondition(ini.tas, ini.alt), atm)
    except TrimError as exc:
        raise ConfigError(src, "initial", str(exc)) from None
    dt = scenario.dt
    T = scenario.duration if duration is None else duration
    n = int(round(T / dt)) + 1
    af = Airframe(ac, atm)
    wind = scenario.wind_field()
    mean = wind.mean
    alt0, ground = ini.alt, ini.ground_alt
    x = tr.state(yaw=ini.heading, alt0=alt0)
    # start with the trim airspeed relative to the air: add the wind at the start to the ground velocity
    Rm = dcm_from_quat(*x[6:10])
    mw = mean.ned(alt0 - ground)
    x[3] += Rm[0] * mw[0] + Rm[3] * mw[1] + Rm[6] * mw[2]
    x[4] += Rm[1] * mw[0] + Rm[4] * mw[1] + Rm[7] * mw[2]
    x[5] += Rm[2] * mw[0] + Rm[5] * mw[1] + Rm[8] * mw[2]
    ap = Autopilot(ac, tr, scenario.autopilot, heading=ini.heading, alt=ini.alt)
    plan = FlightPlan(scenario.plan)
    rec = np.empty((n, 32))
    cmds = np.empty((n, 4))
    cmd = [tr.elevator, tr.aileron, tr.rudder, tr.throttle]
    tas, beta, rho, psi_air = ini.tas, 0.0, atm.at(alt0)[0], ini.heading
    t0 = time.perf_counter()
    every = max(1, n // 200)
    nxt = None
    for k in range(n):
        t = k * dt
        alt = alt0 - x[2]
        agl = alt - ground
        if nxt is None:
            if wind.turbulence is not None:
                wind.step(agl, tas)
            hold = wind.unsteady_ned(t, psi_air)
        else:
            hold = nxt
        # turbulence + gusts at the step's end too: they run linearly across it (see rk4_step)
        if wind.turbulence is not None:
            wind.step(agl, tas)
        nxt = wind.unsteady_ned(t + dt, psi_air)
        targets, bank, exc = plan.advance(t)
        if targets is not None:
            ap.set_targets(targets)
        roll, pitch, yaw = euler_from_quat(x[6], x[7], x[8], x[9])
        Rm = dcm_from_quat(x[6], x[7], x[8], x[9])
        hdot = -(Rm[6] * x[3] + Rm[7] * x[4] + Rm[8] * x[5])
        cmd = ap.command(dt, roll, pitch, yaw, x[10], x[11], x[12], alt, hdot, tas, beta, rho, bank, exc)
        try:
            xn, air = af.rk4_step(x, cmd, dt, hold, mean, alt0, ground, nxt)
        except DepartureError as exc_:
            raise SimulationError(f"{src}: t = {t:.2f} s: {exc_}") from None
        try:
            _check_envelope(t, air, agl, tr.condition.tas)
        except SimulationError as exc_:
            raise SimulationError(f"{src}: {exc_}") from None
        tas, beta, rho = air.tas, air.beta, air.rho
        # direction of the horizontal air-relative velocity, for the turbulence axes
        van = Rm[0] * x[3] + Rm[1] * x[4] + Rm[2] * x[5] - air.wn
        vae = Rm[3] * x[3] + Rm[4] * x[4] + Rm[5] * x[5] - air.we
        psi_air = math.atan2(vae, van)
        rec[k, :13] = x[:13]
        rec[k, 13:17] = x[13:17]
        rec[k, 17:] = (air.fx, air.fy, air.fz, air.pdot, air.qdot, air.rdot, air.wn, air.we, air.wd,
                       air.tas, air.alpha, air.beta, air.alphadot, air.qbar, air.thrust)
        cmds[k] = (ap.alt_target, ap.h_ref, ap.heading, ap.tas_target)
        x = xn
        if progress is not None and k % every == 0:
            progress(k, n)
    wall = time.perf_counter() - t0
    if progress is not None:
        progress(n, n)
    truth = _truth_table(rec, n, dt, ac, atm, alt0)
    frame = LocalFrame(ini.lat, ini.lon, alt0)
    lat, lon, alt = frame.to_geodetic(truth["pn"], truth["pe"], truth["pd"])
    truth["lat"], truth["lon"], truth["alt"] = np.degrees(lat), np.degrees(lon), alt
    truth = {k: truth[k] for k in TRUTH_COLUMNS}
    commands = {"alt_target": cmds[:, 0], "alt_ref": cmds[:, 1], "heading_target": cmds[:, 2],
                "tas_target": cmds[:, 3]}
    return Flight(scenario, ac, frame, truth, tr, wall, commands, {"steps": n})


def _truth_table(rec, n, dt, ac, atm, alt0) -> dict[str, np.ndarray]:
    """Derived columns in numpy from the recorded state (keeps the hot loop lean)."""
    tr = {"t": np.arange(n) * dt}
    names = ("pn", "pe", "pd", "u", "v", "w", "qw", "qx", "qy", "qz", "p", "q", "r",
             "elevator", "aileron", "rudder", "throttle",
             "fx", "fy", "fz", "pdot", "qdot", "rdot", "wn", "we", "wd", "tas", "alpha", "beta",
             "alphadot", "qbar", "thrust")
    for i, name in enumerate(names):
        tr[name] = rec[:, i].copy()
    R = quat_to_dcm_array(rec[:, 6:10])
    vb = rec[:, 3:6]
    vned = np.einsum("nij,nj->ni", R, vb)
    tr["vn"], tr["ve"], tr["vd"] = vned[:, 0], vned[:, 1], vned[:, 2]
    qw, qx, qy, qz = rec[:, 6], rec[:, 7], rec[:, 8], rec[:, 9]
    tr["roll"] = np.arctan2(2 * (qw * qx + qy * qz), 1 - 2 * (qx * qx + qy * qy))
    tr["pitch"] = np.arcsin(np.clip(2 * (qw * qy - qz * qx), -1, 1))
    tr["yaw"] = np.arctan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))
    st = atm.arrays(alt0 - rec[:, 2])
    tr["p_static"], tr["temperature"], tr["rho"] = st.p, st.T, st.rho
    tr["mach"] = tr["tas"] / st.a
    tr["flaps"] = np.full(n, ac.controls.flaps)
    return tr


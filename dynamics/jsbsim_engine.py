"""JSBSim as a second, independent truth source: a scenario flown by a JSBSim aircraft, its
state written in the simulator's truth columns (dynamics.simulate.TRUTH_COLUMNS, SI, NED/FRD), so the
same sensor and fault models and the same flight-log folder follow.

    flight = simulate_jsbsim(load_scenario("survey-20min"), model="c172p")

Flying: a model without an autopilot of its own (c172p, the default) is flown by the project's
(dynamics.autopilot, on JSBSim's trim: its surface commands become JSBSim's normalised ones about the
trimmed commands, surface_gains), plan, excitations and all. A model with one (c172x: `ap/heading_hold`,
`ap/altitude_hold`) is flown by JSBSim's: it follows the plan's headings and altitudes, a PI loop on the
throttle holds a plan's airspeed (`AutothrottleGains`), and an excitation input freezes the loop of its
axis while it runs (the altitude hold for the elevator, the heading hold for the aileron, the airspeed
loop for the throttle), added to the command held at its start.

Conventions: JSBSim's surfaces are read as positions [rad] and mapped to the project's signs (elevator
> 0 trailing edge down, aileron da = (right - left) / 2 with each > 0 trailing edge down, so da > 0 rolls
left; rudder > 0 trailing edge left); its forces exclude gravity, so the specific force at the CG is
(aerodynamic + propulsive force) / mass. Mean wind and its shear come from the scenario's wind model
(dynamics.wind.MeanWind, set every step); turbulence is JSBSim's MIL-spec Dryden (`turb-type` 3) with
the 20 ft wind speed and severity of TURBULENCE, seeded by the scenario's seed.

JSBSim's Python interface: jsbsim.FGFDMExec, properties read and set by name (JSBSim's property tree).
"""
from __future__ import annotations

import dataclasses
import logging
import math
import os
import time
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

from airtwin.dynamics.aircraft import Aircraft, Geometry, MassProperties, Propulsion
from airtwin.dynamics.autopilot import Autopilot
from airtwin.dynamics.earth import G0, LocalFrame
from airtwin.dynamics.rotations import quat_from_euler, quat_to_dcm_array
from airtwin.dynamics.scenario import FlightPlan, Scenario
from airtwin.dynamics.simulate import Flight
from airtwin.dynamics.truth import TRUTH_COLUMNS
from airtwin.errors import JSBSimError

log = logging.getLogger("airtwin.jsbsim")

FT = 0.3048                 # [m]
LBF = 4.4482216152605       # [N]
SLUG = 14.5939029372        # [kg]
SLUG_FT2 = SLUG * FT * FT   # [kg m^2]
PSF = LBF / (FT * FT)       # [Pa]
RPM = 2.0 * math.pi / 60.0   # [rad/s per rpm]
RANKINE = 5.0 / 9.0         # [K]
KT = 1852.0 / 3600.0        # [m/s]

# MIL-F-8785C low-altitude Dryden: wind at 20 ft [kt] and JSBSim's milspec severity (probability of
# exceedance 2e-1, 1e-2, 1e-4)
TURBULENCE = {"light": (15.0, 1), "moderate": (30.0, 3), "severe": (45.0, 5)}
# the command nudge (normalised) that measures a model's command-per-radian gains (surface_gains)
GAIN_PROBE = 0.1

# A textbook-class prior of a Cessna 172's aerodynamics in the project's model structure (Roskam,
# Airplane Flight Dynamics, part I, appendix B, cruise), to give identification its structure and the
# estimator a starting twin: NOT JSBSim's tables (which is the point of identifying it).
C172_PRIOR = {"CL": {"1": 0.307, "alpha": 4.41, "qhat": 3.9, "de": 0.43},
              "CD": {"1": 0.031, "alpha": 0.13, "alpha2": 1.0},
              "CY": {"beta": -0.393, "dr": 0.187},
              "Cl": {"beta": -0.0923, "phat": -0.484, "rhat": 0.0798, "da": -0.229, "dr": 0.0147},
              "Cm": {"1": 0.04, "alpha": -0.613, "qhat": -12.4, "alphadot_hat": -7.27, "de": -1.122},
              "Cn": {"beta": 0.0587, "phat": -0.0278, "rhat": -0.0937, "da": 0.0216, "dr": -0.0645}}  # da > 0 rolls left: adverse yaw is Cn_da > 0


# Rated shaft power of the models the engine knows [W] (from their engine files: c172's O-320 160 hp, the
# DHC-6 Twin Otter's two PT6A-27 of 680 hp): the project's autopilot's throttle gain, and the power-kind
# priors jsbsim-<model>-power.toml (for logs without propeller speeds).
RATED_POWER = {"c172p": 119300.0, "c172x": 119300.0, "DHC6": 2 * 680.0 * 745.7}
# Each model's propellers: diameter [m], C_T(J) = ct0 + ct1 J fitted over the cruise advance ratios of its
# thruster file's C_THRUST table, and the number of engines: the shipped priors' propeller thrust model
# (kind "propeller", from the propellers' speeds the engine records), refined by airtwin identify.
# c172p/c172x: prop_75in2f, 75 in, J 0.5-1.0; DHC-6: 94 in, on its 12 deg pitch stop (JSBSim flies it below
# the governor's rpm), ct_factor 4, J 0.8-1.35.
PROPELLERS = {"c172p": (75 * 0.0254, 0.113, -0.087, 1), "c172x": (75 * 0.0254, 0.113, -0.087, 1),
              "DHC6": (94 * 0.0254, 0.592, -0.354, 2)}


@dataclass(frozen=True)
class AutothrottleGains:
    kp: float = 0.05   # throttle per m/s of airspeed error
    ki: float = 0.01   # throttle per m of integrated error


def _fdm(model: str, dt: float):
    try:
        import jsbsim
    except ImportError:
        raise JSBSimError("JSBSim is not installed: pip install 'airtwin[jsbsim]' (or pip install jsbsim)") from None
    jsbsim.FGJSBBase().debug_lvl = 0  # no start-up banner on stdout
    fdm = jsbsim.FGFDMExec(None)
    fdm.set_debug_level(0)
    if not fdm.load_model(model):
        raise JSBSimError(f"JSBSim cannot load the aircraft {model!r}")
    fdm.set_output_filename(0, os.devnull)  # c172x writes a CSV in the working directory otherwise
    fdm.set_dt(dt)
    return fdm


def jsbsim_aircraft(fdm, model: str) -> Aircraft:
    """The project's Aircraft for a loaded JSBSim model: its mass, inertia and geometry, with the
    textbook prior C172_PRIOR as aerodynamics (structure for identification, a starting twin)."""
    mass = MassProperties(fdm["inertia/weight-lbs"] * LBF / G0, fdm["inertia/ixx-slugs_ft2"] * SLUG_FT2,
                          fdm["inertia/iyy-slugs_ft2"] * SLUG_FT2, fdm["inertia/izz-slugs_ft2"] * SLUG_FT2,
                          fdm["inertia/ixz-slugs_ft2"] * SLUG_FT2)  # JSBSim's tensor has -Ixz off the diagonal, as ours
    geom = Geometry(fdm["metrics/Sw-sqft"] * FT * FT, fdm["metrics/bw-ft"] * FT, fdm["metrics/cbarw-ft"] * FT)
    if model in PROPELLERS:
        D, ct0, ct1, n = PROPELLERS[model]
        prop = Propulsion(kind="propeller", diameter=D, ct0=ct0, ct1=ct1, engines=n)
    else:
        prop = _power_propulsion(model)
    return Aircraft(name=f"jsbsim-{model}", mass=mass, geometry=geom,  # the shipped jsbsim-c172x.toml is this
                    propulsion=prop,
                    aero={c: dict(t) for c, t in C172_PRIOR.items()},
                    description=f"JSBSim {model}: mass, inertia, geometry from the model; aerodynamics a textbook prior",
                    source="JSBSim model data (mass, inertia, geometry); Roskam's Cessna 172 derivatives (prior)")


def _power_propulsion(model: str) -> Propulsion:
    """The rated-power thrust model (kind "power", efficiency 0.8) of a JSBSim model."""
    return Propulsion(power_max=_rated_power(model), efficiency=0.8)


def _rated_power(model: str) -> float:
    if model not in RATED_POWER:
        log.warning("JSBSim %s: its rated power is not in RATED_POWER: the prior takes the Cessna's 160 hp "
                    "(airtwin identify fits the thrust, but a prior file should give the right power)", model)
    return RATED_POWER.get(model, 119300.0)


def simulate_jsbsim(scenario: Scenario, model: str = "c172p", *, duration: float | None = None, progress=None,
                    throttle_gains: AutothrottleGains = AutothrottleGains()):
    """Fly the scenario with a JSBSim aircraft; returns a dynamics.simulate.Flight (truth in SI)."""

    dt = scenario.dt
    T = scenario.duration if duration is None else duration
    n = int(round(T / dt)) + 1
    ini = scenario.initial
    fdm = _fdm(model, dt)
    fdm["ic/lat-geod-deg"] = math.degrees(ini.lat)
    fdm["ic/long-gc-deg"] = math.degrees(ini.lon)
    fdm["ic/h-sl-ft"] = ini.alt / FT
    fdm["ic/psi-true-deg"] = math.degrees(ini.heading)
    if scenario.atmosphere.delta_t != 0.0 or scenario.gusts or ini.ground_alt != 0.0:
        raise JSBSimError(f"{scenario.name}: the JSBSim engine does not carry over an ISA offset, gusts or a "
                          "ground altitude yet (JSBSim's atmosphere is ISA, its terrain at 0 m): remove them")
    mean = scenario.wind.mean_wind()
    wn, we, wd = mean.ned(ini.alt - ini.ground_alt)
    # run_ic and the trim reset atmosphere/wind-*: the wind at the start goes in through the initial
    # conditions, and the start is set by its ground velocity = air velocity (TAS along the heading, level)
    # + wind. Given TAS and the wind, JSBSim's initial condition keeps the ground speed instead: a 5 m/s
    # tailwind started the flight 10 m/s slow, and a crosswind in a 5 deg sideslip.
    fdm["ic/vw-mag-fps"] = math.hypot(wn, we) / FT
    fdm["ic/vw-dir-deg"] = math.degrees(math.atan2(we, wn)) % 360.0   # the direction it blows to
    fdm["ic/vn-fps"] = (ini.tas * math.cos(ini.heading) + wn) / FT
    fdm["ic/ve-fps"] = (ini.tas * math.sin(ini.heading) + we) / FT
    fdm["ic/vd-fps"] = 0.0
    fdm.run_ic()
    fdm["propulsion/set-running"] = -1
    n_eng = _engines(fdm)
    for i in range(n_eng):
        fdm[f"fcs/mixture-cmd-norm[{i}]"] = 1.0
    fdm.run()
    trim = "full"
    try:
        fdm.do_trim(1)
    except Exception:  # jsbsim.TrimFailureError; DHC6 in a crosswind: the longitudinal trim still holds
        try:
            fdm.do_trim(0)
            trim = "longitudinal"
            log.warning("JSBSim %s: the full trim failed; the longitudinal one is used (the lateral axes start "
                        "untrimmed)", model)
        except Exception as exc:
            raise JSBSimError(f"JSBSim {model}: no trim at {ini.tas:.1f} m/s, {ini.alt:.0f} m: {exc}") from None
    intensity = scenario.turbulence.intensity
    if intensity != "none":
        w20, sev = TURBULENCE[intensity]
        fdm["atmosphere/randomseed"] = scenario.seed
        fdm["atmosphere/turb-type"] = 3
        fdm["atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"] = w20 * KT / FT
        fdm["atmosphere/turbulence/milspec/severity"] = sev
    ac = jsbsim_aircraft(fdm, model)
    gains = surface_gains(model, scenario)
    frame = LocalFrame(ini.lat, ini.lon, ini.alt)
    own_ap = _has(fdm, "ap/altitude_hold") and _has(fdm, "ap/heading_hold")
    ours = None
    if own_ap:
        fdm["ap/altitude_setpoint"] = ini.alt / FT
        fdm["ap/heading_setpoint"] = math.degrees(ini.heading)
        fdm["ap/altitude_hold"] = 1
        fdm["ap/heading_hold"] = 1
    else:  # the project's autopilot (dynamics.autopilot) on JSBSim's trim, commands mapped to JSBSim's
        # the autopilot's thrust-per-throttle gain wants a throttle model: the rated power's
        flown = dataclasses.replace(ac, propulsion=_power_propulsion(model))
        ours = _OurAutopilot(fdm, flown, scenario, gains)
    plan = FlightPlan(scenario.plan)
    tas_target, thr_trim, integ = None, float(fdm["fcs/throttle-cmd-norm"]), 0.0
    held = None  # (axis, command held at the input's start)
    cols = ("t", "lat", "lon", "alt", "vn", "ve", "vd", "roll", "pitch", "yaw", "p", "q", "r", "pdot", "qdot",
            "rdot", "fx", "fy", "fz", "wn", "we", "wd", "tas", "alpha", "beta", "alphadot", "qbar", "thrust",
            "elevator", "aileron", "rudder", "throttle", "flaps", "p_static", "temperature", "rho", "mach")
    cols = cols + tuple(f"prop_speed_{i + 1}" for i in range(n_eng))  # each propeller's speed [rad/s]
    rec = np.empty((n, len(cols)))
    t0 = time.perf_counter()
    every = max(1, n // 200)
    for k in range(n):
        t = k * dt
        targets, bank, exc = plan.advance(t)
        if ours is not None:
            ours.step(fdm, dt, targets, bank, exc)
        elif targets is not None:
            if targets.heading is not None:
                fdm["ap/heading_setpoint"] = math.degrees(targets.heading) % 360.0
            if targets.alt is not None:
                fdm["ap/altitude_setpoint"] = targets.alt / FT
            if targets.tas is not None:
                tas_target = targets.tas
        alt = fdm["position/h-sl-ft"] * FT
        wn, we, wd = mean.ned(alt - ini.ground_alt)
        fdm["atmosphere/wind-north-fps"], fdm["atmosphere/wind-east-fps"] = wn / FT, we / FT
        fdm["atmosphere/wind-down-fps"] = wd / FT
        tas = fdm["velocities/vtrue-fps"] * FT
        if ours is None:
            held = _excitation(fdm, exc, held, gains)
        if ours is None and tas_target is not None and not (held and held[0] == "throttle"):
            err = tas_target - tas
            integ = float(np.clip(integ + err * dt, -30.0, 30.0))
            _set_throttle(fdm, float(np.clip(thr_trim + throttle_gains.kp * err + throttle_gains.ki * integ, 0.0, 1.0)))
        rec[k] = _row(fdm, t, n_eng)
        if not fdm.run():
            raise JSBSimError(f"JSBSim {model}: the run stopped at t = {t:.2f} s")
        if alt - ini.ground_alt < 10.0 or not 0.4 * ini.tas < tas < 2.5 * ini.tas:
            raise JSBSimError(f"JSBSim {model}: t = {t:.2f} s: out of the envelope (altitude {alt:.0f} m, "
                              f"airspeed {tas:.1f} m/s)")
        if progress is not None and k % every == 0:
            progress(k, n)
    if progress is not None:
        progress(n, n)
    tr = {c: rec[:, i].copy() for i, c in enumerate(cols)}
    pn, pe, pd = frame.to_ned(np.radians(tr["lat"]), np.radians(tr["lon"]), tr["alt"])
    tr["pn"], tr["pe"], tr["pd"] = np.asarray(pn), np.asarray(pe), np.asarray(pd)
    q = np.array([quat_from_euler(a, b, c) for a, b, c in zip(tr["roll"], tr["pitch"], tr["yaw"])])
    tr["qw"], tr["qx"], tr["qy"], tr["qz"] = q.T
    R = quat_to_dcm_array(q)
    vb = np.einsum("nji,nj->ni", R, np.column_stack([tr["vn"], tr["ve"], tr["vd"]]))
    tr["u"], tr["v"], tr["w"] = vb.T
    truth = {c: tr[c] for c in (*TRUTH_COLUMNS, *cols[-n_eng:])}  # and the propellers' speeds
    sc = dataclasses.replace(scenario, duration=T)
    return Flight(sc, ac, frame, truth, None, time.perf_counter() - t0, {}, {"steps": n, "engine": f"jsbsim {model}", "trim": trim})


def _excitation(fdm, exc, held, gains):
    """Apply an excitation (axis, value [rad or throttle fraction]) on top of the command held at its
    start, with the axis' loop frozen; restore the loop when it ends. Returns the new held state."""
    axis_cmd = {"elevator": "fcs/elevator-cmd-norm", "aileron": "fcs/aileron-cmd-norm",
                "rudder": "fcs/rudder-cmd-norm", "throttle": "fcs/throttle-cmd-norm"}
    loop = {"elevator": "ap/altitude_hold", "aileron": "ap/heading_hold"}
    if exc is None:
        if held is not None:  # the input ended: its command back to where it was, the loop on again
            axis, value = held
            if axis == "throttle":
                _set_throttle(fdm, value)
            else:
                fdm[axis_cmd[axis]] = value
            if axis in loop:
                fdm[loop[axis]] = 1
        return None
    axis, value = exc
    if held is not None and held[0] != axis:  # back to back: the previous input's axis restored first
        held = _excitation(fdm, None, held, gains)
    if held is None:
        if axis in loop:
            fdm[loop[axis]] = 0
        held = (axis, float(fdm[axis_cmd[axis]]))
    # JSBSim's positive aileron command rolls right, the project's positive aileron rolls left
    sign = -1.0 if axis == "aileron" else 1.0
    scale = 1.0 if axis == "throttle" else gains[axis]
    v = float(np.clip(held[1] + sign * scale * value, -1.0 if axis != "throttle" else 0.0, 1.0))
    if axis == "throttle":
        _set_throttle(fdm, v)
    else:
        fdm[axis_cmd[axis]] = v
    return held


_GAINS: dict = {}


def surface_gains(model: str, scenario: Scenario) -> dict[str, float]:
    """JSBSim normalised command per radian of surface position, per axis, for this model: measured on a
    separate trimmed instance by nudging each command by +-GAIN_PROBE and reading the surface after 1 s
    about its trim (the mean of both signs: c172p's aileron differs up and down). Cached per model."""
    if model in _GAINS:
        return _GAINS[model]
    ini = scenario.initial
    out = {}
    for axis, cmd in (("elevator", "fcs/elevator-cmd-norm"), ("aileron", "fcs/aileron-cmd-norm"),
                      ("rudder", "fcs/rudder-cmd-norm")):
        moved = []
        for sign in (1.0, -1.0):
            fdm = _fdm(model, 0.01)
            fdm["ic/h-sl-ft"], fdm["ic/vt-fps"] = ini.alt / FT, ini.tas / FT
            fdm.run_ic()
            fdm["propulsion/set-running"] = -1
            fdm.run()
            try:  # about the trimmed commands: the scales are not linear over the whole range
                fdm.do_trim(1)
            except Exception:  # noqa: BLE001 - the untrimmed gain then
                pass
            pos = lambda: (0.5 * (fdm["fcs/right-aileron-pos-rad"] - fdm["fcs/left-aileron-pos-rad"])  # noqa: E731
                           if axis == "aileron" else fdm[cmd.replace("cmd-norm", "pos-rad")])
            p0, c0 = pos(), fdm[cmd]
            fdm[cmd] = c0 + sign * GAIN_PROBE
            for _ in range(100):
                fdm.run()
            moved.append(abs(pos() - p0))
        out[axis] = GAIN_PROBE / max(float(np.mean(moved)), 1e-6)
    _GAINS[model] = out
    return out


def _has(fdm, prop: str) -> bool:
    try:
        fdm[prop]
        return True
    except KeyError:
        return False


class _OurAutopilot:
    """dynamics.autopilot.Autopilot flying a JSBSim model without an autopilot of its own (c172p): its
    trim feed-forward is JSBSim's trim, its surface commands [rad] become JSBSim's normalised commands
    about the trimmed ones (surface_gains; aileron sign flipped), its throttle goes to every engine."""

    def __init__(self, fdm, aircraft, scenario, gains):

        right, left = fdm["fcs/right-aileron-pos-rad"], fdm["fcs/left-aileron-pos-rad"]
        self.pos0 = (fdm["fcs/elevator-pos-rad"], 0.5 * (right - left), fdm["fcs/rudder-pos-rad"])
        self.cmd0 = (fdm["fcs/elevator-cmd-norm"], fdm["fcs/aileron-cmd-norm"], fdm["fcs/rudder-cmd-norm"])
        trim = SimpleNamespace(theta=fdm["attitude/theta-rad"], elevator=self.pos0[0], aileron=self.pos0[1],
                               rudder=self.pos0[2], throttle=fdm["fcs/throttle-cmd-norm"],
                               condition=SimpleNamespace(tas=scenario.initial.tas))
        self.ap = Autopilot(aircraft, trim, scenario.autopilot, heading=scenario.initial.heading,
                            alt=scenario.initial.alt)
        self.gains = gains

    def step(self, fdm, dt, targets, bank, exc):
        if targets is not None:
            self.ap.set_targets(targets)
        de, da, dr, thr = self.ap.command(
            dt, fdm["attitude/phi-rad"], fdm["attitude/theta-rad"], fdm["attitude/psi-rad"],
            fdm["velocities/p-rad_sec"], fdm["velocities/q-rad_sec"], fdm["velocities/r-rad_sec"],
            fdm["position/h-sl-ft"] * FT, -fdm["velocities/v-down-fps"] * FT, fdm["velocities/vtrue-fps"] * FT,
            fdm["aero/beta-rad"], fdm["atmosphere/rho-slugs_ft3"] * SLUG / FT ** 3, bank, exc)
        k = self.gains
        fdm["fcs/elevator-cmd-norm"] = float(np.clip(self.cmd0[0] + k["elevator"] * (de - self.pos0[0]), -1, 1))
        fdm["fcs/aileron-cmd-norm"] = float(np.clip(self.cmd0[1] - k["aileron"] * (da - self.pos0[1]), -1, 1))
        fdm["fcs/rudder-cmd-norm"] = float(np.clip(self.cmd0[2] + k["rudder"] * (dr - self.pos0[2]), -1, 1))
        _set_throttle(fdm, float(np.clip(thr, 0.0, 1.0)))


def _engines(fdm) -> int:
    """How many engines the model has (JSBSim indexes engine properties from 0)."""
    n = 0
    while True:
        try:
            fdm[f"propulsion/engine[{n}]/thrust-lbs"]
        except KeyError:
            return max(n, 1)
        n += 1


def _set_throttle(fdm, value: float) -> None:
    """Every engine's throttle command (a twin's throttles move together)."""
    for i in range(_engines(fdm)):
        fdm[f"fcs/throttle-cmd-norm[{i}]"] = value


def _row(fdm, t, n_eng=1):
    m = fdm["inertia/weight-lbs"] * LBF / G0
    right, left = fdm["fcs/right-aileron-pos-rad"], fdm["fcs/left-aileron-pos-rad"]
    return (t, fdm["position/lat-geod-deg"], fdm["position/long-gc-deg"], fdm["position/h-sl-ft"] * FT,
            fdm["velocities/v-north-fps"] * FT, fdm["velocities/v-east-fps"] * FT, fdm["velocities/v-down-fps"] * FT,
            fdm["attitude/phi-rad"], fdm["attitude/theta-rad"], fdm["attitude/psi-rad"],
            fdm["velocities/p-rad_sec"], fdm["velocities/q-rad_sec"], fdm["velocities/r-rad_sec"],
            fdm["accelerations/pdot-rad_sec2"], fdm["accelerations/qdot-rad_sec2"], fdm["accelerations/rdot-rad_sec2"],
            fdm["forces/fbx-total-lbs"] * LBF / m, fdm["forces/fby-total-lbs"] * LBF / m,
            fdm["forces/fbz-total-lbs"] * LBF / m,
            fdm["atmosphere/total-wind-north-fps"] * FT, fdm["atmosphere/total-wind-east-fps"] * FT,
            fdm["atmosphere/total-wind-down-fps"] * FT,
            fdm["velocities/vtrue-fps"] * FT, fdm["aero/alpha-rad"], fdm["aero/beta-rad"], fdm["aero/alphadot-rad_sec"],
            fdm["aero/qbar-psf"] * PSF, sum(fdm[f"propulsion/engine[{i}]/thrust-lbs"] for i in range(n_eng)) * LBF,
            fdm["fcs/elevator-pos-rad"], 0.5 * (right - left), fdm["fcs/rudder-pos-rad"],
            fdm["fcs/throttle-pos-norm"], fdm["fcs/flap-pos-rad"],
            fdm["atmosphere/P-psf"] * PSF, fdm["atmosphere/T-R"] * RANKINE,
            fdm["atmosphere/rho-slugs_ft3"] * SLUG / FT ** 3, fdm["velocities/mach"],
            *(fdm[f"propulsion/engine[{i}]/propeller-rpm"] * RPM for i in range(n_eng)))

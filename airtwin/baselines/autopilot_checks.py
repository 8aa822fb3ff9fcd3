"""Baselines: the two open-source autopilots' airspeed checks, rebuilt from their documented logic and
defaults (PX4's airspeed_selector, ArduPilot's AP_Airspeed; docs/baselines.md), to run beside
airtwin's monitor on the same streams. Comparators, not part of airtwin's estimate: neither
autopilot models the aircraft, and neither checks the vanes.

Both judge each Pitot's true airspeed against |v_ground - wind|, with the wind from their own small
filter fed by that same Pitot (so a slow fault drags the wind with it, the weakness their users report):

    PX4-style   wind filter (wind n, e, TAS scale) fusing TAS (noise 1.4 m/s, gate 3 sigma) and a zero-
                sideslip pseudo-measurement (noise 0.3 rad, gate 1 sigma), re-initialised after 5 s of
                rejection; innovation check: integral of max(0, |TAS - |v - w|| - FS_INNOV) dt > FS_INTEG
                for FS_T_STOP s -> invalid; stuck data (raw value unchanged for 2 s) or missing data
                (no sample for 1 s) -> invalid (stuck at once, missing after FS_T_STOP); no re-validation
                (FS_T_START = -1). After the 5 s re-initialisation the wind absorbs a constant error, so the
                integral stops: constant errors below about 7.5 m/s are not caught (peers.md's "7 m/s in
                about 5 s" is the integral rule alone).
    ArduPilot-style   the EKF3 wind (n, e) fusing TAS (noise 1.4 m/s, gate 4 sigma) and a zero-sideslip
                pseudo-measurement (variance 0.03 rad^2 above 5 m/s), one wind fed by the primary sensor (the first
                enabled); every 0.2 s each sensor's test ratio
                |innovation| / sqrt(variance) against WIND_GATE (x 0.7 while disabled): health p <- 0.9 p
                on a bad sample, 0.98 p + 0.02 on a good one; disabled below 0.1, re-enabled above 0.95.

Inputs (AirspeedInputs): each Pitot's latest raw sample as TAS at the navigation solution's times, the
navigation solution's ground velocity and attitude (baselines.ekf.NavEkf: what the autopilot's own EKF gives
it). The load-factor and first-principle checks of PX4 are off by default there and are not built.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from airtwin.dynamics.atmosphere import Atmosphere, pressure_altitude
from airtwin.dynamics.rotations import euler_to_dcm_array
from airtwin.graph.monitor import Event, pitot_sensor_name
from airtwin.sensors.formats.flightlog import FlightLog, FlightLogError
from airtwin.sensors.pitot import mach_from_qc, static_temperature_from_tat, tas_from_qc

# ------------------------------------------------------------------ inputs

@dataclass
class AirspeedInputs:
    """What an autopilot's airspeed check sees, at the navigation solution's times t [s]:
    tas {sensor: TAS [m/s] from the latest raw sample}, since_change / since_sample {sensor: [s]},
    v_ground (n, 3) NED [m/s], R (n, 3, 3) body -> NED."""
    t: np.ndarray
    tas: dict
    since_change: dict
    since_sample: dict
    v_ground: np.ndarray
    R: np.ndarray


def airspeed_inputs(log: FlightLog, nav: dict, recovery: float = 1.0) -> AirspeedInputs:
    """Each Pitot's TAS from its qc, the barometer's static pressure and the TAT probe's temperature
    (ISA at the pressure altitude without one), sampled at nav["t"]; nav: navigation columns (t, vn, ve,
    vd, roll, pitch, yaw)."""
    if "pitot" not in log.streams or "baro" not in log.streams:
        raise FlightLogError(f"{log.folder}: the autopilot checks need pitot.csv and baro.csv")
    t = np.asarray(nav["t"], dtype=float)
    ps = log.streams["pitot"]
    baro = log.streams["baro"]
    p = np.interp(ps["t"], baro["t"], baro["p"])
    tas, since_change, since_sample = {}, {}, {}
    for col in [c for c in ps if c.startswith("qc")]:
        qc = np.maximum(ps[col], 0.0)
        if "tat" in log.streams:
            tat = np.interp(ps["t"], log.streams["tat"]["t"], log.streams["tat"]["tat"])
            T = static_temperature_from_tat(tat, mach_from_qc(qc, p), recovery)
        else:
            T = Atmosphere().arrays(pressure_altitude(p)).T
        v = tas_from_qc(qc, p, T)
        i = np.clip(np.searchsorted(ps["t"], t, side="right") - 1, 0, len(ps["t"]) - 1)
        # time since the raw value last changed (a frozen transducer repeats its value exactly)
        changed = np.concatenate([[True], np.diff(ps[col]) != 0.0])
        last_change = ps["t"][np.maximum.accumulate(np.where(changed, np.arange(len(changed)), 0))]
        name = pitot_sensor_name(col)
        tas[name] = v[i]
        since_change[name] = t - last_change[i]
        since_sample[name] = np.where(ps["t"][i] <= t, t - ps["t"][i], np.inf)
    v_ground = np.column_stack([nav["vn"], nav["ve"], nav["vd"]])
    R = euler_to_dcm_array(np.asarray(nav["roll"]), np.asarray(nav["pitch"]), np.asarray(nav["yaw"]))
    return AirspeedInputs(t, tas, since_change, since_sample, v_ground, R)


# ------------------------------------------------------------------ the autopilots' wind filter

class WindFilter:
    """Wind (n, e) and optionally a TAS scale k (measured TAS = k |v - w|), an EKF fusing TAS and a
    zero-sideslip pseudo-measurement; the autopilots' own small wind estimators."""

    def __init__(self, with_scale: bool, wind_q: float, scale_q: float = 0.0):
        self.n = 3 if with_scale else 2
        self.wind_q, self.scale_q = wind_q, scale_q
        self.reset()

    def reset(self, wind=(0.0, 0.0)):
        self.x = np.array([wind[0], wind[1], 1.0][: self.n])
        self.P = np.diag([25.0, 25.0, 1e-4][: self.n])
        self.rejected_since = None

    def predict(self, dt: float):
        self.P[0, 0] += self.wind_q ** 2 * dt
        self.P[1, 1] += self.wind_q ** 2 * dt
        if self.n == 3:
            self.P[2, 2] += self.scale_q ** 2 * dt

    def tas_innovation(self, tas, v):
        """(innovation [m/s], its variance without the noise, H)."""
        k = self.x[2] if self.n == 3 else 1.0
        rel = np.array([v[0] - self.x[0], v[1] - self.x[1], v[2]])
        speed = math.sqrt(float(rel @ rel))
        H = np.zeros(self.n)
        if speed < 1e-3:
            return 0.0, 0.0, H
        H[0], H[1] = -k * rel[0] / speed, -k * rel[1] / speed
        if self.n == 3:
            H[2] = speed
        return tas - k * speed, float(H @ self.P @ H), H

    def fuse(self, nu, H, var_noise, gate):
        """Fuse one scalar measurement behind a gate [sigma]; True when accepted."""
        S = float(H @ self.P @ H) + var_noise
        if nu * nu > gate * gate * S:
            return False
        K = self.P @ H / S
        self.x = self.x + K * nu
        self.P = self.P - np.outer(K, H @ self.P)
        return True

    def beta_innovation(self, v, R):
        """Zero sideslip: (0 - beta, H); beta = v_b,y / v_b,x of the body air velocity R^T (v - w)."""
        rel = np.array([v[0] - self.x[0], v[1] - self.x[1], v[2]])
        vb = R.T @ rel
        H = np.zeros(self.n)
        if vb[0] < 5.0:
            return None, H
        d = -R.T[:, :2]  # d vb / d w
        H[:2] = (d[1] * vb[0] - vb[1] * d[0]) / vb[0] ** 2
        return -vb[1] / vb[0], H


# ------------------------------------------------------------------ PX4-style validator

@dataclass(frozen=True)
class Px4Params:
    """PX4 airspeed_selector defaults (peers.md)."""
    fs_innov: float = 5.0        # ASPD_FS_INNOV [m/s]
    fs_integ: float = 10.0       # ASPD_FS_INTEG [m]
    fs_t_stop: float = 1.0       # ASPD_FS_T_STOP [s]
    stuck_time: float = 2.0      # raw value unchanged this long: stuck [s]
    missing_time: float = 1.0    # no sample this long: missing [s]
    tas_noise: float = 1.4       # wind filter TAS noise [m/s]
    tas_gate: float = 3.0        # [sigma]
    beta_noise: float = 0.3      # zero-sideslip noise [rad]
    beta_gate: float = 1.0       # [sigma]
    wind_q: float = 0.1          # wind process noise [m/s / sqrt(s)]
    scale_q: float = 1e-4        # TAS-scale process noise [1/sqrt(s)]
    reinit_time: float = 5.0     # continuous TAS rejection this long re-initialises the filter [s]


def px4_validator(inp: AirspeedInputs, sensor: str, prm: Px4Params = Px4Params(), t_start: float = 0.0):
    """Run the PX4-style checks on one Pitot; returns (events, valid (n,) bool, wind (n, 2))."""
    wf = WindFilter(True, prm.wind_q, prm.scale_q)
    t, tas, vg, R = inp.t, inp.tas[sensor], inp.v_ground, inp.R
    valid = np.ones(len(t), dtype=bool)
    wind = np.zeros((len(t), 2))
    events, integ, failing_since, ok = [], 0.0, None, True
    wf.reset((0.0, 0.0))
    for i in range(len(t)):
        dt = float(np.clip(t[i] - t[i - 1], 0.01, 0.2)) if i else 0.1
        wf.predict(dt)
        nu, _, H = wf.tas_innovation(tas[i], vg[i])
        if wf.fuse(nu, H, prm.tas_noise ** 2, prm.tas_gate):
            wf.rejected_since = None
        else:
            wf.rejected_since = t[i] if wf.rejected_since is None else wf.rejected_since
            if t[i] - wf.rejected_since >= prm.reinit_time:
                # re-initialise on what the sensor says now: wind = v_ground - TAS along the heading
                nose = R[i][:2, 0] / max(float(np.linalg.norm(R[i][:2, 0])), 1e-6)
                wf.reset(tuple(vg[i, :2] - tas[i] * nose))
        b, Hb = wf.beta_innovation(vg[i], R[i])
        if b is not None:
            wf.fuse(b, Hb, prm.beta_noise ** 2, prm.beta_gate)
        wind[i] = wf.x[:2]
        if not ok or t[i] < t_start:
            valid[i] = ok
            continue
        # innovation check against the wind after this sample's update (as PX4's)
        e = abs(tas[i] - math.sqrt((vg[i, 0] - wind[i, 0]) ** 2 + (vg[i, 1] - wind[i, 1]) ** 2 + vg[i, 2] ** 2))
        integ = integ + max(0.0, e - prm.fs_innov) * dt if e > prm.fs_innov else 0.0
        if inp.since_change[sensor][i] > prm.stuck_time:
            ok = False
            events.append(Event(float(t[i]), sensor, "failed", "px4_stuck"))
        else:
            # missing data and the innovation check invalidate after FS_T_STOP (only stuck data at once)
            missing = np.isfinite(inp.since_sample[sensor][i]) and inp.since_sample[sensor][i] > prm.missing_time
            if missing or integ > prm.fs_integ:
                failing_since = t[i] if failing_since is None else failing_since
                if t[i] - failing_since >= prm.fs_t_stop - 1e-9:
                    ok = False
                    events.append(Event(float(t[i]), sensor, "failed", "px4_missing" if missing else "px4_innovation"))
            else:
                failing_since = None
        valid[i] = ok
    return events, valid, wind


# ------------------------------------------------------------------ ArduPilot-style health check

@dataclass(frozen=True)
class ArduPilotParams:
    """AP_Airspeed health check and EKF3 airspeed fusion defaults (peers.md)."""
    wind_gate: float = 5.0       # ARSPD_WIND_GATE: test ratio gate [sigma]
    disabled_gate_scale: float = 0.7  # the gate x this while disabled (hysteresis)
    wind_max: float = 0.0        # ARSPD_WIND_MAX [m/s], 0 = off
    period: float = 0.2          # the check runs at most every 200 ms [s]
    p_disable: float = 0.1
    p_enable: float = 0.95
    allow_reenable: bool = True  # ARSPD_OPTIONS bit 1
    tas_noise: float = 1.4       # EKF3 airspeed noise [m/s]
    tas_gate: float = 4.0        # EK3_EAS_I_GATE = 400 [sigma]
    beta_var: float = 0.03       # zero-sideslip pseudo-measurement variance [rad^2]
    # EKF3's wind process noise: sigma dt EK3_WIND_P_NSE per prediction step (0.2 m/s^2 at 100 Hz), i.e.
    # 0.2 sqrt(0.01) m/s/sqrt(s) in level flight (EKF3 raises it with the height rate; not modelled)
    wind_q: float = 0.02         # [m/s / sqrt(s)]


def ardupilot_check(inp: AirspeedInputs, sensors, prm: ArduPilotParams = ArduPilotParams(), t_start: float = 0.0):
    """Run the ArduPilot-style health check on the Pitots `sensors` (a name or a list, the primary first):
    one EKF3-style wind, fed by the primary (the first enabled) sensor, every sensor's test ratio against
    it. Returns (events, healthy {sensor: (n,) bool}, wind (n, 2))."""
    sensors = [sensors] if isinstance(sensors, str) else list(sensors)
    wf = WindFilter(False, prm.wind_q)
    t, vg, R = inp.t, inp.v_ground, inp.R
    healthy = {s: np.ones(len(t), dtype=bool) for s in sensors}
    wind = np.zeros((len(t), 2))
    prob = {s: 1.0 for s in sensors}
    enabled = {s: True for s in sensors}
    events, next_check = [], t[0]
    for i in range(len(t)):
        dt = float(t[i] - t[i - 1]) if i else 0.1
        wf.predict(dt)
        ratios = {}
        for s in sensors:
            nu, var, H = wf.tas_innovation(inp.tas[s][i], vg[i])
            ratios[s] = abs(nu) / math.sqrt(var + prm.tas_noise ** 2)
        primary = next((s for s in sensors if enabled[s]), None)
        if primary is not None:  # EKF3 fuses the primary sensor only, and only while it is enabled
            nu, _, H = wf.tas_innovation(inp.tas[primary][i], vg[i])
            wf.fuse(nu, H, prm.tas_noise ** 2, prm.tas_gate)
        b, Hb = wf.beta_innovation(vg[i], R[i])
        if b is not None:
            wf.fuse(b, Hb, prm.beta_var, 5.0)
        wind[i] = wf.x
        if t[i] >= next_check and t[i] >= t_start:
            next_check = t[i] + prm.period - 1e-9
            for s in sensors:
                gate = prm.wind_gate * (1.0 if enabled[s] else prm.disabled_gate_scale)
                # WIND_MAX compares with the horizontal GPS ground speed
                bad = ratios[s] > gate or (prm.wind_max > 0 and abs(inp.tas[s][i] - np.hypot(vg[i, 0], vg[i, 1]))
                                           > prm.wind_max)
                prob[s] = 0.9 * prob[s] if bad else 0.98 * prob[s] + 0.02
                if enabled[s] and prob[s] < prm.p_disable:
                    enabled[s] = False
                    events.append(Event(float(t[i]), s, "failed", "ardupilot_health"))
                elif not enabled[s] and prm.allow_reenable and prob[s] > prm.p_enable:
                    enabled[s] = True
                    events.append(Event(float(t[i]), s, "readmitted", "ardupilot_health"))
        for s in sensors:
            healthy[s][i] = enabled[s]
    return events, healthy, wind

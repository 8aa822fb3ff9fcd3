"""Baselines: the synthetic airspeeds autopilots and airliners fall back on when the Pitot is lost (issue
6), each from the same log, to set beside airtwin's airspeed through an outage. Comparators only.

    groundspeed minus the last wind   TAS = |v_ground - w(t_loss)|, the wind frozen at the loss
                                      (ArduPilot's and PX4's ASPD_FALLBACK = 1) [m/s]
    pitch table (BUSS style)          alpha = theta - gamma (wings level, gamma from the ground velocity),
                                      TAS = V_trim(alpha) sqrt(n rho_trim / rho), n = -f_z / g: the trim
                                      table's lift curve at the measured load factor and density [m/s]
    thrust table                      TAS where the trim table's throttle at the measured flight-path
                                      angle equals the measured throttle, on the front side of the power
                                      curve (PX4's ASPD_FALLBACK = 2) [m/s]

The tables come from the aircraft model's trims (dynamics.trim) at the flight's mean altitude: give the
twin's aircraft (10-20 % off), not the simulator's, for an honest comparison.
"""
from __future__ import annotations

import numpy as np

from airtwin.dynamics.aircraft import Aircraft
from airtwin.dynamics.atmosphere import Atmosphere, pressure_altitude
from airtwin.dynamics.earth import G0
from airtwin.dynamics.trim import TrimCondition, TrimError, trim
from airtwin.sensors.formats.flightlog import FlightLog, FlightLogError

SMOOTHING = 5.0                             # [s] time constant of the table inputs' low-pass (as BUSS displays)
TAS_GRID = np.arange(32.0, 75.01, 1.0)      # [m/s]
GAMMA_GRID = np.radians([-4.0, -2.0, 0.0, 2.0, 4.0])  # [rad]


def groundspeed_minus_wind(nav: dict, wind: np.ndarray, t_loss: float) -> np.ndarray:
    """|v_ground - w(t_loss)| at nav["t"]: wind (n, 2 or 3) NED [m/s] at the same times, frozen at the
    last sample before t_loss (the vertical wind taken as 0)."""
    t = np.asarray(nav["t"])
    i = max(0, int(np.searchsorted(t, t_loss)) - 1)
    w = np.zeros(3)
    w[:2] = np.asarray(wind)[i, :2]
    v = np.column_stack([nav["vn"], nav["ve"], nav["vd"]])
    return np.linalg.norm(v - w, axis=1)


class TrimTables:
    """Level and climbing trims of an aircraft over TAS_GRID x GAMMA_GRID at one altitude."""

    def __init__(self, aircraft: Aircraft, alt: float):
        self.alt = alt
        self.rho = Atmosphere().at(alt)[0]
        self.alpha = np.full((len(GAMMA_GRID), len(TAS_GRID)), np.nan)
        self.throttle = np.full_like(self.alpha, np.nan)
        for i, g in enumerate(GAMMA_GRID):
            for j, V in enumerate(TAS_GRID):
                try:
                    r = trim(aircraft, TrimCondition(tas=float(V), alt=alt, gamma=float(g)))
                except TrimError:
                    continue
                self.alpha[i, j], self.throttle[i, j] = r.alpha, r.throttle
        level = self.alpha[list(GAMMA_GRID).index(0.0)]
        ok = np.isfinite(level)
        if ok.sum() < 5:
            raise ValueError(f"{aircraft.name}: fewer than 5 level trims at {alt:.0f} m: no airspeed table")
        # alpha falls with speed: the lift curve as V(alpha), alpha increasing
        order = np.argsort(level[ok])
        self.level_alpha, self.level_tas = level[ok][order], TAS_GRID[ok][order]

    def tas_from_alpha(self, alpha, n, rho):
        """V_trim(alpha) sqrt(n rho_trim / rho) [m/s], alpha clamped to the table (a gauge pinned at its
        stop, not a gap)."""
        v = np.interp(alpha, self.level_alpha, self.level_tas)
        return v * np.sqrt(np.maximum(n, 0.1) * self.rho / rho)

    def tas_from_throttle(self, throttle, gamma):
        """The front-side TAS whose trim throttle at gamma (the nearest 2 deg row, gamma clipped to the
        grid's +-4 deg) is the measured one [m/s]; the front side must rise with speed (checked)."""
        out = np.full(len(throttle), np.nan)
        rows = np.clip(np.rint((np.asarray(gamma) - GAMMA_GRID[0]) / (GAMMA_GRID[1] - GAMMA_GRID[0])), 0,
                       len(GAMMA_GRID) - 1).astype(int)
        for r in np.unique(rows):
            thr = self.throttle[r]
            ok = np.isfinite(thr)
            if ok.sum() < 3:
                continue
            v, th = TAS_GRID[ok], thr[ok]
            front = np.arange(len(th)) >= int(np.argmin(th))  # above the minimum-power speed
            v, th = v[front], th[front]
            if np.any(np.diff(th) <= 0):
                raise ValueError(f"the trim table's throttle does not rise with speed at gamma "
                                 f"{np.degrees(GAMMA_GRID[r]):.0f} deg: no thrust airspeed")
            sel = rows == r
            out[sel] = np.interp(np.asarray(throttle)[sel], th, v, left=v[0], right=np.nan)
        return out


def _lowpass(t, x, tau):
    """First-order causal low-pass with time constant tau [s]."""
    y = np.empty(len(x))
    acc = float(x[0])
    for i in range(len(x)):
        dt = float(t[i] - t[i - 1]) if i else 0.0
        a = dt / (tau + dt) if tau > 0 else 1.0
        acc = acc + a * (float(x[i]) - acc) if np.isfinite(x[i]) else acc
        y[i] = acc
    return y


def table_airspeeds(log: FlightLog, nav: dict, aircraft: Aircraft) -> dict[str, np.ndarray]:
    """{"pitch_table": TAS [m/s], "thrust_table": TAS [m/s]} at nav["t"]: attitude and ground velocity
    from the navigation solution, load factor from the IMU, density from the barometer (ISA temperature),
    throttle from controls.csv."""
    for s in ("imu", "baro", "controls"):
        if s not in log.streams:
            raise FlightLogError(f"{log.folder}: the table airspeeds need {s}.csv")
    t = np.asarray(nav["t"])
    v = np.column_stack([nav["vn"], nav["ve"], nav["vd"]])
    gamma = np.arctan2(-v[:, 2], np.hypot(v[:, 0], v[:, 1]))
    alpha = (np.asarray(nav["pitch"]) - gamma) / np.maximum(np.cos(nav["roll"]), 0.3)
    imu = log.streams["imu"]
    n = -np.interp(t, imu["t"], imu["az"]) / G0
    # turbulence moves alpha (vertical gusts in gamma) and the load factor by more than the table can use
    # (moderate: 3 deg, 0.2 g): both low-passed, causally
    alpha, n = _lowpass(t, alpha, SMOOTHING), _lowpass(t, n, SMOOTHING)
    hp = pressure_altitude(np.interp(t, log.streams["baro"]["t"], log.streams["baro"]["p"]))
    rho = Atmosphere().arrays(hp).rho
    tables = TrimTables(aircraft, float(np.median(hp)))
    c = log.streams["controls"]
    throttle = _lowpass(t, np.interp(t, c["t"], c["throttle"]), SMOOTHING)
    gamma = _lowpass(t, gamma, SMOOTHING)
    return {"pitch_table": tables.tas_from_alpha(alpha, n, rho),
            "thrust_table": tables.tas_from_throttle(throttle, gamma) * np.sqrt(tables.rho / rho)}

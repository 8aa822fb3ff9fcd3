"""The fault monitor's innovations at a keyframe, before its measurements enter the graph (graph.monitor
describes the tests that take them). Each air-data sensor is seen by up to two references (channels):

twin: the twin predicts the air-relative velocity from the IMU and the predicted navigation state alone
(graph.monitor.twin_air_velocity), and each Pitot probe and vane is compared with it.

kinematic (no aircraft model): the air velocity is the predicted ground velocity minus a slowly varying
wind, u = R^T (v - w_slow), with covariance (sigma_g^2 + q^2 t_held) I + tau^2 a_b a_b^T: w_slow follows
the smoother's wind through a first-order lag of time constant wind_time while every air-data sensor is
healthy, and is held otherwise (its uncertainty growing at the mean wind's drift q); sigma_g is the gusts'
air velocity it cannot know (kinematic_sigma; the channel's scale adapts to the flight's); a_b = f + R^T g
is the acceleration (body) and tau the GPS latency the log does not state (kinematic_latency): in a turn
the predicted velocity lags the aircraft's by tau a, a sideslip a coordinated turn does not have. A bias
or blockage makes the implied wind jump or drift faster than an air mass does. The Pitots and vanes are
compared with u through the same rows as against the twin (graph.monitor.pitot_innovation,
vane_innovation).

Static port: its pressure altitude against the predicted altitude (GPS and IMU) plus the learned barometer
bias (its kinematic channel).
"""
from __future__ import annotations

import math

import numpy as np

from airtwin.dynamics.atmosphere import R_AIR, pressure_altitude
from airtwin.dynamics.earth import G0
from airtwin.factors.kinematics import cross
from airtwin.factors.twin import TwinModel
from airtwin.graph.config import MonitorConfig
from airtwin.graph.keyframes import Keyframe
from airtwin.graph.monitor import (
    KINEMATIC,
    TWIN,
    pitot_innovation,
    pitot_sensor_name,
    twin_air_velocity,
    vane_innovation,
)
from airtwin.graph.rows import KeyframeRows, count


class SlowWind:
    """The kinematic reference's wind (NED) [m/s]: a first-order lag (time constant tau [s]) of the
    smoother's wind while it may learn, held otherwise; var() its variance per axis [m^2/s^2] beyond the
    gusts': q^2 (t - t_learned) (q [m/s/sqrt(s)])."""

    def __init__(self, tau: float, q: float):
        self.tau, self.q = tau, q
        self.w = None
        self.t_learned = None

    def update(self, t: float, wind, learn: bool) -> None:
        wind = np.asarray(wind, dtype=float)
        if self.w is None:
            self.w, self.t_prev, self.t_learned = wind.copy(), t, t
            return
        if learn:
            a = min(1.0, max(t - self.t_prev, 0.0) / self.tau)
            self.w += a * (wind - self.w)
            self.t_learned = t
        self.t_prev = t

    def var(self, t: float) -> float:
        return self.q * self.q * max(t - self.t_learned, 0.0)


class Innovations:
    """Innovations {sensor: {channel: (nu, S)}} of a keyframe's air-data sensors and static port; counters:
    the run's counters (shared): keyframes with air data the twin could not judge, by reason; latency: the
    GPS latency the kinematic reference cannot know [s] (0 where the log states the receiver's delay, which
    the keyframes compensate)."""

    def __init__(self, rows: KeyframeRows, twin: TwinModel, alt0: float, mcfg: MonitorConfig, counters: dict,
                 latency: float = 0.0):
        self.rows, self.twin, self.alt0, self.mcfg, self.counters = rows, twin, alt0, mcfg, counters
        self.latency = latency
        self.wind = SlowWind(mcfg.wind_time, mcfg.wind_drift)

    def air_data(self, kf: Keyframe, R, v, wind, bias, corr, speed_hint: float, corr_cov=None,
                 learn_wind: bool = True) -> dict:
        """Each air-data sensor's innovations from the predicted state (R, v, wind, IMU bias, twin
        corrections corr with covariance corr_cov) and the keyframe's IMU: against the twin (with
        use_twin) and the kinematic reference (MonitorConfig.kinematic; learn_wind: every air-data sensor is
        healthy, the reference's wind may follow the smoother's)."""
        out: dict[str, dict] = {}
        if self.mcfg.kinematic:
            self.wind.update(kf.t, wind, learn_wind)
        if not (kf.pitot or kf.alpha is not None):
            return out
        if not speed_hint >= self.rows.cfg.min_airspeed or kf.p is None:
            self._untested("below min_airspeed" if kf.p is not None else "no static pressure")
            return out
        T = self.rows.temperature(kf, speed_hint, count_isa=False)
        if T is None:
            self._untested("no temperature")
            return out
        if self.mcfg.kinematic:
            u = R.T @ (np.asarray(v) - self.wind.w)
            P = np.eye(3) * (self.mcfg.kinematic_sigma ** 2 + self.wind.var(kf.t))
            if self.latency > 0 and kf.f_imu is not None:
                d = self.latency * (np.asarray(kf.f_imu) - bias.accelerometer() + R.T @ np.array([0.0, 0.0, G0]))
                P = P + np.outer(d, d)   # in the body frame: R^T (tau a) = tau (f + R^T g)
            self._compare(kf, u, P, T, KINEMATIC, out)
        if self.rows.cfg.use_twin:
            why = ("no controls" if kf.controls is None
                   else "no propeller speed" if self.rows.needs_prop_speed and kf.prop_speed is None else None)
            if why is not None:
                self._untested(why, channel=TWIN)
                return out
            s = self.rows.imu_sample(kf, kf.f_imu - bias.accelerometer(), kf.p / (R_AIR * T))
            res = twin_air_velocity(self.twin, R.T @ (v - wind), s, corr, self.rows.cfg.twin_force_sigma,
                                    self.rows.cfg.twin_moment_sigma, corr_cov=corr_cov)
            if res is None:
                count(self.counters, "monitor_no_prediction")
                return out
            self._compare(kf, res[0], res[1], T, TWIN, out)
        return out

    def _compare(self, kf: Keyframe, u, P, T: float, channel: str, out: dict) -> None:
        """Each Pitot and vane of kf against the air velocity u (body) [m/s] with covariance P."""
        inst, omega = self.rows.inst, np.asarray(kf.omega)
        if not math.isfinite(float(np.linalg.norm(u))):
            return
        if kf.pitot:
            wr, sig = cross(omega, inst.arm["pitot"]), self.rows.pitot_sigma(kf)
            for col, qc in kf.pitot.items():
                out.setdefault(pitot_sensor_name(col), {})[channel] = pitot_innovation(u, P, qc, kf.p, T, wr, sig)
        if kf.alpha is not None:
            wr, sig = cross(omega, inst.arm["vanes"]), self.rows.vane_sigma(kf)
            out.setdefault("alpha_vane", {})[channel] = vane_innovation(u, P, kf.alpha, inst.upwash, wr, sig, "alpha")
            out.setdefault("beta_vane", {})[channel] = vane_innovation(u, P, kf.beta, inst.sidewash, wr, sig, "beta")

    def _untested(self, why: str, channel: str | None = None) -> None:
        """Air data a channel could not judge at this keyframe: counted, by reason (the twin's own reasons
        count only with no kinematic channel to judge them)."""
        if channel == TWIN and self.mcfg.kinematic:
            key = "monitor_twin_untested_reasons"
        else:
            count(self.counters, "monitor_untested_keyframes")
            key = "monitor_untested_reasons"
        reasons = self.counters.setdefault(key, {})
        reasons[why] = reasons.get(why, 0) + 1

    def static(self, kf: Keyframe, pd_pred: float, z_bias: float, R, cov=None) -> dict | None:
        """The static port's innovation {kinematic: (nu, S)}: its pressure altitude against the predicted
        altitude (predicted down position pd_pred [m]) plus the barometer bias z_bias [m];
        S = sigma_baro^2 / n + var(predicted down position) + floor^2 [m^2] (cov: the last joint covariance
        of pose, velocity, wind; None: 1 m^2)."""
        if kf.p is None:
            return None
        try:
            nu = float(pressure_altitude(kf.p)) - (self.alt0 - pd_pred) - z_bias
        except ValueError:  # a pressure outside the ISA range: no test at this keyframe (counted)
            count(self.counters, "monitor_static_out_of_range")
            return None
        var_pos = 1.0
        if cov is not None:  # X's position block, body tangent -> NED down
            var_pos = float((R @ cov[3:6, 3:6] @ R.T)[2, 2])
        return {KINEMATIC: (nu, self.rows.cfg.baro_sigma ** 2 / max(kf.n_baro, 1) + var_pos
                            + self.mcfg.static_sigma_floor ** 2)}

"""The fault monitor's innovations at a keyframe, before its measurements enter the graph (graph.monitor
describes the tests that take them).

Air data: the twin predicts the air-relative velocity from the IMU and the predicted navigation state
alone (graph.monitor.twin_air_velocity), and each Pitot probe and vane is compared with it. Static port:
its pressure altitude against the predicted altitude (GPS and IMU) plus the learned barometer bias.
"""
from __future__ import annotations

import numpy as np

from airtwin.dynamics.atmosphere import R_AIR, pressure_altitude
from airtwin.factors.kinematics import cross
from airtwin.factors.twin import TwinModel
from airtwin.graph.config import MonitorConfig
from airtwin.graph.keyframes import Keyframe
from airtwin.graph.monitor import pitot_innovation, pitot_sensor_name, twin_air_velocity, vane_innovation
from airtwin.graph.rows import KeyframeRows, count


class Innovations:
    """Innovations {sensor: (nu, S)} of a keyframe's air-data sensors and static port; counters: the
    run's counters (shared): keyframes with air data the twin could not judge, by reason."""

    def __init__(self, rows: KeyframeRows, twin: TwinModel, alt0: float, mcfg: MonitorConfig, counters: dict):
        self.rows, self.twin, self.alt0, self.mcfg, self.counters = rows, twin, alt0, mcfg, counters

    def air_data(self, kf: Keyframe, R, v, wind, bias, corr, speed_hint: float, corr_cov=None) -> dict:
        """Each air-data sensor's innovation against the twin's air velocity from the predicted state (R, v,
        wind, IMU bias, twin corrections corr with covariance corr_cov) and the keyframe's IMU."""
        cfg, inst, out = self.rows.cfg, self.rows.inst, {}
        has_air = bool(kf.pitot) or kf.alpha is not None
        why = ("below min_airspeed" if not speed_hint >= cfg.min_airspeed else "no controls" if kf.controls is None
               else "no propeller speed" if self.rows.needs_prop_speed and kf.prop_speed is None
               else "no static pressure" if kf.p is None else None)
        T = self.rows.temperature(kf, speed_hint, count_isa=False) if why is None else None
        if why is None and T is None:
            why = "no temperature"
        if why is not None:
            if has_air:  # air data the monitor could not judge at this keyframe: counted, by reason
                count(self.counters, "monitor_untested_keyframes")
                reasons = self.counters.setdefault("monitor_untested_reasons", {})
                reasons[why] = reasons.get(why, 0) + 1
            return out
        omega = np.asarray(kf.omega)
        s = self.rows.imu_sample(kf, kf.f_imu - bias.accelerometer(), kf.p / (R_AIR * T))
        res = twin_air_velocity(self.twin, R.T @ (v - wind), s, corr, cfg.twin_force_sigma, cfg.twin_moment_sigma,
                                corr_cov=corr_cov)
        if res is None:
            count(self.counters, "monitor_no_prediction")
            return out
        u, P = res
        if kf.pitot:
            wr, sig = cross(omega, inst.arm["pitot"]), self.rows.pitot_sigma(kf)
            for col, qc in kf.pitot.items():
                out[pitot_sensor_name(col)] = pitot_innovation(u, P, qc, kf.p, T, wr, sig)
        if kf.alpha is not None:
            wr, sig = cross(omega, inst.arm["vanes"]), self.rows.vane_sigma(kf)
            out["alpha_vane"] = vane_innovation(u, P, kf.alpha, inst.upwash, wr, sig, "alpha")
            out["beta_vane"] = vane_innovation(u, P, kf.beta, inst.sidewash, wr, sig, "beta")
        return out

    def static(self, kf: Keyframe, pd_pred: float, z_bias: float, R, cov=None) -> tuple[float, float] | None:
        """The static port's innovation: its pressure altitude against the predicted altitude (predicted
        down position pd_pred [m]) plus the barometer bias z_bias [m];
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
        return nu, self.rows.cfg.baro_sigma ** 2 / max(kf.n_baro, 1) + var_pos + self.mcfg.static_sigma_floor ** 2

"""Which measurement rows a keyframe gets, and their sigmas: the Pitot probes, vanes and the twin's force
and moment (the air-data rows), the GPS position, magnetometer and barometer (factors.keyframe's rows),
and the GPS velocity.

A keyframe's air data are window means, its states instants: in turbulence they differ by more than the
averaged noise, so each Pitot and vane row's sigma is sqrt(sigma^2 / n + floor^2) (EstimatorConfig); the
magnetometer's and barometer's are sigma / sqrt(n). A keyframe slower than min_airspeed (on the ground, at
rest, or a state gone wrong) gets no air-data rows (counted). The static temperature comes from the TAT
probe, else from the ISA at the pressure altitude (counted). A static port held out is replaced, for the
Pitot and the twin, by the ISA pressure at the predicted pressure altitude (static_substitute).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from airtwin.dynamics.atmosphere import R_AIR, Atmosphere, pressure_altitude
from airtwin.errors import FlightLogError
from airtwin.factors.keyframe import BaroRow, GpsRow, MagRow, PitotRow, Row, TwinRow, VaneRow
from airtwin.factors.kinematics import cross
from airtwin.factors.twin import ImuSample
from airtwin.graph.config import EstimatorConfig
from airtwin.graph.keyframes import Keyframe, static_temperature
from airtwin.graph.monitor import pitot_sensor_name

SENSOR_PLACES = ("imu", "gps", "pitot", "vanes")


@dataclass(frozen=True)
class Installation:
    """Where the instruments sit and how the air-data probes read (meta.toml's sensors table): lever arms
    [m] (body FRD, from the CG) of the IMU, GPS antenna, Pitot and vanes; the vanes' upwash and sidewash
    gains [-] (alpha_vane = (1 + upwash) alpha); the TAT probe's recovery factor [-]. A log without the
    table (a converted log) has the instruments at the CG, ideal."""

    arm: dict
    upwash: float = 0.0
    sidewash: float = 0.0
    recovery: float = 1.0

    @classmethod
    def from_meta(cls, meta: dict, folder: str | Path = "") -> "Installation":
        sens = meta.get("sensors", {})
        arms = sens.get("lever_arms", {}) if isinstance(sens, dict) else {}
        try:
            arm = {k: np.asarray(arms.get(k, (0.0, 0.0, 0.0)), dtype=float).reshape(3) for k in SENSOR_PLACES}
        except (TypeError, ValueError, AttributeError):
            raise FlightLogError(f"{folder}/meta.toml: sensors.lever_arms must hold three numbers [m] per "
                                 "sensor") from None
        try:
            return cls(arm, float(sens["config"]["vanes"]["upwash"]), float(sens["config"]["vanes"]["sidewash"]),
                       float(sens["config"]["tat"]["recovery"]))
        except (KeyError, TypeError, ValueError):
            return cls(arm)


def count(counters: dict, key: str) -> None:
    counters[key] = counters.get(key, 0) + 1


class KeyframeRows:
    """The rows of one keyframe under the estimator's settings; alt0: the NED origin's altitude [m];
    counters: the run's counters (shared)."""

    def __init__(self, cfg: EstimatorConfig, installation: Installation, needs_prop_speed: bool, alt0: float,
                 counters: dict):
        self.cfg, self.inst, self.needs_prop_speed, self.alt0 = cfg, installation, needs_prop_speed, alt0
        self.counters = counters
        self._isa = Atmosphere()

    def temperature(self, kf: Keyframe, speed_hint: float, count_isa: bool = True) -> float | None:
        """Static air temperature [K]: from the TAT probe (Mach from speed_hint [m/s]), else ISA at the
        pressure altitude (counted), else None (no static pressure either)."""
        T = static_temperature(kf, self.inst.recovery, speed_hint)
        if T is None and kf.p is not None:
            T = self._isa.at(float(pressure_altitude(kf.p)))[2]
            if count_isa:
                count(self.counters, "keyframes_isa_temperature")
        return T

    def pitot_sigma(self, kf: Keyframe) -> float:
        """[Pa]"""
        return math.hypot(self.cfg.pitot_sigma / math.sqrt(kf.n_pitot), self.cfg.pitot_sigma_floor)

    def vane_sigma(self, kf: Keyframe) -> float:
        """[rad]"""
        return math.hypot(self.cfg.vane_sigma / math.sqrt(kf.n_vanes), self.cfg.vane_sigma_floor)

    def imu_sample(self, kf: Keyframe, f_imu, rho: float) -> ImuSample:
        """The twin's inputs at kf: specific force f_imu [m/s^2], the gyro and its slope, controls, air
        density rho [kg/m^3], the IMU lever arm and the propellers' speeds."""
        return ImuSample(tuple(f_imu), tuple(kf.omega), tuple(kf.omega_dot), kf.controls, rho,
                         tuple(self.inst.arm["imu"]), prop_speed=kf.prop_speed or ())

    def air_rows(self, kf: Keyframe, speed_hint: float, fused: Callable[[str], bool],
                 inflation: Callable[[str], float] | None = None, twin_inflation=1.0,
                 twin_floor: np.ndarray | None = None) -> list[Row]:
        """The Pitot, vane and twin rows of kf (fused(sensor): is that sensor's data used now? inflation
        (sensor): its rows' sigma multiple, the fault monitor's covariance modulation; twin_inflation: the
        twin rows' sigma multiple, a twin the monitor found degraded: one for all six, or per row (force X, Y,
        Z, moment L, M, N)); twin_floor: the least 1-sigma of the twin's six rows, its model error where it
        carries the air data alone (None: the configured sigmas)."""
        cfg, arm, rows = self.cfg, self.inst.arm, []
        inflate = inflation or (lambda sensor: 1.0)
        if not speed_hint >= cfg.min_airspeed:
            count(self.counters, "keyframes_below_min_airspeed")
            return rows
        T = self.temperature(kf, speed_hint)
        p = kf.p
        omega = kf.omega  # the gyro bias enters at second order through the lever arms; ignored
        if cfg.use_pitot and kf.pitot and p is not None and T is not None:
            wr = cross(omega, arm["pitot"])
            for col, qc in kf.pitot.items():
                name = pitot_sensor_name(col)
                if fused(name):
                    rows.append(PitotRow(qc, p, T, wr, self.pitot_sigma(kf) * inflate(name)))
        if cfg.use_vanes and kf.alpha is not None:
            s, wr = self.vane_sigma(kf), cross(omega, arm["vanes"])
            if fused("alpha_vane"):
                rows.append(VaneRow(kf.alpha, "alpha", 1.0 + self.inst.upwash, wr, s * inflate("alpha_vane")))
            if fused("beta_vane"):
                rows.append(VaneRow(kf.beta, "beta", 1.0 + self.inst.sidewash, wr, s * inflate("beta_vane")))
        if (cfg.use_twin and kf.controls is not None and p is not None and T is not None
                and not (self.needs_prop_speed and kf.prop_speed is None)):
            k = (twin_inflation,) * 6 if np.isscalar(twin_inflation) else tuple(twin_inflation)
            sig = np.array(cfg.twin_force_sigma + cfg.twin_moment_sigma) * np.asarray(k)
            if twin_floor is not None:
                sig = np.maximum(sig, twin_floor)
            rows.append(TwinRow(self.imu_sample(kf, kf.f_imu, p / (R_AIR * T)), tuple(sig[:3].tolist()),
                                tuple(sig[3:].tolist()) if cfg.use_moment else None))
        return rows

    def navigation_rows(self, kf: Keyframe, static_fused: bool) -> list[Row]:
        """The GPS position, magnetometer and (static_fused) barometer rows of kf."""
        cfg, rows = self.cfg, []
        if kf.gps is not None:
            rows.append(GpsRow(kf.gps["ned"], self.inst.arm["gps"], cfg.gps_pos_sigma))
        if kf.mag is not None:
            rows.append(MagRow(kf.mag, (cfg.mag_sigma / math.sqrt(kf.n_mag),) * 3))
        if kf.p is not None and static_fused:
            rows.append(BaroRow(float(pressure_altitude(kf.p)), cfg.baro_sigma / math.sqrt(kf.n_baro)))
        return rows

    def gps_velocity(self, kf: Keyframe, R_pred: np.ndarray) -> np.ndarray:
        """The CG's velocity NED [m/s] from the fix: the antenna moves by R (omega x r) besides the CG
        (R_pred: the predicted attitude)."""
        return kf.gps["vel"] - R_pred @ np.cross(kf.omega, self.inst.arm["gps"])

    def static_substitute(self, kf: Keyframe, pd_pred: float, z_bias: float) -> Keyframe:
        """A static port held out: the keyframe with the ISA pressure at the predicted pressure altitude
        instead (the predicted down position pd_pred [m] from GPS and IMU, plus the learned barometer bias
        z_bias [m]), for the Pitot and the twin; or with no pressure (counted)."""
        h_p = self.alt0 - pd_pred + z_bias
        try:
            p = float(self._isa.at(h_p)[1])
            count(self.counters, "keyframes_static_substituted")
            return dataclasses.replace(kf, p=p)
        except ValueError:  # a predicted altitude outside the ISA table: no pressure, no air-data rows
            count(self.counters, "keyframes_static_unavailable")
            return dataclasses.replace(kf, p=None)

"""The airtwin estimator: an iSAM2 fixed-lag smoother (online) or a whole-log smoother (batch) over
IMU preintegration, GPS, magnetometer, barometer, Pitot and vanes, and the digital-twin factors.

States per keyframe k (keys from gtsam.symbol_shorthand): X(k) Pose3 (NED, body FRD), V(k) ground
velocity NED [m/s], B(k) IMU bias [acc, gyro], W(k) wind NED [m/s], Z(k) the two height biases [m]:
the barometer's (pressure altitude - altitude) and the GPS's (GPS height - height; GPS heights drift by
metres over minutes while a barometer drifts by decimetres, so the barometer carries the altitude and
the GPS only its datum, as ArduPilot's EKF3 and PX4's EKF2 do), M(k)
magnetometer hard-iron bias, body, as a fraction of the field strength (so that iSAM2's relinearisation
threshold means the same for it as for the other states; reported in nT), C(k) the twin's coefficient
corrections (factors.twin.CORRECTIONS: intercepts and main slopes of the six coefficients and the thrust,
in units of the twin's stated uncertainty, prior N(0, I)), a slow random walk learned while the air data
are healthy and held through an outage (a twin 10-20 % off is biased, and by how much depends on the
flight condition: a correction of its coefficients carries over to other speeds, angles and controls).

Factors per keyframe: CombinedImuFactor (k-1 -> k); random walks of wind, the height biases, hard iron and
the twin's correction; a velocity prior (lever-arm corrected) at GPS fixes; and one stacked factor
(one Python callback per keyframe: the cost lever of GTSAM's CustomFactor) with the Pitot probes, the
vanes, the twin's force and moment residuals, the GPS position (lever arm, height bias), the NED barometer and the magnetometer
against the World Magnetic Model, each row with its own sigma, the Pitot and vane rows behind a robust
kernel. Keyframes slower than min_airspeed get no air-data or twin rows (counted).

Online mode reports each keyframe's estimate right after the update that added it, so what it reports
for time t uses only data up to t. Batch mode refines the whole log by Gauss-Newton from Python,
starting from the online pass.
"""
from __future__ import annotations

import dataclasses
import logging
import math
import time
from dataclasses import dataclass, field

import gtsam
import numpy as np
from gtsam.symbol_shorthand import B, C, M, V, W, X, Z

from airtwin.dynamics.aircraft import Aircraft
from airtwin.dynamics.atmosphere import R_AIR
from airtwin.dynamics.earth import G0
from airtwin.dynamics.rotations import triad
from airtwin.factors.air_data import (PitotMeasurement, VaneMeasurement, air_velocity, airspeed_angles, cross,
                              impact_pressure_and_slope, skew)
from airtwin.factors.custom import checked_factor
from airtwin.dynamics.atmosphere import pressure_altitude
from airtwin.factors.navigation import baro_error, gps_error, mag_error
from airtwin.factors.twin import ImuSample, TwinModel
from airtwin.sensors.formats.flightlog import OUTPUT_UNITS, FlightLog, FlightLogError

from airtwin.graph import EstimatorError
from airtwin.graph.keyframes import Keyframe, build_keyframes, imu_period, reference_field, start_fix, static_temperature
from airtwin.graph.marginals import chain_marginals
from airtwin.graph.monitor import Monitor, pitot_innovation, pitot_sensor_name, twin_air_velocity, vane_innovation

log = logging.getLogger("airtwin.graph")


def check_prop_speeds(flight_log: FlightLog, aircraft: Aircraft) -> None:
    """The engine stream against an aircraft whose thrust comes from the propellers' speeds: there is one,
    with one speed column per engine, and speeds a propeller can turn (tip below Mach 1.2: rpm written as
    rad/s is 9.5 times that). FlightLogError if not."""
    from airtwin.sensors.tachometer import engine_columns

    prop = aircraft.propulsion
    if "engine" not in flight_log.streams:
        raise FlightLogError(f"{flight_log.folder}: the aircraft {aircraft.name!r} takes its thrust from the "
                             "propellers' measured speeds (propulsion kind 'propeller'), and the log has no "
                             "engine.csv (a flight-log format before 1.2, or a logger without a tachometer): "
                             "give an aircraft file with a 'power' or 'thrust' propulsion (for JSBSim's "
                             "models: --aircraft jsbsim-<model>-power), or run without the twin")
    eng = flight_log.streams["engine"]
    cols = engine_columns(eng)
    if len(cols) != prop.engines:
        raise FlightLogError(f"{flight_log.folder}/engine.csv: {len(cols)} propeller speed column(s), the aircraft "
                             f"has {prop.engines} engine(s) (propulsion.engines)")
    limit = 1.2 * 340.3 / (0.5 * prop.diameter)  # [rad/s]
    for c in cols:
        top = float(np.max(eng[c])) if len(eng[c]) else 0.0
        if top > limit:
            raise FlightLogError(f"{flight_log.folder}/engine.csv: column {c}: {top:g} rad/s puts the tip of a "
                                 f"{prop.diameter:g} m propeller beyond Mach 1.2 (wrong unit? this column is in "
                                 "rad/s: rpm x 2 pi / 60)")


@dataclass(frozen=True)
class EstimatorConfig:
    """Estimator settings; sigmas are 1-sigma, per sample for averaged sensors. SI units, rad."""

    mode: str = "online"                 # online | batch
    keyframe_rate: float = 10.0          # [Hz]
    lag: float = 5.0                     # fixed-lag window [s]
    use_pitot: bool = True
    use_vanes: bool = True
    use_twin: bool = True
    use_moment: bool = True
    pitot_sigma: float = 15.0            # [Pa] per sample
    vane_sigma: float = 0.004            # [rad] per sample
    # a keyframe's air data are window means, the states are instants: in turbulence they differ by
    # more than the averaged noise, so each keyframe's sigma is sqrt(sigma^2 / n + floor^2)
    # (moderate turbulence: instant minus 0.1 s mean is 0.11 m/s of TAS (7 Pa), 0.15 deg of alpha and beta;
    # the vanes' floor is held higher: their error and the twin's rows share that cause, see below)
    pitot_sigma_floor: float = 8.0       # [Pa]
    vane_sigma_floor: float = 0.0035     # [rad]
    robust_kernel: str = "huber"         # on the Pitot and vane rows
    robust_k: float = 1.345              # kernel threshold [sigmas]
    # the twin's residual per keyframe with its coefficients corrected: with the simulator's own aircraft
    # at the true states, the instant's IMU sample leaves 0.006 / 0.016 / 0.10 m/s^2 (sensor lag and noise)
    # and, through the rate's slope, 0.038 / 0.018 / 0.013 rad/s^2; the terms the twin does not correct add
    # to that. The sigmas sit 2-3 times above those residuals because the rows' errors are correlated (the
    # same gust moves the side force, both lateral moments and the sideslip vane within a keyframe): at the
    # residuals' own values the fused beta sigma came out half the true error (72 % inside 2 sigma), at
    # these 94 %, with the same accuracy (survey-20min, benchmarks/estimator.py)
    twin_force_sigma: tuple[float, float, float] = (0.03, 0.03, 0.2)    # [m/s^2]
    twin_moment_sigma: tuple[float, float, float] = (0.1, 0.06, 0.04)   # [rad/s^2]
    twin_uncertainty: float = 0.2        # the twin's coefficients' relative 1-sigma (prior of the corrections)
    twin_correction_rw: float = 0.003    # corrections' random walk [1/sqrt(s)], in units of twin_uncertainty
    twin_correction_hold: float = 0.3    # random-walk scale at keyframes without air data (held)
    gps_pos_sigma: tuple[float, float, float] = (1.5, 1.5, 3.0)      # [m]
    gps_vel_sigma: tuple[float, float, float] = (0.08, 0.08, 0.15)   # [m/s]
    mag_sigma: float = 200.0             # [nT] per sample
    hard_iron_prior: float = 300.0       # [nT] residual after calibration (the hard-iron bias is estimated)
    hard_iron_rw: float = 1.0            # [nT/sqrt(s)]
    baro_sigma: float = 0.3              # [m] per sample
    baro_bias_rw: float = 0.01           # [m/sqrt(s)]
    baro_bias_prior: float = 10.0        # [m] pressure altitude - GPS height at the start (QNH, geoid)
    # the GPS height error: a receiver's drifts by metres over tens of minutes (the realistic preset: an
    # integrated random walk, 1-5 m in 20 min). Taken as white noise, the smoother's altitude followed it
    # (0.82 m RMSE over survey-20min, the paper's EKF 0.40; with this state 0.22: benchmarks/baselines.py).
    # Neither GPS nor barometer knows the true height, so GPS height at the start is the altitude's datum
    # (as the EKF's barometer zeroing): the prior is tight. A loose one (2 m) leaves the common shift of
    # altitude and both biases held by priors alone, and iSAM2's Cholesky called that system indeterminate.
    gps_height_bias_prior: float = 0.1   # [m] at the start
    gps_height_bias_rw: float = 0.05     # [m/sqrt(s)]
    # wind random walk [m/s/sqrt(s)]: the wind state carries the turbulence too, so it must follow gusts:
    # moderate Dryden turbulence moves the air mass like a random walk of 1.3-1.5 m/s/sqrt(s) on every
    # scale from 0.01 to 1 s, vertically as much as horizontally. Twice that lets the twin's rows (at the
    # keyframe's instant) set the air velocity of each keyframe rather than the previous keyframe's wind:
    # measured on survey-20min, alpha and beta errors fall by a third and the sigmas come out honest.
    wind_rw_h: float = 3.0
    wind_rw_v: float = 3.0
    wind_prior_sigma: float = 10.0       # [m/s]
    accel_noise: float = 0.01            # [m/s^2] per sample at the IMU rate
    gyro_noise: float = 0.002            # [rad/s] per sample
    accel_bias_rw: float = 2e-4          # [m/s^2/sqrt(s)]
    gyro_bias_rw: float = 2e-5           # [rad/s/sqrt(s)]
    integration_sigma: float = 1e-3      # preintegration's position integration noise [m/sqrt(s)]
    factorization: str = "CHOLESKY"      # iSAM2: CHOLESKY (fast) or QR (more robust)
    relinearize_threshold: float = 0.05  # iSAM2: relinearize a variable when its update exceeds this
    # iSAM2 checks for relinearization every n-th update: each check that fires re-linearises the Python
    # factors of the affected part of the window, the bulk of an update's cost
    relinearize_skip: int = 10
    marginalize_every: float = 0.0       # marginalise old keyframes in blocks of this many seconds (0: each update) [s]
    min_airspeed: float = 15.0           # below it a keyframe gets no air-data or twin rows [m/s]
    batch_iterations: int = 2            # Gauss-Newton iterations at most (batch mode; 2 converge: benchmarks)
    batch_tolerance: float = 1e-3        # stop when an iteration lowers the cost by less than this fraction
    batch_init_lag: float = 0.5          # lag of the batch mode's first pass [s] (its initial values)
    covariance: bool = True              # compute 1-sigma outputs (costs time)
    covariance_every: int = 2            # online: the joint marginal every n-th keyframe, reused in between
    imu_period: float = 0.0              # the IMU period keyframes snap to [s]; 0: the log's median (a live
                                         # run writes the one it used, so that the offline run repeats it)

    def __post_init__(self):
        if self.factorization not in ("CHOLESKY", "QR"):
            raise ValueError(f"factorization must be CHOLESKY or QR, got {self.factorization!r}")
        if self.mode not in ("online", "batch"):
            raise ValueError(f"mode must be online or batch, got {self.mode!r}")
        if not 1.0 <= self.keyframe_rate <= 50.0:
            raise ValueError("keyframe_rate must be within 1..50 Hz")
        if self.lag <= 0:
            raise ValueError("lag must be positive")
        from airtwin.factors.air_data import ROBUST
        if self.robust_kernel != "none" and self.robust_kernel not in ROBUST:
            raise ValueError(f"robust_kernel must be none or one of {', '.join(ROBUST)}, got {self.robust_kernel!r}")
        sigmas = [self.pitot_sigma, self.vane_sigma, self.mag_sigma, self.baro_sigma, self.accel_noise,
                  self.gyro_noise, self.robust_k, self.wind_prior_sigma, self.hard_iron_prior,
                  *self.twin_force_sigma, *self.twin_moment_sigma, *self.gps_pos_sigma, *self.gps_vel_sigma,
                  self.twin_uncertainty, self.integration_sigma, self.baro_bias_prior, self.gps_height_bias_prior]
        if not all(s > 0 for s in sigmas):
            raise ValueError("every sigma, noise and prior must be positive")
        rws = [self.baro_bias_rw, self.gps_height_bias_rw, self.wind_rw_h, self.wind_rw_v, self.accel_bias_rw, self.gyro_bias_rw,
               self.hard_iron_rw, self.twin_correction_rw, self.twin_correction_hold, self.pitot_sigma_floor,
               self.vane_sigma_floor, self.marginalize_every, self.min_airspeed, self.imu_period]
        if self.batch_init_lag <= 0 or self.batch_tolerance < 0:
            raise ValueError("batch_init_lag must be positive and batch_tolerance >= 0")
        if not all(s >= 0 for s in rws) or self.batch_iterations < 0 or self.relinearize_skip < 1 \
                or self.covariance_every < 1:
            raise ValueError("random walks, floors and counts must be >= 0 (relinearize_skip >= 1)")


OUTPUT_COLUMNS = tuple(OUTPUT_UNITS)


class _Rows:
    """The output rows, one float array grown by doubling (a streaming run does not know its length)."""

    def __init__(self, width: int, capacity: int):
        self.data = np.full((max(capacity, 16), width), np.nan)
        self.n = 0

    def set(self, k: int, row) -> None:
        if k >= len(self.data):
            grown = np.full((2 * len(self.data), self.data.shape[1]), np.nan)
            grown[:len(self.data)] = self.data
            self.data = grown
        if row is not None:
            self.data[k] = row
        self.n = max(self.n, k + 1)

    def array(self) -> np.ndarray:
        return self.data[:self.n]


def _first_line(exc: Exception) -> str:
    """The first non-blank line of an exception's message (GTSAM's start with a newline)."""
    return next((ln.strip() for ln in str(exc).splitlines() if ln.strip()), type(exc).__name__)  # estimate.csv: columns and units in sensors.flightlog


@dataclass
class Estimate:
    columns: dict[str, np.ndarray]
    info: dict = field(default_factory=dict)
    monitor: Monitor | None = None       # the fault monitor of the run (events, health), if any


class Estimator:
    def __init__(self, flight_log: FlightLog, aircraft: Aircraft, cfg: EstimatorConfig = EstimatorConfig(),
                 t_end: float | None = None, monitor: Monitor | None = None):
        """monitor: a graph.monitor.Monitor that tests every air-data sensor at each keyframe and switches
        the faulty ones off (online pass; None: every sensor fused unless set_fused says otherwise)."""
        self.log, self.cfg, self.monitor = flight_log, cfg, monitor
        if monitor is not None and (cfg.mode != "online" or not cfg.covariance):
            raise ValueError("the fault monitor needs the online mode with covariances (its predictions carry "
                             "the smoother's marginals)")
        self.twin = TwinModel(aircraft, cfg.twin_uncertainty)
        self.n_corr = self.twin.n_corr
        self._twin_samples: dict[int, ImuSample] = {}  # keyframe -> the twin's inputs (for the outputs)
        self.kfs, self.frame = build_keyframes(flight_log, cfg.keyframe_rate, t_end, cfg.imu_period or None)
        self._needs_prop = aircraft.propulsion.needs_prop_speed
        if cfg.use_twin and self._needs_prop:
            check_prop_speeds(flight_log, aircraft)
        meta = flight_log.meta
        sens = meta.get("sensors", {})
        arms = sens.get("lever_arms", {}) if isinstance(sens, dict) else {}
        try:
            self.arm = {k: np.asarray(arms.get(k, (0.0, 0.0, 0.0)), dtype=float).reshape(3)
                        for k in ("imu", "gps", "pitot", "vanes")}
        except (TypeError, ValueError, AttributeError):
            raise FlightLogError(f"{flight_log.folder}/meta.toml: sensors.lever_arms must hold three numbers "
                                 "[m] per sensor") from None
        try:
            self.upwash = float(sens["config"]["vanes"]["upwash"])
            self.sidewash = float(sens["config"]["vanes"]["sidewash"])
            self.recovery = float(sens["config"]["tat"]["recovery"])
        except (KeyError, TypeError, ValueError):
            self.upwash = self.sidewash = 0.0
            self.recovery = 1.0
        imu = flight_log.stream("imu")
        self.imu_t = imu["t"]
        self.imu_f = np.column_stack([imu["ax"], imu["ay"], imu["az"]])
        self.imu_g = np.column_stack([imu["gx"], imu["gy"], imu["gz"]])
        dt = cfg.imu_period or imu_period(self.imu_t)
        p = gtsam.PreintegrationCombinedParams.MakeSharedD(G0)
        p.setAccelerometerCovariance(np.eye(3) * cfg.accel_noise ** 2 * dt)
        p.setGyroscopeCovariance(np.eye(3) * cfg.gyro_noise ** 2 * dt)
        p.setIntegrationCovariance(np.eye(3) * cfg.integration_sigma ** 2)
        p.setBiasAccCovariance(np.eye(3) * cfg.accel_bias_rw ** 2)
        p.setBiasOmegaCovariance(np.eye(3) * cfg.gyro_bias_rw ** 2)
        self.pim_params = p
        self.mag_scale, self.mag_dir = reference_field(flight_log, self.frame)
        self.counters = {"numerical_failures": 0, "restarts": 0, "keyframes": len(self.kfs)}
        from airtwin.dynamics.atmosphere import Atmosphere
        self._isa = Atmosphere()
        self.fused: dict[str, bool] = {}  # sensor -> fused? (pitot_1.., alpha_vane, beta_vane); default True
        self._held: set[str] = set()      # sensors the monitor holds out now (apart from set_fused)
        self._held_since: float | None = None  # since when the twin's learning is held by the monitor [s]

    def set_fused(self, sensor: str, fused: bool) -> None:
        """Fuse a sensor's measurements from the next keyframe on, or stop (the fault monitor's switch)."""
        self.fused[sensor] = bool(fused)

    def is_fused(self, sensor: str) -> bool:
        return self.fused.get(sensor, True) and sensor not in self._held

    # ------------------------------------------------------------ factors of one keyframe

    def _static_temperature(self, kf: Keyframe, speed_hint: float, count: bool = True):
        """Static air temperature [K]: from the TAT probe, else ISA at the pressure altitude (counted)."""
        T = static_temperature(kf, self.recovery, speed_hint)
        if T is None and kf.p is not None:
            T = self._isa.at(float(pressure_altitude(kf.p)))[2]
            if count:
                self.counters["keyframes_isa_temperature"] = self.counters.get("keyframes_isa_temperature", 0) + 1
        return T

    def _innovations(self, kf: Keyframe, R, v, wind, bias, corr, speed_hint: float) -> dict:
        """Each air-data sensor's innovation {sensor: (nu, S)} at this keyframe against the twin's air
        velocity from the predicted navigation state and the keyframe's IMU (graph.monitor)."""
        cfg, out = self.cfg, {}
        has_air = bool(kf.pitot) or kf.alpha is not None
        why = ("below min_airspeed" if not speed_hint >= cfg.min_airspeed else "no controls" if kf.controls is None
               else "no propeller speed" if self._needs_prop and kf.prop_speed is None
               else "no static pressure" if kf.p is None else None)
        T = self._static_temperature(kf, speed_hint, count=False) if why is None else None
        if why is None and T is None:
            why = "no temperature"
        if why is not None:
            if has_air:  # air data the monitor could not judge at this keyframe: counted, by reason
                key = "monitor_untested_keyframes"
                self.counters[key] = self.counters.get(key, 0) + 1
                self.counters.setdefault("monitor_untested_reasons", {})
                self.counters["monitor_untested_reasons"][why] = self.counters["monitor_untested_reasons"].get(why, 0) + 1
            return out
        omega = np.asarray(kf.omega)
        s = ImuSample(tuple(kf.f_imu - bias.accelerometer()), tuple(omega), tuple(kf.omega_dot), kf.controls,
                      kf.p / (R_AIR * T), tuple(self.arm["imu"]), prop_speed=kf.prop_speed or ())
        mc = self.monitor.cfg
        res = twin_air_velocity(self.twin, R, v, R.T @ (v - wind), s, corr, mc.twin_force_sigma,
                                mc.twin_moment_sigma, corr_cov=self._last_corr_cov)
        if res is None:
            self.counters["monitor_no_prediction"] = self.counters.get("monitor_no_prediction", 0) + 1
            return out
        u, P = res
        if kf.pitot:
            wr = cross(omega, self.arm["pitot"])
            sig = math.hypot(cfg.pitot_sigma / math.sqrt(kf.n_pitot), cfg.pitot_sigma_floor)
            for col, qc in kf.pitot.items():
                out[pitot_sensor_name(col)] = pitot_innovation(u, P, qc, kf.p, T, wr, sig)
        if kf.alpha is not None:
            wr = cross(omega, self.arm["vanes"])
            sig = math.hypot(cfg.vane_sigma / math.sqrt(kf.n_vanes), cfg.vane_sigma_floor)
            out["alpha_vane"] = vane_innovation(u, P, kf.alpha, self.upwash, wr, sig, "alpha")
            out["beta_vane"] = vane_innovation(u, P, kf.beta, self.sidewash, wr, sig, "beta")
        return out

    def _static_innovation(self, kf: Keyframe, pd_pred: float, z_bias: float, R) -> tuple[float, float] | None:
        """The static port's innovation: its pressure altitude against the predicted altitude (GPS and IMU)
        plus the barometer bias [m], S = sigma_baro^2 / n + var(predicted down position) + floor^2 [m^2]."""
        if kf.p is None:
            return None
        try:
            nu = float(pressure_altitude(kf.p)) - (self.frame.alt0 - pd_pred) - z_bias
        except ValueError:  # a pressure outside the ISA range: no test at this keyframe (counted)
            self.counters["monitor_static_out_of_range"] = self.counters.get("monitor_static_out_of_range", 0) + 1
            return None
        var_pos = 1.0
        if self._last_cov is not None:  # X's position block, body tangent -> NED down
            var_pos = float((R @ self._last_cov[3:6, 3:6] @ R.T)[2, 2])
        return nu, self.cfg.baro_sigma ** 2 / max(kf.n_baro, 1) + var_pos + self.monitor.cfg.static_sigma_floor ** 2

    def _static_substitute(self, kf: Keyframe, nav, z: np.ndarray) -> Keyframe:
        """A static port that lies: the keyframe with the ISA pressure at the predicted pressure altitude
        instead (altitude from GPS and IMU, plus the learned barometer bias), or no pressure (counted)."""
        h_p = self.frame.alt0 - float(nav.pose().translation()[2]) + float(z[0])
        try:
            p = float(self._isa.at(h_p)[1])
            self.counters["keyframes_static_substituted"] = self.counters.get("keyframes_static_substituted", 0) + 1
            return dataclasses.replace(kf, p=p)
        except ValueError:  # a predicted altitude outside the ISA table: no pressure, no air-data rows
            self.counters["keyframes_static_unavailable"] = self.counters.get("keyframes_static_unavailable", 0) + 1
            return dataclasses.replace(kf, p=None)

    def _monitor_step(self, k, kf, kf_raw, R, v, wind, bias, corr, speed_hint, pd_pred, z_bias):
        """Innovations, tests and decisions for keyframe k, before its rows are built: a sensor the
        monitor holds out is not fused from this keyframe on. kf: the keyframe as the graph will use it
        (the static substitute when the static port is out), kf_raw: as logged (the static port's test)."""
        innov = self._innovations(kf, R, v, wind, bias, corr, speed_hint)
        st = self._static_innovation(kf_raw, pd_pred, z_bias, R)
        if st is not None:
            innov["static"] = st
        # the twin's corrections stop learning while part of its reference is held out: it predicts less well
        if self._reference_held(kf):
            self._held_since = kf.t if self._held_since is None else self._held_since
        else:
            self._held_since = None
        held_for = 0.0 if self._held_since is None else kf.t - self._held_since
        for e in self.monitor.update(kf.t, innov, held_for):
            log.info("t = %.2f s: %s %s (%s)", e.t, e.sensor, e.event, e.test)
        for sensor in innov:
            if self.monitor.is_fused(sensor):
                self._held.discard(sensor)
            else:
                self._held.add(sensor)

    def _air_rows(self, kf: Keyframe, speed_hint: float):
        """The parts of the stacked air-data factor at this keyframe: list of (kind, payload, sigmas)."""
        cfg, parts = self.cfg, []
        if not speed_hint >= cfg.min_airspeed:  # on the ground, at rest, or a state gone wrong
            self.counters["keyframes_below_min_airspeed"] = self.counters.get("keyframes_below_min_airspeed", 0) + 1
            return parts
        T = self._static_temperature(kf, speed_hint)
        p = kf.p
        omega = kf.omega  # bias enters at second order through the lever arms; ignored
        if cfg.use_pitot and kf.pitot and p is not None and T is not None:
            for col, qc in kf.pitot.items():
                if not self.is_fused(pitot_sensor_name(col)):
                    continue
                m = PitotMeasurement(qc, p, T, tuple(omega), tuple(self.arm["pitot"]))
                parts.append(("pitot", m, [math.hypot(cfg.pitot_sigma / math.sqrt(kf.n_pitot), cfg.pitot_sigma_floor)]))
        if cfg.use_vanes and kf.alpha is not None:
            s = math.hypot(cfg.vane_sigma / math.sqrt(kf.n_vanes), cfg.vane_sigma_floor)
            if self.is_fused("alpha_vane"):
                parts.append(("alpha", VaneMeasurement(kf.alpha, tuple(omega), tuple(self.arm["vanes"]),
                                                       self.upwash), [s]))
            if self.is_fused("beta_vane"):
                parts.append(("beta", VaneMeasurement(kf.beta, tuple(omega), tuple(self.arm["vanes"]),
                                                      self.sidewash), [s]))
        if (cfg.use_twin and kf.controls is not None and p is not None and T is not None
                and not (self._needs_prop and kf.prop_speed is None)):
            s = ImuSample(tuple(kf.f_imu), tuple(omega), tuple(kf.omega_dot), kf.controls, p / (R_AIR * T),
                          tuple(self.arm["imu"]), prop_speed=kf.prop_speed or ())
            parts.append(("force", s, list(cfg.twin_force_sigma)))
            if cfg.use_moment:
                parts.append(("moment", s, list(cfg.twin_moment_sigma)))
        return parts

    def _air_factor(self, k: int, parts):
        """One factor for all of keyframe k's per-keyframe measurements (rows stacked, own sigmas)."""
        kx, kv, kw, kb, kz, km = X(k), V(k), W(k), B(k), Z(k), M(k)
        alt0 = self.frame.alt0
        m_ned = self.mag_scale * self.mag_dir
        mag_scale = self.mag_scale
        sig = np.concatenate([s for _, _, s in parts])
        noise = gtsam.noiseModel.Diagonal.Sigmas(sig)
        # the robust kernel acts on the air-data rows only (Pitot, vanes): IRLS weights applied inside the
        # callback, so the twin, barometer and magnetometer rows keep their Gaussian weight
        rows, n0 = [], 0
        for kind, _, s in parts:
            if kind in ("pitot", "alpha", "beta"):
                rows.append(n0)
            n0 += len(s)
        robust_rows = np.array(rows, dtype=int)
        kernel = None
        if self.cfg.robust_kernel != "none" and len(robust_rows):
            from airtwin.factors.air_data import ROBUST
            kernel = ROBUST[self.cfg.robust_kernel].Create(self.cfg.robust_k)
        kc = C(k)
        twin = self.twin

        n_rows, n_corr = len(sig), self.n_corr
        # the rows' constants, prepared once: every row that depends on the air-relative velocity takes it
        # from one u = R^T (v - w) (plus omega x r at its lever arm), and the twin's force and moment come
        # from one coefficient evaluation (factors.twin.twin_errors): the callback is the cost lever
        air, other, i = [], [], 0
        for kind, m, sg in parts:
            n = len(sg)
            if kind == "pitot":
                air.append(("pitot", i, (m.qc, m.p, m.T, cross(np.asarray(m.omega), np.asarray(m.lever_arm)))))
            elif kind in ("alpha", "beta"):
                air.append((kind, i, (m.angle, 1.0 + m.gain,
                                      cross(np.asarray(m.omega), np.asarray(m.lever_arm)))))
            elif kind == "force":
                # _air_rows puts the moment rows (if any) right after the force rows
                air.append(("twin", i, (m, any(kk == "moment" for kk, _, _ in parts))))
            elif kind == "moment":
                pass  # evaluated with the force
            else:
                other.append((kind, i, m))
            i += n

        def fn(values, jac):
            pose = values.atPose3(kx)
            R, v, w = pose.rotation().matrix(), values.atVector(kv), values.atVector(kw)
            Rt = R.T
            u = Rt @ (v - w)
            e = np.empty(n_rows)
            # d e / d v_r for the air-relative rows; Jacobians (key order X, V, W, B, Z, M, C) follow from it
            D = np.zeros((n_rows, 3))
            Hx, Hb, Hz = np.zeros((n_rows, 6)), np.zeros((n_rows, 6)), np.zeros((n_rows, 2))
            Hm, Hc = np.zeros((n_rows, 3)), np.zeros((n_rows, n_corr))
            for kind, i, c in air:
                if kind == "pitot":
                    qc, p, T, wr = c
                    vr = u + wr
                    Va = math.sqrt(vr @ vr)
                    q_pred, slope = impact_pressure_and_slope(Va, p, T)
                    e[i] = q_pred - qc
                    D[i] = (slope / Va) * vr
                elif kind == "twin":
                    m, moment = c
                    Va, alpha, beta, Ja = airspeed_angles(u)
                    f, Jf, Jcf, wd, Jm, Jcm = twin.evaluate(Va, alpha, beta, m.omega, m.controls, m.rho,
                                                            m.alphadot, values.atVector(kc), m.prop_speed)
                    om, omd, r = np.asarray(m.omega), np.asarray(m.omega_dot), np.asarray(m.lever_arm)
                    ba = values.atConstantBias(kb).accelerometer()
                    f_cg = np.asarray(m.f_imu) - ba - cross(omd, r) - cross(om, cross(om, r))
                    e[i:i + 3] = f - f_cg
                    D[i:i + 3] = Jf @ Ja
                    Hb[i:i + 3, :3] = np.eye(3)
                    Hc[i:i + 3] = Jcf
                    if moment:
                        e[i + 3:i + 6] = wd - omd
                        D[i + 3:i + 6] = Jm @ Ja
                        Hc[i + 3:i + 6] = Jcm
                else:  # a vane
                    angle, k, wr = c
                    Va, alpha, beta, J = airspeed_angles(u + wr)
                    row = 1 if kind == "alpha" else 2
                    e[i] = k * (alpha if row == 1 else beta) - angle
                    D[i] = k * J[row]
            for kind, i, m in other:
                if kind == "baro":
                    ei, Jx, Jz = baro_error(pose, values.atVector(kz)[0], m, alt0)
                    e[i] = ei[0]; Hx[i] = Jx[0]; Hz[i, 0] = Jz[0, 0]
                elif kind == "gps":
                    ned, arm = m
                    ei, Jx, Jg = gps_error(pose, values.atVector(kz)[1], ned, arm)
                    e[i:i + 3] = ei; Hx[i:i + 3] = Jx; Hz[i:i + 3, 1] = Jg
                else:  # magnetometer
                    ei, Jt, Jh = mag_error(R, mag_scale * values.atVector(km), m, m_ned)
                    e[i:i + 3] = ei; Hx[i:i + 3, :3] = Jt; Hm[i:i + 3] = Jh * mag_scale
            scale = None
            if kernel is not None:
                r = e[robust_rows] / sig[robust_rows]
                scale = np.sqrt(np.array([kernel.weight(float(x)) for x in r]))
                e[robust_rows] *= scale
            if not jac:
                return e, []
            # v_r = R^T (v - w): d/dtheta = [u]x, d/dv = R^T, d/dw = -R^T
            Hx[:, :3] += D @ skew(u)
            Hv = D @ Rt
            Hs = [Hx, Hv, -Hv, Hb, Hz, Hm, Hc]
            if scale is not None:
                for H in Hs:
                    H[robust_rows] *= scale[:, None]
            return e, Hs
        return checked_factor(noise, [kx, kv, kw, kb, kz, km, kc], [6, 3, 3, 6, 2, 3, n_corr], fn)

    def _pim(self, i0: int, i1: int, bias) -> gtsam.PreintegratedCombinedMeasurements:
        pim = gtsam.PreintegratedCombinedMeasurements(self.pim_params, bias)
        t = self.imu_t
        for i in range(i0, i1):
            pim.integrateMeasurement(self.imu_f[i], self.imu_g[i], t[i + 1] - t[i])
        return pim

    def _sensor_factors(self, k: int, kf: Keyframe, graph: gtsam.NonlinearFactorGraph, speed_hint: float,
                        R_pred: np.ndarray | None = None):
        cfg = self.cfg
        parts = self._air_rows(kf, speed_hint)
        for kind, payload, _ in parts:
            if kind == "force":
                self._twin_samples[k] = payload
        if kf.gps is not None:
            parts.append(("gps", (kf.gps["ned"], self.arm["gps"]), list(cfg.gps_pos_sigma)))
            v = kf.gps["vel"]
            if R_pred is not None:  # the antenna moves by R (omega x r) besides the CG (predicted attitude)
                v = v - R_pred @ np.cross(kf.omega, self.arm["gps"])
            graph.add(gtsam.PriorFactorVector(V(k), v,
                                              gtsam.noiseModel.Diagonal.Sigmas(np.asarray(cfg.gps_vel_sigma))))
        if kf.mag is not None:
            parts.append(("mag", kf.mag, [cfg.mag_sigma / math.sqrt(kf.n_mag)] * 3))
        if kf.p is not None and self.is_fused("static"):
            parts.append(("baro", float(pressure_altitude(kf.p)), [cfg.baro_sigma / math.sqrt(kf.n_baro)]))
        if parts:
            graph.add(self._air_factor(k, parts))

    def _reference_held(self, kf: Keyframe) -> bool:
        """Is the twin's learning held at kf because a sensor of its reference is held out (not because the
        log has no air data there)?"""
        return bool(self._held) and not self._air_data_present(kf)

    def _air_data_present(self, kf: Keyframe) -> bool:
        """May the twin learn at keyframe kf? Only with its full air-data reference: a fused Pitot, the
        vanes fused (when the log has vanes) and the static port trusted. With part of it gone the
        corrections would learn to fit what is left (lift against alpha alone trades with airspeed), so they
        are held, as in an outage."""
        cfg = self.cfg
        has_pitot = cfg.use_pitot and "pitot" in self.log.streams
        has_vanes = cfg.use_vanes and "vanes" in self.log.streams
        if not (has_pitot or has_vanes):
            return False
        pitot = (not has_pitot) or any(self.is_fused(pitot_sensor_name(c)) for c in kf.pitot)
        vanes = (not has_vanes) or (kf.alpha is not None and self.is_fused("alpha_vane") and self.is_fused("beta_vane"))
        return bool(pitot and vanes and self.is_fused("static"))

    def _between_factors(self, k: int, dt: float, graph, pim):
        cfg = self.cfg
        graph.add(gtsam.CombinedImuFactor(X(k - 1), V(k - 1), X(k), V(k), B(k - 1), B(k), pim))
        s = math.sqrt(max(dt, 1e-3))
        graph.add(gtsam.BetweenFactorVector(W(k - 1), W(k), np.zeros(3), gtsam.noiseModel.Diagonal.Sigmas(
            np.array([cfg.wind_rw_h, cfg.wind_rw_h, cfg.wind_rw_v]) * s)))
        graph.add(gtsam.BetweenFactorVector(Z(k - 1), Z(k), np.zeros(2), gtsam.noiseModel.Diagonal.Sigmas(
            np.array([cfg.baro_bias_rw, cfg.gps_height_bias_rw]) * s)))
        # the twin's correction is learned while air data are fused and held (nearly frozen) without them
        hold = 1.0 if self._air_data_present(self.kfs[k]) else cfg.twin_correction_hold
        graph.add(gtsam.BetweenFactorVector(C(k - 1), C(k), np.zeros(self.n_corr), gtsam.noiseModel.Isotropic.Sigma(
            self.n_corr, cfg.twin_correction_rw * s * hold)))
        graph.add(gtsam.BetweenFactorVector(M(k - 1), M(k), np.zeros(3),
                                            gtsam.noiseModel.Isotropic.Sigma(3, cfg.hard_iron_rw * s / self.mag_scale)))

    def _initial_state(self):
        """Pose from the first GPS fix, accelerometer (down) and magnetometer (TRIAD); wind 0."""
        kf0 = self.kfs[0]
        first_gps, mag = start_fix(self.kfs, self.log.folder, "estimator")
        R = triad(-kf0.f_imu, mag, np.array([0.0, 0.0, 1.0]), self.mag_dir)
        pos = first_gps.gps["ned"] - first_gps.gps["vel"] * (first_gps.t - kf0.t)
        vel = first_gps.gps["vel"]
        z0 = np.zeros(2)  # [barometer bias, GPS height bias]
        if kf0.p is not None:
            z0[0] = float(pressure_altitude(kf0.p) - (self.frame.alt0 - pos[2]))
        return (gtsam.Pose3(gtsam.Rot3(R), pos), vel, gtsam.imuBias.ConstantBias(), np.zeros(3), z0, np.zeros(3),
                np.zeros(self.n_corr))

    def _priors(self, pose, vel, bias, wind, z0, h0, c0, graph):
        """Priors on keyframe 0's states (c0: the twin's correction, zero = the twin as its file says)."""
        graph.add(gtsam.PriorFactorPose3(X(0), pose, gtsam.noiseModel.Diagonal.Sigmas(
            np.array([0.05, 0.05, 0.1, 3.0, 3.0, 5.0]))))
        graph.add(gtsam.PriorFactorVector(V(0), vel, gtsam.noiseModel.Isotropic.Sigma(3, 0.5)))
        graph.add(gtsam.PriorFactorConstantBias(B(0), bias, gtsam.noiseModel.Diagonal.Sigmas(
            np.array([0.1, 0.1, 0.1, 0.005, 0.005, 0.005]))))
        graph.add(gtsam.PriorFactorVector(W(0), wind, gtsam.noiseModel.Diagonal.Sigmas(
            np.array([1.0, 1.0, 0.1]) * self.cfg.wind_prior_sigma)))
        graph.add(gtsam.PriorFactorVector(Z(0), z0, gtsam.noiseModel.Diagonal.Sigmas(
            np.array([self.cfg.baro_bias_prior, self.cfg.gps_height_bias_prior]))))
        graph.add(gtsam.PriorFactorVector(C(0), c0, gtsam.noiseModel.Isotropic.Sigma(self.n_corr, 1.0)))
        graph.add(gtsam.PriorFactorVector(M(0), h0, gtsam.noiseModel.Isotropic.Sigma(
            3, self.cfg.hard_iron_prior / self.mag_scale)))

    # ------------------------------------------------------------ running

    def run(self, progress=None) -> Estimate:
        self._begin()
        batch = self.cfg.mode == "batch"
        t0 = time.perf_counter()
        est, factors = self._online(progress)
        self.counters["online_seconds"] = time.perf_counter() - t0
        if batch:
            t1 = time.perf_counter()
            est = self._batch(factors)
            self.counters["batch_seconds"] = time.perf_counter() - t1
        return self._finish(est)

    def stream(self):
        """A streaming online pass (graph.live): the step generator of online_steps(streaming=True); append
        keyframes to self.kfs (and extend the IMU arrays) between steps, set end_of_stream and exhaust it,
        then finish() gives the Estimate."""
        if self.cfg.mode != "online":
            raise ValueError("streaming needs the online mode")
        self._begin()
        return self.online_steps(streaming=True)

    def finish(self) -> Estimate:
        """The Estimate of a streaming pass that has ended."""
        return self._finish(self._online_result[0])

    def _begin(self):
        self.counters = {"numerical_failures": 0, "restarts": 0, "keyframes": len(self.kfs)}
        self._last_cov = self._last_corr_cov = None
        if self.monitor is not None:  # a second run judges the log afresh
            self.monitor.reset()
            self._held, self._held_since = set(), None
        # batch mode: a quick first pass (online machinery, short lag, no covariances) gives the initial
        # values and the keyframes' factors; Gauss-Newton then smooths the whole log
        batch = self.cfg.mode == "batch"
        self._lag = self.cfg.batch_init_lag if batch else self.cfg.lag
        self._want_cov = self.cfg.covariance and not batch

    def _finish(self, est: Estimate) -> Estimate:
        est.info.update(self.counters)
        if self.monitor is not None:
            est.monitor = self.monitor
            est.info["monitor_events"] = len(self.monitor.events)
            est.info["sensors_isolated_at_end"] = sorted(s for s, h in self.monitor.sensors.items() if not h.fused)
        return est

    def _threshold_map(self):
        """iSAM2 relinearises a variable when its update exceeds these, per tangent component: one number
        cannot fit radians of attitude and metres of position at once (the Python rows hardly depend on
        position, yet a 5 cm position threshold relinearised them on every GPS fix)."""
        th = gtsam.ISAM2ThresholdMap()
        r = self.cfg.relinearize_threshold
        x = np.array([r / 5] * 3 + [r * 10] * 3)       # attitude [rad], position [m]
        for ch, vec in (("x", x), ("v", np.full(3, r)), ("b", np.full(6, r / 5)), ("w", np.full(3, 2 * r)),
                        ("z", np.full(2, r * 10)), ("m", np.full(3, r / 5)), ("c", np.full(self.n_corr, r))):
            th.insert((ch, vec))
        return th

    def _new_smoother(self, factorization: str | None = None):
        params = gtsam.ISAM2Params()
        params.setFactorization(factorization or self.cfg.factorization)
        params.setRelinearizeThreshold(self._threshold_map())
        params.relinearizeSkip = self.cfg.relinearize_skip
        params.findUnusedFactorSlots = True
        return gtsam.IncrementalFixedLagSmoother(getattr(self, "_lag", self.cfg.lag), params)

    def _online(self, progress):
        """The online pass over every keyframe of the log: (estimate, factors per keyframe)."""
        steps = self.online_steps()
        n = len(self.kfs)
        every = max(1, n // 100)
        for k in steps:
            if progress is not None and k % every == 0:
                progress(k, n)
        if progress is not None:
            progress(n, n)
        return self._online_result

    def online_steps(self, streaming: bool = False):
        """The online pass as a generator: yields k after keyframe k is in the smoother and its output row
        is in self.rows[k]. With streaming, it yields None when it has used every keyframe in self.kfs and
        resumes when the caller has appended more (graph.live); it ends when self.end_of_stream is True."""
        cfg, kfs = self.cfg, self.kfs
        self.end_of_stream = not streaming
        smoother = self._new_smoother()
        pose, vel, bias, wind, z0, h0, c0 = self._initial_state()
        graph, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
        self._priors(pose, vel, bias, wind, z0, h0, c0, graph)
        speed = float(np.linalg.norm(vel))
        self._sensor_factors(0, kfs[0], graph, speed, pose.rotation().matrix())
        for key, val in ((X(0), pose), (V(0), vel), (B(0), bias), (W(0), wind), (M(0), h0), (C(0), c0)):
            values.insert(key, val)
        values.insert(Z(0), z0)
        all_factors = [graph]
        stamps = {key: self._stamp(kfs[0].t) for key in self._keys(0)}
        # the outputs in one float array (a tuple of Python floats per keyframe held 1.3 kB: 70 MB an hour)
        self.rows = rows = _Rows(len(OUTPUT_COLUMNS), len(kfs))
        state = (pose, vel, bias, wind, z0, h0, c0)
        smoother = self._update(smoother, graph, values, stamps, 0, state)
        state = self._read(smoother, 0, state)
        first_pass = cfg.mode == "batch"  # its states start the batch solve; its outputs are not needed
        rows.set(0, self._output_row(smoother, 0, kfs[0], state) if not first_pass else None)
        self._online_states = [state]
        lat = self.latencies = []
        yield 0
        k = 1
        while True:
            if k >= len(kfs):
                if self.end_of_stream:
                    break
                yield None
                continue
            tic = time.perf_counter()
            kf, prev = kfs[k], kfs[k - 1]
            pose, vel, bias, wind, z, h, c = state
            pim = self._pim(prev.imu_index, kf.imu_index, bias)
            nav = pim.predict(gtsam.NavState(pose, vel), bias)
            graph, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
            speed = float(np.linalg.norm(nav.velocity() - wind))
            kf_raw, static_out = kf, kf.p is not None and not self.is_fused("static")
            if static_out:
                kf = self._static_substitute(kf_raw, nav, z)
            if self.monitor is not None:
                # before this keyframe's factors: what it decides (a sensor held out, the twin's learning
                # held) applies to this keyframe already; the static port is judged on its own reading,
                # the other sensors with the pressure the graph uses
                self._monitor_step(k, kf, kf_raw, nav.pose().rotation().matrix(), nav.velocity(), wind, bias,
                                   c, speed, float(nav.pose().translation()[2]), float(z[0]))
                if (kf_raw.p is not None and not self.is_fused("static")) != static_out:  # decided just now
                    kf = kf_raw if static_out else self._static_substitute(kf_raw, nav, z)
            self._between_factors(k, kf.t - prev.t, graph, pim)
            n_between = graph.size()
            self._sensor_factors(k, kf, graph, speed, nav.pose().rotation().matrix())
            values.insert(X(k), nav.pose()); values.insert(V(k), nav.velocity())
            values.insert(B(k), bias); values.insert(W(k), wind); values.insert(Z(k), z); values.insert(M(k), h)
            values.insert(C(k), c)
            if first_pass:  # the batch solve needs every keyframe's factors; online, they leave with the window
                all_factors.append(graph)
            stamps = {key: self._stamp(kf.t) for key in self._keys(k)}
            smoother = self._update(smoother, graph, values, stamps, k, state, n_between)
            state = self._read(smoother, k, state)
            if not first_pass:
                rows.set(k, self._output_row(smoother, k, kf, state))
                self._twin_samples.pop(k, None)  # used by that row only (kept for the batch's outputs)
            else:
                self._online_states.append(state)
            lat.append(time.perf_counter() - tic)
            yield k
            k += 1
        if lat:
            self.counters["latency_p50_ms"] = float(np.percentile(lat, 50) * 1e3)
            self.counters["latency_p99_ms"] = float(np.percentile(lat, 99) * 1e3)
        self.counters["keyframes"] = len(kfs)
        self._online_result = (None if first_pass else self._to_estimate(rows.array())), all_factors

    def _stamp(self, t: float) -> float:
        """Smoother timestamp of a keyframe: quantised to marginalize_every seconds, so iSAM2 marginalises
        a block of keyframes at once instead of one per update (each marginalisation re-eliminates the
        whole window); the window then spans lag to lag + marginalize_every."""
        q = self.cfg.marginalize_every
        return math.floor(t / q + 1e-9) * q if q > 0 else t

    @staticmethod
    def _keys(k):
        return (X(k), V(k), B(k), W(k), Z(k), M(k), C(k))

    def _update(self, smoother, graph, values, stamps, k, state, n_between=None):
        """smoother.update; on a numerical failure count it, restart a smoother from the last good state
        (priors at keyframe k-1) and add keyframe k to it; if that fails too, add keyframe k with its IMU
        and random-walk factors only (its measurements are dropped and counted). Returns the smoother."""
        ts = gtsam.FixedLagSmootherKeyTimestampMap()
        for key, t in stamps.items():
            ts.insert((key, t))
        try:
            smoother.update(graph, values, ts)
            return smoother
        except RuntimeError as exc:  # indeterminant system, diverging solve
            self.counters["numerical_failures"] += 1
            log.warning("keyframe %d (t = %.2f s): %s; restarting the smoother from the last good state",
                        k, self.kfs[k].t, _first_line(exc))
            if k == 0:
                raise EstimatorError(f"the first keyframe (t = {self.kfs[0].t:.2f} s) cannot be solved: "
                                     f"{_first_line(exc)}") from None
        self.counters["restarts"] += 1
        pose, vel, bias, wind, z, h, c = state
        g0, v0 = gtsam.NonlinearFactorGraph(), gtsam.Values()
        j = k - 1
        # priors at keyframe k-1: each state's marginal in the failed smoother where it still answers
        # (what was learned, the twin's corrections above all, keeps its certainty), else fixed sigmas
        fallback = {X(j): [0.02, 0.02, 0.05, 2.0, 2.0, 3.0], V(j): [0.3] * 3,
                    B(j): [0.05, 0.05, 0.05, 0.002, 0.002, 0.002], W(j): [3.0] * 3, Z(j): [3.0, 0.5],
                    M(j): [200.0 / self.mag_scale] * 3, C(j): [0.05] * self.n_corr}
        noise = {}
        for key, sig in fallback.items():
            try:
                cov = np.asarray(smoother.marginalCovariance(key))
                np.linalg.cholesky(cov)
                noise[key] = gtsam.noiseModel.Gaussian.Covariance(cov * 1.21)  # 10 % wider in sigma
            except (RuntimeError, IndexError, ValueError, np.linalg.LinAlgError):
                noise[key] = gtsam.noiseModel.Diagonal.Sigmas(np.asarray(sig, dtype=float))
                self.counters["restart_fixed_priors"] = self.counters.get("restart_fixed_priors", 0) + 1
        g0.add(gtsam.PriorFactorPose3(X(j), pose, noise[X(j)]))
        g0.add(gtsam.PriorFactorVector(V(j), vel, noise[V(j)]))
        g0.add(gtsam.PriorFactorConstantBias(B(j), bias, noise[B(j)]))
        g0.add(gtsam.PriorFactorVector(W(j), wind, noise[W(j)]))
        g0.add(gtsam.PriorFactorVector(Z(j), z, noise[Z(j)]))
        g0.add(gtsam.PriorFactorVector(M(j), h, noise[M(j)]))
        g0.add(gtsam.PriorFactorVector(C(j), c, noise[C(j)]))
        for key, val in ((X(j), pose), (V(j), vel), (B(j), bias), (W(j), wind), (M(j), h), (C(j), c)):
            v0.insert(key, val)
        v0.insert(Z(j), z)
        v0.insert(values)
        ts = gtsam.FixedLagSmootherKeyTimestampMap()
        for key in self._keys(j):
            ts.insert((key, self._stamp(self.kfs[j].t)))
        for key, t in stamps.items():
            ts.insert((key, t))
        attempts = [graph]
        if n_between is not None and n_between < graph.size():
            reduced = gtsam.NonlinearFactorGraph()
            for i in range(n_between):
                reduced.add(graph.at(i))
            attempts.append(reduced)
        for i, g in enumerate(attempts):
            # a restarted smoother factors by QR: slower than Cholesky, but it solves the poorly conditioned
            # systems Cholesky gives up on (a fresh window held only by priors is one)
            trial = self._new_smoother("QR")
            full = gtsam.NonlinearFactorGraph(g0)
            full.push_back(g)
            try:
                trial.update(full, v0, ts)
                if i > 0:
                    self.counters["dropped_keyframe_measurements"] = \
                        self.counters.get("dropped_keyframe_measurements", 0) + 1
                return trial
            except RuntimeError as exc:
                self.counters["numerical_failures"] += 1
                log.warning("keyframe %d: restart failed too (%s)", k, _first_line(exc))
        raise EstimatorError(f"keyframe {k} (t = {self.kfs[k].t:.2f} s): the smoother cannot be restarted "
                             "even from IMU and priors alone: the log is inconsistent there")

    def _read(self, smoother, k, state):
        return (smoother.calculateEstimatePose3(X(k)), smoother.calculateEstimateVector(V(k)),
                smoother.calculateEstimateConstantBias(B(k)), smoother.calculateEstimateVector(W(k)),
                smoother.calculateEstimateVector(Z(k)), smoother.calculateEstimateVector(M(k)),
                smoother.calculateEstimateVector(C(k)))

    def _output_row(self, smoother, k, kf, state, cov=None):
        pose, vel, bias, wind, z, h, c = state
        R = pose.rotation().matrix()
        vr, Jt, Jv, Jw = air_velocity(R, vel, wind)
        tas, alpha, beta, Ja = airspeed_angles(vr)
        sig = np.full(6, np.nan)
        if getattr(self, "_want_cov", self.cfg.covariance):
            try:
                if cov is None:
                    # the first marginal after an update costs about as much as the update itself: with
                    # covariance_every = n, keyframes in between reuse the last one (at most (n-1)/rate s old)
                    n = self.cfg.covariance_every
                    if k % n == 0 or self._last_cov is None:
                        keys = [X(k), V(k), W(k)] + ([C(k)] if self.monitor is not None else [])
                        full = smoother.getISAM2().jointMarginalCovariance(keys).fullMatrix()
                        self._last_cov = full[:12, :12]
                        self._last_corr_cov = full[12:, 12:] if self.monitor is not None else None
                    cov = self._last_cov
                J = np.zeros((3, 12))
                J[:, 0:3] = Ja @ Jt
                J[:, 6:9] = Ja @ Jv
                J[:, 9:12] = Ja @ Jw
                sig[:3] = np.sqrt(np.maximum(np.diag(J @ cov @ J.T), 0.0))
                sig[3:] = np.sqrt(np.maximum(np.diag(cov[9:12, 9:12]), 0.0))
            except (RuntimeError, IndexError, ValueError):
                pass
        ypr = pose.rotation().ypr()
        t = pose.translation()
        lat, lon, alt = self.frame.to_geodetic(t[0], t[1], t[2])
        ba, bg = bias.accelerometer(), bias.gyroscope()
        # the learned correction as what it changes at this keyframe's condition (exact: linear in c);
        # 0 where the twin is not used
        dfm = np.zeros(6)
        s = self._twin_samples.get(k)
        if s is not None and tas > 1.0:
            _, _, Jf, _, _, Jm = self.twin.evaluate(tas, alpha, beta, s.omega, s.controls, s.rho, s.alphadot,
                                                    prop_speed=s.prop_speed)
            dfm = np.concatenate([Jf @ c, Jm @ c])
        return (kf.t, tas, sig[0], alpha, sig[1], beta, sig[2], wind[0], wind[1], wind[2], sig[3], sig[4], sig[5],
                math.degrees(lat), math.degrees(lon), float(alt), vel[0], vel[1], vel[2], ypr[2], ypr[1], ypr[0],
                t[0], t[1], t[2], ba[0], ba[1], ba[2], bg[0], bg[1], bg[2], z[0], *(h * self.mag_scale), *dfm, z[1])

    def _to_estimate(self, rows) -> Estimate:
        arr = np.array(rows, dtype=float)
        return Estimate({c: arr[:, i] for i, c in enumerate(OUTPUT_COLUMNS)})

    def _batch(self, factors) -> Estimate:
        """Gauss-Newton over the whole log from Python (GTSAM's optimizers copy the Values into every Python
        callback: gtsam-notes), from the initial pass's estimates, with a backtracking line search; the
        covariances come from the last linearisation (at the iterate before the converged step)."""
        tic = time.perf_counter
        graph = gtsam.NonlinearFactorGraph()
        for g in factors:
            graph.push_back(g)
        vals = gtsam.Values()
        for k, st in enumerate(self._online_states):
            for key, val in zip(self._keys(k), st):
                vals.insert(key, val)
        timers = {"linearize": 0.0, "solve": 0.0, "error": 0.0}

        def error(v):
            t1 = tic()
            e = graph.error(v)
            timers["error"] += tic() - t1
            return e

        lin, lin_at = None, None
        iterations, history = 0, []
        for _ in range(self.cfg.batch_iterations):
            t1 = tic()
            lin, lin_at = graph.linearize(vals), "current"
            t2 = tic()
            delta = lin.optimize()
            timers["linearize"] += t2 - t1
            timers["solve"] += tic() - t2
            iterations += 1
            # the cost at vals is the linearisation's at delta = 0 (no separate evaluation), and the linear
            # model's decrease says when Gauss-Newton has converged, before any trial step is spent
            err = lin.error(delta.scale(0.0))
            history.append(float(err))
            predicted = err - lin.error(delta)
            if predicted < self.cfg.batch_tolerance * max(err, 1.0):
                break
            step, trial = 1.0, vals.retract(delta)
            e2 = error(trial)
            while e2 > err and step > 1.0 / 16:
                step *= 0.5
                trial = vals.retract(delta.scale(step))
                e2 = error(trial)
            if e2 > err:  # no descent along the Gauss-Newton step: keep the current values
                break
            improved = err - e2
            vals, err, lin_at = trial, e2, "previous"
            if improved < self.cfg.batch_tolerance * max(err, 1.0):
                break
        self.counters.update({"batch_error": float(err) if lin is not None else float("nan"),
                              "batch_iterations": iterations, "batch_cost_history": history,
                              **{f"batch_{k}_seconds": v for k, v in timers.items()}})
        covs = None
        if self.cfg.covariance:
            t1 = tic()
            blocks = [list(self._keys(k)) for k in range(len(self.kfs))]
            dims = dict(zip(self._keys(0), (6, 3, 6, 3, 2, 3, self.n_corr)))
            dims = {key: dims[blocks[0][i]] for b in blocks for i, key in enumerate(b)}
            try:
                covs = chain_marginals(lin if lin is not None else graph.linearize(vals), blocks, dims, [0, 1, 3])
            except (RuntimeError, ValueError) as exc:
                log.warning("batch marginals failed: %s", exc)
                self.counters["batch_marginals_failed"] = 1
            self.counters["batch_marginals_seconds"] = tic() - t1
        self._want_cov = True
        t1 = tic()
        rows = []
        nan_cov = np.full((12, 12), np.nan)
        for k, kf in enumerate(self.kfs):
            state = tuple(getter(key) for getter, key in zip(
                (vals.atPose3, vals.atVector, vals.atConstantBias, vals.atVector, vals.atVector, vals.atVector,
                 vals.atVector), self._keys(k)))
            rows.append(self._output_row(None, k, kf, state, covs[k] if covs is not None else nan_cov))
        self.counters["batch_output_seconds"] = tic() - t1
        self.counters["batch_linearized_at"] = lin_at or "none"
        return self._to_estimate(rows)

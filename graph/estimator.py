"""The airtwin estimator: an iSAM2 fixed-lag smoother (online) or a whole-log smoother (batch) over IMU
preintegration, GPS, magnetometer, barometer, Pitot and vanes, and the digital-twin factors.

    est = Estimator(flight_log, aircraft, EstimatorConfig(), monitor=None)
    estimate = est.run()                       # every keyframe of the log, then close()

or, streaming (graph.streaming feeds it live):

    solved = est.push(keyframes)               # keyframe indices solved now; est.row(k) their outputs
    estimate = est.close()

States per keyframe (graph.smoother): pose, velocity, IMU bias, wind, the two height biases [barometer,
GPS] (GPS heights drift by metres over minutes while a barometer drifts by decimetres, so the barometer
carries the altitude and the GPS only its datum, as ArduPilot's EKF3 and PX4's EKF2 do), magnetometer
hard iron (as a fraction of the field strength, so that iSAM2's relinearisation threshold means the same
for it as for the other states; reported in nT), and the twin's coefficient corrections
(factors.twin.CORRECTIONS: intercepts and main slopes of the six coefficients and the thrust, in units of
the twin's stated uncertainty, prior N(0, I)): a slow random walk learned while the air data are healthy
and held through an outage (a twin 10-20 % off is biased, and by how much depends on the flight condition:
a correction of its coefficients carries over to other speeds, angles and controls).

Factors per keyframe: CombinedImuFactor (k-1 -> k); random walks of wind, the height biases, hard iron and
the twin's correction; a velocity prior (lever-arm corrected) at GPS fixes; and one stacked factor
(factors.keyframe) with the rows graph.rows gives it: Pitot probes, vanes, the twin's force and moment,
GPS position, barometer and magnetometer, the Pitot and vane rows behind a robust kernel.

With a fault monitor (graph.monitor), each keyframe's air-data sensors are tested before its rows are
built (graph.innovations), and a sensor the monitor holds out is not fused from that keyframe on.

Online mode reports each keyframe's estimate right after the update that added it, so what it reports
for time t uses only data up to t. Batch mode refines the whole log by Gauss-Newton from Python
(graph.batch), starting from a short-lag online pass.
"""
from __future__ import annotations

import dataclasses
import logging
import math
import time
from collections import deque

import gtsam
import numpy as np
from gtsam.symbol_shorthand import B, C, M, V, W, X, Z

from airtwin.dynamics.aircraft import Aircraft
from airtwin.dynamics.atmosphere import pressure_altitude
from airtwin.dynamics.earth import G0
from airtwin.dynamics.rotations import triad
from airtwin.errors import EstimatorError
from airtwin.factors.air_data import m_estimator
from airtwin.factors.keyframe import TwinRow, keyframe_factor, keyframe_keys
from airtwin.factors.kinematics import air_velocity
from airtwin.factors.twin import CORRECTIONS, INTERCEPT_CORRECTIONS, TwinModel, twin_rows
from airtwin.factors.wind import MEAN, WIND, gust_time_constant, wind_factor, wind_transition
from airtwin.graph.batch import NAN_COV, gauss_newton, keyframe_marginals
from airtwin.graph.config import EstimatorConfig
from airtwin.graph.innovations import Innovations
from airtwin.graph.keyframes import (
    Keyframe,
    build_keyframes,
    check_prop_speeds,
    gps_delay,
    imu_period,
    imu_stream,
    log_frame,
    reference_field,
    start_fix,
)
from airtwin.graph.monitor import Monitor, output_runs, pitot_sensor_name
from airtwin.graph.outputs import Estimate, OutputRows, air_data_sigmas, estimate_of, output_row
from airtwin.graph.rows import Installation, KeyframeRows
from airtwin.graph.smoother import Smoother, keys, state_from, state_slices
from airtwin.sensors.formats.flightlog import FlightLog

log = logging.getLogger("airtwin.graph")


def gust_from_flight(cfg: EstimatorConfig, twin: Aircraft | None) -> tuple[bool, float | None]:
    """(are the gusts' sigmas the flight's own where nothing sees the wind, the horizontal gust rms [m/s]
    of the replays that chose so, or None): cfg.wind_gust_from_flight when given (for any air); else the
    twin's validation's choice (its replay flew both), which holds up to wind_gust_alike times the
    replays' gust rms (`gust_sigma_h`; None in an older file: for any air); else (no twin, no validation)
    no."""
    if cfg.wind_gust_from_flight is not None:
        return bool(cfg.wind_gust_from_flight), None
    val = (twin.validation or {}) if twin is not None else {}
    ref = val.get("gust_sigma_h")
    return bool(val.get("gust_from_flight", 0.0) > 0.5), (None if ref is None else float(ref))


def horizontal_rms(sigma_ned) -> float:
    """The rms [m/s] of the north and east components of a per-axis NED 1-sigma (the gusts')."""
    return float(np.sqrt(np.mean(np.square(np.asarray(sigma_ned)[:2]))))


class RunningMean:
    """A running mean of a flight quantity x: the plain mean of the first samples, then an exponential one
    over about `horizon` seconds (each sample's weight max(1/n, dt / horizon); horizon inf: the plain mean
    throughout). value None until the first sample; seconds: the time the samples cover [s]."""

    def __init__(self, horizon: float):
        self.horizon, self.value, self.n, self.seconds = horizon, None, 0, 0.0

    def add(self, x: np.ndarray, dt: float) -> None:
        self.n += 1
        self.seconds += dt
        a = max(1.0 / self.n, min(1.0, dt / self.horizon))
        self.value = np.array(x, dtype=float) if self.value is None else self.value + a * (x - self.value)


def span_inputs(prop) -> tuple[bool, bool]:
    """(TAS, throttle): whether the thrust model prop (dynamics.aircraft.Propulsion) has fitted terms in
    each, which extrapolate beyond the fit's span (ModelError.extrapolation): the power map's (in the
    throttle, a square where efficiency2 is fitted; in 1 / V) and the rated thrust's (the throttle); a
    propeller's thrust comes from its measured speed (C_T of the advance ratio, not the lever or V
    alone), so neither applies to it."""
    return prop.kind == "power", prop.kind in ("power", "thrust")


def twin_corrections(aircraft: Aircraft, which: str = "auto") -> tuple:
    """The coefficients the smoother corrects online (factors.twin.CORRECTIONS' pairs): "all", "intercepts"
    (INTERCEPT_CORRECTIONS), or "auto": intercepts for a twin fitted to flight data (its file states a
    model error), all for a prior. A fitted twin's slopes and intercepts come from one fit, its trim lines
    (Cm.1 + Cm.alpha alpha + Cm.de de = 0 in steady flight) good to its residual where each term alone may
    be 20 % off; the air data before a loss, mostly at one condition, cannot tell a slope's correction
    from an intercept's, and slopes learnt there tilt those lines at other speeds (docs/estimator.md)."""
    if which == "auto":
        which = "intercepts" if aircraft.model_error is not None else "all"
    return INTERCEPT_CORRECTIONS if which == "intercepts" else CORRECTIONS


class Estimator:
    """The estimator over one flight log (its meta.toml, frame, IMU rate and streams; the keyframes are
    pushed, or built from the log by run()).

    monitor: a graph.monitor.Monitor that tests every air-data sensor at each keyframe and switches the
    faulty ones off (online mode with covariances; None: every sensor fused unless set_fused says
    otherwise)."""

    def __init__(self, flight_log: FlightLog, aircraft: Aircraft, cfg: EstimatorConfig = EstimatorConfig(),
                 monitor: Monitor | None = None):
        self.log, self.cfg, self.monitor = flight_log, cfg, monitor
        if monitor is not None and (cfg.mode != "online" or not cfg.covariance):
            raise ValueError("the fault monitor needs the online mode with covariances (its predictions carry "
                             "the smoother's marginals)")
        self.twin = TwinModel(aircraft, cfg.twin_uncertainty, twin_corrections(aircraft, cfg.twin_corrections))
        self.n_corr = self.twin.n_corr
        self._engine_x = None   # (the engine's throttle, the lever, t) at the last keyframe
        # a twin whose file states its model error (identified) weighs that where it carries the air data alone
        me = aircraft.model_error
        self._twin_model_error = np.concatenate(me.at_rate(cfg.keyframe_rate)) if me is not None else None
        self._model_error = me
        self._span_inputs = span_inputs(aircraft.propulsion)
        self._throttle_order = 2 if aircraft.propulsion.kind == "power" and aircraft.propulsion.efficiency2 else 1
        # ... scaled by its rows' rms on this flight against its validation flights' (twin_model_error_from_flight)
        self._learn_rows = cfg.use_twin and cfg.twin_model_error_from_flight != "off"
        self._scaled_rows = np.array([cfg.twin_model_error_from_flight == "all"] * 3 + [True] * 3)
        self._twin_rms = me.rms if me is not None and self._learn_rows else None
        self._gust_sigma = np.array([cfg.wind_gust_sigma_h, cfg.wind_gust_sigma_h, cfg.wind_gust_sigma_v])
        self._gust_tau = np.array([gust_time_constant(sg, rw) for sg, rw in
                                   zip(self._gust_sigma, (cfg.wind_rw_h, cfg.wind_rw_h, cfg.wind_rw_v))])
        self._mean_rw = np.array([cfg.wind_mean_rw_h, cfg.wind_mean_rw_h, cfg.wind_mean_rw_v])
        # while air data are fused: the estimated gust's mean square per axis [m^2/s^2], and the twin's rows
        # at the estimate, their mean and mean square (e, e^2)
        self._gust = RunningMean(cfg.wind_gust_learn_time)
        self._rows = RunningMean(cfg.twin_model_error_learn_time)
        # where nothing sees the wind, the flight's gusts (EstimatorConfig.wind_gust_from_flight; by default
        # as the twin's validation chose, Aircraft.validation["gust_from_flight"], in air like its flights')
        self._gust_from_flight, self._gust_validated = gust_from_flight(cfg, aircraft if cfg.use_twin else None)
        self._gust_used = None   # the outage's gusts: "flight" or "configured" (None: no outage)
        self._t0 = math.inf    # the first keyframe's time [s]
        self.frame = log_frame(flight_log)
        imu = imu_stream(flight_log)
        self._needs_prop = aircraft.propulsion.needs_prop_speed
        if cfg.use_twin and self._needs_prop:
            check_prop_speeds(flight_log, aircraft)
        self.installation = Installation.from_meta(flight_log.meta, flight_log.folder)
        self.imu_period = cfg.imu_period or imu_period(imu["t"])
        p = gtsam.PreintegrationCombinedParams.MakeSharedD(G0)
        p.setAccelerometerCovariance(np.eye(3) * cfg.accel_noise ** 2 * self.imu_period)
        p.setGyroscopeCovariance(np.eye(3) * cfg.gyro_noise ** 2 * self.imu_period)
        p.setIntegrationCovariance(np.eye(3) * cfg.integration_sigma ** 2)
        p.setBiasAccCovariance(np.eye(3) * cfg.accel_bias_rw ** 2)
        p.setBiasOmegaCovariance(np.eye(3) * cfg.gyro_bias_rw ** 2)
        self._pim_params = p
        self.mag_scale, self.mag_dir = reference_field(flight_log, self.frame)
        self._m_ned = self.mag_scale * self.mag_dir
        self._kernel = m_estimator(cfg.robust_kernel, cfg.robust_k) if cfg.robust_kernel != "none" else None
        self.streams = set(flight_log.streams)    # the streams the log has (add_streams: late ones)
        self.fused: dict[str, bool] = {}  # sensor -> fused? (pitot_1.., alpha_vane, beta_vane, static); default True
        self._reset()

    def _reset(self):
        """A new pass: counters, outputs, the monitor's state and the sensors it held out start afresh."""
        self.counters = {"numerical_failures": 0, "restarts": 0, "keyframes": 0}
        self.rows = KeyframeRows(self.cfg, self.installation, self._needs_prop, self.frame.alt0, self.counters)
        self._innovations = (Innovations(self.rows, self.twin, self.frame.alt0, self.monitor.cfg, self.counters,
                                         0.0 if gps_delay(self.log.meta) > 0 else self.monitor.cfg.kinematic_latency)
                             if self.monitor is not None else None)
        if self.monitor is not None:
            self.monitor.reset()
        self._held: set[str] = set()             # sensors the monitor holds out now (apart from set_fused)
        self._held_since: float | None = None   # since when the twin's learning is held by the monitor [s]
        self._last_cov = self._last_corr_cov = None
        # where pose, velocity and wind (and the corrections) sit in a keyframe's joint marginal
        sl = state_slices(self.n_corr)
        self._pvw = np.r_[np.arange(sl["x"].start, sl["v"].stop), np.arange(sl["w"].start, sl["w"].start + 3)]
        self._corr_slice = sl["c"]
        # batch mode: a quick first pass (online machinery, short lag, no covariances) gives the initial
        # values and the keyframes' factors; Gauss-Newton then smooths the whole log
        self._batch = self.cfg.mode == "batch"
        self._lag = self.cfg.batch_init_lag if self._batch else self.cfg.lag
        self._want_cov = self.cfg.covariance and not self._batch
        self._smoother: Smoother | None = None
        self._pending: deque[Keyframe] = deque()
        self._seen_gps = self._seen_mag = False
        self._prev: Keyframe | None = None     # the last keyframe solved
        self._state = None                      # and its state estimate
        self._k = 0                             # the next keyframe's index
        self.outputs = OutputRows()
        self._twin_samples: dict = {}           # keyframe -> the twin's inputs (for the outputs)
        self._factors: list = []                # batch: each keyframe's factors ...
        self._states: list = []                 # ... its first-pass state
        self._times: list[float] = []           # ... and time [s]
        self.latencies: list[float] = []        # per keyframe [s]
        self._ended = self._failed = False

    # ------------------------------------------------------------ the sensor switch

    def set_fused(self, sensor: str, fused: bool) -> None:
        """Fuse a sensor's measurements from the next keyframe on, or stop (the fault monitor's switch)."""
        self.fused[sensor] = bool(fused)

    def is_fused(self, sensor: str) -> bool:
        return self.fused.get(sensor, True) and sensor not in self._held

    def add_streams(self, names) -> None:
        """Streams that began to deliver after the log this estimator was made from (a streaming run):
        from now on the log has them (the twin's learning then waits for their sensors too)."""
        self.streams |= set(names)

    def _wind_seen(self, kf: Keyframe) -> bool:
        """Does an air-data row see the wind at keyframe kf: a fused Pitot, or fused vanes?"""
        cfg = self.cfg
        pitot = cfg.use_pitot and any(self.is_fused(pitot_sensor_name(c)) for c in kf.pitot)
        vanes = cfg.use_vanes and kf.alpha is not None and (self.is_fused("alpha_vane") or self.is_fused("beta_vane"))
        return bool(pitot or vanes)

    def _flight_gusts(self) -> bool:
        """Are the outage's gusts the flight's own (learned so far)? As gust_from_flight chose, where the
        flight's horizontal gust rms is within wind_gust_alike times its validation flights': a replay's
        choice holds for air like the replay's (one in still air prefers the small gusts a rougher flight
        does not have)."""
        if not self._gust_from_flight or self._gust.value is None:
            return False
        if self._gust_validated is None:
            return True
        return horizontal_rms(np.sqrt(self._gust.value)) <= self.cfg.wind_gust_alike * self._gust_validated

    def _air_data_present(self, kf: Keyframe) -> bool:
        """May the twin learn at keyframe kf? Only with its full air-data reference: a fused Pitot, the
        vanes fused (when the log has vanes) and the static port trusted. With part of it gone the
        corrections would learn to fit what is left (lift against alpha alone trades with airspeed), so they
        are held, as in an outage."""
        cfg = self.cfg
        has_pitot = cfg.use_pitot and "pitot" in self.streams
        has_vanes = cfg.use_vanes and "vanes" in self.streams
        if not (has_pitot or has_vanes):
            return False
        pitot = (not has_pitot) or any(self.is_fused(pitot_sensor_name(c)) for c in kf.pitot)
        vanes = (not has_vanes) or (kf.alpha is not None and self.is_fused("alpha_vane") and self.is_fused("beta_vane"))
        return bool(pitot and vanes and self.is_fused("static"))

    # ------------------------------------------------------------ running

    def keyframes(self, t_end: float | None = None) -> list[Keyframe]:
        """The log's keyframes up to t_end [s] (all: None), at this estimator's rate and IMU period."""
        return build_keyframes(self.log, self.cfg.keyframe_rate, t_end, self.imu_period)[0]

    def run(self, progress=None, t_end: float | None = None) -> Estimate:
        """The whole log (up to t_end [s]) in one pass, then close(); progress(k, n) now and then."""
        self._reset()
        kfs = self.keyframes(t_end)
        t0 = time.perf_counter()
        n = len(kfs)
        every = max(1, n // 100)
        for kf in kfs:
            for k in self.push([kf]):
                if progress is not None and k % every == 0:
                    progress(k, n)
        if progress is not None:
            progress(n, n)
        self._end_pass()
        self.counters["online_seconds"] = time.perf_counter() - t0
        return self.close()

    def push(self, keyframes) -> list[int]:
        """Add keyframes (in time order, after the last one pushed, each with the IMU samples since the one
        before: graph.keyframes builds them so) and solve them: the indices solved now (online mode:
        est.row(k) holds each one's output). The pass starts once a GPS fix and a magnetometer reading have
        come (its initial pose); keyframes before that wait. EstimatorError for a keyframe out of order or
        without its IMU samples; after any error the pass is over (close() gives what was solved)."""
        solved = []
        try:
            last = self._pending[-1] if self._pending else self._prev
            for kf in keyframes:
                if last is not None and not kf.t > last.t:
                    raise EstimatorError(f"{self.log.folder}: a keyframe at t = {kf.t:.3f} s pushed after the one "
                                         f"at {last.t:.3f} s: keyframes go in time order")
                if last is not None and kf.imu is None:
                    raise EstimatorError(f"{self.log.folder}: the keyframe at t = {kf.t:.3f} s has no IMU samples "
                                         "since the previous one (a build's first keyframe has none: build with a "
                                         "margin)")
                last = kf
                self._pending.append(kf)
                self._seen_gps = self._seen_gps or kf.gps is not None
                self._seen_mag = self._seen_mag or kf.mag is not None
            if self._smoother is None:
                if not (self._seen_gps and self._seen_mag):
                    return solved
                solved.append(self._start())
            while self._pending:
                solved.append(self._step(self._pending.popleft()))
        except BaseException:
            self._failed = True
            raise
        return solved

    def row(self, k: int) -> dict[str, float]:
        """Keyframe k's output (OUTPUT_COLUMNS -> value)."""
        return self.outputs.row(k)

    def close(self) -> Estimate:
        """End the pass: batch mode solves the whole log now; the Estimate. After a push that raised,
        the Estimate of the keyframes solved before it."""
        if self._smoother is None and not self._failed:
            start_fix(list(self._pending), self.log.folder, "estimator")   # says which is missing
        self._end_pass()
        if self._batch and not self._failed:
            t1 = time.perf_counter()
            est = self._batch_estimate()
            self.counters["batch_seconds"] = time.perf_counter() - t1
        else:
            est = self.outputs.estimate()
        est.info.update(self.counters)
        # the gusts' 1-sigma NED [m/s] learned while air data were fused (what an outage's wind uses)
        est.info["wind_gust_sigma"] = None if self._gust.value is None else [float(x) for x in np.sqrt(self._gust.value)]
        est.info["wind_gust_outage"] = self._gust_used
        scale, rms = self.twin_model_error_scale(), self.twin_row_rms()
        est.info["twin_model_error_scale"] = None if scale is None else [float(x) for x in scale]
        est.info["twin_row_rms"] = None if rms is None else [float(x) for x in rms]
        est.info["twin_row_seconds"] = float(self._rows.seconds)
        if self.monitor is not None:
            est.monitor = self.monitor
            est.info["monitor_events"] = len(self.monitor.events)
            est.info["sensors_isolated_at_end"] = sorted(s for s, h in self.monitor.sensors.items() if not h.fused)
            # when each sensor's first channel armed [s] (None: never; nothing was decided for it)
            est.info["monitor_armed_at"] = {s: h.armed_at for s, h in sorted(self.monitor.sensors.items())}
        return est

    def _end_pass(self):
        if self._ended:
            return
        self._ended = True
        if self.latencies:
            self.counters["latency_p50_ms"] = float(np.percentile(self.latencies, 50) * 1e3)
            self.counters["latency_p99_ms"] = float(np.percentile(self.latencies, 99) * 1e3)
        self.counters["keyframes"] = self._k

    # ------------------------------------------------------------ one keyframe

    def _start(self) -> int:
        """Keyframe 0: its state from the first GPS fix, the accelerometer (down) and the magnetometer
        (TRIAD), wind 0, with priors; then in the smoother."""
        kf0 = self._engine(self._pending[0])
        self._t0 = min(self._t0, kf0.t)
        first_gps, mag = start_fix(list(self._pending), self.log.folder, "estimator")
        R = triad(-kf0.f_imu, mag, np.array([0.0, 0.0, 1.0]), self.mag_dir)
        pos = first_gps.gps["ned"] - first_gps.gps["vel"] * (first_gps.t - kf0.t)
        vel = first_gps.gps["vel"]
        z0 = np.zeros(2)  # [barometer bias, GPS height bias]
        if kf0.p is not None:
            z0[0] = float(pressure_altitude(kf0.p) - (self.frame.alt0 - pos[2]))
        pose, bias, wind, h0, c0 = (gtsam.Pose3(gtsam.Rot3(R), pos), gtsam.imuBias.ConstantBias(), np.zeros(6),
                                    np.zeros(3), np.zeros(self.n_corr))
        self._pending.popleft()
        self._smoother = Smoother(self.cfg, self._lag, self.n_corr, self.mag_scale, self.counters)
        graph, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
        self._priors(pose, vel, bias, wind, z0, h0, c0, graph)
        self._sensor_factors(0, kf0, graph, float(np.linalg.norm(vel)), pose.rotation().matrix(), c0)
        for key, val in ((X(0), pose), (V(0), vel), (B(0), bias), (W(0), wind), (M(0), h0), (C(0), c0)):
            values.insert(key, val)
        values.insert(Z(0), z0)
        state = (pose, vel, bias, wind, z0, h0, c0)
        self._smoother.update(graph, values, 0, kf0.t, state)
        state = self._smoother.estimate(0)
        self._record(0, kf0, graph, state)
        return 0

    def _step(self, kf: Keyframe) -> int:
        tic = time.perf_counter()
        k, prev = self._k, self._prev
        kf = self._engine(kf)
        pose, vel, bias, wind6, z, h, c = self._state
        wind = wind6[WIND]
        pim = self._preintegrate(kf, bias)
        nav = pim.predict(gtsam.NavState(pose, vel), bias)
        R_nav, pd_nav = nav.pose().rotation().matrix(), float(nav.pose().translation()[2])
        graph, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
        speed = float(np.linalg.norm(nav.velocity() - wind))
        kf_raw, static_out = kf, kf.p is not None and not self.is_fused("static")
        if static_out:
            kf = self.rows.static_substitute(kf_raw, pd_nav, float(z[0]))
        if self.monitor is not None:
            # before this keyframe's factors: what it decides (a sensor held out, the twin's learning held)
            # applies to this keyframe already; the static port is judged on its own reading, the other
            # sensors with the pressure the graph uses
            self._monitor_step(kf, kf_raw, R_nav, nav.velocity(), wind, bias, c, speed, pd_nav, float(z[0]))
            if (kf_raw.p is not None and not self.is_fused("static")) != static_out:  # decided just now
                kf = kf_raw if static_out else self.rows.static_substitute(kf_raw, pd_nav, float(z[0]))
        self._between_factors(k, kf_raw, kf.t - prev.t, graph, pim)
        n_between = graph.size()
        self._sensor_factors(k, kf, graph, speed, R_nav, c)
        values.insert(X(k), nav.pose()); values.insert(V(k), nav.velocity())
        values.insert(B(k), bias); values.insert(W(k), wind6); values.insert(Z(k), z); values.insert(M(k), h)
        values.insert(C(k), c)
        self._smoother.update(graph, values, k, kf.t, self._state, prev.t, n_between)
        state = self._smoother.estimate(k)
        self._record(k, kf_raw, graph, state)
        self.latencies.append(time.perf_counter() - tic)
        return k

    def _record(self, k: int, kf: Keyframe, graph, state) -> None:
        """Keyframe k solved: its output (online) or its factors and state (batch's first pass)."""
        t = kf.t
        if self._batch:   # the batch solve needs every keyframe's factors; online, they leave with the window
            self._factors.append(graph)
            self._states.append(state)
            self._times.append(t)
        learn = k > 0 and t - self._t0 >= self.cfg.wind_gust_settle and self._air_data_present(kf)
        if learn and self._learn_rows and k in self._twin_samples:
            self._learn_twin_rows(state, self._twin_samples[k], t - self._prev.t)
        if not self._batch:
            self.outputs.set(k, self._output(k, t, state))
            if k > 0:
                self._twin_samples.pop(k, None)  # used by that row only (kept for the batch's outputs)
        if learn:
            # the flight's gusts: the estimated wind less the mean wind, a running mean of their squares
            # over up to wind_gust_learn_time
            g = np.asarray(state[3][WIND]) - np.asarray(state[3][MEAN])
            self._gust.add(g * g, t - self._prev.t)
        self._state, self._prev, self._k = state, kf, k + 1

    def _learn_twin_rows(self, state, sample, dt: float) -> None:
        """The twin's six rows at the estimate (corrections and accelerometer bias included) into their
        running mean and mean square over up to twin_model_error_learn_time."""
        pose, vel, bias, wind, _, _, c = state
        u = air_velocity(pose.rotation().matrix(), vel, np.asarray(wind)[:3])
        if not np.linalg.norm(u) > 1.0:
            return
        e = twin_rows(self.twin, u, sample, c, bias.accelerometer()).e
        if not np.all(np.isfinite(e)):
            return
        self._rows.add(np.concatenate([e, e * e]), dt)

    def twin_row_rms(self) -> np.ndarray | None:
        """The twin's six rows' rms at the estimate while the air data were fused, each less its mean
        (force [m/s^2], moment [rad/s^2]); None until twin_model_error_learn_min seconds of rows are in."""
        m = self._rows.value
        if m is None or self._rows.seconds < self.cfg.twin_model_error_learn_min:
            return None
        return np.sqrt(np.maximum(m[6:] - m[:6] ** 2, 0.0))

    def twin_model_error_scale(self) -> np.ndarray | None:
        """Each twin row's model-error scale, max(1, its rms on this flight / on the twin's validation
        flights) (6,), 1 for the rows twin_model_error_from_flight leaves; None before twin_row_rms has a
        figure, or without theirs."""
        rms = self.twin_row_rms() if self._twin_rms is not None else None
        return None if rms is None else np.where(self._scaled_rows, np.maximum(1.0, rms / self._twin_rms), 1.0)

    def _engine(self, kf: Keyframe) -> Keyframe:
        """The keyframe with its throttle replaced by the engine's (Propulsion.engine_lag: the thrust
        follows the lever through a first-order lag); as it is without a lag or controls."""
        prop = self.twin.prop
        if prop.engine_lag <= 0.0 or kf.controls is None or not math.isfinite(kf.controls[3]):
            return kf
        u = kf.controls[3]
        if self._engine_x is None:
            x = u
        else:   # the lever over the step: the mean of the two keyframes' window means
            x0, u0, t0 = self._engine_x
            x = prop.engine_throttle(x0, 0.5 * (u0 + u), kf.t - t0)
        self._engine_x = (x, u, kf.t)
        c = kf.controls
        return dataclasses.replace(kf, controls=(c[0], c[1], c[2], x, c[4]))

    def _preintegrate(self, kf: Keyframe, bias) -> gtsam.PreintegratedCombinedMeasurements:
        """The IMU samples from the previous keyframe to kf, preintegrated with the bias estimate."""
        pim = gtsam.PreintegratedCombinedMeasurements(self._pim_params, bias)
        t, f, g = kf.imu
        for i in range(len(f)):
            pim.integrateMeasurement(f[i], g[i], t[i + 1] - t[i])
        return pim

    def _monitor_step(self, kf, kf_raw, R, v, wind, bias, corr, speed_hint, pd_pred, z_bias):
        """Innovations, tests and decisions for the keyframe, before its rows are built: a sensor the
        monitor holds out is not fused from this keyframe on. kf: the keyframe as the graph will use it
        (the static substitute when the static port is out), kf_raw: as logged (the static port's test)."""
        healthy = not self._held and all(h.state == "healthy" for h in self.monitor.sensors.values())
        innov = self._innovations.air_data(kf, R, v, wind, bias, corr, speed_hint, self._last_corr_cov,
                                           learn_wind=healthy)
        st = self._innovations.static(kf_raw, pd_pred, z_bias, R, self._last_cov)
        if st is not None:
            innov["static"] = st
        # the twin's corrections stop learning while part of its reference is held out: it predicts less well
        if self._held and not self._air_data_present(kf):
            self._held_since = kf.t if self._held_since is None else self._held_since
        else:
            self._held_since = None
        held_for = 0.0 if self._held_since is None else kf.t - self._held_since
        speed = float(np.linalg.norm(v))
        condition = (math.atan2(R[2, 1], R[2, 2]), math.asin(max(-1.0, min(1.0, -float(v[2]) / speed)))
                     if speed > 1.0 else 0.0)
        events = self.monitor.update(kf.t, innov, held_for, condition, output_runs(kf_raw))
        if self.cfg.use_twin and self._last_corr_cov is not None:
            # the corrections' prior variance grows with their random walk [c^2]
            q = self.cfg.twin_correction_rw ** 2 * (kf.t - self.monitor.t0)
            events += self.monitor.check_file(kf.t, corr, self._last_corr_cov, 1.0 + q, self.twin.correction_names)
        for e in events:
            log.info("t = %.2f s: %s %s (%s)", e.t, e.sensor, e.event, e.test)
        for sensor in innov:
            if self.monitor.is_fused(sensor):
                self._held.discard(sensor)
            else:
                self._held.add(sensor)

    def _sensor_factors(self, k: int, kf: Keyframe, graph, speed_hint: float, R_pred: np.ndarray,
                        c: np.ndarray) -> None:
        """The GPS velocity prior and the stacked keyframe factor of keyframe k; c: the twin's corrections
        as last solved, the twin rows' constants where the air data are gone."""
        mon = self.monitor
        # where the twin carries the air data alone it weighs what its model error says it is worth
        floor = None if self._air_data_present(kf) or self._twin_model_error is None else self._twin_model_error
        if floor is not None and (scale := self.twin_model_error_scale()) is not None:
            floor = floor * scale
        if floor is not None:
            # beyond the speeds and throttles the fit saw, the twin's thrust is an extrapolation
            use_tas, use_throttle = self._span_inputs
            throttle = kf.controls[3] if kf.controls is not None and use_throttle else None
            span = (self.cfg.twin_span_min_tas, self.cfg.twin_span_min_throttle)
            floor = floor * self._model_error.extrapolation(speed_hint if use_tas else None, throttle,
                                                            self._throttle_order, span)
        rows = self.rows.air_rows(kf, speed_hint, self.is_fused, mon.inflation if mon is not None else None,
                                  mon.twin_row_inflation if mon is not None else 1.0, floor)
        for r in rows:
            if isinstance(r, TwinRow):
                self._twin_samples[k] = r.sample
        if kf.gps is not None:
            graph.add(gtsam.PriorFactorVector(V(k), self.rows.gps_velocity(kf, R_pred),
                                              gtsam.noiseModel.Diagonal.Sigmas(np.asarray(self.cfg.gps_vel_sigma))))
        rows += self.rows.navigation_rows(kf, self.is_fused("static"))
        if rows:
            # without air data the corrections are not observable, yet left as variables they kept
            # learning from the wind's prior (gusts reverting to a mean make the flow angles look
            # kinematically known): on the Navion's 19-minute outage every slope grew, the estimated
            # alpha and beta shrank to 0.8 of the truth's, and their sigmas claimed the drift was known.
            # The rows take them as last solved, not as at the loss: the last healthy keyframes go on
            # converging in the window (on a 40 s Navion flight with 20 s of air data, the loss's values
            # gave 0.47 m/s of TAS error, the last solved 0.19)
            held = None if self._air_data_present(kf) else c
            graph.add(keyframe_factor(keyframe_keys(k), rows, self.twin, self.frame.alt0, self._m_ned,
                                      self.mag_scale, self._kernel, held))

    def _between_factors(self, k: int, kf: Keyframe, dt: float, graph, pim) -> None:
        cfg = self.cfg
        graph.add(gtsam.CombinedImuFactor(X(k - 1), V(k - 1), X(k), V(k), B(k - 1), B(k), pim))
        s = math.sqrt(max(dt, 1e-3))
        # the gusts revert to the mean wind, which drifts slowly (factors.wind): with nothing that sees the
        # wind, its estimate stays near the mean's and its uncertainty bounded
        sigma = self._gust_sigma
        if not self._wind_seen(kf):
            own = self._flight_gusts()
            if own:
                # nothing sees the wind: its gusts are the flight's so far, with the configured time constant
                sigma = np.clip(np.sqrt(self._gust.value), cfg.wind_gust_sigma_min, self._gust_sigma)
            self._gust_used = "flight" if own else "configured"
        graph.add(wind_factor(W(k - 1), W(k), *wind_transition(sigma, self._gust_tau, self._mean_rw, dt)))
        graph.add(gtsam.BetweenFactorVector(Z(k - 1), Z(k), np.zeros(2), gtsam.noiseModel.Diagonal.Sigmas(
            np.array([cfg.baro_bias_rw, cfg.gps_height_bias_rw]) * s)))
        # the twin's correction is learned while air data are fused and held (nearly frozen) without them
        hold = 1.0 if self._air_data_present(kf) else cfg.twin_correction_hold
        graph.add(gtsam.BetweenFactorVector(C(k - 1), C(k), np.zeros(self.n_corr), gtsam.noiseModel.Isotropic.Sigma(
            self.n_corr, cfg.twin_correction_rw * s * hold)))
        graph.add(gtsam.BetweenFactorVector(M(k - 1), M(k), np.zeros(3),
                                            gtsam.noiseModel.Isotropic.Sigma(3, cfg.hard_iron_rw * s / self.mag_scale)))

    def _priors(self, pose, vel, bias, wind, z0, h0, c0, graph) -> None:
        """Priors on keyframe 0's states (c0: the twin's correction, zero = the twin as its file says)."""
        cfg = self.cfg
        graph.add(gtsam.PriorFactorPose3(X(0), pose, gtsam.noiseModel.Diagonal.Sigmas(
            np.array([0.05, 0.05, 0.1, 3.0, 3.0, 5.0]))))
        graph.add(gtsam.PriorFactorVector(V(0), vel, gtsam.noiseModel.Isotropic.Sigma(3, 0.5)))
        graph.add(gtsam.PriorFactorConstantBias(B(0), bias, gtsam.noiseModel.Diagonal.Sigmas(
            np.array([0.1, 0.1, 0.1, 0.005, 0.005, 0.005]))))
        w0 = cfg.wind_prior_sigma
        graph.add(gtsam.PriorFactorVector(W(0), wind, gtsam.noiseModel.Diagonal.Sigmas(
            np.array([w0, w0, 0.1 * w0, w0, w0, cfg.wind_mean_prior_v]))))
        graph.add(gtsam.PriorFactorVector(Z(0), z0, gtsam.noiseModel.Diagonal.Sigmas(
            np.array([cfg.baro_bias_prior, cfg.gps_height_bias_prior]))))
        graph.add(gtsam.PriorFactorVector(C(0), c0, gtsam.noiseModel.Isotropic.Sigma(self.n_corr, 1.0)))
        graph.add(gtsam.PriorFactorVector(M(0), h0, gtsam.noiseModel.Isotropic.Sigma(
            3, cfg.hard_iron_prior / self.mag_scale)))

    # ------------------------------------------------------------ outputs

    def _output(self, k: int, t: float, state) -> tuple:
        """Keyframe k's output row, with 1-sigma from the smoother's joint marginal of pose, velocity and
        wind (and, for the monitor, the twin's corrections)."""
        sig = np.full(6, np.nan)
        if self._want_cov:
            try:
                # the first marginal after an update costs about as much as the update itself: with
                # covariance_every = n, keyframes in between reuse the last one (at most (n-1)/rate s old)
                if k % self.cfg.covariance_every == 0 or self._last_cov is None:
                    # every state of the keyframe: the smoother keeps it for a restart's prior
                    full = self._smoother.joint_marginal(keys(k))
                    self._smoother.remember(k, full)
                    self._last_cov = full[np.ix_(self._pvw, self._pvw)]   # pose, velocity, wind
                    cs = self._corr_slice
                    self._last_corr_cov = full[cs, cs] if self.monitor is not None else None
                sig = air_data_sigmas(state[0].rotation().matrix(), state[1], state[3][WIND], self._last_cov)
            except (RuntimeError, IndexError, ValueError):
                pass
        return output_row(t, state, sig, self.frame, self.mag_scale, self.twin, self._twin_samples.get(k))

    def _batch_estimate(self) -> Estimate:
        """Gauss-Newton over the whole log from the first pass's states; marginals by the chain recursion."""
        graph = gtsam.NonlinearFactorGraph()
        for g in self._factors:
            graph.push_back(g)
        vals = gtsam.Values()
        for k, st in enumerate(self._states):
            for key, val in zip(keys(k), st):
                vals.insert(key, val)
        vals, lin, lin_at = gauss_newton(graph, vals, self.cfg, self.counters)
        covs = None
        if self.cfg.covariance:
            covs = keyframe_marginals(lin, graph, vals, len(self._times), self.n_corr, self.counters)
        t1 = time.perf_counter()
        rows = []
        for k, t in enumerate(self._times):
            cov = covs[k] if covs is not None else NAN_COV
            state = state_from(vals, k)
            sig = air_data_sigmas(state[0].rotation().matrix(), state[1], state[3][WIND], cov[:12, :12])
            rows.append(output_row(t, state, sig, self.frame, self.mag_scale, self.twin, self._twin_samples.get(k)))
        self.counters["batch_output_seconds"] = time.perf_counter() - t1
        self.counters["batch_linearized_at"] = lin_at
        return estimate_of(rows)

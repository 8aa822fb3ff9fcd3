"""The estimator's and the fault monitor's settings: every threshold with its default and unit, in one
place. Plain dataclasses (no GTSAM): `airtwin estimate --config FILE` and `--monitor-config FILE` read TOML
files of these fields (dynamics.config.build: unknown keys and wrong types name the file and the field,
and each range check below names its field).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from airtwin.dynamics.config import require
from airtwin.factors import ROBUST_KERNELS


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
    # which coefficients the smoother corrects (graph.estimator.twin_corrections): "all" (intercepts, main
    # slopes, thrust), "intercepts" (each coefficient's intercept and the thrust), or "auto": intercepts for a
    # twin fitted to flight data (its file states a model error), all for any other
    twin_corrections: str = "auto"
    # beyond the fit's span of speeds and throttles (ModelError.extrapolation) its least half-width: an
    # autopilot's speed hold wanders by about 1 m/s, its throttle in level flight by a few per cent; a
    # span narrower than that (a throttle left alone) is the data's noise, not an envelope
    twin_span_min_tas: float = 2.0       # [m/s]
    twin_span_min_throttle: float = 0.05  # [-]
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
    # It is the short-time rate of the gusts (factors.wind): they revert to a slowly varying mean wind
    # with 1-sigma wind_gust_sigma_h/_v, so their time constant is 2 sigma^2 / rate^2 (0.9 s, 2 s).
    # Above a few hundred metres Dryden turbulence is isotropic: moderate turbulence at 500-800 m has
    # vertical gusts of 2.9 m/s rms (survey-20min); a 1.5 m/s vertical sigma held the Navion's outage
    # vertical wind too tight and doubled its TAS error (0.45 against 0.24 m/s at 3 m/s).
    # Without air data the wind's uncertainty then stays bounded, and the vertical wind returns to the
    # mean's, which starts at zero (wind_mean_prior_v) and drifts at wind_mean_rw_v.
    wind_rw_h: float = 3.0
    wind_rw_v: float = 3.0
    wind_gust_sigma_h: float = 2.0       # [m/s]
    wind_gust_sigma_v: float = 3.0       # [m/s]
    wind_mean_rw_h: float = 0.1          # the mean wind's random walk [m/s/sqrt(s)] (shear met in climbs)
    wind_mean_rw_v: float = 0.01         # [m/s/sqrt(s)]
    wind_prior_sigma: float = 10.0       # [m/s] the horizontal wind at the start
    wind_mean_prior_v: float = 0.5       # [m/s] the mean vertical wind at the start (near zero)
    # where nothing sees the wind (wind_gust_from_flight true; None: as the twin's validation chose, else
    # false), its gusts are those of the flight so far: the rms of the estimated gust
    # (wind less mean wind) while air data were fused after the first wind_gust_settle seconds (the wind
    # estimate's settling), averaged over up to wind_gust_learn_time, kept within
    # wind_gust_sigma_min and the configured sigmas; their time constant stays the configured one. The
    # configured sigmas are near moderate turbulence's (2.6-2.9 m/s): in light turbulence they let a twin
    # identified on a routine flight pull the wind 2 m/s where it held within 0.5; but one identified on a designed
    # flight tracks the gusts better with them (its model error, white-equivalent, overstates its error at
    # the gusts' time scales). So the validation replays both and keeps the better.
    wind_gust_from_flight: bool | None = None
    wind_gust_learn_time: float = 120.0  # [s]
    wind_gust_settle: float = 10.0       # [s]
    wind_gust_sigma_min: float = 0.3     # [m/s]
    # the validation's choice of the flight's gusts holds for a flight whose learned horizontal gust rms is
    # at most this many times its validation flights' (the twin file's [validation] gust_sigma_h); in
    # rougher air the configured gusts are used
    wind_gust_alike: float = 1.5         # [-]
    # an identified twin's model error (its file's [model_error]) is what its identification's flights
    # showed; the flight estimated may have what those lacked (turbulence whose moments the model does not
    # have, manoeuvres it was not fitted on). While the full air data are fused, after wind_gust_settle, the
    # twin's rows are evaluated at the estimate and their rms (each less its running mean, over up to
    # twin_model_error_learn_time) compared with the same on those flights (ModelError.force_rms,
    # moment_rms): where the twin carries the air data alone each row's model error is scaled by
    # max(1, this flight's rms / theirs), once twin_model_error_learn_min seconds of rows are in: the
    # moment rows ("moments", the default), every row ("all") or none ("off"). The force rows' rms at the
    # estimate grows in turbulence with the estimate's own alpha and beta error (lift and side force are
    # steep in them), not only with the model's: scaled too, they made the twin weigh too little (JSBSim
    # twin benchmark, moderate turbulence, c172p, c172x, DHC-6: TAS 0.68, 0.70, 0.53 m/s with the moments
    # alone, 0.75, 0.74, 0.60 with all).
    twin_model_error_from_flight: str = "moments"
    twin_model_error_learn_time: float = 120.0  # [s] (inf: the whole flight so far, equally weighted)
    twin_model_error_learn_min: float = 20.0    # [s]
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
        require(self.mode in ("online", "batch"), "mode", self.mode, "online or batch")
        require(self.factorization in ("CHOLESKY", "QR"), "factorization", self.factorization, "CHOLESKY or QR")
        require(self.twin_corrections in ("auto", "all", "intercepts"), "twin_corrections", self.twin_corrections,
                "auto, all or intercepts")
        require(self.twin_model_error_from_flight in ("moments", "all", "off"), "twin_model_error_from_flight",
                self.twin_model_error_from_flight, "moments, all or off")
        require(self.robust_kernel == "none" or self.robust_kernel in ROBUST_KERNELS, "robust_kernel",
                self.robust_kernel, f"none or one of {', '.join(ROBUST_KERNELS)}")
        require(1.0 <= self.keyframe_rate <= 50.0, "keyframe_rate", self.keyframe_rate, "within 1..50 Hz")
        for name in ("lag", "pitot_sigma", "vane_sigma", "mag_sigma", "baro_sigma", "accel_noise", "gyro_noise",
                     "robust_k", "wind_prior_sigma", "hard_iron_prior", "twin_force_sigma", "twin_moment_sigma",
                     "gps_pos_sigma", "gps_vel_sigma", "twin_uncertainty", "integration_sigma", "baro_bias_prior",
                     "gps_height_bias_prior", "batch_init_lag", "wind_rw_h", "wind_rw_v", "wind_gust_sigma_h",
                     "wind_gust_sigma_v", "wind_mean_rw_h", "wind_mean_rw_v", "wind_mean_prior_v",
                     "wind_gust_learn_time", "wind_gust_sigma_min", "wind_gust_settle", "wind_gust_alike",
                     "twin_model_error_learn_min", "twin_model_error_learn_time", "twin_span_min_tas",
                     "twin_span_min_throttle"):
            v = getattr(self, name)
            require(all(x > 0 for x in (v if isinstance(v, tuple) else (v,))), name, v, "> 0")
        for name in ("baro_bias_rw", "gps_height_bias_rw", "accel_bias_rw",
                     "gyro_bias_rw", "hard_iron_rw", "twin_correction_rw", "twin_correction_hold",
                     "pitot_sigma_floor", "vane_sigma_floor", "marginalize_every", "min_airspeed", "imu_period",
                     "batch_tolerance", "batch_iterations"):
            require(getattr(self, name) >= 0, name, getattr(self, name), ">= 0")
        for name in ("relinearize_skip", "covariance_every"):
            require(getattr(self, name) >= 1, name, getattr(self, name), ">= 1")
        require(self.relinearize_threshold > 0, "relinearize_threshold", self.relinearize_threshold, "> 0")


#: the monitor's whitening per sensor kind (MonitorConfig.whiten_phi, whiten_scale) [-]
WHITEN_PHI = {"pitot": 0.0, "alpha": 0.04, "beta": 0.05, "static": 0.11}
WHITEN_SCALE = {"pitot": 0.5, "alpha": 0.75, "beta": 0.65, "static": 0.25}

#: the monitor's tests (graph.monitor, one class each), by name (MonitorConfig.tests)
MONITOR_TESTS = ("instant", "window", "glrt", "cusum", "ewma", "floating")

#: what a live run changes of the defaults (airtwin live; a --config file overrides them): latency counts
#: more than throughput there, and iSAM2's relinearisation check every 3rd update instead of every 10th
#: spreads the work (benchmarks/live.py: step p99 81 ms against 89 ms on paper-200s)
LIVE_SETTINGS = {"relinearize_skip": 3}


@dataclass(frozen=True)
class MonitorConfig:
    """Every threshold of the monitor, with its unit; false-alarm probabilities are per sensor. The twin's
    prediction of the air data takes the estimator's twin sigmas (EstimatorConfig.twin_force_sigma,
    twin_moment_sigma): one model error, one number."""

    false_alarms_per_hour: float = 1e-3  # designed false-alarm rate of a healthy sensor, shared by its 5 tests [1/h]
    settle_time: float = 30.0            # no test before the estimator has run this long (start-up) [s]
    hard_sigma: float = 8.0              # instant |z| beyond this isolates at once [sigma]
    accumulate_clip: float = 4.0         # the accumulating tests (window, GLRT, CUSUM, EWMA) take z clipped to
                                         # +- this: one outlier is the instant test's, a sustained shift theirs [sigma]
    confirm_time: float = 0.3            # a suspicion this long becomes a failure [s]
    hold_time: float = 3.0               # all tests quiet this long before re-admission [s]
    readmit_fraction: float = 0.5        # "quiet": every statistic below this fraction of its threshold
    readmit_sigma: float = 3.0           # isolated: a keyframe with |z| beyond this restarts the tests and the hold [sigma]
    readmit_level: float = 1.0           # isolated: ... or the innovation's level (not whitened, 1 s mean) beyond this [sigma]
    window: float = 3.0                  # window of the window-sum and GLRT tests [s]
    cusum_shift: float = 1.0             # mean shift the CUSUM is tuned to [sigma]
    ewma_lambda: float = 0.05            # EWMA weight of the newest keyframe
    # whitening (AR(1) coefficient and scale of the normalised innovation): phi fitted on healthy flights
    # (benchmarks/monitor.py: survey-20min, moderate turbulence, twin 10-20 % off), the scales wider than
    # that fit, set on the false-alarm campaign (docs/monitor.md)
    # (a file's table replaces the kinds it names: [whiten_scale] pitot = 0.6 keeps the others' defaults)
    whiten_phi: dict[str, float] = field(default_factory=lambda: dict(WHITEN_PHI))
    whiten_scale: dict[str, float] = field(default_factory=lambda: dict(WHITEN_SCALE))
    static_sigma_floor: float = 1.0      # the static port's innovation: altitude model error floor [m]
    # pressure altitude minus GPS height wanders by a metre over tens of seconds on a healthy aircraft
    # (static source error with the flight condition, the GPS height's own drift): the static channel's
    # mean follows it with this time constant; a port blocked in a climb departs at the climb rate [s]
    static_drift_time: float = 20.0
    tests: tuple[str, ...] = ("instant", "window", "glrt", "cusum", "ewma")  # which run (MONITOR_TESTS)
    floating_window: float = 10.0        # the floating limiter's window of recent mean and spread [s]
    # accommodation: "exclude" holds a suspect sensor's rows out of the graph at once; "modulate" keeps
    # fusing it with its rows' sigmas multiplied by (ratio / modulate_from), capped at modulate_max, where
    # ratio is its worst test statistic over that test's threshold (graded: a degrading sensor fades out,
    # a recovering one fades back in); either way a confirmed failure is excluded
    accommodation: str = "exclude"
    modulate_from: float = 0.5           # [-] of a threshold
    modulate_max: float = 30.0           # [-] largest sigma multiple before exclusion
    # arming and adaptive normalisation of each channel (one reference's view of one sensor)
    arm_time: float = 30.0               # a channel decides nothing before this long of samples on this flight [s]
    adapt_time: float = 120.0            # time constant of the channel's mean, scale and AR(1) fit [s] (0: fixed)
    max_scale: float = 6.0               # a channel whose fitted scale exceeds this never arms: not validated [-]
    gate_sigma: float = 4.0              # a sample beyond this |z| does not teach the normalisation [sigma] ...
    gate_level: float = 3.0              # ... nor one whose level |r - m| / scale is beyond this [sigma]
    phi_max: float = 0.95                # largest AR(1) coefficient of the whitening [-]
    # the kinematic channel: each Pitot and vane against GPS velocity minus a slowly varying wind
    kinematic: bool = True
    kinematic_sigma: float = 1.0         # the gusts' air velocity the reference cannot know, per axis [m/s]
    kinematic_scale: float = 0.5         # floor of the kinematic channels' fitted scale [-]
    wind_time: float = 20.0              # time constant of the kinematic reference's wind [s]
    wind_drift: float = 0.1              # the mean wind's drift while that wind is held [m/s/sqrt(s)]
    # a GPS receiver's velocity lags by its latency tau, off by -tau a (a: the acceleration, NED); a log that
    # states the receiver's delay has it compensated (graph.keyframes), one that does not leaves tau unknown:
    # the reference's covariance then holds (kinematic_latency a)(kinematic_latency a)^T (a turn's 5 m/s^2
    # and 0.25 s are 1.3 m/s, 1.3 deg of sideslip at 55 m/s)
    kinematic_latency: float = 0.3       # [s]
    # the twin's validated envelope: its error follows the flight condition (a turn, a climb), so its
    # channels keep a mean per condition bin, learned once seen this long, and judge a bin not seen yet
    # with the flight's mean and envelope_widen times the scale, never trusted alone there (inf: do not
    # judge it; the kinematic channel decides there alone)
    envelope_dwell: float = 10.0         # [s]
    envelope_widen: float = 2.0          # [-]
    static_envelope_widen: float = 3.0   # the static port's channel, keyed alike [-]
    envelope_bank: float = math.radians(10.0)   # bank-angle bin [rad]
    envelope_gamma: float = math.radians(3.0)   # flight-path-angle bin [rad] (wider than turbulence moves it)
    # the twin under suspicion
    twin_validated_fit: float = 1.2      # the twin, not re-arming, in a condition it has learned, that fits a sensor
                                         # within this multiple of its shipped scale decides alone on it [-]
    twin_trust_fit: float = 4.0          # ... one that fits it within this multiple is trusted on it: its word
                                         # alone decides ... [-]
    twin_alone_sigma: float = 3.0        # ... where it claims an offset of this many of its sigmas [sigma]
    twin_alone_keyframes: int = 2        # the twin's word alone decides only once it has held this many keyframes
                                         # running, its claimed offset of one sign (one keyframe's glitch in its inputs
                                         # moves its solution, a manoeuvre's transient swings it both ways; a fault holds) [-]
    twin_confirm_time: float = 1.0       # the twin's word alone confirms a failure after this long [s]
    corroborate_sigma: float = 1.5       # ... and the kinematic channel must see the offset by this many of its sigmas [sigma]
    refute_sigma: float = 3.0            # the kinematic channel refutes the twin's claim against a sensor when the
                                         # two predictions differ by this many kinematic sigmas, and a trusted
                                         # twin the kinematic channel's by this many twin sigmas [sigma] ...
    refute_unseen_widen: float = 3.0     # ... times this in a flight condition the twin has not learned [-]
    twin_fit_limit: float = 3.0          # a twin whose channels fit this many times their shipped scales is degraded [-]
    twin_widen: float = 1.5              # each time the twin is found degraded its channels widen by this [-]
    twin_max_widen: float = 4.0          # ... up to this multiple; its rows in the graph widen alike [-]
    # the twin's file against the flight: its learned corrections c (in units of the file's stated 1-sigma)
    # are, if the file is right, N(0, I - P) in the directions the flight informs (P: their covariance);
    # c' (I - P)^+ c beyond the chi-square quantile 1 - twin_file_p for twin_file_time: the file is off
    twin_file_p: float = 1e-3            # the test's false-alarm probability for a file within its claim [-]
    twin_file_min_info: float = 0.1      # directions whose variance the flight reduced by less are not tested [-]
    twin_file_time: float = 5.0          # the exceedance must last this long [s]
    # the frozen-output check: a reading exactly unchanged (a stuck transducer, a logger repeating its last
    # value) for a run of samples that, at the repeat rate the sensor showed on this flight, has a
    # probability below frozen_p, and for at least frozen_min_time, isolates the sensor at once
    frozen: bool = True
    frozen_p: float = 1e-9               # probability of such a run on a healthy sensor [-]
    frozen_min_time: float = 0.5         # and at least this long unchanged [s]
    held_scale: float = 1.5              # while the twin's learning is held (part of its air-data reference
                                         # out), the whitening scales grow to this multiple [-] ...
    held_ramp: float = 30.0              # ... linearly over this time from the hold's start [s]

    def __post_init__(self):
        require(0 < self.false_alarms_per_hour < 3600, "false_alarms_per_hour", self.false_alarms_per_hour,
                "in (0, 3600)")
        for name in ("hard_sigma", "accumulate_clip", "window", "readmit_sigma", "readmit_level", "held_ramp", "cusum_shift"):
            require(getattr(self, name) > 0, name, getattr(self, name), "> 0")
        for name in ("confirm_time", "hold_time", "settle_time", "static_sigma_floor", "twin_confirm_time"):
            require(getattr(self, name) >= 0, name, getattr(self, name), ">= 0")
        require(0 < self.readmit_fraction <= 1, "readmit_fraction", self.readmit_fraction, "in (0, 1]")
        require(0 < self.ewma_lambda < 1, "ewma_lambda", self.ewma_lambda, "in (0, 1)")
        require(self.held_scale >= 1, "held_scale", self.held_scale, ">= 1")
        require(isinstance(self.twin_alone_keyframes, int) and self.twin_alone_keyframes >= 1, "twin_alone_keyframes",
                self.twin_alone_keyframes, "a whole number >= 1")
        require(len(self.tests) > 0 and all(t in MONITOR_TESTS for t in self.tests), "tests", self.tests,
                f"a non-empty list of {', '.join(MONITOR_TESTS)}")
        require(self.accommodation in ("exclude", "modulate"), "accommodation", self.accommodation,
                "exclude or modulate")
        for name in ("floating_window", "kinematic_sigma", "kinematic_scale", "wind_time", "refute_sigma",
                     "gate_sigma", "gate_level", "max_scale", "static_drift_time",
                     "envelope_bank", "envelope_gamma", "corroborate_sigma",
                     "twin_trust_fit", "twin_alone_sigma", "twin_validated_fit"):
            require(getattr(self, name) > 0, name, getattr(self, name), "> 0")
        require(0 < self.frozen_p < 1, "frozen_p", self.frozen_p, "in (0, 1)")
        for name in ("arm_time", "adapt_time", "wind_drift", "kinematic_latency", "envelope_dwell", "frozen_min_time", "twin_file_time"):
            require(getattr(self, name) >= 0, name, getattr(self, name), ">= 0")
        for name in ("modulate_from", "twin_file_p", "twin_file_min_info"):
            require(0 < getattr(self, name) <= 1, name, getattr(self, name), "in (0, 1]")
        for name in ("modulate_max", "twin_widen", "twin_max_widen", "envelope_widen", "twin_fit_limit", "refute_unseen_widen",
                     "static_envelope_widen"):
            require(getattr(self, name) >= 1, name, getattr(self, name), ">= 1")
        require(0 <= self.phi_max < 1, "phi_max", self.phi_max, "in [0, 1)")
        for name, default in (("whiten_phi", WHITEN_PHI), ("whiten_scale", WHITEN_SCALE)):
            given = getattr(self, name)
            for kind in given:
                require(kind in default, f"{name}.{kind}", kind, f"one of the sensor kinds {', '.join(default)}")
            object.__setattr__(self, name, {**default, **given})
        for kind, v in self.whiten_phi.items():
            require(-1 < float(v) < 1, f"whiten_phi.{kind}", v, "in (-1, 1)")
        for kind, v in self.whiten_scale.items():
            require(float(v) > 0, f"whiten_scale.{kind}", v, "> 0")

"""The air-data fault monitor: innovations against the digital twin, statistical tests, decisions.

Innovation. At each keyframe, before its measurements enter the graph, the twin predicts every air-data
measurement from the IMU and the navigation state alone: the air-relative velocity u (body) that best
explains the keyframe's specific force and angular acceleration through the aircraft model (the twin's
force and moment rows, with the learned coefficient corrections; Gauss-Newton on the 6 rows), with its
covariance P_u = (D^T W D)^-1. No air-data sensor enters that prediction, so each sensor's innovation
depends on that sensor alone (a common-mode failure of every Pitot shows in every Pitot's innovation,
where voting among them sees nothing):

    Pitot i:  nu = qc_i - qc(|u + omega x r_i|, p, T)      S = h P_u h^T + sigma_qc^2     [Pa]
    vanes:    nu = angle - (1 + k) angle(u + omega x r)     S = h P_u h^T + sigma^2        [rad]

The normalised innovation r = nu / sqrt(S) is autocorrelated (turbulence and the twin's model error move
neighbouring keyframes alike); it is whitened by an AR(1) fit on healthy data, z = (r - phi r_prev) /
(s sqrt(1 - phi^2)), so that z ~ N(0, 1), white, on a healthy sensor.

Tests on z (each a class with its statistic and a threshold from a false-alarm probability):
  instant    chi-square of one keyframe, z^2 (dof 1)
  window     sum of z^2 over the last n keyframes (dof n)
  cusum      two-sided CUSUM for a mean shift of `cusum_shift` sigmas
  ewma       exponentially weighted mean of z
  glrt       generalised likelihood ratio for a constant bias over the window: (sum z)^2 / n (dof 1)

Decisions per sensor (SensorHealth): healthy -> suspect (a test fires: the sensor's rows are held out of
the graph from that keyframe on, tentatively) -> failed and isolated (the suspicion lasts confirm_time,
or the instant test fires beyond its hard threshold) -> readmitted (every statistic below readmit_fraction
of its threshold for hold_time; while isolated, a keyframe beyond readmit_sigma restarts the tests, so that
they judge the sensor on its keyframes since the fault's last trace). A suspicion that clears before confirmation returns to healthy (and
the rows are fused again). Every change is an Event.
"""
from __future__ import annotations

import math
from array import array
from collections import deque
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy import stats

from airtwin.factors.air_data import pitot_row, vane_row
from airtwin.factors.kinematics import airspeed_angles
from airtwin.factors.twin import ImuSample, TwinModel, twin_rows
from airtwin.graph.config import MonitorConfig

HEALTHY, SUSPECT, ISOLATED = "healthy", "suspect", "isolated"
FROZEN = "output:frozen"    # the test name of the frozen-output check (the evidence is the sensor's own output)
NOT_ARMED, DEGRADED = "not armed", "degraded"


@dataclass(frozen=True)
class Event:
    t: float
    sensor: str
    event: str          # suspect | failed | isolated | readmitted | cleared | common_mode | degraded (the twin)
    test: str           # the test that decided it ("" when none)


def pitot_sensor_name(col: str) -> str:
    """pitot.csv column -> sensor name: qc -> pitot_1, qc_2 -> pitot_2."""
    return "pitot_1" if col == "qc" else "pitot_" + col[3:]


def output_runs(kf) -> dict:
    """A keyframe's repeats of each air-data output (Keyframe.unchanged) by sensor name, for the
    frozen-output check."""
    names = {"alpha": "alpha_vane", "beta": "beta_vane", "p": "static"}
    return {names.get(col) or pitot_sensor_name(col): v for col, v in kf.unchanged.items()}


#: the tests that judge one keyframe's z against a band (the others accumulate, and take z clipped)
OUTLIER_TESTS = ("instant", "floating")

#: the air-data kind each twin row mostly carries (force X, Y, Z; moment L, M, N): the X force (thrust minus
#: drag) the airspeed, the lift and pitching moment alpha, the side force, rolling and yawing moments beta.
#: A twin that predicts one kind worse than it claims has those rows widened, not all six (its thrust and
#: drag off, its lift may still help alpha)
TWIN_ROW_KIND = ("pitot", "beta", "alpha", "beta", "alpha", "beta")


@lru_cache(maxsize=64)
def _chi2_isf(p: float, dof: int) -> float:
    """The chi-square quantile exceeded with probability p (the file check asks it every keyframe)."""
    return float(stats.chi2.isf(p, dof))


def sensor_kind(sensor: str) -> str:
    return "pitot" if sensor.startswith("pitot") else sensor.split("_")[0]


# ------------------------------------------------------------------ the twin's air data

def twin_air_velocity(twin: TwinModel, u0, sample: ImuSample, corr, force_sigma, moment_sigma,
                      iterations: int = 3, corr_cov=None):
    """The body air-relative velocity u [m/s] that best explains the keyframe's IMU through the twin
    (sample.f_imu bias-corrected), and its covariance (3x3): Gauss-Newton on the twin's 6 rows
    (factors.twin.twin_rows, sigmas force_sigma [m/s^2], moment_sigma [rad/s^2]) from u0. With corr_cov,
    the covariance of the twin's corrections, their uncertainty is carried into u's
    (du/dc = -H^-1 D^T W dE/dc): wide while the twin is still learning, tight once it has. None when
    degenerate (slower than 5 m/s, a singular system)."""
    w = 1.0 / np.concatenate([force_sigma, moment_sigma]) ** 2
    u = np.asarray(u0, dtype=float).copy()
    for _ in range(iterations):
        if not airspeed_angles(u)[0] > 5.0:
            return None
        tw = twin_rows(twin, u, sample, corr)
        D = tw.D
        H = D.T @ (w[:, None] * D)
        try:
            du = -np.linalg.solve(H, D.T @ (w * tw.e))
        except np.linalg.LinAlgError:
            return None
        u = u + du
        if float(du @ du) < 1e-8:
            break
    try:
        P = np.linalg.inv(H)
    except np.linalg.LinAlgError:
        return None
    if corr_cov is not None:
        G = -P @ (D.T @ (w[:, None] * tw.Jc))
        P = P + G @ corr_cov @ G.T
    return u, P


def pitot_innovation(u, P, qc, p, T, wr, sigma):
    """(nu [Pa], S [Pa^2]) of one Pitot against the twin's air velocity u (body) with covariance P:
    nu = -pitot_row's error, S = h P h^T + sigma^2 (h: its de/du)."""
    e, h = pitot_row(u, wr, qc, p, T)
    return -e, float(h @ P @ h) + sigma * sigma


def vane_innovation(u, P, angle, gain, wr, sigma, which: str):
    """(nu [rad], S [rad^2]) of the alpha or beta vane against the twin's air velocity (vane_row)."""
    e, h = vane_row(u, wr, angle, 1.0 + gain, which)
    return -e, float(h @ P @ h) + sigma * sigma


# ------------------------------------------------------------------ tests

class _Test:
    name = ""

    def __init__(self, p: float):
        self.p = p

    def reset(self):
        pass


class InstantChiSquare(_Test):
    """z^2 of one keyframe against chi2(1)."""
    name = "instant"

    def __init__(self, p):
        super().__init__(p)
        self.threshold = float(stats.chi2.isf(p, 1))

    def update(self, z):
        return z * z


class WindowSum(_Test):
    """sum of z^2 over the last n keyframes against chi2(n); while the window fills after a reset, the sum
    of the m keyframes it holds against chi2(m), reported on the chi2(n) scale (sum x q_n / q_m)."""
    name = "window"

    def __init__(self, p, n):
        super().__init__(p)
        self.n, self.threshold = n, float(stats.chi2.isf(p, n))
        self._scale = self.threshold / stats.chi2.isf(p, np.arange(1, n + 1))
        self.reset()

    def reset(self):
        self.buf, self.i, self.sum, self.count = np.zeros(self.n), 0, 0.0, 0

    def update(self, z):
        self.sum += z * z - self.buf[self.i]
        self.buf[self.i] = z * z
        self.i = (self.i + 1) % self.n
        self.count = min(self.count + 1, self.n)
        return self.sum * self._scale[self.count - 1]


class Glrt(_Test):
    """GLRT for a constant bias over the last n keyframes: (sum z)^2 / n against chi2(1) (over the m it
    holds while it fills after a reset: (sum z)^2 / m, chi2(1) as well)."""
    name = "glrt"

    def __init__(self, p, n):
        super().__init__(p)
        self.n, self.threshold = n, float(stats.chi2.isf(p, 1))
        self.reset()

    def reset(self):
        self.buf, self.i, self.sum, self.count = np.zeros(self.n), 0, 0.0, 0

    def update(self, z):
        self.sum += z - self.buf[self.i]
        self.buf[self.i] = z
        self.i = (self.i + 1) % self.n
        self.count = min(self.count + 1, self.n)
        return self.sum * self.sum / self.count


class Cusum(_Test):
    """Two-sided CUSUM for a mean shift of `shift` sigmas: g = max(0, g +- z - shift / 2); the threshold h
    gives an average run length of 1/p keyframes between false alarms (Siegmund's approximation)."""
    name = "cusum"

    def __init__(self, p, shift):
        super().__init__(p)
        self.k = shift / 2.0
        arl = 1.0 / p
        # Siegmund: ARL0 = (exp(2 k (h + 1.166)) - 2 k (h + 1.166) - 1) / (2 k^2), one side; two sides
        # halve it, so each side needs 2 / p. Increasing in h: bisection.
        target = 2.0 * arl

        def arl0(h):
            b = 2.0 * self.k * (h + 1.166)
            return (math.exp(min(b, 700.0)) - b - 1.0) / (2.0 * self.k ** 2)
        lo, hi = 0.0, 1.0
        while arl0(hi) < target:
            hi *= 2.0
        for _ in range(100):
            h = 0.5 * (lo + hi)
            lo, hi = (h, hi) if arl0(h) < target else (lo, h)
        h = hi
        self.threshold = h
        self.reset()

    def reset(self):
        self.gp = self.gm = 0.0

    def update(self, z):
        self.gp = max(0.0, self.gp + z - self.k)
        self.gm = max(0.0, self.gm - z - self.k)
        return max(self.gp, self.gm)


class Ewma(_Test):
    """|EWMA of z| against its stationary sigma sqrt(lambda / (2 - lambda)) times a Gaussian quantile."""
    name = "ewma"

    def __init__(self, p, lam):
        super().__init__(p)
        self.lam = lam
        # an alarm is the start of a run of keyframes beyond the threshold; at the monitor's levels (5-6
        # of the EWMA's sigmas) such a run lasts about one keyframe, so the per-keyframe exceedance
        # probability is the alarm rate (conservative: at p = 1e-3, where runs are longer, the alarm rate
        # measures 0.4 p; tests/test_monitor.py)
        self.threshold = float(stats.norm.isf(p / 2.0)) * math.sqrt(lam / (2.0 - lam))
        self.reset()

    def reset(self):
        self.m = 0.0

    def update(self, z):
        self.m = self.lam * z + (1.0 - self.lam) * self.m
        return abs(self.m)


class FloatingLimiter(_Test):
    """The floating limiter (Napolitano et al.; Balzano et al. 2018): a threshold that follows the
    residual's recent mean and spread, |z - mean_n| / std_n over the previous n keyframes, against the
    Student-t quantile at p (n - 1 dof, times sqrt(1 + 1/n): a new sample against a sample's mean and
    spread); it sees onsets (a jump out of the recent band) and floats up with a slow drift. Needs 10
    keyframes after a reset; the spread is floored at 0.5 (a quiet spell must not make noise an alarm)."""
    name = "floating"
    MIN = 10

    def __init__(self, p, n):
        super().__init__(p)
        self.n = max(n, self.MIN + 1)
        self.threshold = float(stats.t.isf(p / 2.0, self.n - 1)) * math.sqrt(1.0 + 1.0 / self.n)
        self.reset()

    def reset(self):
        self.buf, self.i, self.count, self.s1, self.s2 = np.zeros(self.n), 0, 0, 0.0, 0.0

    def update(self, z):
        out = 0.0
        if self.count >= self.MIN:
            m = self.s1 / self.count
            sd = max(math.sqrt(max(self.s2 / self.count - m * m, 0.0) * self.count / (self.count - 1)), 0.5)
            out = abs(z - m) / sd
        if self.count == self.n:
            old = self.buf[self.i]
            self.s1 -= old
            self.s2 -= old * old
        self.buf[self.i] = z
        self.s1 += z
        self.s2 += z * z
        self.i = (self.i + 1) % self.n
        self.count = min(self.count + 1, self.n)
        return out


def make_tests(cfg: MonitorConfig, rate: float) -> list[_Test]:
    """The tests cfg.tests names, sharing the designed false-alarm rate (Bonferroni)."""
    p = cfg.false_alarms_per_hour / (3600.0 * rate) / len(cfg.tests)
    n = max(2, int(round(cfg.window * rate)))
    make = {"instant": lambda: InstantChiSquare(p), "window": lambda: WindowSum(p, n), "glrt": lambda: Glrt(p, n),
            "cusum": lambda: Cusum(p, cfg.cusum_shift), "ewma": lambda: Ewma(p, cfg.ewma_lambda),
            "floating": lambda: FloatingLimiter(p, int(round(cfg.floating_window * rate)))}
    return [make[name]() for name in cfg.tests]


# ------------------------------------------------------------------ channels

TWIN, KINEMATIC = "twin", "kinematic"


@dataclass
class Verdict:
    """One channel's view of one keyframe: z [sigma], the first test over its threshold (None), |z| beyond
    hard_sigma, every statistic below readmit_fraction of its threshold, the worst statistic over its
    threshold [-], the innovation nu and its sigma sqrt(S) x scale [the sensor's unit]."""
    armed: bool
    z: float
    fired: str | None
    hard: bool
    quiet: bool
    ratio: float
    worst: tuple
    nu: float
    sigma: float
    level: float = 0.0    # (r - m) / scale: the innovation itself, where whitening (phi >= 0.5) hides an offset [sigma]
    offset: float = 0.0   # (r - m) sqrt(S): the innovation less the channel's learned mean [the sensor's unit]
    seen: bool = True     # the flight condition is one the channel has learned (Channel.validated)


class Channel:
    """One reference's view of one sensor (the twin's prediction, or the kinematic one): the normalised
    innovation r = nu / sqrt(S), its normalisation on this flight and the tests.

        e = (r - m) - phi (r_prev - m),      z = e / sqrt(v_e F)

    m is the mean of r on this flight, phi its lag-1 autocorrelation, v_e the variance of e and F its
    long-run factor: n var(mean of n consecutive e) / v_e over the tests' window (n = window x rate), 1 for
    white e. A reference's error is rarely white (a twin's model error follows the flight condition for
    seconds, the gusts the kinematic reference cannot know last longer than a keyframe), and the window,
    GLRT, CUSUM and EWMA tests add up keyframes: without F they read a slow wander as a bias. All are
    learned on this flight, with equal weights while the channel arms, then exponentially over adapt_time
    (the mean over mean_time where given), only from samples the tests accept (|z| below gate_sigma, no
    test over its threshold, the sensor healthy). sqrt(v_e F) is floored at floor sqrt(1 - phi^2) (floor:
    the reference's shipped scale), phi capped at phi_max. With adapt_time = 0 the normalisation is fixed
    (m = 0, F = 1, the floor and the shipped phi). The channel arms after arm_time of samples, if its
    scale sqrt(v_e F / (1 - phi^2)) <= max_scale: until then it decides nothing (health.csv: not armed)."""

    def __init__(self, name: str, cfg: MonitorConfig, rate: float, phi0: float, floor: float,
                 mean_time: float | None = None):
        """mean_time [s]: the mean's own time constant, shorter than adapt_time where the reference drifts
        (the static port's: weather, temperature, the GPS height)."""
        self.name, self.cfg, self.rate, self.phi0, self.floor = name, cfg, rate, phi0, floor
        self.mean_w = 1.0 / ((mean_time or cfg.adapt_time or 1.0) * rate)
        self.tests = make_tests(cfg, rate)
        self.adaptive = cfg.adapt_time > 0
        self.arm_n = int(round(cfg.arm_time * rate))
        self.widen = 1.0
        self.nw = max(2, int(round(cfg.window * rate)))
        self.n, self.m = 0, 0.0
        self.v, self.c1 = floor * floor, phi0 * floor * floor           # of r - m
        self.ve = floor * floor * (1.0 - phi0 * phi0)                    # of e
        self.vb = self.ve / self.nw                                     # of the window's mean of e
        self._buf, self._i, self._sum = np.zeros(self.nw), 0, 0.0
        self.r_prev = None
        self.armed = self.arm_n == 0
        self.last: dict = {}
        # a keyed channel (the twin's) keeps its mean per flight condition, and judges with a wider scale
        # in conditions it has not seen for envelope_dwell (the twin's error follows the condition)
        self.keyed = False
        self.widen_unseen = cfg.envelope_widen
        self._means: dict = {}        # key -> [samples, mean]
        self._key = None
        self.dwell_n = int(round(cfg.envelope_dwell * rate))

    def validated(self, key) -> bool:
        """Has the channel seen the flight condition `key` long enough to judge in it?"""
        return not self.keyed or key is None or self._means.get(key, (0, 0.0))[0] >= self.dwell_n

    def _mean(self, key) -> float:
        if not self.keyed or key is None or key not in self._means:
            return self.m
        n, mk = self._means[key]
        return mk if n > 0 else self.m

    @property
    def phi(self) -> float:
        if not self.adaptive:
            return self.phi0
        return min(max(self.c1 / self.v, 0.0), self.cfg.phi_max) if self.v > 0 else 0.0

    @property
    def long_run(self) -> float:
        """F [-]"""
        return max(1.0, self.nw * self.vb / self.ve) if self.adaptive and self.ve > 0 else 1.0

    def sigma_e(self) -> float:
        """The denominator of z: sqrt(v_e F), floored, widened [-]."""
        phi = self.phi
        floor = self.floor * math.sqrt(1.0 - phi * phi)
        s = max(math.sqrt(self.ve * self.long_run), floor) if self.adaptive else floor
        return s * self.widen

    @property
    def fit(self) -> float:
        """How much wider than its shipped scale the reference predicts on this flight [-]:
        sqrt(v_e F / (1 - phi^2)) / floor (1 with a fixed normalisation)."""
        if not self.adaptive:
            return 1.0
        return math.sqrt(self.ve * self.long_run / (1.0 - self.phi ** 2)) / self.floor

    @property
    def scale(self) -> float:
        """The channel's scale on r [-]: sqrt(v_e F / (1 - phi^2))."""
        return self.sigma_e() / math.sqrt(1.0 - self.phi ** 2)

    def evaluate(self, nu: float, S: float, held: float = 1.0, key=None, strict: bool = False) -> Verdict:
        """held: the scale's multiple while the twin's learning is held [-]; key: the flight condition (a
        keyed channel's mean is the condition's); strict: no wider scale in a condition not seen yet (an
        isolated sensor is taken back only on the channel's own standard)."""
        cfg = self.cfg
        r = nu / math.sqrt(S)
        phi = self.phi
        self._key = key
        known = self.validated(key)
        m = self._mean(key) if known else self.m
        prev = m if self.r_prev is None else self.r_prev
        self._r, self._e, self._m_used = r, (r - m) - phi * (prev - m), m
        if not known and not strict:  # a condition not seen yet: judged with the flight's mean and a wider
            if math.isinf(self.widen_unseen):  # scale, or (widen inf) not judged: the tests wait, unchanged
                return Verdict(False, 0.0, None, False, True, 0.0, ("unseen condition", 0.0, 1.0), nu,
                               math.sqrt(S) * self.scale, 0.0, (r - m) * math.sqrt(S), False)
            held *= self.widen_unseen
        z = self._e / (self.sigma_e() * held)
        fired, quiet, ratio, worst = None, True, 0.0, ("", 0.0, 1.0)
        zc = max(-cfg.accumulate_clip, min(cfg.accumulate_clip, z))   # one glitch must not fill a 3 s window
        for test in self.tests:
            st = test.update(z if test.name in OUTLIER_TESTS else zc)
            self.last[test.name] = (st, test.threshold)
            q = st / test.threshold
            if q > ratio:
                ratio, worst = q, (test.name, st, test.threshold)
            if st > test.threshold and fired is None:
                fired = test.name
            if st > cfg.readmit_fraction * test.threshold:
                quiet = False
        scale = self.scale
        return Verdict(self.armed, z, fired, abs(z) > cfg.hard_sigma, quiet, ratio, worst,
                       nu, math.sqrt(S) * scale, (r - m) / (scale * held) if phi >= 0.5 else 0.0,
                       (r - m) * math.sqrt(S), known)

    def learn(self, verdict: Verdict, accept: bool) -> None:
        """Teach the normalisation this keyframe's r (accept: the sensor healthy, no test fired), and arm.
        While arming every sample of a healthy sensor teaches (that is what the flight is like)."""
        r, e = self._r, self._e
        if self.armed and not verdict.armed:  # a condition not learned yet, not judged: only its own mean learns
            if accept and self.adaptive and self.keyed and self._key is not None:
                nk, mk = self._means.setdefault(self._key, [0, self.m])
                self._means[self._key] = [nk + 1, mk + (r - mk) / min(nk + 1, max(int(self.cfg.adapt_time * self.rate), 1))]
            self.r_prev = r
            return
        if not verdict.armed and self.adaptive:
            accept = accept or verdict.fired is not None or verdict.hard
        # the gate takes the innovation's level as well as its whitened step: a strongly autocorrelated
        # channel whitens a step into a small z, and learning the step would widen the channel to it (a
        # 2 deg vane bias, 4 of a poor twin's sigmas, widened it by half within 1.5 s); a level gate at
        # gate_level leaves out 0.3 % of a healthy channel's samples, too few to narrow it
        gated = abs(verdict.z) < self.cfg.gate_sigma and abs(r - self._m_used) < self.cfg.gate_level * self.scale
        if self.adaptive and accept and (not verdict.armed or gated):
            self.n += 1
            w = 1.0 / self.n if self.n <= max(self.arm_n, 1) else 1.0 / (self.cfg.adapt_time * self.rate)
            d, dp = r - self.m, (self.r_prev - self.m) if self.r_prev is not None else 0.0
            self.m += max(w, self.mean_w) * d
            if self.keyed and self._key is not None:
                nk, mk = self._means.setdefault(self._key, [0, self.m])
                nk += 1
                mk += (r - mk) / min(nk, max(int(self.cfg.adapt_time * self.rate), 1))
                self._means[self._key] = [nk, mk]
                d = r - mk
            self.v = (1.0 - w) * (self.v + w * d * d)
            self.c1 = (1.0 - w) * self.c1 + w * d * dp
            self.ve = (1.0 - w) * self.ve + w * e * e if self.n > 1 else max(e * e, 1e-12)
            self._sum += e - self._buf[self._i]
            self._buf[self._i] = e
            self._i = (self._i + 1) % self.nw
            if self.n >= self.nw:
                b = self._sum / self.nw
                wb = 1.0 / (self.n - self.nw + 1) if self.n - self.nw + 1 <= max(self.arm_n, 1) else w
                self.vb = (1.0 - wb) * self.vb + wb * b * b
        elif not self.adaptive and accept:
            self.n += 1
        if not self.armed and self.n >= self.arm_n and self.scale <= self.cfg.max_scale * self.widen:
            self.armed = True
            for test in self.tests:
                test.reset()
        self.r_prev = r

    def disarm(self, widen: float) -> None:
        """The reference was found wrong: widen its scale, forget its statistics' recent history and arm
        again after arm_time of samples."""
        self.widen = min(self.widen * widen, self.cfg.twin_max_widen)
        self.armed, self.n = self.arm_n == 0, 0
        for test in self.tests:
            test.reset()

    def reset_tests(self) -> None:
        for test in self.tests:
            test.reset()


class FrozenOutput:
    """The frozen-output check of one sensor's output samples. On a healthy sensor a sample equals the one
    before at the rate p0 = (repeats + 1) / (samples + 2) (noise, resolution, a logger's duplicates),
    learned on this flight; a run of r such samples then has the probability p0^r. The check fires when

        p0^r < frozen_p   and   the value unchanged for >= frozen_min_time [s]

    (a stuck transducer repeats its last value exactly; a blocked line does not: its noise goes on).
    It arms after arm_time of samples and learns only from a healthy sensor's samples below threshold."""

    def __init__(self, cfg: MonitorConfig):
        self.cfg = cfg
        self.repeats, self.n, self.t0 = 0, 0, None
        self.run, self.held = 0, 0.0

    @property
    def p0(self) -> float:
        return (self.repeats + 1.0) / (self.n + 2.0)

    @property
    def threshold(self) -> float:
        """The run [samples] whose probability is frozen_p."""
        return math.log(self.cfg.frozen_p) / math.log(self.p0)

    def armed(self, t: float) -> bool:
        return self.t0 is not None and t - self.t0 >= self.cfg.arm_time

    def update(self, t: float, unchanged: tuple) -> bool:
        """One keyframe's (repeats, samples, run, time unchanged [s]); True when the output is frozen."""
        if self.t0 is None:
            self.t0 = t
        _, _, self.run, self.held = unchanged
        return self.armed(t) and self.run >= self.threshold and self.held >= self.cfg.frozen_min_time - 1e-9

    def learn(self, unchanged: tuple, accept: bool) -> None:
        if accept and self.run < self.threshold:
            self.repeats += unchanged[0]
            self.n += unchanged[1]


# ------------------------------------------------------------------ decisions

class SensorHealth:
    """One sensor's channels and state machine. `update(t, nu, S)` for a sensor with one reference;
    Monitor.update for several."""

    def __init__(self, sensor: str, cfg: MonitorConfig, rate: float):
        self.sensor, self.cfg, self.rate = sensor, cfg, rate
        self.kind = sensor_kind(sensor)
        self.channels: dict[str, Channel] = {}
        self.state = HEALTHY
        self.since = None           # time the current suspicion / quiet spell started
        self.ratio = 0.0            # the worst armed statistic over its threshold at the latest keyframe
        self.twin_refuted = False   # the kinematic channel disagreed with the twin's accusation just now
        self.armed_at = None        # when a channel first armed [s]
        self._level = deque()       # isolated: the innovations' levels over the last second [sigma]
        self._spell = None          # the twin's lone accusation: [keyframes, sums of its nu, kinematic nu and sigma]
        self.output = FrozenOutput(cfg)

    def channel(self, name: str) -> Channel:
        ch = self.channels.get(name)
        if ch is None:
            if name == KINEMATIC and self.kind != "static":
                phi0, floor = 0.0, self.cfg.kinematic_scale
            else:
                phi0, floor = float(self.cfg.whiten_phi.get(self.kind, 0.0)), float(self.cfg.whiten_scale.get(self.kind, 1.0))
            ch = self.channels[name] = Channel(name, self.cfg, self.rate, phi0, floor,
                                               self.cfg.static_drift_time if self.kind == "static" else None)
            # keyed by the flight condition: the twin's error follows it, and so does the static port's
            # reference (the navigation's altitude in a sustained turn or climb, where the GPS's lags and
            # lever arms a converted log does not give show)
            ch.keyed = (name == TWIN or self.kind == "static") and self.cfg.adapt_time > 0
            ch.widen_unseen = self.cfg.static_envelope_widen if self.kind == "static" else self.cfg.envelope_widen
        return ch

    @property
    def fused(self) -> bool:
        if self.cfg.accommodation == "modulate":
            return self.state != ISOLATED
        return self.state == HEALTHY

    @property
    def armed(self) -> bool:
        return any(ch.armed for ch in self.channels.values())

    @property
    def inflation(self) -> float:
        """The rows' sigma multiple (accommodation = modulate): 1 below modulate_from of every threshold,
        then ratio / modulate_from, at most modulate_max [-]."""
        if self.cfg.accommodation != "modulate" or self.state == ISOLATED:
            return 1.0
        return min(max(1.0, self.ratio / self.cfg.modulate_from), self.cfg.modulate_max)

    def held_factor(self, held_for: float) -> float:
        """While the twin's learning has been held for held_for [s] its corrections were fitted to earlier
        conditions, so it predicts less and less well as the flight moves on: the scale grows to held_scale
        over held_ramp; at once it is as good as before, so a sensor's own suspicion does not loosen its
        own test."""
        cfg = self.cfg
        return 1.0 + (cfg.held_scale - 1.0) * min(1.0, max(held_for, 0.0) / cfg.held_ramp)

    def update(self, t: float, nu: float, S: float, held_for: float = 0.0) -> list[Event]:
        """One keyframe of a sensor with one reference (the twin's): innovation nu with its variance S."""
        v = self.channel(TWIN).evaluate(nu, S, self.held_factor(held_for))
        events = self.decide(t, {TWIN: v})
        self.learn({TWIN: v})
        return events

    def decide(self, t: float, verdicts: dict[str, Verdict], distrusted: frozenset = frozenset(),
               twin_trusted: bool = True, frozen: bool = False) -> list[Event]:
        """The state machine on the armed channels' verdicts (a channel in `distrusted`: its reference is
        under suspicion this keyframe, its evidence does not count; twin_trusted: the twin's word on this
        sensor may decide alone (Monitor.twin_trusted);
        frozen: the frozen-output check fired, which isolates at once and bars re-admission)."""
        cfg = self.cfg
        if frozen and self.state != ISOLATED:
            self.worst = (FROZEN, float(self.output.run), self.output.threshold)
            self._spell = None
            return self._isolate(t, FROZEN)
        self.twin_refuted = False
        # the kinematic evidence first: an event names it where both references saw the fault
        use = {n: verdicts[n] for n in sorted(verdicts, key=lambda n: n != KINEMATIC)
               if verdicts[n].armed and n not in distrusted}
        fired = next((f"{n}:{v.fired}" for n, v in use.items() if v.fired), None)
        hard = next((f"{n}:instant" for n, v in use.items() if v.hard), None)
        kin = use.get(KINEMATIC)
        # the twin's word alone (the kinematic channel armed and quiet, or not armed yet) decides as any
        # validated reference's where the twin fits this sensor within twin_validated_fit of its shipped
        # scale, in a flight condition it has learned, and is not re-arming after being found wrong; else
        # its accusation must last twin_confirm_time, and then decides if
        #   - the twin is trusted on this sensor (not re-arming; fitting it within twin_validated_fit, or
        #     within twin_trust_fit in a condition it has learned) and claims an offset of twin_alone_sigma
        #     of its own sigmas (a twin's error that follows the flight condition is a sigma or two, a
        #     failure more), or
        #   - the kinematic channel, where armed, sees at least half of the offset the twin claims (the
        #     midpoint between "the sensor is off by what the twin says" and "the sensor is right, the twin is
        #     off"), at most twice it (both references off the same way, by different amounts, in a turn: the
        #     twin's side force and the kinematics' GPS latency, is not one fault), and at least
        #     corroborate_sigma of its own sigmas (a gust or a vane's lag must not pass)
        # (in a flight condition the twin has not learned, only a validated twin's clear claim decides alone);
        # either way its word alone must have held twin_alone_keyframes running, claiming an offset of one
        # sign: a fault outlives a keyframe and keeps its sign, a glitch of the twin's inputs (a control
        # step, an IMU spike) moves its solution for one, and a poorly learned control derivative swings it
        # both ways through a manoeuvre's transient
        ch = self.channels.get(TWIN)
        seen = TWIN not in use or use[TWIN].seen
        fit = ch.fit if twin_trusted and ch is not None and ch.armed else math.inf
        validated = fit <= cfg.twin_validated_fit and seen          # heard as any validated reference
        trusted = fit <= cfg.twin_validated_fit or (fit <= cfg.twin_trust_fit and seen)  # heard on a clear claim
        twin_only = (bool(fired or hard) and KINEMATIC in self.channels
                     and not (kin is not None and (kin.fired or kin.hard)))
        alone = False
        if twin_only and TWIN in use:
            k = verdicts.get(KINEMATIC)
            if self._spell and use[TWIN].offset * self._spell[1] < 0:
                self._spell = None
            self._spell = self._spell or [0, 0.0, 0.0, 0.0, 0.0]
            self._spell[0] += 1
            self._spell[1] += use[TWIN].offset
            self._spell[2] += use[TWIN].sigma
            self._spell[3] += k.offset if k is not None else 0.0
            self._spell[4] += k.sigma if k is not None else 0.0
            alone = self._spell[0] >= cfg.twin_alone_keyframes and (
                validated or (trusted and abs(self._spell[1]) >= cfg.twin_alone_sigma * self._spell[2]))
        else:
            self._spell = None
        twin_only = twin_only and not alone   # a trusted twin's clear claim decides as any reference's
        quiet = bool(use) and all(v.quiet for v in use.values())
        self.ratio = max((v.ratio for v in use.values()), default=0.0)
        worst = max(verdicts.items(), key=lambda kv: (kv[1].armed, kv[1].ratio))
        self.worst = (f"{worst[0]}:{worst[1].worst[0]}", worst[1].worst[1], worst[1].worst[2])
        if frozen:
            self.worst = (FROZEN, float(self.output.run), self.output.threshold)
        events = []
        if self.state == HEALTHY:
            if hard and not twin_only:
                events += self._isolate(t, hard)
            elif hard or fired:  # the twin's word alone: a suspicion first
                self.state, self.since = SUSPECT, t
                events.append(Event(t, self.sensor, "suspect", hard or fired))
        elif self.state == SUSPECT:
            confirm = cfg.twin_confirm_time if twin_only else cfg.confirm_time
            if (hard and not twin_only) or (fired and t - self.since >= confirm - 1e-9):
                if twin_only and kin is not None and self._spell:
                    _, sum_t, _, sum_k, sum_sk = self._spell
                    seen = sum_k * math.copysign(1.0, sum_t)
                    if (seen < 0.5 * abs(sum_t) or abs(sum_t) < 0.5 * seen
                            or seen < cfg.corroborate_sigma * sum_sk):
                        self.twin_refuted, self.state, self.since, self._spell = True, HEALTHY, None, None
                        return [Event(t, self.sensor, "cleared", "kinematic disagrees")]
                events += self._isolate(t, hard or fired)
            elif not fired:
                self.state, self.since = HEALTHY, None
                events.append(Event(t, self.sensor, "cleared", ""))
        else:  # isolated: re-admission after hold_time of quiet statistics
            # the innovation's level (over about a second) as well as its whitened step: whitening a
            # strongly autocorrelated reference (the kinematic one) leaves little of a constant offset in z
            self._level.append({n: v.level for n, v in use.items()})
            level = max((abs(sum(lv.get(n, 0.0) for lv in self._level)) / len(self._level) for n in use), default=0.0)
            if (frozen or fired or level > cfg.readmit_level
                    or any(abs(v.z) > cfg.readmit_sigma for v in use.values())):
                # the fault goes on: the tests restart, so that they judge only the keyframes after its last
                # trace (a window holding the tail of a clearing blockage would keep the sensor out 3 s more)
                self.since = None
                self._reset_tests()
            elif quiet:
                self.since = t if self.since is None else self.since
                if t - self.since >= cfg.hold_time - 1e-9:
                    self.state, self.since = HEALTHY, None
                    self._reset_tests()
                    events.append(Event(t, self.sensor, "readmitted", ""))
            else:
                self.since = None
        return events

    def learn(self, verdicts: dict[str, Verdict]) -> None:
        ok = self.state == HEALTHY
        for n, v in verdicts.items():
            self.channels[n].learn(v, ok and not v.fired and not v.hard)

    def _reset_tests(self):
        for ch in self.channels.values():
            ch.reset_tests()

    def _isolate(self, t, test):
        """Isolate; the tests restart from here, so re-admission judges the sensor from isolation on
        (a CUSUM that climbed during the fault would otherwise take minutes to come down)."""
        self.state, self.since = ISOLATED, None
        self._level = deque(maxlen=max(1, int(round(self.rate))))
        self._reset_tests()
        return [Event(t, self.sensor, "failed", test), Event(t, self.sensor, "isolated", test)]


class HealthLog:
    """Monitor.health, compactly: one row per sensor and keyframe (t [s], sensor, test, statistic,
    threshold, state), stored as float and small-int columns (a tuple per row held 0.7 kB per keyframe:
    25 MB an hour); iterating gives the rows as tuples."""

    def __init__(self):
        self._f = array("d")          # t, value, threshold, flattened
        self._c = array("H")          # sensor, test, state codes, flattened
        self._names: dict[str, int] = {}
        self._by_code: list[str] = []

    def _code(self, name: str) -> int:
        if name not in self._names:
            self._names[name] = len(self._by_code)
            self._by_code.append(name)
        return self._names[name]

    def append(self, row):
        t, sensor, test, value, thr, state = row
        self._f.extend((t, value, thr))
        self._c.extend((self._code(sensor), self._code(test), self._code(state)))

    def __len__(self):
        return len(self._c) // 3

    def __iter__(self):
        f, c, n = self._f, self._c, self._by_code
        for i in range(len(self)):
            yield (f[3 * i], n[c[3 * i]], n[c[3 * i + 1]], f[3 * i + 1], f[3 * i + 2], n[c[3 * i + 2]])


class Monitor:
    """The bank of SensorHealth. `update` takes one keyframe's innovations {sensor: {channel: (nu, S)}}
    (channels "twin" and "kinematic"; a bare (nu, S) is the twin's).

    The twin as a suspect: at a keyframe where the twin's channel accuses air-data sensors, its evidence is
    set aside (the twin is degraded, not the sensors) when
      - the kinematic channel refutes it: for an accused sensor whose kinematic channel is armed and did not
        fire, the twin's and the kinematic prediction differ by more than refute_sigma kinematic sigmas; or
      - it accuses every air-data group the twin predicts (Pitots, alpha vane, beta vane; two at least) at
        once and the kinematic channel confirms none of them.
    Then "twin degraded" is an event (sensor "twin", the test says which evidence), the twin's channels
    widen by twin_widen and arm again on this flight's statistics (until then the kinematic channel alone
    decides), and the graph's twin rows widen alike (twin_inflation); "readmitted" when they have armed.
    A twin whose armed channels fit its air data more than twin_fit_limit times wider than its shipped
    scales is degraded too (it predicts worse than it claims), and the rows carrying that kind widen by that fit.
    """

    def __init__(self, cfg: MonitorConfig = MonitorConfig(), rate: float = 10.0, record_innovations: bool = False):
        """record_innovations: keep every tested (t, sensor, nu, S) in `innovations` (whitening fits;
        benchmarks/monitor.py), off by default (an hour online would hold 180 000 of them)."""
        self.cfg, self.rate, self.record_innovations = cfg, rate, record_innovations
        self.reset()

    def reset(self):
        """Forget every sensor's tests, states and events (a new run over a log)."""
        self.sensors: dict[str, SensorHealth] = {}
        self.events: list[Event] = []
        self.health = HealthLog()       # (t, sensor, statistic name, value, threshold, state) per row
        self.innovations: list[tuple] = []  # (t, sensor, nu, S) tested, in the sensor's unit (whitening fits)
        self.common_mode_reported = False
        self.twin_widen = 1.0
        self._rearming = False          # the twin found wrong: its channels arm again
        self._poor: dict[str, float] = {}   # sensor kind -> the twin's fit there (scale / its shipped scale) beyond twin_fit_limit
        self.t0 = None
        self._twin_row = None
        self._kin_refuted_at = None     # when the twin last refuted the kinematic reference [s]
        self.file_off = False           # the twin's file found off its stated uncertainty (check_file)
        self._file_since = None         # when the file's chi-square began to exceed its threshold [s]
        self._file_row = None           # (statistic, threshold) of the last check_file

    @property
    def twin_state(self) -> str:
        """The twin's predictions: degraded while re-arming or fitting worse than it claims."""
        return DEGRADED if self._rearming or self._poor else HEALTHY

    def check_file(self, t: float, corr, corr_cov, prior_var: float = 1.0, names=()) -> list[Event]:
        """The twin's file against this flight. Its learned corrections c are in units of the file's stated
        1-sigma (prior N(0, prior_var I); prior_var grows with their random walk). If the file is right,
        their estimate is N(0, A), A = prior_var I - P (P: their posterior covariance [c^2]), and

            chi2 = c' A^+ c  over the directions where A's eigenvalue exceeds twin_file_min_info prior_var

        follows a chi-square law with that many degrees of freedom. Beyond its 1 - twin_file_p quantile for
        twin_file_time [s] the file is off: "twin degraded" (test: "off its file", the largest corrections
        in sigmas), once a flight. The corrections then carry the difference: the twin's predictions are
        judged by their own fit (twin_state), not by this. names: the corrections' terms (TwinModel)."""
        if self.t0 is None or t - self.t0 < self.cfg.settle_time:
            return []
        c = np.asarray(corr, float)
        P = np.asarray(corr_cov, float)
        if c.size == 0 or P.shape != (c.size, c.size) or not (np.all(np.isfinite(c)) and np.all(np.isfinite(P))):
            return []
        lam, vec = np.linalg.eigh(prior_var * np.eye(c.size) - 0.5 * (P + P.T))
        keep = lam > self.cfg.twin_file_min_info * prior_var
        dof = int(keep.sum())
        if dof == 0:
            return []
        z = vec[:, keep].T @ c
        chi2 = float(np.sum(z * z / lam[keep]))
        thr = _chi2_isf(self.cfg.twin_file_p, dof)
        self._file_row = (chi2, thr)
        if self.file_off or chi2 <= thr:
            self._file_since = None
            return []
        if self._file_since is None:
            self._file_since = t
        if t - self._file_since < self.cfg.twin_file_time - 1e-9:
            return []
        self.file_off = True
        worst = np.argsort(-np.abs(c))[:3]
        terms = ", ".join(f"{names[i] if i < len(names) else i} {c[i] / np.sqrt(prior_var):+.1f}" for i in worst)
        ev = Event(t, "twin", "degraded", f"off its file: chi2 {chi2:.0f} > {thr:.0f} on {dof} terms ({terms} sigma)")
        self.events.append(ev)
        return [ev]

    @property
    def twin_trusted(self) -> bool:
        """The twin's word may decide alone (SensorHealth.decide asks more of it, per sensor): it is not
        re-arming after being found wrong. A twin degraded by its fit alone may still be trusted on some
        sensors: one whose thrust and drag are off predicts the airspeed poorly and may still predict alpha
        and beta, from lift and side force, well."""
        return not self._rearming

    def is_fused(self, sensor: str) -> bool:
        h = self.sensors.get(sensor)
        return h is None or h.fused

    def inflation(self, sensor: str) -> float:
        """The sigma multiple of the sensor's rows now (accommodation = modulate; else 1) [-]."""
        h = self.sensors.get(sensor)
        return 1.0 if h is None else h.inflation

    @property
    def twin_inflation(self) -> float:
        """The largest sigma multiple of the graph's twin rows [-] (twin_row_inflation)."""
        return max(self.twin_row_inflation)

    @property
    def twin_row_inflation(self) -> tuple[float, ...]:
        """The sigma multiple of each of the graph's twin rows (force X, Y, Z, moment L, M, N) [-]: how far
        its channels have been widened, or how much worse than it claims it predicts the air-data kind that
        row carries (TWIN_ROW_KIND), at most twin_max_widen."""
        cap = self.cfg.twin_max_widen
        return tuple(min(max(self.twin_widen, self._poor.get(kind, 1.0)), cap) for kind in TWIN_ROW_KIND)

    def condition_key(self, condition) -> tuple | None:
        """The flight condition's bin: bank angle and flight-path angle [rad] in envelope_bank and
        envelope_gamma steps (the twin's channels judge only in bins they have seen)."""
        if condition is None:
            return None
        bank, gamma = condition
        return (int(round(bank / self.cfg.envelope_bank)), int(round(gamma / self.cfg.envelope_gamma)))

    def update(self, t: float, innovations: dict, held_for: float = 0.0, condition=None,
               unchanged: dict | None = None) -> list[Event]:
        """held_for [s]: how long the twin's learning has been held at this keyframe (SensorHealth.held_factor);
        condition: (bank, flight-path angle) [rad] of this keyframe (None: one condition throughout);
        unchanged: {sensor: (repeats, samples, run, time unchanged [s])} of its output samples
        (graph.keyframes.Keyframe.unchanged), for the frozen-output check."""
        events = []
        key = self.condition_key(condition)
        if self.t0 is None:
            self.t0 = t
        if t - self.t0 < self.cfg.settle_time:
            return events
        verdicts: dict[str, dict[str, Verdict]] = {}
        for sensor, chans in innovations.items():
            if isinstance(chans, tuple):
                chans = {TWIN: chans}
            h = self.sensors.get(sensor)
            if h is None:
                h = self.sensors[sensor] = SensorHealth(sensor, self.cfg, self.rate)
            vs = {}
            for name, (nu, S) in chans.items():
                if not (math.isfinite(nu) and S > 0):
                    continue
                vs[name] = h.channel(name).evaluate(nu, S, h.held_factor(held_for) if name == TWIN else 1.0, key,
                                                    h.state == ISOLATED)
                if self.record_innovations:
                    self.innovations.append((t, sensor, float(nu), float(S)) if name == TWIN
                                            else (t, f"{sensor}:{name}", float(nu), float(S)))
            if vs:
                verdicts[sensor] = vs
        distrust = self._judge_twin(t, verdicts, events)
        kin_refuted = self._judge_kinematic(t, verdicts, events) if not distrust else frozenset()
        unchanged = unchanged or {}
        for sensor, vs in verdicts.items():
            h = self.sensors[sensor]
            out = unchanged.get(sensor) if self.cfg.frozen else None
            frozen = out is not None and h.output.update(t, out)
            mine = distrust | ({KINEMATIC} if sensor in kin_refuted else frozenset())
            events += h.decide(t, vs, mine, self.twin_trusted, frozen)
            h.learn(vs)
            if out is not None:
                h.output.learn(out, h.state == HEALTHY)
            if h.armed_at is None and h.armed:
                h.armed_at = t
            name, value, thr = h.worst
            self.health.append((t, sensor, name, value, thr, h.state if h.armed else NOT_ARMED))
            if h.twin_refuted:
                self._degrade(t, f"kinematic disagrees: {sensor}", events)
        if self._twin_row is not None:
            self.health.append((t, "twin", "accused groups", *self._twin_row, self.twin_state))
        if self._file_row is not None:
            self.health.append((t, "twin", "file chi2", *self._file_row, DEGRADED if self.file_off else HEALTHY))
        was = self.twin_state
        if self._rearming and all(h.channels[TWIN].armed for h in self.sensors.values() if TWIN in h.channels):
            self._rearming = False
        self._check_fit(t, events, was)
        if was != HEALTHY and self.twin_state == HEALTHY:
            events.append(Event(t, "twin", "readmitted", ""))
        pitots = [h for s, h in self.sensors.items() if sensor_kind(s) == "pitot"]
        if len(pitots) > 1:
            all_out = all(h.state == ISOLATED for h in pitots)
            if all_out and not self.common_mode_reported:
                events.append(Event(t, "pitot", "common_mode", "every Pitot isolated"))
                self.common_mode_reported = True
            elif not all_out:
                self.common_mode_reported = False
        self.events += events
        return events

    def _judge_twin(self, t: float, verdicts: dict, events: list) -> frozenset:
        """{TWIN} when the twin's evidence is set aside at this keyframe (the class's rules), else empty."""
        accused, groups, refuted, confirmed = [], set(), [], False
        armed_groups = set()
        for sensor, vs in verdicts.items():
            v = vs.get(TWIN)
            if v is None or not v.armed or self.sensors[sensor].kind == "static":
                continue
            armed_groups.add(self.sensors[sensor].kind)
            if not (v.fired or v.hard) or self.sensors[sensor].state == ISOLATED:
                continue
            accused.append(sensor)
            groups.add(self.sensors[sensor].kind)
            k = vs.get(KINEMATIC)
            if k is not None and k.armed:
                if k.fired or k.hard:
                    confirmed = True
                elif abs(v.nu - k.nu) > self.cfg.refute_sigma * k.sigma:
                    refuted.append(sensor)
        self._twin_row = ((float(len(groups)), float(max(len(armed_groups), 2)))
                          if armed_groups or self.twin_state != HEALTHY else None)
        if not accused:
            return frozenset()
        why = None
        if refuted:
            why = "refuted by kinematic: " + " ".join(refuted)
        elif len(groups) >= 2 and groups == armed_groups and not confirmed:
            why = "every air-data sensor at once"
        if why is None:
            return frozenset()
        self._degrade(t, why, events)
        return frozenset({TWIN})

    def _judge_kinematic(self, t: float, verdicts: dict, events: list) -> frozenset:
        """The sensors whose kinematic evidence is set aside at this keyframe: the kinematic channel accuses
        the sensor, and the twin, trusted, armed and quiet, puts the sensor where it reads, its prediction
        and the kinematic one refute_sigma twin sigmas apart (refute_unseen_widen times more in a flight
        condition the twin has not learned). The
        kinematic reference's wind is then the suspect (an undetected slow Pitot fault drags the smoother's
        wind with it, and a turn rotates that error onto the sideslip), and its tests restart for that
        sensor (what they added up came from that wind): "kinematic degraded" is an event
        (sensor "kinematic") when this starts, "readmitted" wind_time after it last happened (its wind has
        had the time to follow the smoother's)."""
        refuted = []
        if self.twin_trusted:
            for sensor, vs in verdicts.items():
                k, w = vs.get(KINEMATIC), vs.get(TWIN)
                h = self.sensors[sensor]
                if (k is None or w is None or not k.armed or not (k.fired or k.hard) or h.state == ISOLATED
                        or h.kind == "static" or not h.channels[TWIN].armed or w.fired or w.hard):
                    continue
                sigma = w.sigma * (1.0 if w.seen else self.cfg.refute_unseen_widen)
                if h.channels[TWIN].fit <= self.cfg.twin_trust_fit and abs(k.offset - w.offset) > self.cfg.refute_sigma * sigma:
                    refuted.append(sensor)
                    h.channels[KINEMATIC].reset_tests()  # what they added up came from a wrong reference
        if refuted:
            if self._kin_refuted_at is None:
                events.append(Event(t, KINEMATIC, "degraded", "refuted by twin: " + " ".join(refuted)))
            self._kin_refuted_at = t
        elif self._kin_refuted_at is not None and t - self._kin_refuted_at >= self.cfg.wind_time - 1e-9:
            self._kin_refuted_at = None
            events.append(Event(t, KINEMATIC, "readmitted", ""))
        return frozenset(refuted)

    def _degrade(self, t: float, why: str, events: list) -> None:
        """The twin found wrong: an event, its channels widened and re-armed, its rows widened."""
        if not self._rearming:
            if self.twin_state == HEALTHY:
                events.append(Event(t, "twin", "degraded", why))
            self._rearming = True
            self.twin_widen = min(self.twin_widen * self.cfg.twin_widen, self.cfg.twin_max_widen)
            for h in self.sensors.values():
                if TWIN in h.channels:
                    h.channels[TWIN].disarm(self.cfg.twin_widen)

    def _check_fit(self, t: float, events: list, was: str) -> None:
        """A twin whose armed channels of a sensor kind fit its air data twin_fit_limit times wider than its
        shipped scales predicts that kind worse than it claims: degraded (its word on that kind no longer
        decides alone), and the rows carrying that kind widen by that fit (twin_row_inflation; back below 0.8
        of the limit: healthy again)."""
        fits: dict[str, tuple] = {}
        for s, h in self.sensors.items():
            if TWIN in h.channels and h.channels[TWIN].armed and h.state == HEALTHY and h.kind != "static":
                fits[h.kind] = max(fits.get(h.kind, (0.0, "")), (h.channels[TWIN].fit, s))
        limit = self.cfg.twin_fit_limit
        poor_before = bool(self._poor)
        for kind, (fit, sensor) in fits.items():
            if fit > limit:
                self._poor[kind] = max(fit, 1.0 + 1e-9)
            elif fit < 0.8 * limit:
                self._poor.pop(kind, None)
        if self._poor and not poor_before and was == HEALTHY and not self._rearming:
            fit, sensor = max(v for k, v in fits.items() if k in self._poor)
            events.append(Event(t, "twin", "degraded", f"predicts {sensor} {fit:.1f} x wider than it claims"))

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
from dataclasses import dataclass

import numpy as np
from scipy import stats

from airtwin.factors.air_data import pitot_row, vane_row
from airtwin.factors.kinematics import airspeed_angles
from airtwin.factors.twin import ImuSample, TwinModel, twin_rows
from airtwin.graph.config import MonitorConfig

HEALTHY, SUSPECT, ISOLATED = "healthy", "suspect", "isolated"


@dataclass(frozen=True)
class Event:
    t: float
    sensor: str
    event: str          # suspect | failed | isolated | readmitted | cleared | common_mode
    test: str           # the test that decided it ("" when none)


def pitot_sensor_name(col: str) -> str:
    """pitot.csv column -> sensor name: qc -> pitot_1, qc_2 -> pitot_2."""
    return "pitot_1" if col == "qc" else "pitot_" + col[3:]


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


# ------------------------------------------------------------------ decisions

class SensorHealth:
    """One sensor's whitening, tests and state machine."""

    def __init__(self, sensor: str, cfg: MonitorConfig, rate: float):
        self.sensor, self.cfg, self.rate = sensor, cfg, rate
        kind = sensor_kind(sensor)
        self.phi = float(cfg.whiten_phi.get(kind, 0.0))
        self.scale = float(cfg.whiten_scale.get(kind, 1.0))
        per_keyframe = cfg.false_alarms_per_hour / (3600.0 * rate)
        n = max(2, int(round(cfg.window * rate)))
        # five tests share the designed rate (Bonferroni)
        p = per_keyframe / 5.0
        self.tests = [InstantChiSquare(p), WindowSum(p, n), Glrt(p, n), Cusum(p, cfg.cusum_shift),
                      Ewma(p, cfg.ewma_lambda)]
        self.state = HEALTHY
        self.r_prev = 0.0
        self.since = None           # time the current suspicion / quiet spell started
        self.last = {}              # test -> (statistic, threshold) of the latest keyframe

    @property
    def fused(self) -> bool:
        return self.state == HEALTHY

    def update(self, t: float, nu: float, S: float, held_for: float = 0.0) -> list[Event]:
        """One keyframe's innovation nu with its variance S; held_for [s]: how long the twin's learning has
        been held (its corrections were fitted to earlier conditions, so it predicts less and less well as
        the flight moves on: the scale grows to held_scale over held_ramp; at once it is as good as before,
        so a sensor's own suspicion does not loosen its own test)."""
        cfg = self.cfg
        r = nu / math.sqrt(S)
        scale = self.scale * (1.0 + (cfg.held_scale - 1.0) * min(1.0, max(held_for, 0.0) / cfg.held_ramp))
        z = (r - self.phi * self.r_prev) / (scale * math.sqrt(1.0 - self.phi ** 2))
        self.r_prev = r
        fired, quiet = None, True
        for test in self.tests:
            s = test.update(z)
            self.last[test.name] = (s, test.threshold)
            if s > test.threshold and fired is None:
                fired = test.name
            if s > cfg.readmit_fraction * test.threshold:
                quiet = False
        hard = abs(z) > cfg.hard_sigma
        events = []
        if self.state == HEALTHY:
            if hard:
                events += self._isolate(t, "instant")
            elif fired:
                self.state, self.since = SUSPECT, t
                events.append(Event(t, self.sensor, "suspect", fired))
        elif self.state == SUSPECT:
            if hard or (fired and t - self.since >= cfg.confirm_time - 1e-9):
                events += self._isolate(t, "instant" if hard else fired)
            elif not fired:
                self.state, self.since = HEALTHY, None
                events.append(Event(t, self.sensor, "cleared", ""))
        else:  # isolated: re-admission after hold_time of quiet statistics
            if fired or abs(z) > cfg.readmit_sigma:
                # the fault goes on: the tests restart, so that they judge only the keyframes after its last
                # trace (a window holding the tail of a clearing blockage would keep the sensor out 3 s more)
                self.since = None
                for test in self.tests:
                    test.reset()
            elif quiet:
                self.since = t if self.since is None else self.since
                if t - self.since >= cfg.hold_time - 1e-9:
                    self.state, self.since = HEALTHY, None
                    for test in self.tests:
                        test.reset()
                    events.append(Event(t, self.sensor, "readmitted", ""))
            else:
                self.since = None
        return events

    def _isolate(self, t, test):
        """Isolate; the tests restart from here, so re-admission judges the sensor from isolation on
        (a CUSUM that climbed during the fault would otherwise take minutes to come down)."""
        self.state, self.since = ISOLATED, None
        for tst in self.tests:
            tst.reset()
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
    """The bank of SensorHealth; `update` takes one keyframe's innovations {sensor: (nu, S)}."""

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
        self.t0 = None

    def is_fused(self, sensor: str) -> bool:
        h = self.sensors.get(sensor)
        return h is None or h.fused

    def update(self, t: float, innovations: dict[str, tuple[float, float]], held_for: float = 0.0) -> list[Event]:
        """held_for [s]: how long the twin's learning has been held at this keyframe (SensorHealth.update)."""
        events = []
        if self.t0 is None:
            self.t0 = t
        if t - self.t0 < self.cfg.settle_time:
            return events
        for sensor, (nu, S) in innovations.items():
            if not (math.isfinite(nu) and S > 0):
                continue
            h = self.sensors.get(sensor)
            if h is None:
                h = self.sensors[sensor] = SensorHealth(sensor, self.cfg, self.rate)
            events += h.update(t, nu, S, held_for)
            if self.record_innovations:
                self.innovations.append((t, sensor, float(nu), float(S)))
            worst = max(h.last.items(), key=lambda kv: kv[1][0] / kv[1][1])
            self.health.append((t, sensor, worst[0], worst[1][0], worst[1][1], h.state))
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

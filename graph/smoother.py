"""The smoother core: GTSAM's iSAM2 fixed-lag smoother over the keyframes' states, its restarts after a
numerical failure, its estimates and its marginals.

States per keyframe k (keys from gtsam.symbol_shorthand, STATE_KEYS): X(k) Pose3 (NED, body FRD), V(k)
ground velocity NED [m/s], B(k) IMU bias [acc, gyro], W(k) wind and mean wind NED [m/s] (Vector6, factors.wind), Z(k) the height biases
[barometer, GPS] [m], M(k) magnetometer hard iron / field strength [-], C(k) the twin's coefficient
corrections [-]. A state is the tuple of their values in that order.
"""
from __future__ import annotations

import logging
import math

import gtsam
import numpy as np
from gtsam.symbol_shorthand import B, C, M, V, W, X, Z

from airtwin.errors import EstimatorError
from airtwin.graph.config import EstimatorConfig

log = logging.getLogger("airtwin.graph")

#: the key families of a keyframe's state, in a state tuple's order
STATE_KEYS = (X, V, B, W, Z, M, C)
#: a restart's prior is the last good keyframe's marginal covariance times this (10 % wider in sigma)
RESTART_WIDEN = 1.21


def keys(k: int) -> tuple[int, ...]:
    """The state keys of keyframe k: X, V, B, W, Z, M, C."""
    return tuple(f(k) for f in STATE_KEYS)


def state_slices(n_corr: int) -> dict[str, slice]:
    """Where each state family sits in a keyframe's joint marginal over keys(k) (tangent dimensions:
    pose 6 [rotation, translation], velocity 3, bias 6, wind 6 [wind, mean wind], height biases 2,
    hard iron 3, corrections n_corr)."""
    dims = {"x": 6, "v": 3, "b": 6, "w": 6, "z": 2, "m": 3, "c": n_corr}
    out, i = {}, 0
    for name, d in dims.items():
        out[name] = slice(i, i + d)
        i += d
    return out


def first_line(exc: Exception) -> str:
    """The first non-blank line of an exception's message (GTSAM's start with a newline)."""
    return next((ln.strip() for ln in str(exc).splitlines() if ln.strip()), type(exc).__name__)


def state_from(values: gtsam.Values, k: int) -> tuple:
    """Keyframe k's state out of Values."""
    get = (values.atPose3, values.atVector, values.atConstantBias, values.atVector, values.atVector,
           values.atVector, values.atVector)
    return tuple(g(key) for g, key in zip(get, keys(k)))


class Smoother:
    """iSAM2 fixed-lag smoother over lag [s] of keyframes; counters: the run's counters (shared).

    update() adds a keyframe's factors and states. On a numerical failure (an indeterminate system, a
    diverging solve) it is counted and the smoother restarted from the last good state: one joint prior on
    keyframe k-1's states (their joint marginal: the failed smoother's where it still answers, else the
    last one remember() kept; failing both, each state's own marginal, else fixed sigmas) and keyframe k
    again; if that fails too, keyframe k with its IMU and random-walk factors only (its measurements
    dropped, counted)."""

    def __init__(self, cfg: EstimatorConfig, lag: float, n_corr: int, mag_scale: float, counters: dict):
        self.cfg, self.lag, self.n_corr, self.mag_scale, self.counters = cfg, lag, n_corr, mag_scale, counters
        self.isam = self._new(cfg.factorization)
        self._remembered = None   # (k, keyframe k's joint marginal over keys(k)), for a restart

    def remember(self, k: int, cov: np.ndarray) -> None:
        """Keep keyframe k's joint marginal (over keys(k)): a smoother that fails no longer answers
        marginals, and the restart needs the last good one."""
        self._remembered = (k, cov)

    def stamp(self, t: float) -> float:
        """Smoother timestamp of a keyframe at t [s]: quantised to marginalize_every seconds, so iSAM2
        marginalises a block of keyframes at once instead of one per update (each marginalisation
        re-eliminates the whole window); the window then spans lag to lag + marginalize_every."""
        q = self.cfg.marginalize_every
        return math.floor(t / q + 1e-9) * q if q > 0 else t

    def _threshold_map(self):
        """iSAM2 relinearises a variable when its update exceeds these, per tangent component: one number
        cannot fit radians of attitude and metres of position at once (the Python rows hardly depend on
        position, yet a 5 cm position threshold relinearised them on every GPS fix)."""
        th = gtsam.ISAM2ThresholdMap()
        r = self.cfg.relinearize_threshold
        x = np.array([r / 5] * 3 + [r * 10] * 3)       # attitude [rad], position [m]
        for ch, vec in (("x", x), ("v", np.full(3, r)), ("b", np.full(6, r / 5)), ("w", np.full(6, 2 * r)),
                        ("z", np.full(2, r * 10)), ("m", np.full(3, r / 5)), ("c", np.full(self.n_corr, r))):
            th.insert((ch, vec))
        return th

    def _new(self, factorization: str):
        params = gtsam.ISAM2Params()
        params.setFactorization(factorization)
        params.setRelinearizeThreshold(self._threshold_map())
        params.relinearizeSkip = self.cfg.relinearize_skip
        params.findUnusedFactorSlots = True
        return gtsam.IncrementalFixedLagSmoother(self.lag, params)

    def update(self, graph, values, k: int, t: float, state, t_prev: float | None = None,
               n_between: int | None = None) -> None:
        """Add keyframe k at t [s] (its factors graph, the first n_between of them the IMU and random-walk
        factors, its initial values); state: keyframe k-1's estimate, at t_prev [s] (the restart's
        priors)."""
        ts = gtsam.FixedLagSmootherKeyTimestampMap()
        for key in keys(k):
            ts.insert((key, self.stamp(t)))
        try:
            self.isam.update(graph, values, ts)
            return
        except RuntimeError as exc:  # indeterminant system, diverging solve
            self.counters["numerical_failures"] += 1
            log.warning("keyframe %d (t = %.2f s): %s; restarting the smoother from the last good state",
                        k, t, first_line(exc))
            if k == 0:
                raise EstimatorError(f"the first keyframe (t = {t:.2f} s) cannot be solved: "
                                     f"{first_line(exc)}") from None
        self.counters["restarts"] += 1
        self.isam = self._restart(graph, values, k, t, state, t_prev, n_between)

    def _restart(self, graph, values, k, t, state, t_prev, n_between):
        pose, vel, bias, wind, z, h, c = state
        g0, v0 = gtsam.NonlinearFactorGraph(), gtsam.Values()
        j = k - 1
        for key, val in zip(keys(j), state):
            v0.insert(key, val)
        prior = self._joint_prior(j, v0)
        if prior is not None:
            g0.add(prior)
        else:
            fallback = {X(j): [0.02, 0.02, 0.05, 2.0, 2.0, 3.0], V(j): [0.3] * 3,
                        B(j): [0.05, 0.05, 0.05, 0.002, 0.002, 0.002], W(j): [3.0] * 6, Z(j): [3.0, 0.5],
                        M(j): [200.0 / self.mag_scale] * 3, C(j): [0.05] * self.n_corr}
            noise = {}
            for key, sig in fallback.items():
                # what was learned, the twin's corrections above all, keeps its certainty
                try:
                    cov = np.asarray(self.isam.marginalCovariance(key))
                    np.linalg.cholesky(cov)
                    noise[key] = gtsam.noiseModel.Gaussian.Covariance(cov * RESTART_WIDEN)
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
        v0.insert(values)
        ts = gtsam.FixedLagSmootherKeyTimestampMap()
        for key in keys(j):
            ts.insert((key, self.stamp(t_prev)))
        for key in keys(k):
            ts.insert((key, self.stamp(t)))
        attempts = [graph]
        if n_between is not None and n_between < graph.size():
            reduced = gtsam.NonlinearFactorGraph()
            for i in range(n_between):
                reduced.add(graph.at(i))
            attempts.append(reduced)
        for i, g in enumerate(attempts):
            # a restarted smoother factors by QR: slower than Cholesky, but it solves the poorly conditioned
            # systems Cholesky gives up on (a fresh window held only by priors is one)
            trial = self._new("QR")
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
                log.warning("keyframe %d: restart failed too (%s)", k, first_line(exc))
        raise EstimatorError(f"keyframe {k} (t = {t:.2f} s): the smoother cannot be restarted "
                             "even from IMU and priors alone: the log is inconsistent there")

    def _joint_prior(self, j: int, at: gtsam.Values):
        """Keyframe j's states' joint marginal in the failed smoother, widened by RESTART_WIDEN, as one
        Gaussian prior about `at` (a LinearContainerFactor); None where the smoother no longer answers.
        The states' correlations are what an outage lives on: ground velocity and wind are each known to
        metres per second, their difference, the air velocity, far better; a prior per state drops that
        (a restart in an outage then let the wind, and the TAS with it, wander by 2 m/s)."""
        ks = keys(j)
        try:
            cov = self.joint_marginal(ks)
        except (RuntimeError, IndexError, ValueError):
            # a smoother that failed inside GTSAM answers nothing: the last marginal kept, if recent
            # (covariance_every keyframes at most, so within a few tenths of a second)
            got = self._remembered
            if got is None or not 0 <= j - got[0] <= max(1, self.cfg.covariance_every):
                return None
            cov = got[1]
        sl = state_slices(self.n_corr)
        if cov.shape[0] != sl["c"].stop:
            return None
        try:
            info = np.linalg.inv(cov * RESTART_WIDEN)
            info = 0.5 * (info + info.T)
            np.linalg.cholesky(info)
        except np.linalg.LinAlgError:
            return None
        dims = [x.stop - x.start for x in sl.values()]
        off = np.concatenate([[0], np.cumsum(dims)])
        # the information matrix as a sum of one- and two-key blocks (GTSAM's Python constructors take
        # at most three keys), joined into one factor
        parts = gtsam.GaussianFactorGraph()
        for a, ka in enumerate(ks):
            sa = slice(off[a], off[a + 1])
            parts.push_back(gtsam.HessianFactor(ka, info[sa, sa], np.zeros(dims[a]), 0.0))
            for b in range(a + 1, len(ks)):
                sb = slice(off[b], off[b + 1])
                parts.push_back(gtsam.HessianFactor(ka, ks[b], np.zeros((dims[a], dims[a])), info[sa, sb],
                                                    np.zeros(dims[a]), np.zeros((dims[b], dims[b])),
                                                    np.zeros(dims[b]), 0.0))
        self.counters["restart_joint_priors"] = self.counters.get("restart_joint_priors", 0) + 1
        return gtsam.LinearContainerFactor(gtsam.HessianFactor(parts), at)

    def estimate(self, k: int) -> tuple:
        """Keyframe k's state estimate."""
        s = self.isam
        return (s.calculateEstimatePose3(X(k)), s.calculateEstimateVector(V(k)),
                s.calculateEstimateConstantBias(B(k)), s.calculateEstimateVector(W(k)),
                s.calculateEstimateVector(Z(k)), s.calculateEstimateVector(M(k)), s.calculateEstimateVector(C(k)))

    def joint_marginal(self, key_list) -> np.ndarray:
        """The joint marginal covariance of the keys (tangent spaces, in their order)."""
        return self.isam.getISAM2().jointMarginalCovariance(list(key_list)).fullMatrix()

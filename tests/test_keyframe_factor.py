"""The smoother's stacked keyframe factor (one Python callback per keyframe: Pitot, vanes, twin force and
moment, magnetometer, barometer, GPS position): Jacobians against central differences at random states, and its rows
equal to the separately tested factors' errors (so their zero-at-truth tests carry over)."""
import dataclasses

import gtsam
import numpy as np
import pytest
from gtsam.symbol_shorthand import B, C, M, V, W, X, Z

from airtwin.dynamics.scenario import load_scenario
from airtwin.dynamics.simulate import simulate
from airtwin.factors.air_data import pitot_error, vane_error
from airtwin.factors.navigation import baro_error, gps_error, mag_error
from airtwin.factors.twin import force_error, moment_error
from airtwin.graph.smoother import Estimator, EstimatorConfig
from airtwin.sensors.formats.flightlog import read_log, write_flight
from airtwin.sensors.suite import load_suite, measure_flight
from test_factors import assert_jacobians, random_values

N_STATES = 20


@pytest.fixture(scope="module")
def estimator(tmp_path_factory):
    sc = load_scenario("paper-200s")
    sc = dataclasses.replace(sc, duration=3.0, plan=())
    fl = simulate(sc)
    log = read_log(write_flight(tmp_path_factory.mktemp("kf"), fl, measure_flight(fl, load_suite("realistic"), [],
                                                                                     seed=1)))
    return Estimator(log, fl.aircraft.perturbed(2), EstimatorConfig(robust_kernel="none"))


def _values(rng, est, k):
    vals = random_values(rng, k)
    vals.insert(M(k), rng.normal(0, 300, 3) / est.mag_scale)
    vals.insert(C(k), rng.normal(0, 1.0, est.n_corr))
    vals.erase(Z(k))
    vals.insert(Z(k), rng.normal(0, 5, 2))  # the smoother's height biases: [barometer, GPS]
    return vals


def _parts(est, k, unit=False):
    """The keyframe's rows; unit=True gives every row sigma 1 (the numeric Jacobian is of the unwhitened
    error, linearize() whitens)."""
    kf = est.kfs[k]
    parts = est._air_rows(kf, 53.0)
    parts.append(("mag", kf.mag, [200.0] * 3))
    parts.append(("baro", 480.0, [0.3]))
    parts.append(("gps", (np.array([30.0, -20.0, -480.0]), np.array([0.5, 0.1, -0.8])), [1.5, 1.5, 3.0]))
    return [(kind, m, [1.0] * len(sg)) for kind, m, sg in parts] if unit else parts


@pytest.mark.parametrize("seed", range(N_STATES))
def test_keyframe_factor_jacobians(estimator, seed):
    rng = np.random.default_rng(seed)
    k = 10 + seed
    parts = _parts(estimator, k, unit=True)
    assert [p[0] for p in parts] == ["pitot", "alpha", "beta", "force", "moment", "mag", "baro", "gps"]
    assert_jacobians(estimator._air_factor(k, parts), _values(rng, estimator, k), rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("seed", range(5))
def test_keyframe_factor_rows_equal_the_separate_factors(estimator, seed):
    rng = np.random.default_rng(100 + seed)
    k = 12
    parts = _parts(estimator, k)
    vals = _values(rng, estimator, k)
    e = estimator._air_factor(k, parts).unwhitenedError(vals)
    pose = vals.atPose3(X(k))
    R, v, w = pose.rotation().matrix(), vals.atVector(V(k)), vals.atVector(W(k))
    ba, c = vals.atConstantBias(B(k)).accelerometer(), vals.atVector(C(k))
    m_ned = estimator.mag_scale * estimator.mag_dir
    want = np.concatenate([
        pitot_error(R, v, w, parts[0][1])[0], vane_error(R, v, w, parts[1][1], "alpha")[0],
        vane_error(R, v, w, parts[2][1], "beta")[0], force_error(estimator.twin, R, v, w, ba, parts[3][1], c)[0],
        moment_error(estimator.twin, R, v, w, parts[4][1], c)[0],
        mag_error(R, estimator.mag_scale * vals.atVector(M(k)), parts[5][1], m_ned)[0],
        baro_error(pose, vals.atVector(Z(k))[0], 480.0, estimator.frame.alt0)[0],
        gps_error(pose, vals.atVector(Z(k))[1], *parts[7][1])[0]])
    assert np.allclose(e, want, rtol=1e-10, atol=1e-9)


def test_the_robust_kernel_scales_only_the_air_data_rows(estimator):
    """Huber IRLS inside the callback: a Pitot row far out is down-weighted by sqrt(w), the twin rows
    keep their Gaussian weight."""
    rng = np.random.default_rng(7)
    k = 15
    parts = _parts(estimator, k)
    vals = _values(rng, estimator, k)
    plain = estimator._air_factor(k, parts).unwhitenedError(vals)
    robust_est = dataclasses.replace(estimator.cfg, robust_kernel="huber", robust_k=1.345)
    object.__setattr__(estimator, "cfg", robust_est)
    try:
        e = estimator._air_factor(k, parts).unwhitenedError(vals)
    finally:
        object.__setattr__(estimator, "cfg", dataclasses.replace(robust_est, robust_kernel="none"))
    sig = np.concatenate([s for _, _, s in parts])
    r = plain[:3] / sig[:3]
    w = np.where(np.abs(r) <= 1.345, 1.0, 1.345 / np.abs(r))
    assert np.allclose(e[:3], plain[:3] * np.sqrt(w), rtol=1e-9)
    assert np.allclose(e[3:], plain[3:], rtol=1e-12)
    assert np.any(w < 1.0)  # the random state puts some air-data row beyond the kernel's threshold

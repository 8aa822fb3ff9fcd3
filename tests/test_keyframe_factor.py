"""The smoother's stacked keyframe factor (factors.keyframe: Pitot, vanes, twin force and moment,
magnetometer, barometer, GPS position in one Python callback), built from the rows the estimator gives a
real keyframe (graph.rows): Jacobians against central differences at random states, and its rows equal to
the standalone factors' errors (so their zero-at-truth tests carry over)."""
import dataclasses

import gtsam
import numpy as np
import pytest
from gtsam.symbol_shorthand import B, C, M, V, W, X, Z
from test_factors import assert_jacobians, random_values

from airtwin.dynamics.scenario import load_scenario
from airtwin.dynamics.simulate import simulate
from airtwin.factors.air_data import PitotMeasurement, VaneMeasurement, m_estimator, pitot_factor, vane_factor
from airtwin.factors.keyframe import BaroRow, GpsRow, MagRow, PitotRow, TwinRow, VaneRow, keyframe_factor, keyframe_keys
from airtwin.factors.navigation import baro_row, gps_factor, mag_factor
from airtwin.factors.twin import twin_force_factor, twin_moment_factor
from airtwin.graph.config import EstimatorConfig
from airtwin.graph.estimator import Estimator
from airtwin.sensors.formats.flightlog import read_log, write_flight
from airtwin.sensors.suite import load_suite, measure_flight

N_STATES = 20


@pytest.fixture(scope="module")
def estimator(tmp_path_factory):
    sc = load_scenario("paper-200s")
    sc = dataclasses.replace(sc, duration=3.0, plan=())
    fl = simulate(sc)
    log = read_log(write_flight(tmp_path_factory.mktemp("kf"), fl, measure_flight(fl, load_suite("realistic"), [],
                                                                                     seed=1)))
    return Estimator(log, fl.aircraft.perturbed(2), EstimatorConfig(robust_kernel="none"))


@pytest.fixture(scope="module")
def keyframes(estimator):
    return estimator.keyframes()


def _values(rng, est, k):
    vals = random_values(rng, k)
    vals.insert(M(k), rng.normal(0, 300, 3) / est.mag_scale)
    vals.insert(C(k), rng.normal(0, 1.0, est.n_corr))
    vals.erase(Z(k))
    vals.insert(Z(k), rng.normal(0, 5, 2))  # the smoother's height biases: [barometer, GPS]
    w = vals.atVector(W(k))
    vals.erase(W(k))
    vals.insert(W(k), np.concatenate([w, w + rng.normal(0, 2, 3)]))  # the smoother's [wind, mean wind]
    return vals


def _rows(est, kf, unit=False):
    """The keyframe's rows as the estimator builds them, plus a GPS fix with a lever arm; unit=True gives
    every row sigma 1 (the numeric Jacobian is of the unwhitened error, linearize() whitens)."""
    rows = est.rows.air_rows(kf, 53.0, est.is_fused)
    rows += [MagRow(kf.mag, (200.0,) * 3), BaroRow(480.0, 0.3),
             GpsRow(np.array([30.0, -20.0, -480.0]), np.array([0.5, 0.1, -0.8]), (1.5, 1.5, 3.0))]
    if not unit:
        return rows
    one = {PitotRow: {"sigma": 1.0}, VaneRow: {"sigma": 1.0}, MagRow: {"sigma": (1.0,) * 3},
           BaroRow: {"sigma": 1.0}, GpsRow: {"sigma": (1.0,) * 3},
           TwinRow: {"sigma_force": (1.0,) * 3, "sigma_moment": (1.0,) * 3}}
    return [dataclasses.replace(r, **one[type(r)]) for r in rows]


def _factor(est, k, rows, kernel=None):
    return keyframe_factor(keyframe_keys(k), rows, est.twin, est.frame.alt0, est.mag_scale * est.mag_dir,
                           est.mag_scale, kernel)


@pytest.mark.parametrize("seed", range(N_STATES))
def test_keyframe_factor_jacobians(estimator, keyframes, seed):
    rng = np.random.default_rng(seed)
    k = 10 + seed
    rows = _rows(estimator, keyframes[k], unit=True)
    assert [type(r).__name__ for r in rows] == ["PitotRow", "VaneRow", "VaneRow", "TwinRow", "MagRow", "BaroRow",
                                                "GpsRow"]
    assert_jacobians(_factor(estimator, k, rows), _values(rng, estimator, k), rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("seed", range(5))
def test_keyframe_factor_rows_equal_the_standalone_factors(estimator, keyframes, seed):
    rng = np.random.default_rng(100 + seed)
    k = 12
    kf = keyframes[k]
    rows = _rows(estimator, kf)
    vals = _values(rng, estimator, k)
    e = _factor(estimator, k, rows).unwhitenedError(vals)
    # the standalone factors on the same states (their bias keys take doubles: separate Values)
    single = gtsam.Values()
    for key in (X(k), V(k), W(k), B(k), M(k), C(k)):
        single.insert(key, vals.atPose3(key) if key == X(k) else vals.atConstantBias(key) if key == B(k)
                      else vals.atVector(key)[:3] if key == W(k) else vals.atVector(key))
    z = vals.atVector(Z(k))
    pitot, alpha, beta, twin, mag, baro, gps = rows
    unit1, unit3 = gtsam.noiseModel.Unit.Create(1), gtsam.noiseModel.Unit.Create(3)
    arm = estimator.installation.arm
    pm = PitotMeasurement(pitot.qc, pitot.p, pitot.T, tuple(kf.omega), tuple(arm["pitot"]))
    am = VaneMeasurement(alpha.angle, tuple(kf.omega), tuple(arm["vanes"]), alpha.k - 1.0)
    bm = VaneMeasurement(beta.angle, tuple(kf.omega), tuple(arm["vanes"]), beta.k - 1.0)
    g = gtsam.Values(single)
    g.insert(Z(k), float(z[1]))
    want = np.concatenate([
        pitot_factor(X(k), V(k), W(k), pm, unit1).unwhitenedError(single),
        vane_factor(X(k), V(k), W(k), am, "alpha", unit1).unwhitenedError(single),
        vane_factor(X(k), V(k), W(k), bm, "beta", unit1).unwhitenedError(single),
        twin_force_factor(X(k), V(k), W(k), B(k), estimator.twin, twin.sample, unit3, kc=C(k)).unwhitenedError(single),
        twin_moment_factor(X(k), V(k), W(k), estimator.twin, twin.sample, unit3, kc=C(k)).unwhitenedError(single),
        mag_factor(X(k), M(k), mag.field, estimator.mag_scale * estimator.mag_dir, estimator.mag_scale,
                   unit3).unwhitenedError(single),
        baro_row(vals.atPose3(X(k)), z[0], baro.h, estimator.frame.alt0)[0],
        gps_factor(X(k), Z(k), gps.ned, gps.arm, unit3).unwhitenedError(g)])
    assert np.allclose(e, want, rtol=1e-10, atol=1e-9)


def test_the_robust_kernel_scales_only_the_air_data_rows(estimator, keyframes):
    """Huber IRLS inside the callback: a Pitot row far out is down-weighted by sqrt(w), the twin rows
    keep their Gaussian weight."""
    rng = np.random.default_rng(7)
    k = 15
    rows = _rows(estimator, keyframes[k])
    vals = _values(rng, estimator, k)
    plain = _factor(estimator, k, rows).unwhitenedError(vals)
    e = _factor(estimator, k, rows, m_estimator("huber", 1.345)).unwhitenedError(vals)
    sig = np.concatenate([r.sigmas for r in rows])
    r = plain[:3] / sig[:3]
    w = np.where(np.abs(r) <= 1.345, 1.0, 1.345 / np.abs(r))
    assert np.allclose(e[:3], plain[:3] * np.sqrt(w), rtol=1e-9)
    assert np.allclose(e[3:], plain[3:], rtol=1e-12)
    assert np.any(w < 1.0)  # the random state puts some air-data row beyond the kernel's threshold


def test_where_the_twin_carries_the_air_data_alone_its_rows_weigh_its_model_error(estimator, keyframes):
    """An identified twin's model error (Aircraft.model_error, white-equivalent per keyframe) is the least
    sigma of its six rows where it carries the air data alone; the configured sigmas stay where they are
    larger, and without a floor the rows are as configured."""
    kf = keyframes[12]
    cfg = estimator.cfg
    plain = next(r for r in estimator.rows.air_rows(kf, 53.0, estimator.is_fused) if isinstance(r, TwinRow))
    assert plain.sigma_force == cfg.twin_force_sigma and plain.sigma_moment == cfg.twin_moment_sigma
    floor = np.array([0.2, 0.01, 0.7, 0.08, 0.16, 0.01])
    wide = next(r for r in estimator.rows.air_rows(kf, 53.0, estimator.is_fused, twin_floor=floor)
                if isinstance(r, TwinRow))
    assert wide.sigmas == pytest.approx(tuple(np.maximum(floor, cfg.twin_force_sigma + cfg.twin_moment_sigma)))


@pytest.mark.parametrize("seed", range(5))
def test_with_the_corrections_held_the_factor_is_the_full_one_at_them_without_their_key(estimator, keyframes, seed):
    """Without air data the twin's corrections are constants of the factor (their key dropped): its error
    is the full factor's with C at the held value, and its Jacobians on the six remaining keys are numeric."""
    rng = np.random.default_rng(200 + seed)
    k = 14
    rows = [r for r in _rows(estimator, keyframes[k], unit=True) if not isinstance(r, (PitotRow, VaneRow))]
    vals = _values(rng, estimator, k)
    c = vals.atVector(C(k))
    held = keyframe_factor(keyframe_keys(k), rows, estimator.twin, estimator.frame.alt0,
                           estimator.mag_scale * estimator.mag_dir, estimator.mag_scale, corrections=c)
    assert C(k) not in held.keys() and len(held.keys()) == 6
    assert np.allclose(held.unwhitenedError(vals), _factor(estimator, k, rows).unwhitenedError(vals), rtol=1e-12)
    vals.erase(C(k))  # the held factor must not read the corrections' key
    assert_jacobians(held, vals, rtol=1e-5, atol=1e-6)

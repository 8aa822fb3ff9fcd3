"""An identified twin's model error on the flight it flies: its moment rows' rms while the air data are
fused, against the same on the flights that calibrated it, scales its outage sigmas.

Two 60 s stretches of the paper's flight (realistic sensors): one in still air, one in moderate
turbulence with an 8 m/s wind. The twin is the simulator's own Navion with a stated model error; its
yardstick (ModelError.force_rms, moment_rms) is measured on the still-air flight.
"""
import dataclasses
import math
import tempfile
from pathlib import Path

import numpy as np
import pytest

from airtwin.dynamics.aircraft import ModelError
from airtwin.dynamics.scenario import Segment, TurbulenceConfig, WindConfig, load_scenario
from airtwin.dynamics.simulate import simulate
from airtwin.graph.config import EstimatorConfig
from airtwin.graph.estimator import Estimator
from airtwin.sensors.formats.flightlog import read_log, write_flight
from airtwin.sensors.suite import load_suite, measure_flight
from airtwin.twin_validation import with_measured_rows, with_row_rms, without_air_data

T_LOSS = 40.0   # the air data end here [s]
# above the configured sigmas, the force rows looser than the moment rows: these carry alpha and beta
MODEL_ERROR = ModelError(force=(0.5, 0.5, 1.0), moment=(0.15, 0.1, 0.06))


def _log(root, turbulent: bool):
    sc = load_scenario("paper-200s")
    extra = dict(wind=WindConfig(speed=8.0, from_dir=4.0), turbulence=TurbulenceConfig("moderate")) if turbulent else {}
    sc = dataclasses.replace(sc, duration=60.0, seed=7, plan=tuple(p for p in sc.plan if p.t <= 60.0), **extra)
    fl = simulate(sc)
    return read_log(write_flight(root / ("moderate" if turbulent else "still"), fl,
                                 measure_flight(fl, load_suite("realistic"), [], seed=1))), fl.aircraft


@pytest.fixture(scope="module")
def flights(tmp_path_factory):
    root = tmp_path_factory.mktemp("model-error")
    (still, ac), (windy, _) = _log(root, False), _log(root, True)
    twin = with_measured_rows(dataclasses.replace(ac, model_error=MODEL_ERROR), [still])
    return still, windy, twin


def test_the_yardstick_is_the_rows_rms_at_the_estimate_with_the_air_data(flights):
    """with_measured_rows: the rows' rms over the whole flight (each less its mean), positive and of the
    size of the instruments' noise on the exact model (force 0.003-0.03 m/s^2, moment 0.005-0.02 rad/s^2:
    the accelerometer's noise and the differenced gyro's); two flights pool by their seconds."""
    still, _, twin = flights
    rms = twin.model_error.rms
    assert np.all((rms[:3] > 0.001) & (rms[:3] < 0.05)) and np.all((rms[3:] > 0.002) & (rms[3:] < 0.03)), rms
    assert twin.model_error.force == MODEL_ERROR.force and twin.model_error.moment == MODEL_ERROR.moment

    class Ref:
        def __init__(self, r, s):
            self.info = {"twin_row_rms": list(r), "twin_row_seconds": s}
    pooled = with_row_rms(twin, [Ref(np.ones(6), 30.0), Ref(3 * np.ones(6), 10.0)]).model_error.rms
    assert pooled == pytest.approx(np.sqrt((30 * 1 + 10 * 9) / 40.0) * np.ones(6))
    assert with_row_rms(twin, [Ref([0.0] * 6, 10.0)]) is twin     # a zero rms would divide by zero: not taken
    assert with_measured_rows(dataclasses.replace(twin, model_error=None), [still]).model_error is None


def test_in_turbulence_the_moment_rows_model_error_grows_and_so_do_the_outage_sigmas(flights):
    """On the flight the yardstick came from, the scale stays near 1 (the same statistic over its first
    40 s); in moderate turbulence the moment rows' rms at the estimate is larger (the pitching moment's
    about 1.8 times: gusts the exact model meets through the estimate's alpha), so their model error is
    scaled up, the force rows' is not, and the outage's sigmas are larger than without (the moment rows
    carry alpha and beta here), by no more than the scale."""
    still, windy, twin = flights
    own = Estimator(without_air_data(still, T_LOSS), twin, EstimatorConfig(covariance=False))
    own.run()
    s_own = own.twin_model_error_scale()
    assert s_own is not None and np.all(s_own[:3] == 1.0) and np.all(s_own[3:] < 1.25), s_own

    runs = {}
    for mode in ("moments", "off"):
        est = Estimator(without_air_data(windy, T_LOSS), twin, EstimatorConfig(twin_model_error_from_flight=mode))
        runs[mode] = (est.run(), est.twin_model_error_scale())
    scale = runs["moments"][1]
    assert runs["off"][1] is None and runs["off"][0].info["twin_row_rms"] is None
    assert np.all(scale[:3] == 1.0) and scale[4] > 1.4 and np.all(scale[3:] >= 1.0), scale
    c_on, c_off = runs["moments"][0].columns, runs["off"][0].columns
    out = c_on["t"] > T_LOSS + 5.0
    sig = {q: (np.median(c_on[q][out]), np.median(c_off[q][out])) for q in ("tas_sigma", "alpha_sigma", "beta_sigma")}
    # larger, but by no more than the largest scale: rows s times looser widen the posterior at most s times
    for q, (on, off) in sig.items():
        assert off * 0.999 <= on <= off * scale.max(), (q, sig, scale)
    assert sig["alpha_sigma"][0] > 1.05 * sig["alpha_sigma"][1] and sig["beta_sigma"][0] > 1.05 * sig["beta_sigma"][1]
    # before the loss the scale has no part
    pre = (c_on["t"] > 5.0) & (c_on["t"] < T_LOSS)
    assert np.allclose(c_on["tas"][pre], c_off["tas"][pre], atol=1e-6)


@pytest.mark.parametrize("order", [1, 2])
def test_beyond_the_fits_data_the_scale_is_the_least_squares_prediction_variance(order):
    """ModelError.extrapolation against a least-squares fit itself: a polynomial of the order fitted to x
    spread evenly over the span, var(prediction at x) = x^T (A^T A)^-1 x; the scale is the square root
    of its ratio to the same at the span's edge, 1 inside, and only the X-force row moves."""
    lo, hi = 0.55, 0.85
    x = np.linspace(lo, hi, 4001)
    A = np.vander(x, order + 1)
    M = np.linalg.inv(A.T @ A)

    def var(x0):
        a = np.vander(np.array([x0]), order + 1)[0]
        return a @ M @ a

    me = ModelError(force=(0.1, 0.1, 0.1), moment=(0.1, 0.1, 0.1), tas_range=(50.0, 56.0), throttle_range=(lo, hi))
    for x0 in (0.6, 0.7, 0.84):
        assert np.all(me.extrapolation(53.0, x0, order) == 1.0)
    for x0 in (0.9, 1.0, 0.4, 0.2):
        k = me.extrapolation(53.0, x0, order)
        assert k[0] == pytest.approx(np.sqrt(var(x0) / var(hi)), rel=2e-3), x0
        assert k[0] > 1.0 and np.all(k[1:] == 1.0)
    # continuous at the edge; the square extrapolates faster than the line
    assert me.extrapolation(53.0, hi + 1e-6, order)[0] == pytest.approx(1.0, abs=1e-4)
    # the speed moves it as a line does, and the larger of the two counts
    assert me.extrapolation(62.0, 0.7, order)[0] == pytest.approx(np.sqrt((1 + 3 * 3.0 ** 2) / 4.0))
    assert me.extrapolation(62.0, 1.0, order)[0] == max(me.extrapolation(62.0, 0.7, order)[0],
                                                          me.extrapolation(53.0, 1.0, order)[0])
    # without a span (a file from before, a log without throttle) nothing changes
    plain = ModelError(force=(0.1, 0.1, 0.1), moment=(0.1, 0.1, 0.1))
    assert np.all(plain.extrapolation(80.0, 1.0, order) == 1.0)


def test_a_span_must_be_low_then_high():
    with pytest.raises(ValueError, match="throttle_range"):
        ModelError(force=(0.1, 0.1, 0.1), moment=(0.1, 0.1, 0.1), throttle_range=(0.9, 0.5))


def test_beyond_the_throttles_the_fit_saw_the_outage_leans_less_on_the_twins_thrust(flights):
    """The same outage with a twin whose fit saw a throttle span that excludes the flight's: its X-force
    row weighs less, so the TAS sigma is larger from the loss on, and the same before it."""
    still, _, twin = flights
    thr = still.stream("controls")["throttle"]
    me = twin.model_error
    inside = dataclasses.replace(twin, model_error=dataclasses.replace(me, throttle_range=(0.0, 1.0)))
    lo = float(np.max(thr)) + 0.1
    beyond = dataclasses.replace(twin, model_error=dataclasses.replace(me, throttle_range=(lo, lo + 0.1)))
    cols = {}
    for name, tw in (("inside", inside), ("beyond", beyond)):
        cols[name] = Estimator(without_air_data(still, T_LOSS), tw, EstimatorConfig()).run().columns
    a, b = cols["inside"], cols["beyond"]
    out = a["t"] > T_LOSS + 5.0
    # the lift row carries most of the outage's TAS: the X row's share moves its sigma by a few per cent
    # (4.9 % here; numerical noise is below 1e-6, as before the loss)
    assert np.median(b["tas_sigma"][out]) > 1.03 * np.median(a["tas_sigma"][out])
    pre = (a["t"] > 5.0) & (a["t"] < T_LOSS)
    assert np.allclose(a["tas"][pre], b["tas"][pre], atol=1e-6)


def test_a_span_narrower_than_its_least_half_width_is_not_an_envelope():
    """A throttle left alone spans only its noise: with the least half-width the same setting is inside."""
    me = ModelError(force=(0.1, 0.1, 0.1), moment=(0.1, 0.1, 0.1), throttle_range=(0.7623, 0.7641))
    assert me.extrapolation(53.0, 0.76, 2)[0] > 5.0
    assert me.extrapolation(53.0, 0.76, 2, (2.0, 0.05))[0] == 1.0
    assert me.extrapolation(53.0, 1.0, 2, (2.0, 0.05))[0] > 5.0


def test_a_propellers_measured_speed_has_no_throttle_or_airspeed_span():
    """A propeller-kind twin's thrust comes from its measured speed (C_T of the advance ratio): beyond the
    fit's span of throttle or airspeed it is no extrapolation, so neither span scales its rows; the
    power map's thrust takes both, a rated thrust the throttle alone."""
    from airtwin.dynamics.aircraft import Propulsion
    from airtwin.graph.estimator import span_inputs

    assert span_inputs(Propulsion(kind="power", power_max=100e3)) == (True, True)
    assert span_inputs(Propulsion(kind="thrust", thrust_max=2000.0)) == (False, True)
    assert span_inputs(Propulsion(kind="propeller", diameter=1.9, ct0=0.1)) == (False, False)


def test_a_fitted_twin_corrects_its_intercepts_and_a_prior_all_its_main_terms(flights):
    """A twin fitted to flight data (its file states a model error) learns each coefficient's intercept and
    the thrust online, a prior its main slopes too; the setting overrides either way."""
    from airtwin.factors.twin import CORRECTIONS, INTERCEPT_CORRECTIONS
    from airtwin.graph.estimator import twin_corrections

    still, _, twin = flights
    prior = dataclasses.replace(twin, model_error=None)
    assert twin_corrections(twin) == INTERCEPT_CORRECTIONS and twin_corrections(prior) == CORRECTIONS
    assert twin_corrections(twin, "all") == CORRECTIONS
    assert twin_corrections(prior, "intercepts") == INTERCEPT_CORRECTIONS
    assert {c for _, c in INTERCEPT_CORRECTIONS} == {"1", ""} and len(INTERCEPT_CORRECTIONS) == 7
    est = Estimator(still, twin, EstimatorConfig())
    assert est.twin.correction_names == ("CL.1", "CD.1", "CY.1", "Cl.1", "Cm.1", "Cn.1", "thrust")
    assert est.n_corr == 7 and Estimator(still, prior, EstimatorConfig()).n_corr > 7
    with pytest.raises(ValueError, match="twin_corrections"):
        EstimatorConfig(twin_corrections="slopes")


@pytest.mark.slow   # 40 s on one core; the fast suite checks the setting above
def test_a_fitted_twin_keeps_its_trim_lines_through_an_outage_and_a_speed_change():
    """The simulator's own Navion, fitted (a model error stated), its pitching moment's intercept off by
    0.01 (a CG 2 % of the chord off the fit's): 40 s of air data at 53.6 m/s with an elevator doublet,
    then the loss, and the autopilot slows to 45 m/s. Learning the intercepts, the estimate keeps alpha
    within 0.05 deg and TAS within 0.1 m/s of the truth at the new speed; learning the slopes as well
    (the prior's setting), the slopes learnt in those 40 s tilt its trim lines and alpha and TAS are off by twice
    as much or more."""
    sc = load_scenario("paper-200s")
    plan = (Segment(0.0), Segment(10.0, excitation="doublet", axis="elevator", amplitude=math.radians(2.0)),
            Segment(15.0), Segment(45.0, tas=45.0))
    fl = simulate(dataclasses.replace(sc, duration=100.0, seed=7, plan=plan))
    with tempfile.TemporaryDirectory() as root:
        data = measure_flight(fl, load_suite("realistic"), [], seed=1)
        log = read_log(write_flight(Path(root) / "slowing", fl, data))
        twin = with_measured_rows(dataclasses.replace(fl.aircraft, model_error=MODEL_ERROR), [log])
        off = dataclasses.replace(twin, aero={**twin.aero, "Cm": {**twin.aero["Cm"], "1": twin.aero["Cm"]["1"] + 0.01}})
        lost = without_air_data(log, 40.0)
        tr = fl.truth
        err = {}
        for which in ("auto", "all"):
            c = Estimator(lost, off, EstimatorConfig(twin_corrections=which)).run().columns
            k = np.clip(np.searchsorted(tr["t"], c["t"] - 1e-9), 0, len(tr["t"]) - 1)
            sel = c["t"] > 70.0   # slowed (the phugoid still swings it by a few m/s)
            assert np.mean(tr["tas"][k][sel]) < 48.0
            err[which] = (np.degrees(np.sqrt(np.mean((c["alpha"] - tr["alpha"][k])[sel] ** 2))),
                          float(np.sqrt(np.mean((c["tas"] - tr["tas"][k])[sel] ** 2))))
    assert err["auto"][0] < 0.05 and err["auto"][1] < 0.1, err
    assert err["all"][0] > 2.0 * err["auto"][0] and err["all"][1] > 1.5 * err["auto"][1], err

"""Fault library: each fault's physical signature on the paper's 200 s flight.

The paper-200s flight cruises level at 500 m, then climbs at 1.5 m/s from 120 s to ~180 s (to 590 m).
Expected signatures come from the hydrostatic law (dp/dh = -rho g), the compressible Pitot formula
written out here, and the fault definitions (time constants, magnitudes) - not from the fault code.
"""
import math

import numpy as np
import pytest

from airtwin.dynamics.atmosphere import G0, pressure_altitude
from airtwin.dynamics.config import ConfigError
from airtwin.sensors.faults import Fault, parse_fault
from airtwin.sensors.pitot import tas_from_qc
from airtwin.sensors.suite import load_suite, measure_flight

DT = 0.01   # the paper flight's simulation step


def _quiet(**extra):
    """Paper preset, Pitot and barometer noise off (their lags are 1.6 ms and 16 ms), only those streams."""
    over = {"pitot": {"channel": {"noise_std": 0.0}}, "barometer": {"channel": {"noise_std": 0.0}},
            "streams": ["pitot", "baro"]}
    for k, v in extra.items():
        over[k] = {**over.get(k, {}), **v} if isinstance(v, dict) else v
    return load_suite("paper", over)


def _run(flight, specs, suite=None, seed=0):
    return measure_flight(flight, suite or _quiet(), [parse_fault(s) for s in specs], seed=seed)


def _truth_at(flight, t):
    k = np.round(np.asarray(t) / DT).astype(int)
    tr = flight.truth
    return {c: tr[c][k] for c in ("t", "p_static", "temperature", "mach", "tas", "alt", "rho", "alpha", "beta")}


def _qc_true(tr):
    return tr["p_static"] * ((1.0 + 0.2 * tr["mach"] ** 2) ** 3.5 - 1.0)


def _ias(qc, tr):
    """Airspeed computed from a (possibly wrong) qc with the true static pressure and temperature."""
    return tas_from_qc(qc, tr["p_static"], tr["temperature"])


def _window(t, a, b):
    return (t >= a) & (t < b)


# ------------------------------------------------------------------ pneumatic faults

def test_trapped_total_pressure_airspeed_rises_in_climb(paper_flight):
    """Ram port and drain blocked at 100 s: the total pressure is trapped, so qc = p_t0 - p rises as the
    static pressure falls in the climb, at d qc/dt = rho g climb_rate (hydrostatic)."""
    s = _run(paper_flight, ["pitot:trapped@100"]).streams["pitot"]
    tr = _truth_at(paper_flight, s["t"])
    qc = s["qc"]
    level = _window(s["t"], 101, 119)
    assert np.ptp(qc[level]) < 15.0                     # level flight: p within a few Pa
    climb = _window(s["t"], 130, 170)
    slope = np.polyfit(s["t"][climb], qc[climb], 1)[0]
    climb_rate = np.polyfit(tr["t"][climb], tr["alt"][climb], 1)[0]
    assert climb_rate == pytest.approx(1.5, rel=0.1)
    assert slope == pytest.approx(tr["rho"][climb].mean() * G0 * climb_rate, rel=0.01)
    # indicated airspeed: 1/2 rho V_i^2 = 1/2 rho V^2 + rho g dh (incompressible), i.e. the airspeed
    # reads as if the climb's potential energy had gone into speed, V_i^2 = V^2 + 2 g dh; the true
    # airspeed holds
    after = _window(s["t"], 190, 200)
    before = _window(s["t"], 95, 100)
    dh = tr["alt"][after].mean() - tr["alt"][before].mean()
    V = tr["tas"][before].mean()
    ias_after = _ias(qc, tr)[after].mean()
    assert ias_after == pytest.approx(math.sqrt(V ** 2 + 2 * G0 * dh), rel=0.02)
    assert ias_after - V > 12.0
    assert abs(tr["tas"][after].mean() - V) < 0.5
    assert np.allclose(_ias(qc, tr)[s["t"] < 99], tr["tas"][s["t"] < 99], atol=0.05)


def test_static_port_blocked_freezes_altitude_and_corrupts_qc(paper_flight):
    """Static port blocked at 100 s: the barometer (hence pressure altitude) stays at its 100 s value while
    the aircraft climbs 90 m; every Pitot then reads qc + (p - p_frozen), i.e. -rho g dh: airspeed low."""
    d = _run(paper_flight, ["static:blocked@100"])
    b, s = d.streams["baro"], d.streams["pitot"]
    tb = _truth_at(paper_flight, b["t"])
    p_frozen = paper_flight.truth["p_static"][int(round(100 / DT)) - 1]
    on = b["t"] >= 100.5
    np.testing.assert_allclose(b["p"][on], p_frozen, atol=0.5)
    alt_baro = pressure_altitude(b["p"])
    np.testing.assert_allclose(alt_baro[on], pressure_altitude(p_frozen), atol=0.05)
    assert tb["alt"][-1] - tb["alt"][on][0] > 85.0       # while the truth climbs
    np.testing.assert_allclose(alt_baro[b["t"] < 99], tb["alt"][b["t"] < 99], atol=0.1)
    ts = _truth_at(paper_flight, s["t"])
    on = s["t"] >= 100.5
    np.testing.assert_allclose(s["qc"][on], _qc_true(ts)[on] + ts["p_static"][on] - p_frozen, atol=1.0)
    # at the top of the climb that is rho g dh ~ 1000 Pa low: the airspeed reads ~ g dh / V low
    top = s["t"] >= 190
    dh = ts["alt"][top].mean() - 500.0
    assert np.mean(_qc_true(ts)[top] - s["qc"][top]) == pytest.approx(ts["rho"][top].mean() * G0 * dh, rel=0.03)
    assert np.mean(ts["tas"][top] - _ias(s["qc"], ts)[top]) > 0.8 * G0 * dh / 53.6


@pytest.mark.parametrize("spec, tau", [("pitot:drain_open@70", 3.0), ("pitot:drain_open@70:tau=5", 5.0)])
def test_drain_open_qc_decays_to_zero(paper_flight, spec, tau):
    """Ram port blocked, drain open (at 70 s, level flight): the total line bleeds to static,
    qc ~ qc0 exp(-(t - t0)/tau) -> 0 (tau 3 s by default, the fault table's value)."""
    s = _run(paper_flight, [spec]).streams["pitot"]
    t, qc = s["t"], s["qc"]
    qc0 = qc[np.searchsorted(t, 70.0) - 1]
    at = lambda x: qc[np.searchsorted(t, x)]  # noqa: E731
    assert at(70 + tau) / qc0 == pytest.approx(math.exp(-1.0), rel=0.05)
    assert at(70 + 2 * tau) / qc0 == pytest.approx(math.exp(-2.0), rel=0.05)
    settled = _window(t, 70 + 7 * tau, 119)
    assert np.all(np.abs(qc[settled]) < 0.005 * qc0)
    tr = _truth_at(paper_flight, t)
    assert np.all(_ias(qc, tr)[settled] < 5.0)            # airspeed reads about zero
    # in the climb the bled line lags the falling static pressure by tau: qc = tau rho g climb_rate
    climb = _window(t, 140, 170)
    climb_rate = np.polyfit(t[climb], tr["alt"][climb], 1)[0]
    assert qc[climb].mean() == pytest.approx(tau * tr["rho"][climb].mean() * G0 * climb_rate, rel=0.05)


def test_partial_blockage_settles_to_fraction(paper_flight):
    """Partial blockage: qc follows g qc with time constant tau."""
    g, tau = 0.6, 3.0
    s = _run(paper_flight, [f"pitot:partial@95:magnitude={g},tau={tau}"]).streams["pitot"]
    t = s["t"]
    ratio = s["qc"] / _qc_true(_truth_at(paper_flight, t))
    at = lambda x: ratio[np.searchsorted(t, x)]  # noqa: E731
    assert at(94.9) == pytest.approx(1.0, abs=0.002)
    assert (at(95 + tau) - g) / (1 - g) == pytest.approx(math.exp(-1.0), rel=0.05)
    assert (at(95 + 2 * tau) - g) / (1 - g) == pytest.approx(math.exp(-2.0), rel=0.05)
    np.testing.assert_allclose(ratio[_window(t, 95 + 6 * tau, 119)], g, atol=0.005)
    # defaults: magnitude 0.7, tau 10 s (settled by 6 tau, before the climb)
    s = _run(paper_flight, ["pitot:partial@55"]).streams["pitot"]
    r = s["qc"] / _qc_true(_truth_at(paper_flight, s["t"]))
    assert (r[np.searchsorted(s["t"], 65.0)] - 0.7) / 0.3 == pytest.approx(math.exp(-1.0), rel=0.1)
    np.testing.assert_allclose(r[_window(s["t"], 100, 119)], 0.7, atol=0.01)


def test_intermittent_blockage_drops_then_recovers(paper_flight):
    """Ice crystals 50-80 s: qc falls to ~0 within seconds, then recovers once the blockage clears."""
    s = _run(paper_flight, ["pitot:intermittent@50-80"]).streams["pitot"]
    t = s["t"]
    tr = _truth_at(paper_flight, t)
    ratio = s["qc"] / _qc_true(tr)
    assert np.all(np.abs(ratio[_window(t, 40, 50)] - 1) < 0.002)
    assert np.all(ratio[_window(t, 58, 80)] < 0.01)       # 8 s in: gone (tau 1 s)
    assert 0.3 < ratio[np.searchsorted(t, 81.0)] < 0.9    # recovering, not instantly
    assert np.all(np.abs(ratio[t >= 88] - 1) < 0.002)     # recovered
    np.testing.assert_allclose(_ias(s["qc"], tr)[t >= 88], tr["tas"][t >= 88], atol=0.05)


# ------------------------------------------------------------------ signal faults on the Pitot

def test_bias_reads_b_metres_per_second_fast(paper_flight):
    s = _run(paper_flight, ["pitot:bias@100:magnitude=3"]).streams["pitot"]
    tr = _truth_at(paper_flight, s["t"])
    err = _ias(s["qc"], tr) - tr["tas"]
    np.testing.assert_allclose(err[s["t"] >= 100], 3.0, atol=0.02)   # also through the climb
    np.testing.assert_allclose(err[s["t"] < 100], 0.0, atol=0.02)


def test_ramp_error_grows_at_given_rate(paper_flight):
    s = _run(paper_flight, ["pitot:ramp@100-180:magnitude=0.05"]).streams["pitot"]
    tr = _truth_at(paper_flight, s["t"])
    err = _ias(s["qc"], tr) - tr["tas"]
    on = _window(s["t"], 100, 180)
    slope, intercept = np.polyfit(s["t"][on] - 100, err[on], 1)
    assert slope == pytest.approx(0.05, rel=0.01)
    assert abs(intercept) < 0.02
    np.testing.assert_allclose(err[~on], 0.0, atol=0.02)   # a signal fault simply stops at t_end


def test_stuck_output_is_constant(paper_flight):
    suite = load_suite("paper", {"streams": ["pitot"]})    # with its noise (6.5 Pa)
    s = _run(paper_flight, ["pitot:stuck@100"], suite).streams["pitot"]
    t, qc = s["t"], s["qc"]
    i0 = np.searchsorted(t, 100.0)
    assert np.all(qc[i0:] == qc[i0 - 1])
    assert np.std(np.diff(qc[:i0])) > 5.0                  # it was alive before
    assert np.ptp(_qc_true(_truth_at(paper_flight, t))[i0:]) > 10.0   # the truth went on changing


def test_erratic_scatter_grows_to_given_std(paper_flight):
    suite = load_suite("paper", {"streams": ["pitot"]})
    for spec, extra in (("pitot:erratic@100:magnitude=60", 60.0), ("pitot:erratic@100", 100.0)):
        s = _run(paper_flight, [spec], suite, seed=4).streams["pitot"]
        resid = s["qc"] - _qc_true(_truth_at(paper_flight, s["t"]))
        assert np.std(resid[s["t"] < 100]) == pytest.approx(6.5, rel=0.1)
        assert np.std(resid[s["t"] >= 100]) == pytest.approx(math.hypot(6.5, extra), rel=0.1)


def test_scale_drift(paper_flight):
    k = 0.002
    s = _run(paper_flight, [f"pitot:scale@100:magnitude={k}"]).streams["pitot"]
    t = s["t"]
    ratio = s["qc"] / _qc_true(_truth_at(paper_flight, t))
    np.testing.assert_allclose(ratio[t >= 100], 1 - k * (t[t >= 100] - 100), atol=1e-3)
    np.testing.assert_allclose(ratio[t < 100], 1.0, atol=1e-3)
    assert ratio[-1] == pytest.approx(0.8, abs=1e-3)


def test_common_mode_and_single_probe(paper_flight):
    """'pitot' hits every probe (common mode defeats voting); 'pitot_2' only the second."""
    suite = _quiet(pitot={"count": 3})
    healthy = _run(paper_flight, [], suite).streams["pitot"]
    assert {"qc_1", "qc_2", "qc_3"} <= set(healthy)
    tr = _truth_at(paper_flight, healthy["t"])
    on = healthy["t"] >= 100
    s = _run(paper_flight, ["pitot:bias@100:magnitude=3"], suite).streams["pitot"]
    for c in ("qc_1", "qc_2", "qc_3"):
        np.testing.assert_allclose((_ias(s[c], tr) - tr["tas"])[on], 3.0, atol=0.02, err_msg=c)
    s = _run(paper_flight, ["pitot_2:bias@100:magnitude=3"], suite).streams["pitot"]
    np.testing.assert_allclose((_ias(s["qc_2"], tr) - tr["tas"])[on], 3.0, atol=0.02)
    for c in ("qc_1", "qc_3"):
        np.testing.assert_array_equal(s[c], healthy[c])
    s = _run(paper_flight, ["pitot:drain_open@70"], suite).streams["pitot"]
    late = _window(healthy["t"], 95, 119)                # 8 time constants on, still level
    for c in ("qc_1", "qc_2", "qc_3"):
        assert np.all(np.abs(s[c][late]) < 10.0), c
    s = _run(paper_flight, ["pitot_2:drain_open@70"], suite).streams["pitot"]
    assert np.all(np.abs(s["qc_2"][late]) < 10.0)
    for c in ("qc_1", "qc_3"):
        np.testing.assert_allclose(s[c], _qc_true(tr), atol=1.0, err_msg=c)


# ------------------------------------------------------------------ vanes, GPS, magnetometer

def test_vane_faults(paper_flight):
    suite = load_suite("paper", {"vanes": {"alpha": {"noise_std": 0.0}, "beta": {"noise_std": 0.0}},
                                 "streams": ["vanes"]})
    healthy = measure_flight(paper_flight, suite).streams["vanes"]
    t = healthy["t"]
    tr = _truth_at(paper_flight, t)
    # healthy vanes read the truth (16 ms lag: 2e-4 rad at the turn entry's fastest sideslip change)
    np.testing.assert_allclose(healthy["alpha"], tr["alpha"], atol=3e-4)
    np.testing.assert_allclose(healthy["beta"], tr["beta"], atol=3e-4)
    on = t >= 100
    i0 = np.searchsorted(t, 100.0)

    v = _run(paper_flight, ["alpha_vane:stuck@100"], suite).streams["vanes"]
    assert np.all(v["alpha"][on] == v["alpha"][i0 - 1])
    assert np.ptp(tr["alpha"][on]) > 1e-3                 # the climb moved the true alpha
    np.testing.assert_array_equal(v["beta"], healthy["beta"])

    v = _run(paper_flight, ["beta_vane:bias@100:magnitude=0.02"], suite).streams["vanes"]
    np.testing.assert_allclose((v["beta"] - healthy["beta"])[on], 0.02, atol=1e-12)
    np.testing.assert_allclose((v["beta"] - healthy["beta"])[~on], 0.0, atol=1e-12)
    np.testing.assert_array_equal(v["alpha"], healthy["alpha"])

    v = _run(paper_flight, ["alpha_vane:ramp@100:magnitude=0.001"], suite).streams["vanes"]
    err = v["alpha"] - healthy["alpha"]
    np.testing.assert_allclose(err[on], 0.001 * (t[on] - 100), atol=1e-12)
    np.testing.assert_allclose(err[~on], 0.0, atol=1e-12)
    assert (v["alpha"] - tr["alpha"])[-1] == pytest.approx(0.001 * (t[-1] - 100), abs=3e-4)


def test_gps_outage_removes_fixes(paper_flight):
    suite = load_suite("paper", {"streams": ["gps"]})
    full = measure_flight(paper_flight, suite, seed=2).streams["gps"]
    g = _run(paper_flight, ["gps:outage@50-80"], suite, seed=2).streams["gps"]
    delay = 0.25  # the paper's receiver reports each fix one 0.25 s sample late
    assert not np.any(_window(g["t"] - delay, 50, 80))      # no fix was measured during the outage
    assert len(full["t"]) - len(g["t"]) == 120              # 30 s at 4 Hz
    assert np.any(_window(g["t"] - delay, 49, 50)) and np.any(_window(g["t"] - delay, 80, 81))
    keep = ~_window(full["t"] - delay, 50, 80)
    for c in full:
        np.testing.assert_array_equal(g[c], full[c][keep])


def test_mag_disturbance_adds_body_vector(paper_flight):
    suite = load_suite("paper", {"streams": ["mag"]})
    vec = np.array([2000.0, -500.0, 1000.0])
    base = measure_flight(paper_flight, suite, seed=6).streams["mag"]
    m = _run(paper_flight, ["mag:disturbance@50-80:vector=2000/-500/1000"], suite, seed=6).streams["mag"]
    diff = np.column_stack([m[c] - base[c] for c in ("mx", "my", "mz")])
    t = m["t"]
    np.testing.assert_allclose(diff[_window(t, 50.1, 80)], np.broadcast_to(vec, diff[_window(t, 50.1, 80)].shape),
                               atol=1e-6)     # 0.1 s = 25 time constants of the 2 pi 40 rad/s lag
    np.testing.assert_allclose(diff[(t < 50) | (t >= 80.1)], 0.0, atol=1e-6)


# ------------------------------------------------------------------ parsing and validation

def test_parse_fault_round_trip():
    f = parse_fault("pitot_2:bias@60-90:magnitude=3")
    assert (f.sensor, f.kind, f.t_start, f.t_end, f.magnitude) == ("pitot_2", "bias", 60.0, 90.0, 3.0)
    f = parse_fault("mag:disturbance@30-40:vector=2000/0/0")
    assert f.vector == (2000.0, 0.0, 0.0) and f.t_end == 40.0
    f = parse_fault(" pitot:trapped@120 ")
    assert f.t_end is None and f.active(np.array([119.99, 120.0, 1e6])).tolist() == [False, True, True]
    f = parse_fault("pitot:partial@10:magnitude=0.5,tau=4")
    assert (f.value, f.time_constant) == (0.5, 4.0)


@pytest.mark.parametrize("spec, message", [
    ("pitot", "expected SENSOR:KIND@T_START"),
    ("pitot:trapped", "expected SENSOR:KIND@T_START"),
    ("pitot:trapped@", "expected SENSOR:KIND@T_START"),
    ("pitot:trapped@-5", "expected SENSOR:KIND@T_START"),
    ("pitot:bias@10:magnitude=fast", "magnitude must be a number, got 'fast'"),
    ("pitot:bias@10:size=3", "parameter 'size=3' is not magnitude=, tau= or vector="),
    ("pitot:bias@10:magnitude", "parameter 'magnitude' is not magnitude="),
    ("mag:disturbance@1:vector=1/2", "vector needs three components"),
    ("wing:bias@10:magnitude=1", "unknown sensor 'wing'"),
    ("pitot_9:bias@10:magnitude=1", "unknown sensor 'pitot_9'"),
    ("pitot:melted@10", "unknown fault kind 'melted'"),
    ("static:trapped@10", "unknown fault kind 'trapped'"),
    ("pitot:bias@20-10:magnitude=1", "t_end must be after t_start"),
    ("pitot:intermittent@10", "needs t_end"),
    ("pitot:bias@10", "a bias fault needs a magnitude"),
    ("pitot:ramp@10", "a ramp fault needs a magnitude"),
    ("mag:disturbance@10", "non-zero vector"),
    ("pitot:partial@10:tau=0", "tau must be positive"),
])
def test_parse_fault_errors(spec, message):
    with pytest.raises(ValueError) as e:
        parse_fault(spec)
    assert message in str(e.value)
    assert repr(spec) in str(e.value) or spec in str(e.value)    # the message names the spec


@pytest.mark.parametrize("kwargs, message", [
    (dict(sensor="rudder", kind="stuck", t_start=1.0), "unknown sensor"),
    (dict(sensor="gps", kind="bias", t_start=1.0, magnitude=1.0), "unknown fault kind"),
    (dict(sensor="pitot", kind="stuck", t_start=10.0, t_end=10.0), "t_end must be after t_start"),
    (dict(sensor="pitot", kind="intermittent", t_start=10.0), "needs t_end"),
    (dict(sensor="alpha_vane", kind="bias", t_start=1.0), "needs a magnitude"),
    (dict(sensor="pitot", kind="stuck", t_start=math.nan), "t_start"),
    (dict(sensor="pitot", kind="stuck", t_start=-1.0), "t_start"),
])
def test_fault_validation(kwargs, message):
    with pytest.raises(ValueError, match=message):
        Fault(**kwargs)


def test_fault_on_missing_probe_is_config_error(paper_flight):
    with pytest.raises(ConfigError, match="pitot_3.*1 Pitot probe"):
        measure_flight(paper_flight, _quiet(), [parse_fault("pitot_3:bias@10:magnitude=1")])
    # with three probes it is accepted
    d = measure_flight(paper_flight, _quiet(pitot={"count": 3}), [parse_fault("pitot_3:bias@10:magnitude=1")])
    assert "qc_3" in d.streams["pitot"]


@pytest.mark.parametrize("spec", ["pitot:bias@10:magnitude=nan", "pitot:bias@10:magnitude=inf",
                                  "mag:disturbance@1:vector=1/2/nan", "pitot:erratic@10:magnitude=-inf"])
def test_non_finite_parameters_rejected(spec):
    """A NaN magnitude would silently turn the whole stream after t_start into NaN."""
    with pytest.raises(ValueError, match="finite"):
        parse_fault(spec)


def test_exponent_times_parse():
    assert parse_fault("pitot:trapped@1e-3").t_start == pytest.approx(1e-3)
    f = parse_fault("pitot:bias@1e1-2.5e1:magnitude=1")
    assert (f.t_start, f.t_end) == (10.0, 25.0)


def test_signal_fault_on_one_probe_leaves_the_others_unchanged(paper_flight):
    """pitot_1 erratic must not change qc_2 or qc_3 (their noise, too), nor qc_1 before the fault."""
    suite = load_suite("paper", {"pitot": {"count": 3}, "streams": ["pitot"]})
    healthy = measure_flight(paper_flight, suite, seed=1).streams["pitot"]
    s = _run(paper_flight, ["pitot_1:erratic@100"], suite, seed=1).streams["pitot"]
    for c in ("qc_2", "qc_3"):
        np.testing.assert_array_equal(s[c], healthy[c])
    before = s["t"] < 100
    np.testing.assert_array_equal(s["qc_1"][before], healthy["qc_1"][before])
    assert np.std(s["qc_1"][~before] - healthy["qc_1"][~before]) == pytest.approx(100.0, rel=0.1)


@pytest.mark.parametrize("spec", ["pitot:trapped@150", "static:blocked@150", "pitot:drain_open@150-170"])
def test_a_fault_changes_nothing_before_it_starts(paper_flight, spec):
    """A healthy line passes the pressure unchanged, so the output before t_start is the fault-free one."""
    clean = _run(paper_flight, [], seed=3).streams
    faulty = _run(paper_flight, [spec], seed=3).streams
    for name in ("pitot", "baro"):
        before = clean[name]["t"] < 150.0
        col = "qc" if name == "pitot" else "p"
        assert np.array_equal(clean[name][col][before], faulty[name][col][before])


def test_channel_overrides_inf_bandwidth_and_axis_counts():
    suite = load_suite("realistic", {"pitot": {"channel": {"bandwidth": math.inf}}})
    assert math.isinf(suite.pitot.channel.bandwidth)
    with pytest.raises(ConfigError, match=r"sensors.imu: accel.noise_std has 2 values"):
        load_suite("realistic", {"imu": {"accel": {"noise_std": [0.1, 0.2]}}})
    with pytest.raises(ConfigError, match="expected a finite number"):
        load_suite("realistic", {"pitot": {"channel": {"noise_std": math.inf}}})

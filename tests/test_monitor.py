"""graph.monitor: the tests' false-alarm rates against their design, detection of a bias, the decision
state machine, and the twin's air velocity against truth."""
import math

import numpy as np
import pytest
from scipy import stats

from airtwin.dynamics.rotations import quat_to_dcm_array
from airtwin.factors.twin import ImuSample, TwinModel
from airtwin.graph.config import WHITEN_PHI, MonitorConfig

#: no whitening: z = nu / sqrt(S) for every sensor kind
#: and fixed: every channel armed at once, no normalisation learned on the flight
RAW = {"whiten_phi": {k: 0.0 for k in WHITEN_PHI}, "whiten_scale": {k: 1.0 for k in WHITEN_PHI},
       "arm_time": 0.0, "adapt_time": 0.0}
from airtwin.graph.monitor import (
    HEALTHY,
    ISOLATED,
    Cusum,
    Ewma,
    Glrt,
    InstantChiSquare,
    Monitor,
    SensorHealth,
    WindowSum,
    pitot_innovation,
    twin_air_velocity,
)


@pytest.mark.parametrize("make", [lambda p: InstantChiSquare(p), lambda p: WindowSum(p, 30), lambda p: Glrt(p, 30)])
def test_false_alarm_rate_of_the_chi_square_tests(make):
    """On white N(0, 1) the statistic exceeds its threshold with the designed probability per keyframe."""
    p = 0.01
    test = make(p)
    z = np.random.default_rng(1).standard_normal(200_000)
    s = np.array([test.update(x) for x in z])[100:]
    rate = np.mean(s > test.threshold)
    assert rate == pytest.approx(p, rel=0.15), rate


def test_cusum_average_run_length_matches_its_design():
    """Siegmund's threshold: the mean number of keyframes between false alarms is about 1/p (within a
    factor of 2: the approximation is for one side, the test has two)."""
    p = 1e-3
    c = Cusum(p, 1.0)
    z = np.random.default_rng(2).standard_normal(400_000)
    runs, n = [], 0
    for x in z:
        n += 1
        if c.update(x) > c.threshold:
            runs.append(n)
            n = 0
            c.reset()
    arl = float(np.mean(runs))
    assert 0.5 / p < arl < 2.0 / p, arl


def test_ewma_alarm_rate_is_near_its_design_on_both_sides():
    """Alarms (the first keyframe of each run beyond the threshold) on white noise: at most the designed
    rate, and not orders of magnitude below it (a threshold scaled the wrong way gave p / 50)."""
    from scipy.signal import lfilter

    p, lam = 1e-3, 0.05
    e = Ewma(p, lam)
    m = np.abs(lfilter([lam], [1.0, -(1.0 - lam)], np.random.default_rng(3).standard_normal(2_000_000)))
    beyond = m > e.threshold
    rate = np.count_nonzero(beyond[1:] & ~beyond[:-1]) / len(m)
    assert p / 4 < rate < p, rate
    z = np.random.default_rng(5).standard_normal(3000)  # and the class computes that same statistic
    assert np.allclose([e.update(x) for x in z], np.abs(lfilter([lam], [1.0, -(1.0 - lam)], z)))


def test_windows_filling_after_a_reset_keep_their_false_alarm_rate():
    """While a window fills (m < n keyframes), the window and GLRT statistics hold their designed rate
    at every m: no blind spot after a reset (re-admission judges those keyframes)."""
    p, n = 0.01, 30
    rng = np.random.default_rng(6)
    for make in (lambda: WindowSum(p, n), lambda: Glrt(p, n)):
        hits = np.zeros(n)
        trials = 4000
        for _ in range(trials):
            t = make()
            for m, x in enumerate(rng.standard_normal(n)):
                hits[m] += t.update(x) > t.threshold
        rates = hits / trials
        assert np.all(rates < 2.2 * p) and rates.mean() == pytest.approx(p, rel=0.3), rates


def test_a_bias_is_found_by_the_cusum_and_glrt_within_the_expected_time():
    """A 1-sigma shift: CUSUM (tuned to 1 sigma) and GLRT (30 keyframes) fire within ~ a few dozen samples."""
    p = 1e-6
    rng = np.random.default_rng(4)
    for test in (Cusum(p, 1.0), Glrt(p, 30)):
        z = rng.standard_normal(2000)
        for x in z[:1000]:
            assert test.update(x) <= test.threshold  # no alarm before
        delay = next(i for i, x in enumerate(z[1000:] + 1.0) if test.update(x) > test.threshold)
        assert delay < 80, (test.name, delay)


def _feed(h, t0, t1, rate, value, S=1.0):
    events = []
    for t in np.arange(t0, t1, 1.0 / rate):
        events += h.update(float(t), value, S)
    return events


def test_state_machine_suspect_isolate_readmit():
    cfg = MonitorConfig(hard_sigma=50.0, confirm_time=0.3, hold_time=5.0, **RAW)
    h = SensorHealth("pitot_1", cfg, 10.0)
    assert _feed(h, 0.0, 10.0, 10.0, 0.0) == [] and h.state == HEALTHY and h.fused
    ev = _feed(h, 10.0, 12.0, 10.0, 10.0)  # a 10-sigma fault: suspect at once, failed 0.3 s later
    kinds = [e.event for e in ev]
    assert kinds[:3] == ["suspect", "failed", "isolated"] and h.state == ISOLATED and not h.fused
    assert ev[1].t - ev[0].t == pytest.approx(0.3, abs=1e-9)
    ev = _feed(h, 12.0, 30.0, 10.0, 0.0)  # healthy again: quiet for hold_time, then readmitted once
    assert [e.event for e in ev] == ["readmitted"] and h.fused
    assert ev[0].t >= 12.0 + cfg.hold_time - 1e-9


def test_a_clearing_fault_is_readmitted_hold_time_after_its_last_trace_and_only_once():
    """A fault clears leaving a short tail (half a second at 4 sigma, as a blockage's line recovers): the
    tail must not stay in the window's memory; the sensor comes back hold_time after it, once."""
    cfg = MonitorConfig(**RAW)
    for seed in range(5):
        h = SensorHealth("pitot_1", cfg, 10.0)
        rng = np.random.default_rng(seed)
        events = []
        for t in np.round(np.arange(0.0, 60.0, 0.1), 6):
            bias = 40.0 if 10.0 <= t < 30.0 else (4.0 if 30.0 <= t < 30.5 else 0.0)
            events += h.update(t, bias + rng.normal(), 1.0)
        kinds = [(e.t, e.event) for e in events if e.event in ("isolated", "readmitted")]
        assert [k for _, k in kinds] == ["isolated", "readmitted"], kinds
        assert 30.4 + cfg.hold_time - 1e-9 <= kinds[1][0] <= 30.5 + cfg.hold_time + 0.3, kinds


def test_a_held_twin_widens_the_tests():
    """A 0.8 sigma bias (what a twin that stopped learning leaves on a healthy vane over a climb) fires the
    CUSUM on a learning twin, and nothing once the twin has been held for held_ramp (whitening scale x
    held_scale 2: 0.4 sigma, below the CUSUM's allowance of cusum_shift / 2); a hold that has just begun
    changes nothing (a 9 sigma jump still isolates at once)."""
    cfg = MonitorConfig(**RAW, held_scale=2.0, held_ramp=30.0)
    z = 0.8 + np.random.default_rng(4).standard_normal(1200)
    for held_for, expect in ((0.0, True), (30.0, False)):
        h = SensorHealth("alpha_vane", cfg, 10.0)
        events = [e for i, x in enumerate(z) for e in h.update(i / 10.0, x, 1.0, held_for)]
        assert any(e.event == "failed" for e in events) is expect, (held_for, events[:3])
    h = SensorHealth("alpha_vane", cfg, 10.0)
    assert [e.event for e in h.update(0.0, 9.0, 1.0, held_for=0.1)] == ["failed", "isolated"]


def test_a_hard_fault_isolates_at_once_and_a_blip_clears():
    cfg = MonitorConfig(hard_sigma=8.0, **RAW)  # z = nu / sqrt(S)
    h = SensorHealth("alpha_vane", cfg, 10.0)
    _feed(h, 0.0, 5.0, 10.0, 0.0)
    ev = h.update(5.0, 20.0, 1.0)
    assert [e.event for e in ev] == ["failed", "isolated"] and ev[0].test == "twin:instant"
    h2 = SensorHealth("beta_vane", cfg, 10.0)
    _feed(h2, 0.0, 5.0, 10.0, 0.0)
    ev = h2.update(5.0, 6.0, 1.0) + h2.update(5.1, 0.0, 1.0)  # one 6-sigma keyframe, then nothing
    assert [e.event for e in ev] == ["suspect", "cleared"] and h2.state == HEALTHY


def test_no_decision_while_the_estimator_settles():
    m = Monitor(MonitorConfig(settle_time=20.0, **RAW), 10.0)
    assert m.update(0.0, {"pitot_1": (0.0, 1.0)}) == []
    assert m.update(5.0, {"pitot_1": (1e3, 1.0)}) == [] and m.is_fused("pitot_1")  # start-up transient
    assert [e.event for e in m.update(21.0, {"pitot_1": (1e3, 1.0)})] == ["failed", "isolated"]


def test_common_mode_is_reported_when_every_pitot_is_isolated():
    m = Monitor(MonitorConfig(hard_sigma=8.0, settle_time=0.0, **RAW), 10.0)
    for t in np.arange(0.0, 3.0, 0.1):
        m.update(float(t), {f"pitot_{i}": (0.0, 1.0) for i in (1, 2, 3)})
    ev = m.update(3.0, {f"pitot_{i}": (30.0, 1.0) for i in (1, 2, 3)})
    assert [e.event for e in ev if e.sensor == "pitot"] == ["common_mode"]
    assert all(not m.is_fused(f"pitot_{i}") for i in (1, 2, 3))


def test_the_twin_air_velocity_is_the_truth_with_the_true_aircraft(windy_flight):
    """With the simulator's aircraft and noise-free IMU values, the twin's air velocity is the truth's and
    a Pitot reading the true qc has a zero innovation."""
    tr = windy_flight.truth
    twin = TwinModel(windy_flight.aircraft)
    for k in (500, 2500, 4500):
        R = quat_to_dcm_array(np.array([[tr["qw"][k], tr["qx"][k], tr["qy"][k], tr["qz"][k]]]))[0]
        u_ground = np.array([tr["u"][k], tr["v"][k], tr["w"][k]])  # truth: ground velocity, body
        v = np.array([tr["vn"][k], tr["ve"][k], tr["vd"][k]])
        wind = np.array([tr["wn"][k], tr["we"][k], tr["wd"][k]])
        u_air = R.T @ (v - wind)
        assert np.allclose(R.T @ v, u_ground, atol=1e-6)  # R is body -> NED, as the estimator's
        s = ImuSample((tr["fx"][k], tr["fy"][k], tr["fz"][k]), (tr["p"][k], tr["q"][k], tr["r"][k]),
                      (tr["pdot"][k], tr["qdot"][k], tr["rdot"][k]),
                      (tr["elevator"][k], tr["aileron"][k], tr["rudder"][k], tr["throttle"][k], tr["flaps"][k]),
                      tr["rho"][k], (0.0, 0.0, 0.0), tr["alphadot"][k])
        u, P = twin_air_velocity(twin, u_air + np.array([2.0, 1.0, -1.0]), s, None,
                                 (0.03, 0.03, 0.2), (0.1, 0.06, 0.04), iterations=10)
        assert np.allclose(u, u_air, atol=1e-6), (u, u_air)
        assert np.all(np.linalg.eigvalsh(P) > 0)
        from airtwin.factors.kinematics import impact_pressure_and_slope
        qc, _ = impact_pressure_and_slope(float(np.linalg.norm(u_air)), tr["p_static"][k], tr["temperature"][k])
        nu, S = pitot_innovation(u, P, qc, tr["p_static"][k], tr["temperature"][k], np.zeros(3), 5.0)
        assert abs(nu) < 1e-6 * qc and S > 25.0


def test_the_estimator_isolates_a_biased_pitot_and_a_second_run_repeats_the_first(windy_flight, tmp_path):
    """The monitor inside the estimator: a 10 m/s Pitot bias at 40 s is isolated at once, the airspeed
    stays with the truth, and running the same Estimator again gives the same events (the monitor and
    the sensors it held out start afresh)."""
    from airtwin.graph.config import EstimatorConfig
    from airtwin.graph.estimator import Estimator
    from airtwin.sensors.faults import parse_fault
    from airtwin.sensors.formats.flightlog import read_log, write_flight
    from airtwin.sensors.suite import load_suite, measure_flight

    data = measure_flight(windy_flight, load_suite("realistic"), [parse_fault("pitot:bias@40:magnitude=10")], seed=3)
    log = read_log(write_flight(tmp_path / "log", windy_flight, data))
    mon = Monitor(MonitorConfig(settle_time=10.0, arm_time=20.0), 10.0)  # armed before the fault
    est = Estimator(log, windy_flight.aircraft, EstimatorConfig(), monitor=mon)
    first = est.run()
    events = [(e.t, e.sensor, e.event) for e in mon.events]
    assert events[:2] == [(pytest.approx(40.0, abs=0.2), "pitot_1", "failed"),
                          (pytest.approx(40.0, abs=0.2), "pitot_1", "isolated")], events
    assert all(e[1] == "pitot_1" and e[2] in ("failed", "isolated") for e in events), events
    tr = windy_flight.truth
    c = first.columns
    k = np.clip(np.searchsorted(tr["t"], c["t"] - 1e-9), 0, len(tr["t"]) - 1)
    assert np.max(np.abs(c["tas"] - tr["tas"][k])[c["t"] >= 40.0]) < 1.5
    second = est.run()
    assert [(e.t, e.sensor, e.event) for e in mon.events] == events
    assert np.array_equal(second.columns["tas"], c["tas"])


@pytest.mark.parametrize("spec,sensor", [("pitot:stuck@40", "pitot_1"), ("alpha_vane:stuck@40", "alpha_vane")])
def test_the_estimator_isolates_a_stuck_output_as_frozen(windy_flight, tmp_path, spec, sensor):
    """A Pitot or vane whose output freezes at 40 s (in moderate turbulence, where the frozen value stays
    plausible for a while) is isolated by the frozen-output check within frozen_min_time and a keyframe,
    and nothing else fails."""
    from airtwin.graph.config import EstimatorConfig
    from airtwin.graph.estimator import Estimator
    from airtwin.sensors.faults import parse_fault
    from airtwin.sensors.formats.flightlog import read_log, write_flight
    from airtwin.sensors.suite import load_suite, measure_flight

    data = measure_flight(windy_flight, load_suite("realistic"), [parse_fault(spec)], seed=3)
    log = read_log(write_flight(tmp_path / "log", windy_flight, data))
    mon = Monitor(MonitorConfig(settle_time=10.0, arm_time=20.0), 10.0)
    Estimator(log, windy_flight.aircraft, EstimatorConfig(), monitor=mon).run()
    failed = [e for e in mon.events if e.event == "failed"]
    assert [(e.sensor, e.test) for e in failed] == [(sensor, "output:frozen")], mon.events
    assert 40.5 <= failed[0].t <= 40.7


def test_keyframes_the_monitor_cannot_judge_are_counted(windy_flight, tmp_path):
    """Without the control transducers the twin cannot predict the air data: every keyframe with air data
    is counted as untested, by reason, and nothing is declared (no event is not "healthy")."""
    import dataclasses as dc

    from airtwin.graph.config import EstimatorConfig
    from airtwin.graph.estimator import Estimator
    from airtwin.sensors.formats.flightlog import read_log, write_flight
    from airtwin.sensors.suite import load_suite, measure_flight

    data = measure_flight(windy_flight, load_suite("realistic"), [], seed=3)
    log = read_log(write_flight(tmp_path / "log", windy_flight, data))
    log = dc.replace(log, streams={k: v for k, v in log.streams.items() if k != "controls"})
    mon = Monitor(MonitorConfig(settle_time=5.0, kinematic=False), 10.0)
    est = Estimator(log, windy_flight.aircraft, EstimatorConfig(), monitor=mon).run()
    n = est.info["monitor_untested_keyframes"]
    assert n >= len(est.columns["t"]) - 2 and est.info["monitor_untested_reasons"] == {"no controls": n}
    assert mon.events == [] and set(mon.sensors) == {"static"}  # the static port needs no twin
    # with the kinematic channel (the default) the same keyframes are judged without the twin
    mon = Monitor(MonitorConfig(settle_time=5.0), 10.0)
    est = Estimator(log, windy_flight.aircraft, EstimatorConfig(), monitor=mon).run()
    assert "monitor_untested_keyframes" not in est.info
    assert est.info["monitor_twin_untested_reasons"]["no controls"] >= len(est.columns["t"]) - 2
    assert {"pitot_1", "alpha_vane", "beta_vane", "static"} <= set(mon.sensors)
    assert all(set(h.channels) == {"kinematic"} for h in mon.sensors.values())


# ------------------------------------------------------------------ channels, arming, the twin as a suspect

def _kf_stream(mon, t0, t1, make, rate=10.0):
    events = []
    for t in np.round(np.arange(t0, t1, 1.0 / rate), 6):
        events += mon.update(float(t), make(float(t)))
    return events


def test_the_floating_limiter_keeps_its_false_alarm_rate_and_sees_a_jump():
    from airtwin.graph.monitor import FloatingLimiter
    p = 1e-3
    z = np.random.default_rng(3).standard_normal(200_000)
    fl = FloatingLimiter(p, 100)
    s = np.array([fl.update(x) for x in z])[200:]
    assert 0.5 * p < np.mean(s > fl.threshold) < 1.6 * p
    fl = FloatingLimiter(1e-6, 100)
    for x in z[:300]:
        fl.update(x)
    assert fl.update(8.0) > fl.threshold  # an 8 sigma step out of the recent band


def test_a_channel_arms_on_the_flights_own_scale():
    """Innovations four times wider than their stated S (a twin worse than it says): with fixed whitening
    the tests fire at once; a channel that learns the flight's scale first decides nothing for arm_time
    (health: not armed) and then raises no alarm on the same healthy stream, yet still sees a bias."""
    rng = np.random.default_rng(5)
    x = 4.0 * rng.standard_normal(6000)
    fixed = Monitor(MonitorConfig(settle_time=0.0, **RAW), 10.0)
    assert any(e.event == "failed" for e in _kf_stream(fixed, 0.0, 60.0, lambda t: {"pitot_1": (x[int(t * 10)], 1.0)}))
    cfg = MonitorConfig(settle_time=0.0, arm_time=30.0, whiten_scale={"pitot": 1.0}, whiten_phi={"pitot": 0.0})
    mon = Monitor(cfg, 10.0)
    bias = lambda t: 20.0 if t >= 500.0 else 0.0  # 5 of the flight's sigmas
    ev = _kf_stream(mon, 0.0, 600.0, lambda t: {"pitot_1": (x[int(t * 10)] + bias(t), 1.0)})
    states = [row[5] for row in mon.health if row[1] == "pitot_1"]
    assert set(states[:299]) == {"not armed"} and states[301] == "healthy"
    failed = [e for e in ev if e.event == "failed"]
    assert failed and failed[0].t >= 500.0 and failed[0].t < 502.0, failed
    assert mon.sensors["pitot_1"].channels["twin"].scale == pytest.approx(4.0, rel=0.15)
    # and a twin that predicts four times worse than it claims (twin_fit_limit 3) is reported so, its rows widened
    assert mon.sensors["pitot_1"].channels["twin"].fit > cfg.twin_fit_limit
    assert any(e.sensor == "twin" and e.event == "degraded" for e in ev) and mon.twin_inflation > 3.0
    # only the rows that carry the airspeed (the X force) widen: a twin off on the Pitot may still help alpha
    widened = mon.twin_row_inflation
    assert widened[0] == pytest.approx(min(mon.sensors["pitot_1"].channels["twin"].fit, cfg.twin_max_widen))
    assert widened[1:] == (1.0,) * 5


def test_the_long_run_factor_reads_a_slow_wander_as_noise_not_bias():
    """e white: F = 1; e with a slow component AR(1) whitening cannot take out (offsets of 0.6 sigma that
    hold for 5 s, as a twin's model error over a manoeuvre): F > 1 and the tests raise no alarm."""
    from airtwin.graph.monitor import Channel
    rng = np.random.default_rng(8)
    cfg = MonitorConfig(arm_time=30.0, whiten_scale={"pitot": 0.1})
    white = Channel("twin", cfg, 10.0, 0.0, 0.1)
    slow = Channel("twin", cfg, 10.0, 0.0, 0.1)
    wander = np.repeat(rng.choice([-0.6, 0.6], 240), 50)
    z = rng.standard_normal(12000)
    alarms = 0
    for i in range(12000):
        v = white.evaluate(z[i], 1.0)
        white.learn(v, not v.fired)
        v = slow.evaluate(z[i] + wander[i], 1.0)
        alarms += bool(v.armed and v.fired)
        slow.learn(v, not v.fired)
    assert white.long_run == pytest.approx(1.0, abs=0.3)
    assert slow.long_run > 3.0 and alarms == 0


def _two_channel(mon, t, twin, kin):
    return mon.update(t, {s: {"twin": (twin.get(s, 0.0), 1.0), "kinematic": (kin.get(s, 0.0), 1.0)} for s in twin})


AIR = ("pitot_1", "alpha_vane", "beta_vane")


def _armed_monitor(seed):
    """A monitor over three air-data sensors with both channels at unit scale, armed on 40 s of white
    innovations; and its random generator."""
    cfg = MonitorConfig(settle_time=0.0, arm_time=20.0, whiten_scale={"pitot": 1.0, "alpha": 1.0, "beta": 1.0},
                        kinematic_scale=1.0)
    mon, rng = Monitor(cfg, 10.0), np.random.default_rng(seed)
    for t in np.round(np.arange(0.0, 40.0, 0.1), 6):
        _two_channel(mon, float(t), {s: rng.normal() for s in AIR}, {s: rng.normal() for s in AIR})
    return mon, rng


def _fly(mon, rng, t1, twin_offset: dict, kin_offset: dict):
    """Keyframes from 40 s to t1 [s]: the channels' innovations, white, plus the offsets {sensor: sigmas}."""
    events = []
    for t in np.round(np.arange(40.0, t1, 0.1), 6):
        n = {s: rng.normal() for s in AIR}
        events += _two_channel(mon, float(t), {s: n[s] + twin_offset.get(s, 0.0) for s in AIR},
                               {s: (n[s] if s in kin_offset else rng.normal()) + kin_offset.get(s, 0.0) for s in AIR})
    return events


def test_a_twin_that_disagrees_with_every_sensor_is_degraded_and_isolates_none():
    """Every air-data sensor off against the twin by 12 of its sigmas, all consistent with the kinematics:
    the twin is reported degraded (once), no sensor fails."""
    mon, rng = _armed_monitor(2)
    events = _fly(mon, rng, 60.0, {s: 12.0 for s in AIR}, {})
    assert not any(e.event == "failed" for e in events), events
    deg = [e for e in events if e.sensor == "twin" and e.event == "degraded"]
    assert len(deg) == 1 and mon.twin_inflation > 1.0
    assert any(row[1] == "twin" and row[5] == "degraded" for row in mon.health)


def test_a_bias_both_references_see_is_isolated_by_the_kinematic_evidence():
    mon, rng = _armed_monitor(4)
    events = _fly(mon, rng, 50.0, {"pitot_1": 20.0}, {"pitot_1": 20.0})
    failed = [e for e in events if e.event == "failed"]
    assert [e.sensor for e in failed] == ["pitot_1"] and failed[0].t == pytest.approx(40.0)
    assert failed[0].test.startswith("kinematic:") and mon.twin_state == "healthy"


def test_the_kinematic_channel_refutes_a_twin_that_accuses_one_sensor():
    """The twin says the alpha vane is 12 of its sigmas off; the kinematic reference, armed and quiet,
    puts the vane where it reads (its sigma is 1, the twin's claim 12): the twin is degraded, the vane kept."""
    mon, rng = _armed_monitor(6)
    events = _fly(mon, rng, 50.0, {"alpha_vane": 12.0}, {})
    assert not any(e.event == "failed" for e in events), events
    assert any(e.sensor == "twin" and e.event == "degraded" and "alpha_vane" in e.test for e in events)


def test_covariance_modulation_is_graded_and_excludes_a_confirmed_failure():
    cfg = MonitorConfig(accommodation="modulate", **RAW, modulate_from=0.5, modulate_max=30.0)
    h = SensorHealth("pitot_1", cfg, 10.0)
    _feed(h, 0.0, 10.0, 10.0, 0.0)
    assert h.inflation == 1.0 and h.fused
    inflations = []
    for x in (2.0, 3.0, 4.0, 5.0):  # a growing offset: the sigma grows with it, the sensor still fused
        h2 = SensorHealth("pitot_1", cfg, 10.0)
        _feed(h2, 0.0, 10.0, 10.0, 0.0)
        h2.update(10.0, x, 1.0)
        inflations.append(h2.inflation)
        assert h2.fused
    assert inflations == sorted(inflations) and inflations[0] >= 1.0 and inflations[-1] > inflations[0]
    ev = _feed(h, 10.0, 12.0, 10.0, 7.0)  # persistent: suspect, then failed and excluded
    assert "isolated" in [e.event for e in ev] and not h.fused and h.inflation == 1.0


def test_the_kinematic_references_wind_lags_holds_and_grows_uncertain():
    """w_slow follows a wind step through a first-order lag of wind_time, stays put while held (a sensor
    under suspicion must not drag it), and its variance grows at the mean wind's drift while held."""
    from airtwin.graph.innovations import SlowWind
    w = SlowWind(tau=20.0, q=0.1)
    w.update(0.0, [0.0, 0.0, 0.0], True)
    for t in np.arange(0.1, 20.05, 0.1):
        w.update(float(t), [5.0, 0.0, 0.0], True)
    assert w.w[0] == pytest.approx(5.0 * (1.0 - np.exp(-1.0)), rel=0.03) and w.var(20.0) == 0.0
    held = w.w.copy()
    for t in np.arange(20.1, 40.05, 0.1):
        w.update(float(t), [-10.0, 3.0, 0.0], False)
    assert np.array_equal(w.w, held)
    assert w.var(40.0) == pytest.approx(0.1 ** 2 * 20.0, rel=0.01)


def test_window_repeats_count_what_a_loop_counts():
    from airtwin.graph.keyframes import _window_repeats
    rng = np.random.default_rng(3)
    v = np.round(rng.normal(size=400), 0)        # coarse: many repeats
    v[200:260] = v[199]                          # and a frozen stretch
    t = np.arange(400) * 0.02
    edges = np.arange(-0.05, 8.05, 0.1)
    rep, run, held = _window_repeats(t, v, edges)
    for k in range(len(edges) - 1):
        idx = np.flatnonzero((t >= edges[k]) & (t < edges[k + 1]))
        if not len(idx):
            assert run[k] == -1
            continue
        assert rep[k] == sum(1 for i in idx if i > 0 and v[i] == v[i - 1])
        i = j = idx[-1]
        while j > 0 and v[j] == v[j - 1]:
            j -= 1
        assert run[k] == i - j and held[k] == pytest.approx(t[i] - t[j])


def _output_flight(resolution, frozen_from=None, frozen_to=None, t1=600.0, seed=5):
    """A Pitot whose innovations are white and whose output samples (50 Hz, noise 1, rounded to
    `resolution`) freeze over [frozen_from, frozen_to): the monitor's events."""
    from airtwin.graph.keyframes import _window_repeats
    rng = np.random.default_rng(seed)
    t = np.round(np.arange(0.0, t1, 0.02), 6)
    y = np.round(rng.normal(size=len(t)) / resolution) * resolution
    if frozen_from is not None:
        on = (t >= frozen_from) & (t < frozen_to)
        y[on] = y[np.argmax(on) - 1]
    times = np.round(np.arange(0.0, t1 - 0.1, 0.1), 6)
    rep, run, held = _window_repeats(t, y, np.concatenate([times - 0.05, [times[-1] + 0.05]]))
    mon = Monitor(MonitorConfig(settle_time=0.0, arm_time=20.0), 10.0)
    for k, tk in enumerate(times):
        mon.update(float(tk), {"pitot_1": {"kinematic": (rng.normal() * 0.5, 1.0)}},
                   unchanged={"pitot_1": (int(rep[k]), 5, int(run[k]), float(held[k]))})
    return mon


@pytest.mark.parametrize("resolution", [1e-3, 1.0])
def test_a_frozen_output_is_isolated_at_once_and_a_noisy_one_never(resolution):
    """A fine output (a repeat once in 2500 samples) and a coarse one (noise 1 rounded to 1: a repeat in
    every fourth): neither is called frozen over 10 minutes; frozen from 300 s, both are isolated
    (output:frozen) once the run is improbable and frozen_min_time long, and readmitted hold_time after
    they move again."""
    assert not _output_flight(resolution).events
    mon = _output_flight(resolution, 300.0, 330.0)
    failed = [e for e in mon.events if e.event == "failed"]
    assert [(e.sensor, e.test) for e in failed] == [("pitot_1", "output:frozen")]
    assert 300.5 <= failed[0].t <= 301.0
    back = [e for e in mon.events if e.event == "readmitted"]
    assert len(back) == 1 and 333.0 <= back[0].t <= 334.0


def _coarse_kinematic_flight(seed, twin_offset, t_fault=40.0, t1=60.0, bank_after=None, twin_noise=1.0, **settings):
    """Three sensors, the twin's channel at unit scale, the kinematic one ten times coarser than the twin
    predicts (as on a real aircraft: gusts it cannot know); armed over 40 s of white innovations at wings level. From t_fault the
    twin's innovations of the alpha vane carry twin_offset [twin sigmas] and the kinematic's nothing it can
    see; bank_after: the bank angle [rad] flown from t_fault on; twin_noise: the twin's error over its
    shipped scale (its fit); settings: more MonitorConfig fields. The monitor and its events from t_fault."""
    cfg = MonitorConfig(settle_time=0.0, arm_time=20.0, whiten_scale={"pitot": 1.0, "alpha": 1.0, "beta": 1.0},
                        kinematic_scale=1.0, **settings)
    mon, rng = Monitor(cfg, 10.0), np.random.default_rng(seed)
    events = []
    for t in np.round(np.arange(0.0, t1, 0.1), 6):
        off = twin_offset if t >= t_fault else 0.0
        bank = bank_after if (bank_after is not None and t >= t_fault) else 0.0
        ev = mon.update(float(t), {s: {"twin": (twin_noise * (rng.normal() + (off if s == "alpha_vane" else 0.0)), 1.0),
                                       "kinematic": (10.0 * twin_noise * rng.normal(), 100.0 * twin_noise ** 2)}
                            for s in AIR},
                        condition=(bank, 0.0))
        events += ev if t >= t_fault else []
    return mon, events


def test_a_trusted_twins_clear_claim_decides_alone_and_a_small_one_does_not():
    """The kinematic reference ten times coarser than the twin can neither confirm nor refute what the
    twin claims about the alpha vane. A twin that predicts 2.5 times worse than it claims (trusted, not
    validated): a claim of 6 of its sigmas isolates the vane (within the confirm time), one of 2 sigmas
    does not, and the twin is then found wrong. A twin that predicts as it claims (validated): its claim
    of 2 sigmas isolates the vane, as any validated reference's would."""
    mon, events = _coarse_kinematic_flight(7, 6.0, twin_noise=2.5)
    failed = [e for e in events if e.event == "failed"]
    assert [(e.sensor, e.test.split(":")[0]) for e in failed] == [("alpha_vane", "twin")]
    assert 40.0 < failed[0].t <= 41.0
    mon, events = _coarse_kinematic_flight(8, 2.0, twin_noise=2.5)
    assert not any(e.event == "failed" for e in events), events
    assert any(e.sensor == "twin" and e.event == "degraded" for e in events)
    mon, events = _coarse_kinematic_flight(8, 2.0)
    failed = [e for e in events if e.event == "failed"]
    assert [(e.sensor, e.test.split(":")[0]) for e in failed] == [("alpha_vane", "twin")], events


def test_the_twin_alone_decides_nothing_in_a_flight_condition_it_has_not_seen():
    """Armed at wings level, a twin that predicts 2.5 times worse than it claims meets a 30 deg bank where
    its alpha is 6 sigmas off (its error follows the condition), the kinematic reference too coarse to
    tell: nothing fails there while the bin
    is new, nor once it has learned it; with the bin never judged (envelope_widen inf) nothing is even
    suspected."""
    mon, events = _coarse_kinematic_flight(9, 6.0, t1=80.0, bank_after=np.radians(30.0), twin_noise=2.5)
    assert not any(e.event == "failed" for e in events), events
    mon, events = _coarse_kinematic_flight(9, 6.0, t1=80.0, bank_after=np.radians(30.0), twin_noise=2.5,
                                           envelope_widen=float("inf"))
    assert not any(e.event in ("failed", "suspect") for e in events), events


def test_a_trusted_quiet_twin_refutes_the_kinematic_channel():
    """The kinematic reference puts the beta vane 12 sigmas off (its wind dragged by an undetected slow
    Pitot fault, rotated onto the sideslip in a turn) while the twin, armed and quiet, puts it where it
    reads: the kinematic evidence is set aside ("kinematic degraded"), nothing fails; the same offset
    seen by both references isolates the vane."""
    mon, rng = _armed_monitor(11)
    events = _fly(mon, rng, 50.0, {}, {"beta_vane": 12.0})
    assert not any(e.event == "failed" for e in events), events
    assert [(e.sensor, e.event) for e in events if e.sensor == "kinematic"] == [("kinematic", "degraded")]
    mon, rng = _armed_monitor(11)
    events = _fly(mon, rng, 50.0, {"beta_vane": 12.0}, {"beta_vane": 12.0})
    assert [e.sensor for e in events if e.event == "failed"] == ["beta_vane"]


def _informed(rng, n, info):
    """A posterior covariance of n corrections with prior I after observations of information `info`."""
    H = rng.standard_normal((3 * n, n)) * np.sqrt(info / (3 * n))
    return np.linalg.inv(np.eye(n) + H.T @ H)


def test_twin_file_check_false_alarm_rate_for_a_file_within_its_claim():
    """Corrections drawn as a right file's would be, c ~ N(0, I - P), exceed the chi-square threshold with
    the designed probability (here 5 % per keyframe, each keyframe a fresh draw)."""
    rng = np.random.default_rng(3)
    mon = Monitor(MonitorConfig(settle_time=0.0, twin_file_p=0.05, twin_file_time=0.0), 10.0)
    mon.update(0.0, {})
    hits = 0
    for i in range(3000):
        P = _informed(rng, 12, rng.uniform(1, 200))
        c = np.linalg.cholesky(np.eye(12) - P + 1e-12 * np.eye(12)) @ rng.standard_normal(12)
        mon.file_off = False
        hits += bool(mon.check_file(0.1 * i, c, P))
    assert hits / 3000 == pytest.approx(0.05, abs=0.012), hits


def test_twin_file_check_reports_a_file_30_percent_off_a_20_percent_claim():
    """A twin off by 1.5 of its stated sigmas on every term, on a well-informed flight, is reported once,
    after twin_file_time, naming its largest corrections; a file off by 0.5 sigma is not."""
    rng = np.random.default_rng(4)
    n = 21
    P = _informed(rng, n, 400.0)
    names = tuple(f"C{i}" for i in range(n))
    signs = rng.choice([-1.0, 1.0], n)
    for size, expect in ((0.5, False), (1.5, True)):
        mon = Monitor(MonitorConfig(settle_time=0.0), 10.0)
        mon.update(0.0, {})
        c = size * signs
        c[7] = 3.0 * signs[7]
        ev = [e for k in range(1, 100) for e in mon.check_file(0.1 * k, c, P, 1.0, names)]
        assert mon.file_off is expect
        if expect:
            assert len(ev) == 1 and ev[0].sensor == "twin" and ev[0].event == "degraded"
            assert ev[0].t == pytest.approx(0.1 + MonitorConfig().twin_file_time, abs=0.11)
            assert f"C7 {3.0 * signs[7]:+.1f}" in ev[0].test
        else:
            assert not ev


def test_twin_file_check_ignores_what_the_flight_does_not_inform():
    """A correction the flight leaves at its prior variance is not tested, however large its value."""
    P = np.eye(4) * 0.01
    P[3, 3] = 0.99
    mon = Monitor(MonitorConfig(settle_time=0.0, twin_file_time=0.0), 10.0)
    mon.update(0.0, {})
    assert mon.check_file(1.0, np.array([0.1, -0.2, 0.1, 50.0]), P) == []
    assert mon._file_row[1] == pytest.approx(stats.chi2.isf(1e-3, 3))  # 3 informed directions


def test_a_validated_twins_one_keyframe_glitch_isolates_nothing_a_fault_one_keyframe_later():
    """The twin validated (unit scale, as it claims), the kinematic reference ten times wider (no refuting
    it). One keyframe 12 twin sigmas off (a control step through the twin's inputs): a suspicion, cleared,
    and the window tests, fed z clipped to accumulate_clip, do not fill with it. Four keyframes of 12 sigmas
    alternating in sign: nothing isolated. The same offset held: the sensor isolated one keyframe after it
    starts (twin_alone_keyframes 2)."""
    cfg = MonitorConfig(settle_time=0.0, arm_time=20.0, whiten_scale={"pitot": 1.0, "alpha": 1.0, "beta": 1.0},
                        kinematic_scale=1.0)
    mon, rng = Monitor(cfg, 10.0), np.random.default_rng(11)

    def step(t, beta_off=0.0):
        return mon.update(t, {s: {"twin": (rng.normal() + (beta_off if s == "beta_vane" else 0.0), 1.0),
                                  "kinematic": (10.0 * rng.normal(), 100.0)} for s in AIR})
    events = []
    for t in np.round(np.arange(0.0, 49.95, 0.1), 6):
        events += step(float(t), 12.0 if t == 45.0 else 0.0)
    assert mon.sensors["beta_vane"].channels["twin"].fit < cfg.twin_validated_fit
    assert not any(e.event == "failed" for e in events), events
    assert [(e.t, e.event) for e in events if e.sensor == "beta_vane"] == [(45.0, "suspect"), (45.1, "cleared")]
    # a manoeuvre's transient through a poorly learned control derivative: 12 sigmas, then the other way,
    # four keyframes running: it holds, but not its sign
    swing = {50.0: 12.0, 50.1: -12.0, 50.2: 12.0, 50.3: -12.0}
    for t in np.round(np.arange(50.0, 60.0, 0.1), 6):
        events += step(float(t), swing.get(float(t), 0.0))
    assert not any(e.event == "failed" for e in events), events
    for t in np.round(np.arange(60.0, 62.0, 0.1), 6):
        events += step(float(t), 12.0)
    failed = [e for e in events if e.event == "failed"]
    assert [(e.sensor, e.t) for e in failed] == [("beta_vane", 60.1)] and failed[0].test == "twin:instant"


def _turn_innovation(bank: float, lag: float, latency: float):
    """(nu, S) of the beta vane's kinematic channel in a level coordinated turn (heading north, bank
    [rad], 55 m/s, no wind, no sideslip) whose predicted velocity lags the aircraft's by lag [s]."""
    import gtsam

    from airtwin.dynamics.earth import G0
    from airtwin.graph.config import EstimatorConfig
    from airtwin.graph.innovations import Innovations
    from airtwin.graph.keyframes import Keyframe
    from airtwin.graph.rows import Installation, KeyframeRows

    V, g = 55.0, np.array([0.0, 0.0, G0])
    c, s = math.cos(bank), math.sin(bank)
    R = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])    # body to NED: roll only
    a = np.array([0.0, G0 * math.tan(bank), 0.0])                  # centripetal, to the right
    v = np.array([V, 0.0, 0.0]) - lag * a
    rate = a[1] / V
    kf = Keyframe(t=0.0, imu_index=0, alpha=0.0, beta=0.0, n_vanes=1, p=95000.0, n_baro=1,
                  f_imu=R.T @ (a - g), omega=R.T @ np.array([0.0, 0.0, rate]), omega_dot=np.zeros(3))
    cfg = EstimatorConfig(use_twin=False)
    counters: dict = {}
    rows = KeyframeRows(cfg, Installation.from_meta({}), False, 0.0, counters)
    inn = Innovations(rows, None, 0.0, MonitorConfig(), counters, latency)
    out = inn.air_data(kf, R, v, np.zeros(3), gtsam.imuBias.ConstantBias(), None, V)
    return out["beta_vane"]["kinematic"]


def test_the_kinematic_reference_allows_for_a_gps_latency_the_log_does_not_state():
    """A GPS that lags by tau leaves the predicted velocity off by tau a; in a 30 deg banked turn at 55 m/s
    that is a sideslip of tau g sin(bank) / V (1.3 deg for 0.25 s) the vane does not read. With a latency of
    0.3 s allowed for, the innovation's variance grows by (0.3 g sin(bank) / V)^2 and the lag lies within one
    sigma; in straight flight (a = 0) the allowance adds nothing."""
    from airtwin.dynamics.earth import G0
    bank, V = math.radians(30.0), 55.0
    nu0, S0 = _turn_innovation(bank, 0.25, 0.0)
    nu, S = _turn_innovation(bank, 0.25, 0.3)
    assert abs(nu) == pytest.approx(0.25 * G0 * math.sin(bank) / V, rel=0.05) and nu == nu0
    assert S - S0 == pytest.approx((0.3 * G0 * math.sin(bank) / V) ** 2, rel=0.05)
    assert abs(nu) / math.sqrt(S) < 1.0 < abs(nu0) / math.sqrt(S0)
    _, S_level = _turn_innovation(0.0, 0.25, 0.3)
    _, S_level0 = _turn_innovation(0.0, 0.25, 0.0)
    assert S_level == pytest.approx(S_level0, rel=1e-9)

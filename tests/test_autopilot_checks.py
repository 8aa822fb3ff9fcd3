"""baselines.autopilot_checks: the PX4-style and ArduPilot-style airspeed checks against the timings their
documentation gives (docs/baselines.md), on straight flight in a steady wind where the truth is
known exactly, and the wind filter's sideslip Jacobian against finite differences."""
import math

import numpy as np
import pytest

from airtwin.baselines.autopilot_checks import AirspeedInputs, WindFilter, ardupilot_check, px4_validator
from airtwin.dynamics.rotations import euler_to_dcm_array

WIND = np.array([3.0, -4.0])


def _straight(bias_from=None, bias=0.0, bias_to=math.inf, duration=120.0, stuck_from=None):
    """10 Hz, heading 30 deg, 50 m/s ground velocity, the wind above; the Pitot reads the true TAS
    (+ a little noise) plus bias over [bias_from, bias_to)."""
    t = np.arange(0.0, duration, 0.1)
    n = len(t)
    yaw = math.radians(30.0)
    v = np.tile([50.0 * math.cos(yaw), 50.0 * math.sin(yaw), 0.0], (n, 1))
    tas = np.hypot(v[:, 0] - WIND[0], v[:, 1] - WIND[1]) + np.random.default_rng(0).normal(0, 0.2, n)
    if bias_from is not None:
        tas = tas + np.where((t >= bias_from) & (t < bias_to), bias, 0.0)
    since_change = np.zeros(n)
    if stuck_from is not None:
        i0 = int(np.searchsorted(t, stuck_from))
        tas[i0:] = tas[i0]
        since_change[i0:] = t[i0:] - t[i0]
    # the air-relative heading: a crab angle into the wind, zero sideslip
    air = v[:, :2] - WIND
    R = euler_to_dcm_array(np.zeros(n), np.zeros(n), np.arctan2(air[:, 1], air[:, 0]))
    return AirspeedInputs(t, {"pitot_1": tas}, {"pitot_1": since_change}, {"pitot_1": np.zeros(n)}, v, R)


def test_healthy_sensor_passes_and_the_wind_filters_find_the_wind():
    inp = _straight()
    for run in (px4_validator, ardupilot_check):
        events, ok, wind = run(inp, "pitot_1", t_start=20.0)
        ok = ok["pitot_1"] if isinstance(ok, dict) else ok
        assert events == [] and ok.all(), run.__name__
        assert np.allclose(wind[-100:, :2].mean(axis=0), WIND, atol=0.5), (run.__name__, wind[-1])


def test_px4_a_10_m_s_bias_fails_in_3_s_and_one_below_fs_innov_never():
    """peers.md: a constant 10 m/s error fails in about 2 s of integration plus FS_T_STOP 1 s; an error
    below ASPD_FS_INNOV (5 m/s) is never caught by the innovation check."""
    events, ok, _ = px4_validator(_straight(60.0, 10.0), "pitot_1", t_start=20.0)
    assert [e.test for e in events] == ["px4_innovation"]
    assert 2.8 <= events[0].t - 60.0 <= 3.4, events
    assert not ok[-1]  # no re-validation (ASPD_FS_T_START = -1)
    events, _, _ = px4_validator(_straight(60.0, 4.0), "pitot_1", t_start=20.0)
    assert events == []


def test_px4_stuck_output_fails_after_2_s():
    events, _, _ = px4_validator(_straight(stuck_from=60.0), "pitot_1", t_start=20.0)
    assert [e.test for e in events] == ["px4_stuck"] and 2.0 <= events[0].t - 60.0 <= 2.2, events


def test_ardupilot_22_bad_samples_disable_and_about_144_good_ones_reenable():
    """peers.md: from p = 1, 22 bad samples at 5 Hz (about 4.4 s) disable the sensor; back above 0.95
    takes about 144 good samples (about 29 s)."""
    events, ok, _ = ardupilot_check(_straight(60.0, 10.0, bias_to=80.0), "pitot_1", t_start=20.0)
    kinds = [(e.event, round(e.t - 60.0, 1)) for e in events]
    assert [k for k, _ in kinds] == ["failed", "readmitted"], kinds
    assert 4.0 <= events[0].t - 60.0 <= 4.8, kinds
    # re-enabled about 29 s after the first good sample (the sensor is good again from 80 s)
    assert 26.0 <= events[1].t - 80.0 <= 32.0, kinds
    events, _, _ = ardupilot_check(_straight(60.0, 3.0), "pitot_1", t_start=20.0)
    assert events == []  # 3 m/s: the test ratio stays under WIND_GATE


def test_wind_filter_sideslip_jacobian_matches_finite_differences():
    rng = np.random.default_rng(1)
    for _ in range(20):
        wf = WindFilter(True, 0.1, 1e-4)
        wf.x = np.array([*rng.normal(0, 5, 2), 1.0 + rng.normal(0, 0.05)])
        v = np.array([40.0, 10.0, 0.0]) + rng.normal(0, 5, 3)
        R = euler_to_dcm_array(*(np.array([x]) for x in rng.normal(0, 0.3, 3)))[0]
        b0, H = wf.beta_innovation(v, R)
        for j in range(2):
            wf.x[j] += 1e-6
            b1, _ = wf.beta_innovation(v, R)
            wf.x[j] -= 1e-6
            # the innovation is 0 - beta: its slope is -dbeta/dw, H is dbeta/dw
            assert -(b1 - b0) / 1e-6 == pytest.approx(H[j], abs=1e-6)
        nu0, _, Ht = wf.tas_innovation(50.0, v)
        for j in range(3):
            wf.x[j] += 1e-6
            nu1, _, _ = wf.tas_innovation(50.0, v)
            wf.x[j] -= 1e-6
            assert -(nu1 - nu0) / 1e-6 == pytest.approx(Ht[j], abs=1e-5)


def test_px4_missing_data_fails_after_t_stop():
    inp = _straight()
    inp.since_sample["pitot_1"][:] = np.maximum(0.0, inp.t - 60.0)  # no sample after 60 s
    events, _, _ = px4_validator(inp, "pitot_1", t_start=20.0)
    # missing once 1 s has passed without a sample, invalid FS_T_STOP (1 s) later
    assert [e.test for e in events] == ["px4_missing"] and 2.0 <= events[0].t - 60.0 <= 2.3, events


def test_ardupilot_one_wind_from_the_primary_and_only_the_faulty_probe_disabled():
    """Two Pitots, the second biased by 10 m/s from 60 s: the one EKF3-style wind is fed by the primary
    (healthy) probe, so the biased one alone is disabled, and the wind stays right."""
    a, b = _straight(), _straight(60.0, 10.0)
    inp = AirspeedInputs(a.t, {"pitot_1": a.tas["pitot_1"], "pitot_2": b.tas["pitot_1"]},
                         {"pitot_1": a.since_change["pitot_1"], "pitot_2": b.since_change["pitot_1"]},
                         {"pitot_1": a.since_sample["pitot_1"], "pitot_2": b.since_sample["pitot_1"]},
                         a.v_ground, a.R)
    events, ok, wind = ardupilot_check(inp, ["pitot_1", "pitot_2"], t_start=20.0)
    assert [(e.sensor, e.event) for e in events] == [("pitot_2", "failed")], events
    assert ok["pitot_1"].all() and np.allclose(wind[-1], WIND, atol=0.5)

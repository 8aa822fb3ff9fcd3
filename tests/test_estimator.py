"""The estimator end to end: simulate -> write -> read -> estimate, judged against the truth.

One 40 s stretch of the paper's flight (still air, realistic sensors, seed 1) is simulated once per module
and written as a flight-log folder; the variants (air data cut, a Pitot bias, streams missing, a 15 s log
for the command line) are built from it or beside it. The online estimator runs at about 7x real time,
so every run here is a few seconds.
"""
import dataclasses
import json
import shutil

import gtsam
import numpy as np
import pytest

from airtwin.cli import main
from airtwin.dynamics.config import ConfigError
from airtwin.dynamics.scenario import load_scenario
from airtwin.dynamics.simulate import simulate
from airtwin.estimation import estimate_log
from airtwin.graph.config import EstimatorConfig
from airtwin.graph.estimator import Estimator
from airtwin.graph.keyframes import build_keyframes, gps_delay
from airtwin.graph.outputs import OUTPUT_COLUMNS
from airtwin.metrics import estimate_errors, estimate_metrics
from airtwin.sensors.faults import parse_fault
from airtwin.sensors.formats.flightlog import FlightLogError, read_log, read_stream, write_flight
from airtwin.sensors.suite import load_suite, measure_flight

T_CAUSAL = 25.0      # the cut of the t_end causality test [s]
T_TRUNC = 15.0       # the cut of the truncated-log causality test [s]
T_AIR_LOST = 20.0    # pitot.csv and vanes.csv end here [s]
T_FROM = 10.0        # convergence time before the accuracy checks [s]
SIGMA_COLUMNS = ("tas_sigma", "alpha_sigma", "beta_sigma", "wn_sigma", "we_sigma", "wd_sigma")


def _short_flight(duration):
    sc = load_scenario("paper-200s")
    sc = dataclasses.replace(sc, duration=duration, plan=tuple(s for s in sc.plan if s.t <= duration))
    return simulate(sc)


def _cut(data, streams, t_end):
    """A copy of SensorData with the named streams ending at t_end (the others untouched)."""
    out = dict(data.streams)
    for name in streams:
        cols = data.streams[name]
        keep = cols["t"] <= t_end
        out[name] = {c: v[keep] for c, v in cols.items()}
    return dataclasses.replace(data, streams=out)


def _tas_error(est, truth, t_from, t_to=None):
    """|TAS error| [m/s] at the keyframes with t_from <= t <= t_to."""
    c = est.columns
    t = c["t"]
    sel = (t >= t_from) & (t <= (t[-1] if t_to is None else t_to))
    return np.abs(estimate_errors(c, truth)["tas"][sel])


# ------------------------------------------------------------------ module fixtures

@pytest.fixture(scope="module")
def flight40():
    return _short_flight(40.0)


@pytest.fixture(scope="module")
def sensors40(flight40):
    return measure_flight(flight40, load_suite("realistic"), [], seed=1)


@pytest.fixture(scope="module")
def log40(tmp_path_factory, flight40, sensors40):
    folder = write_flight(tmp_path_factory.mktemp("log40"), flight40, sensors40)
    return read_log(folder)


@pytest.fixture(scope="module")
def truth40(log40):
    return log40.streams["truth"]


@pytest.fixture(scope="module")
def online40(log40, flight40):
    return Estimator(log40, flight40.aircraft, EstimatorConfig()).run()


@pytest.fixture(scope="module")
def lost_log(tmp_path_factory, flight40, sensors40):
    """The same flight, but the Pitot and the vanes stop logging at 20 s (the other streams go on)."""
    folder = write_flight(tmp_path_factory.mktemp("air_lost"), flight40,
                          _cut(sensors40, ("pitot", "vanes"), T_AIR_LOST))
    return read_log(folder)


@pytest.fixture(scope="module")
def lost_runs(lost_log, flight40):
    """Max |TAS error| over 25..40 s after the air data is lost: true twin, no twin, perturbed twin."""
    truth = lost_log.streams["truth"]
    runs = {"twin": (flight40.aircraft, EstimatorConfig()),
            "no twin": (flight40.aircraft, EstimatorConfig(use_twin=False)),
            "perturbed twin": (flight40.aircraft.perturbed(seed=3), EstimatorConfig())}
    out = {}
    for name, (ac, cfg) in runs.items():
        est = Estimator(lost_log, ac, cfg).run()
        assert est.info["numerical_failures"] == 0, name
        out[name] = float(_tas_error(est, truth, 25.0, 40.0).max())
    return out


@pytest.fixture(scope="module")
def log15(tmp_path_factory):
    """15 s of the paper's flight with realistic sensors, for the command line."""
    fl = _short_flight(15.0)
    return write_flight(tmp_path_factory.mktemp("log15"), fl, measure_flight(fl, load_suite("realistic"), [], seed=1))


# ------------------------------------------------------------------ 1. the whole chain

def test_whole_chain_on_a_short_flight(log40, truth40, online40):
    """simulate -> write -> read_log -> Estimator.run -> metrics against truth."""
    c = online40.columns
    assert tuple(c) == OUTPUT_COLUMNS
    t = c["t"]
    assert len(t) == 401 and t[0] == pytest.approx(0.0) and t[-1] == pytest.approx(40.0)
    assert np.allclose(np.diff(t), 0.1, atol=1e-9)  # keyframes at 10 Hz
    for col in OUTPUT_COLUMNS:
        if not col.endswith("_sigma"):
            assert np.all(np.isfinite(c[col])), col
    for col in SIGMA_COLUMNS:
        assert np.all(np.isfinite(c[col])) and np.all(c[col] > 0), col
    # the sigmas must say something: a huge sigma would make the coverage check below trivial
    assert np.max(c["tas_sigma"][t >= T_FROM]) < 0.3
    assert online40.info["numerical_failures"] == 0 and online40.info["restarts"] == 0
    assert online40.info["keyframes"] == 401

    m = estimate_metrics(c, truth40, t_from=T_FROM)
    assert m["keyframes"] == 301
    msg = json.dumps(m, default=float)
    assert m["tas_rmse"] < 0.3, msg
    assert m["alpha_rmse_deg"] < 0.3 and m["beta_rmse_deg"] < 0.3, msg
    assert max(m["roll_rmse_deg"], m["pitch_rmse_deg"], m["yaw_rmse_deg"]) < 0.5, msg
    assert max(m["vn_rmse"], m["ve_rmse"], m["vd_rmse"]) < 0.1, msg
    assert m["tas_inside_2sigma"] >= 0.9, msg
    assert m["alt_rmse"] < 1.0, msg


# ------------------------------------------------------------------ 2. causality and batch

def test_online_estimate_does_not_change_when_the_log_is_cut_at_t_end(log40, flight40, online40):
    """Acceptance 5: what online reports for time t is final at t: the run to t_end = 25 s gives the
    same numbers, bit for bit, at every keyframe up to 25 s."""
    short = Estimator(log40, flight40.aircraft, EstimatorConfig()).run(t_end=T_CAUSAL)
    ts = short.columns["t"]
    assert ts[-1] == pytest.approx(T_CAUSAL) and len(ts) == 251
    n = len(ts)
    for col in OUTPUT_COLUMNS:
        assert np.array_equal(short.columns[col], online40.columns[col][:n], equal_nan=True), col


def test_online_estimate_uses_no_data_valid_after_its_time(log40, flight40, online40):
    """Stronger than t_end: remove from the log every sample valid after 15 s (GPS by its validity time,
    report time less the receiver's delay); the keyframes whose averaging windows end before 15 s are
    unchanged, so nothing later in the log (whole-log statistics, later fixes) reaches them."""
    delay = gps_delay(log40.meta)
    assert delay > 0  # the realistic GPS reports late: the cut below is not the report time
    streams = {}
    for name, cols in log40.streams.items():
        tv = cols["t"] - (delay if name == "gps" else 0.0)
        keep = tv <= T_TRUNC
        streams[name] = {c: v[keep] for c, v in cols.items()}
    cut = dataclasses.replace(log40, streams=streams)
    est = Estimator(cut, flight40.aircraft, EstimatorConfig()).run()
    t = online40.columns["t"]
    k = np.flatnonzero(t <= T_TRUNC - 0.1 + 1e-9)  # window [t - 0.05, t + 0.05) and the gyro slope inside
    assert len(k) == 150 and len(est.columns["t"]) == 151
    for col in OUTPUT_COLUMNS:
        assert np.array_equal(est.columns[col][k], online40.columns[col][k], equal_nan=True), col


def test_batch_smooths_with_the_future_and_is_no_worse(log40, flight40, truth40, online40):
    batch = Estimator(log40, flight40.aircraft, EstimatorConfig(mode="batch")).run()
    b, o = batch.columns, online40.columns
    assert tuple(b) == OUTPUT_COLUMNS and np.array_equal(b["t"], o["t"])
    before = o["t"] < T_CAUSAL
    d_tas = np.max(np.abs(b["tas"] - o["tas"])[before])
    d_pos = np.max(np.abs(np.column_stack([b[c] - o[c] for c in ("pn", "pe", "pd")]))[before])
    assert d_tas > 1e-3 or d_pos > 1e-2, (d_tas, d_pos)  # the batch moved the past: it used the future
    assert np.isfinite(batch.info["batch_error"])
    for col in SIGMA_COLUMNS:
        assert np.all(np.isfinite(b[col])) and np.all(b[col] > 0), col
    mb = estimate_metrics(b, truth40, t_from=T_FROM)
    mo = estimate_metrics(o, truth40, t_from=T_FROM)
    assert mb["tas_rmse"] <= mo["tas_rmse"], (mb["tas_rmse"], mo["tas_rmse"])
    assert mb["tas_inside_2sigma"] >= 0.9


# ------------------------------------------------------------------ 3. air data lost

def test_the_estimator_sees_no_air_data_after_the_cut(lost_log):
    kfs, _ = build_keyframes(lost_log)
    after = [kf for kf in kfs if kf.t > T_AIR_LOST + 0.05]
    before = [kf for kf in kfs if kf.t < T_AIR_LOST - 0.05]
    assert len(after) > 150
    assert all(not kf.pitot and kf.alpha is None and kf.beta is None for kf in after)
    assert all(kf.pitot and kf.alpha is not None for kf in before)
    assert all(kf.gps is not None or kf.mag is not None for kf in after)  # navigation goes on


def test_air_data_lost_true_twin_and_no_twin(lost_runs):
    msg = ", ".join(f"{k}: max |TAS error| {v:.3f} m/s" for k, v in lost_runs.items()) + " over 25..40 s"
    assert lost_runs["twin"] < 1.0, msg
    assert lost_runs["no twin"] < 1.0, msg


@pytest.fixture(scope="module")
def windy_lost_runs(tmp_path_factory, windy_flight):
    """Moderate turbulence, a 1-cos gust at 40 s and wind shear; Pitot and vanes end at 20 s. RMS and max
    |TAS error| over 22..60 s: true twin, perturbed twin (10-20 % off, mass 3 %), no twin."""
    data = _cut(measure_flight(windy_flight, load_suite("realistic"), [], seed=1), ("pitot", "vanes"), 20.0)
    log = read_log(write_flight(tmp_path_factory.mktemp("windy_lost"), windy_flight, data))
    out = {}
    for name, ac, cfg in (("twin", windy_flight.aircraft, EstimatorConfig()),
                          ("perturbed twin", windy_flight.aircraft.perturbed(3), EstimatorConfig()),
                          ("no twin", windy_flight.aircraft, EstimatorConfig(use_twin=False))):
        err = _tas_error(Estimator(log, ac, cfg).run(), log.streams["truth"], 22.0, 60.0)
        out[name] = (float(np.sqrt(np.mean(err ** 2))), float(err.max()))
    return out


def test_in_turbulence_the_twin_carries_the_airspeed_that_kinematics_lose(windy_lost_runs):
    """Without air data the kinematics alone hold the mean wind: gusts and turbulence become airspeed
    error (moderate turbulence: about 2 m/s). The twin turns the IMU's specific force back into the air-
    relative velocity, gust by gust."""
    r = windy_lost_runs
    msg = ", ".join(f"{k}: TAS RMSE {v[0]:.3f}, max {v[1]:.3f} m/s" for k, v in r.items()) + " over 22..60 s"
    assert r["twin"][0] < 0.6 and r["perturbed twin"][0] < 0.8, msg
    assert r["no twin"][0] > 1.5 and r["no twin"][0] > 4 * r["perturbed twin"][0], msg


def test_an_outage_takes_the_gusts_of_the_flight_so_far(online40, truth40, tmp_path_factory, windy_flight):
    """The gusts' sigma an outage uses is learned from the estimated wind while air data are fused: near
    the truth's gust rms (wind less its 20 s running mean), in moderate turbulence as in still air."""
    def truth_gust_rms(tr):
        t, w = tr["t"], np.column_stack([tr["wn"], tr["we"], tr["wd"]])
        n = int(round(20.0 / np.median(np.diff(t))))
        mean = np.column_stack([np.convolve(w[:, i], np.ones(n) / n, mode="same") for i in range(3)])
        return np.sqrt(np.mean((w - mean)[(t > 10.0) & (t < t[-1] - 10.0)] ** 2, axis=0))

    log = read_log(write_flight(tmp_path_factory.mktemp("windy"), windy_flight,
                                measure_flight(windy_flight, load_suite("realistic"), [], seed=1)))
    windy = Estimator(log, windy_flight.aircraft, EstimatorConfig()).run(t_end=45.0)
    for est, tr in ((windy, log.streams["truth"]), (online40, truth40)):
        learned, truth = np.array(est.info["wind_gust_sigma"]), truth_gust_rms(tr)
        # within 1.6 times, and 0.2 m/s of estimation noise (still air)
        assert np.all(learned <= 1.6 * truth + 0.2) and np.all(learned >= truth / 1.6), (learned, truth)
    assert np.all(np.array(windy.info["wind_gust_sigma"])[:2] > 2 * np.array(online40.info["wind_gust_sigma"])[:2])


def test_the_flights_gusts_are_used_as_the_config_or_else_the_twins_validation_says():
    from airtwin.graph.estimator import gust_from_flight
    ac = _short_flight(1.0).aircraft
    chose = dataclasses.replace(ac, validation={"gust_from_flight": 1.0, "gust_sigma_h": 0.4})
    assert gust_from_flight(EstimatorConfig(), ac) == (False, None)     # no validation: the configured gusts
    assert gust_from_flight(EstimatorConfig(), chose) == (True, 0.4)    # in air like the validation's
    assert gust_from_flight(EstimatorConfig(wind_gust_from_flight=False), chose) == (False, None)
    assert gust_from_flight(EstimatorConfig(wind_gust_from_flight=True), None) == (True, None)


def test_the_validations_choice_of_gusts_holds_only_in_air_like_its_flights(lost_log, flight40):
    """A twin whose validation chose the flight's gusts in air at least as rough as this flight's (still
    air; the replay's gusts 10 m/s) uses them in the outage: its wind sigma is smaller than with the
    configured gusts. Validated in far calmer air (0.001 m/s), it uses the configured gusts, exactly as
    without a validation."""
    runs = {}
    for name, gust in (("alike", 10.0), ("calmer", 0.001), ("none", None)):
        val = {} if gust is None else {"gust_from_flight": 1.0, "gust_sigma_h": gust}
        est = Estimator(lost_log, dataclasses.replace(flight40.aircraft, validation=val)).run()
        c = est.columns
        runs[name] = (est.info["wind_gust_outage"], float(np.asarray(c["wn_sigma"])[c["t"] > 30.0].mean()))
    assert runs["alike"][0] == "flight" and runs["calmer"][0] == runs["none"][0] == "configured", runs
    assert runs["calmer"][1] == pytest.approx(runs["none"][1], rel=1e-6), runs
    assert runs["alike"][1] < 0.7 * runs["none"][1], runs


def test_air_data_lost_perturbed_twin(lost_runs):
    msg = ", ".join(f"{k}: max |TAS error| {v:.3f} m/s" for k, v in lost_runs.items()) + " over 25..40 s"
    assert lost_runs["perturbed twin"] < 1.5, msg


def test_without_air_data_no_estimate_follows_the_twins_correction_chain(lost_log, flight40):
    """Without air data the twin's corrections are not observable: its rows take them as the flight
    left them, so how loosely their random walk may drift then (twin_correction_hold x 100) changes no
    estimate. Left as variables, they learned from the wind's prior instead (0.1 m/s of TAS here)."""
    out = []
    for hold in (0.3, 30.0):
        est = Estimator(lost_log, flight40.aircraft.perturbed(seed=3), EstimatorConfig(twin_correction_hold=hold)).run()
        t = np.asarray(est.columns["t"])
        after = t > T_AIR_LOST + 1.0
        out.append(np.column_stack([np.asarray(est.columns[k])[after] for k in ("tas", "alpha", "beta")]))
    assert len(out[0]) > 150
    assert np.abs(out[0] - out[1]).max(axis=0) == pytest.approx(np.zeros(3), abs=1e-6)


# ------------------------------------------------------------------ 4. the fuse switch

def test_unfusing_a_biased_pitot(tmp_path_factory, flight40):
    """A Pitot reading 5 m/s high from 5 s: fused, it pulls the airspeed; switched off, no Pitot row
    enters the graph and the twin, vanes and kinematics keep the airspeed."""
    data = measure_flight(flight40, load_suite("realistic"), [parse_fault("pitot:bias@5:magnitude=5")], seed=1)
    log = read_log(write_flight(tmp_path_factory.mktemp("pitot_bias"), flight40, data))
    truth = log.streams["truth"]
    t_end = 20.0
    errs = {}
    # still air: the wind random walk tuned for it (the default, 1 m/s/sqrt(s), is sized for moderate
    # turbulence), and the twin is the simulator's own aircraft, trusted as exact: no correction freedom
    # (with the default correction prior the x-force, the only airspeed information left, is free)
    still_air = EstimatorConfig(wind_rw_h=0.15, wind_rw_v=0.05, twin_uncertainty=1e-3)
    for fused in (True, False):
        est = Estimator(log, flight40.aircraft, still_air)
        est.set_fused("pitot_1", fused)
        assert est.is_fused("pitot_1") is fused and est.is_fused("alpha_vane")
        kinds = [type(r).__name__ for kf in est.keyframes(t_end)[::25] for r in est.rows.air_rows(kf, 53.0, est.is_fused)]
        assert ("PitotRow" in kinds) is fused and "VaneRow" in kinds and "TwinRow" in kinds
        errs[fused] = _tas_error(est.run(t_end=t_end), truth, T_FROM, t_end)
    msg = (f"max |TAS error| over {T_FROM:g}..{t_end:g} s: fused {errs[True].max():.3f} m/s "
           f"(mean {errs[True].mean():.3f}), unfused {errs[False].max():.3f} m/s")
    assert errs[False].max() < 0.5, msg
    assert errs[True].max() > errs[False].max(), msg
    assert errs[True].mean() > 1.0, msg  # measurably pulled by the 5 m/s bias, not just noisier


# ------------------------------------------------------------------ 5. bad input and the command line

@pytest.mark.parametrize("stream, expect", [("imu", "imu"), ("gps", "gps"), ("mag", "magnetometer")])
def test_a_log_without_a_needed_stream_is_a_clear_error(tmp_path, capsys, log15, stream, expect):
    folder = tmp_path / "log"
    shutil.copytree(log15, folder)
    (folder / f"{stream}.csv").unlink()
    with pytest.raises(FlightLogError, match=expect) as exc:
        estimate_log(folder)
    assert str(folder) in str(exc.value)
    assert main(["estimate", str(folder), "-o", str(tmp_path / "out"), "-q", "--no-plots"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("airtwin: error:") and expect in err and "Traceback" not in err
    assert not (tmp_path / "out" / "estimate.csv").exists()


def test_an_unknown_config_key_names_the_file_and_key(tmp_path, capsys, log15):
    cfg = tmp_path / "tuning.toml"
    cfg.write_text("lag = 3.0\nwind_rw = 0.2\n")
    with pytest.raises(ConfigError, match="wind_rw: unknown key") as exc:
        estimate_log(log15, config=cfg)
    assert "tuning.toml" in str(exc.value)
    assert main(["estimate", str(log15), "-o", str(tmp_path / "out"), "--config", str(cfg), "-q"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("airtwin: error:") and "tuning.toml" in err and "wind_rw" in err
    assert "Traceback" not in err


@pytest.mark.parametrize("args, mode, max_tas_rmse", [
    (["--mode", "batch"], "batch", 0.3),
    (["--no-twin"], "online", 0.3),
    # no air data from the start: the twin is never calibrated, its coefficients 20 % uncertain (1 sigma)
    (["--no-air-data"], "online", 3.0),
])
def test_cli_estimate_writes_its_outputs(tmp_path, capsys, log15, args, mode, max_tas_rmse):
    out = tmp_path / "est"
    assert main(["estimate", str(log15), "-o", str(out), "-q", *args]) == 0
    stdout = capsys.readouterr().out
    assert "estimated 15 s (151 keyframes, " + mode in stdout and "TAS RMSE" in stdout
    est = read_stream(out, "estimate", required=OUTPUT_COLUMNS)
    assert list(est) == list(OUTPUT_COLUMNS) and len(est["t"]) == 151
    summary = json.loads((out / "metrics.json").read_text())
    assert summary["mode"] == mode and summary["keyframes"] == 151 and summary["numerical_failures"] == 0
    m = summary["metrics"]
    assert 0 < m["tas_rmse"] < max_tas_rmse, m
    assert m["tas_inside_2sigma"] >= 0.9, m  # whatever the accuracy, the uncertainty says it
    # the fault monitor runs by default in online mode; no air data or batch mode: no monitor.
    # This 15 s log ends inside the monitor's settle time, so it tests nothing and reports no event
    # (detection itself: tests/test_monitor.py, tests/test_campaign.py, the demo in tests/test_cli.py)
    monitored = "--no-air-data" not in args and mode == "online"
    assert (out / "health.csv").exists() is monitored and (out / "events.csv").exists() is monitored
    if monitored:
        assert summary["events"] == [] and "fault monitor: 0 event(s)" in stdout
        head = (out / "health.csv").read_text().splitlines()
        assert head == ["t,sensor,test,statistic,threshold,state"]
    assert (out / "estimate.png").stat().st_size > 20000


def test_cli_flags_reach_the_estimator_config(log15):
    """--no-air-data and --no-twin switch the estimator's sensors off (not just the plot title)."""
    _, est, cfg, _ = estimate_log(log15, no_air_data=True, no_twin=True, t_end=2.0)
    assert cfg.use_pitot is False and cfg.use_vanes is False and cfg.use_twin is False
    assert len(est.columns["t"]) == 21


def test_no_twin_needs_no_aircraft(log15, tmp_path):
    """--no-twin on a log whose aircraft is unknown here (a converted log of the user's airframe): the
    kinematics alone, with the monitor's kinematic channel; the same numbers as with a known aircraft
    (no aircraft model enters), and an aircraft is still asked for with the twin."""
    from airtwin.errors import ConfigError
    log = tmp_path / "log"
    shutil.copytree(log15, log)
    meta = (log / "meta.toml").read_text()
    (log / "meta.toml").write_text(meta.replace('name = "navion-nelson"', 'name = "my-own-uav"'))
    assert 'name = "my-own-uav"' in (log / "meta.toml").read_text()
    _, a, _, _ = estimate_log(log, no_twin=True, monitor=True)
    _, b, _, _ = estimate_log(log15, no_twin=True, monitor=True, aircraft="jsbsim-DHC6")
    assert np.array_equal(a.columns["tas"], b.columns["tas"])
    assert all(set(h.channels) == {"kinematic"} for h in a.monitor.sensors.values())
    with pytest.raises(ConfigError, match="unknown aircraft|my-own-uav"):
        estimate_log(log, t_end=2.0)


# ------------------------------------------------------------------ 6. numerical failure

class _FailingSmoother:
    """A smoother whose update raises on the chosen calls (counted over every smoother of a run)."""

    def __init__(self, inner, calls, fail_on):
        self._inner, self._calls, self._fail_on = inner, calls, fail_on

    def update(self, *args):
        self._calls.append(1)
        if len(self._calls) in self._fail_on:
            raise RuntimeError("Indeterminant linear system detected while working near variable 0 (Symbol: x0).")
        return self._inner.update(*args)

    def __getattr__(self, name):
        return getattr(self._inner, name)


def _failing_run(monkeypatch, log, aircraft, fail_on, t_end):
    """A run whose iSAM2 smoothers (the first and every restart's) fail at the updates numbered fail_on."""
    calls = []
    original = gtsam.IncrementalFixedLagSmoother
    monkeypatch.setattr(gtsam, "IncrementalFixedLagSmoother",
                        lambda *a: _FailingSmoother(original(*a), calls, fail_on))
    est = Estimator(log, aircraft, EstimatorConfig())
    return est.run(t_end=t_end), calls


def test_a_numerical_failure_restarts_the_smoother_and_the_run_goes_on(monkeypatch, log40, flight40, truth40,
                                                                        online40):
    """The 50th update (keyframe 49, t = 4.9 s) fails: counted, one restart from the last good state, and
    the run completes with the estimate still on the truth."""
    t_end = 15.0
    est, calls = _failing_run(monkeypatch, log40, flight40.aircraft, {50}, t_end)
    assert est.info["numerical_failures"] == 1 and est.info["restarts"] == 1
    c = est.columns
    assert len(c["t"]) == 151 and len(calls) == 152  # one update per keyframe, plus the restart's
    # before the failure: exactly the undisturbed run
    assert np.array_equal(c["tas"][:49], online40.columns["tas"][:49])
    err = _tas_error(est, truth40, c["t"][49], t_end)
    assert len(err) == 102 and err.max() < 0.5, f"max |TAS error| after the restart {err.max():.3f} m/s"
    assert np.all(np.isfinite(c["tas"])) and np.all(np.isfinite(c["pn"]))


def test_a_failure_that_repeats_on_the_restart_does_not_end_the_run(monkeypatch, log40, flight40, truth40):
    """The update that failed is retried on the fresh smoother with the same keyframe's factors: when
    that fails as well (the keyframe itself is degenerate) the run must still go on."""
    t_end = 15.0
    est, _ = _failing_run(monkeypatch, log40, flight40.aircraft, {50, 51}, t_end)
    assert est.info["numerical_failures"] >= 2
    assert len(est.columns["t"]) == 151
    err = _tas_error(est, truth40, 5.5, t_end)
    assert err.max() < 0.5, f"max |TAS error| after the restarts {err.max():.3f} m/s"


def test_push_refuses_keyframes_out_of_order_or_without_their_imu(log40, flight40):
    """The streaming API: keyframes go in time order, each with the IMU samples since the one before."""
    import dataclasses as dc

    from airtwin.errors import EstimatorError
    est = Estimator(log40, flight40.aircraft, EstimatorConfig())
    kfs = est.keyframes(t_end=3.0)
    assert est.push(kfs[:10]) == list(range(10))
    with pytest.raises(EstimatorError, match="time order"):
        est.push([kfs[5]])
    est = Estimator(log40, flight40.aircraft, EstimatorConfig())
    est.push(kfs[:10])
    with pytest.raises(EstimatorError, match="no IMU samples"):
        est.push([dc.replace(kfs[10], imu=None)])
    assert len(est.close().columns["t"]) == 10    # what was solved before


def test_a_restart_in_an_outage_keeps_the_states_joint_uncertainty(monkeypatch, lost_log, flight40):
    """Without air data the air velocity (ground velocity less wind) is known far better than either
    alone: a restart at 25 s, 5 s into the outage, must carry their correlation over (one joint prior),
    so the TAS and its sigma after it stay those of the run that did not fail."""
    t_end = 30.0
    ref = Estimator(lost_log, flight40.aircraft, EstimatorConfig()).run(t_end=t_end).columns
    est, _ = _failing_run(monkeypatch, lost_log, flight40.aircraft, {251}, t_end)
    assert est.info["restarts"] == 1 and est.info.get("restart_joint_priors") == 1
    c = est.columns
    after = (c["t"] >= 25.0) & (c["t"] <= t_end)
    ratio = c["tas_sigma"][after] / ref["tas_sigma"][after]
    assert np.all(ratio < 1.15) and np.all(ratio > 0.9), f"TAS sigma after the restart / without it: {ratio.min():.2f}..{ratio.max():.2f}"
    assert np.max(np.abs(c["tas"][after] - ref["tas"][after])) < 0.1

"""The command line: outputs, JSON shape, and clear errors (exit 2, no traceback) on bad input."""
import dataclasses
import json

import numpy as np
import pytest

from airtwin.cli import main
from airtwin.dynamics.config import ConfigError
from airtwin.dynamics.simulate import TRUTH_COLUMNS
from airtwin.sensors.formats.flightlog import read_meta, read_stream


def test_trim_json(capsys):
    assert main(["trim", "--aircraft", "navion-nelson", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) >= {"trim", "modes"}
    names = [m["name"] for m in out["modes"]]
    assert names == ["short period", "phugoid", "dutch roll", "roll", "spiral"]
    for m in out["modes"]:
        assert set(m) >= {"name", "eigenvalue", "wn", "zeta", "tau"} and len(m["eigenvalue"]) == 2
    sp = out["modes"][0]
    assert sp["wn"] == pytest.approx(3.60, rel=0.05)
    assert out["trim"]["tas"] == pytest.approx(53.64)


def test_trim_text_and_turn(capsys):
    assert main(["trim", "--speed", "50", "--altitude", "800", "--turn-rate", "3"]) == 0
    out = capsys.readouterr().out
    assert "short period" in out and "bank" in out


def test_trim_untrimmable_is_a_clear_error(capsys):
    assert main(["trim", "--speed", "53.64", "--climb-rate", "6"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("airtwin: error:") and "not enough power" in err and "Traceback" not in err


def test_simulate_writes_a_flight_log(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["simulate", "--scenario", "paper-200s", "--duration", "30", "-o", str(out), "-q"]) == 0
    truth = read_stream(out, "truth", required=tuple(TRUTH_COLUMNS))
    assert list(truth) == list(TRUTH_COLUMNS)
    assert truth["t"][-1] == pytest.approx(30.0)
    assert np.allclose(np.diff(truth["t"]), 0.01)
    meta = read_meta(out)
    assert meta["format_version"].startswith("1.")
    assert meta["aircraft"]["name"] == "navion-nelson"
    assert meta["origin"]["lat_deg"] == pytest.approx(-37.928)
    assert meta["streams"]["truth"]["columns"] == list(TRUTH_COLUMNS)
    assert (out / "flight.png").stat().st_size > 20000
    assert truth["lat"][0] == pytest.approx(-37.928, abs=1e-9)


def test_simulate_write_read_is_exact_at_the_file_resolution(tmp_path):
    from airtwin.dynamics.scenario import load_scenario
    from airtwin.dynamics.simulate import simulate
    from airtwin.sensors.formats.flightlog import decimals, quantize, write_flight
    fl = simulate(load_scenario("paper-200s"), duration=5.0)
    write_flight(tmp_path, fl)
    back = read_stream(tmp_path, "truth")
    q = quantize("truth", fl.truth)
    for k, v in fl.truth.items():
        assert np.array_equal(back[k], q[k]), k
        assert np.max(np.abs(q[k] - v)) <= 0.5 * 10.0 ** -decimals("truth", k) * (1 + 1e-9), k


@pytest.mark.parametrize("body, expect", [
    ('name = "x"\n[initial]\naltitude = 500.0\n', "initial.altitude: unknown key"),
    ('name = "x"\nduration = "long"\n', "duration: expected a number"),
    ('name = "x"\n[initial]\ntas = 120.0\n', "initial"),
    ('name = "x\n', "not valid TOML"),
])
def test_simulate_bad_scenario_file(tmp_path, capsys, body, expect):
    p = tmp_path / "bad.toml"
    p.write_text(body)
    assert main(["simulate", "--scenario", str(p), "-o", str(tmp_path / "o"), "-q"]) == 2
    err = capsys.readouterr().err
    assert "bad.toml" in err and expect in err and "Traceback" not in err


def test_simulate_bad_duration(tmp_path, capsys):
    assert main(["simulate", "--scenario", "paper-200s", "--duration", "nan", "-o", str(tmp_path), "-q"]) == 2
    assert "--duration" in capsys.readouterr().err


def test_unknown_aircraft(capsys):
    assert main(["trim", "--aircraft", "spitfire"]) == 2
    assert "unknown aircraft" in capsys.readouterr().err


def test_demo(tmp_path, capsys):
    assert main(["demo", "-o", str(tmp_path / "demo"), "-q"]) == 0
    out = capsys.readouterr().out
    assert "altitude hold" in out and "overshoot" in out
    assert (tmp_path / "demo" / "flight.png").exists()
    assert (tmp_path / "demo" / "truth.csv").exists()
    # the demo estimates the flight from the log it wrote, with a twin 10-20 % off
    assert "estimated 200 s (2001 keyframes, online)" in out
    m = json.loads((tmp_path / "demo" / "metrics.json").read_text())["metrics"]
    assert m["tas_rmse"] < 0.3 and m["alpha_rmse_deg"] < 0.3 and m["beta_rmse_deg"] < 0.3, m
    assert (tmp_path / "demo" / "estimate.png").stat().st_size > 20000
    # the iced Pitot is found and isolated in the climb, nothing else fails
    events = (tmp_path / "demo" / "events.csv").read_text().splitlines()[1:]
    failed = [e.split(",") for e in events if ",failed," in e]
    assert failed and all(f[1] == "pitot_1" for f in failed) and 120.0 <= float(failed[0][0]) <= 126.0, events
    assert (tmp_path / "demo" / "health.png").stat().st_size > 20000  # the monitor's view, per sensor
    # the estimate folder as a report: metrics, the monitor's events, both plots in one page
    assert main(["report", str(tmp_path / "demo"), "-o", str(tmp_path / "rep")]) == 0
    md = (tmp_path / "rep" / "report.md").read_text()
    assert "## Against truth" in md and "| tas |" in md and "pitot_1 | failed" in md
    assert (tmp_path / "rep" / "report.html").read_text().count("data:image/png;base64,") == 2


def test_list(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    assert "navion-seckel" in out and "paper-200s" in out


def test_simulate_with_sensors_and_faults_round_trip_and_determinism(tmp_path, capsys):
    """simulate -> write -> read gives identical arrays; same seed, same files."""
    import filecmp

    from airtwin.dynamics.scenario import load_scenario
    from airtwin.dynamics.simulate import simulate
    from airtwin.sensors.faults import parse_fault
    from airtwin.sensors.formats.flightlog import read_log
    from airtwin.sensors.suite import load_suite, measure_flight

    args = ["simulate", "--scenario", "paper-200s", "--duration", "20", "--sensors", "realistic",
            "--fault", "pitot:bias@5-10:magnitude=3", "--fault", "gps:outage@12-14", "--no-plots", "-q"]
    assert main(args + ["-o", str(tmp_path / "a")]) == 0
    assert main(args + ["-o", str(tmp_path / "b")]) == 0
    for name in ("truth", "imu", "gps", "mag", "baro", "pitot", "vanes", "tat", "controls"):
        assert filecmp.cmp(tmp_path / "a" / f"{name}.csv", tmp_path / "b" / f"{name}.csv", shallow=False), name
    log = read_log(tmp_path / "a")
    assert [f.kind for f in log.faults] == ["bias", "outage"]
    assert all(r.n_skipped == 0 for r in log.reports.values())
    # the same arrays as measured in memory
    sc = dataclasses.replace(load_scenario("paper-200s"), duration=20.0,
                             plan=tuple(s for s in load_scenario("paper-200s").plan if s.t <= 20))
    data = measure_flight(simulate(sc), load_suite("realistic"),
                          [parse_fault("pitot:bias@5-10:magnitude=3"), parse_fault("gps:outage@12-14")], seed=sc.seed)
    for name, cols in data.streams.items():
        for c, v in cols.items():
            assert np.array_equal(log.streams[name][c], v), (name, c)
    gps_t = log.streams["gps"]["t"]
    assert not np.any((gps_t - 0.25 >= 12) & (gps_t - 0.25 < 14))  # no fix measured in the outage (delay 0.25 s)
    meta = read_meta(tmp_path / "a")
    assert meta["sensors"]["preset"] == "realistic" and meta["faults"]["count"] == 2
    assert set(meta["streams"]) >= {"truth", "imu", "gps", "pitot"}


def test_simulate_sensors_none_writes_truth_only(tmp_path):
    assert main(["simulate", "--scenario", "paper-200s", "--duration", "5", "--sensors", "none",
                 "--no-plots", "-q", "-o", str(tmp_path)]) == 0
    assert (tmp_path / "truth.csv").exists() and not (tmp_path / "imu.csv").exists()


@pytest.mark.parametrize("spec, expect", [
    ("pitot:melted@10", "unknown fault kind 'melted'"),
    ("pitot_9:bias@10:magnitude=1", "unknown sensor 'pitot_9'"),
    ("pitot:bias@10", "needs a magnitude"),
    ("pitot:trapped", "expected SENSOR:KIND@T_START"),
    ("pitot:trapped@30-20", "t_end must be after t_start"),
    ("pitot:trapped@500", "after the flight ends"),
    ("pitot_2:bias@5:magnitude=1", "1 Pitot probe"),
])
def test_bad_fault_spec_is_a_clear_error(tmp_path, capsys, spec, expect):
    rc = main(["simulate", "--scenario", "paper-200s", "--duration", "10", "--fault", spec, "--no-plots", "-q",
               "-o", str(tmp_path)])
    err = capsys.readouterr().err
    assert rc == 2 and expect in err and "Traceback" not in err


def test_scenario_sensors_and_faults_tables(tmp_path):
    from airtwin.sensors.formats.flightlog import read_log
    p = tmp_path / "s.toml"
    p.write_text('name = "s"\nduration = 10.0\n[initial]\nalt = 500.0\n'
                 '[sensors]\npreset = "paper"\n[sensors.pitot]\ncount = 3\n'
                 '[[faults]]\nsensor = "pitot_2"\nkind = "stuck"\nt_start = 4.0\n')
    assert main(["simulate", "--scenario", str(p), "--no-plots", "-q", "-o", str(tmp_path / "o")]) == 0
    log = read_log(tmp_path / "o")
    assert set(log.streams["pitot"]) == {"t", "qc_1", "qc_2", "qc_3"}
    assert log.meta["sensors"]["preset"] == "paper"
    qc2 = log.streams["pitot"]["qc_2"][log.streams["pitot"]["t"] >= 4.0]
    assert np.ptp(qc2) == 0.0  # stuck
    p.write_text('name = "s"\n[sensors.pitot]\ncount = "three"\n')
    assert main(["simulate", "--scenario", str(p), "--no-plots", "-q", "-o", str(tmp_path / "o2")]) == 2
    p.write_text('name = "s"\n[[faults]]\nsensor = "pitot"\nkind = "trapped"\nstart = 4.0\n')
    assert main(["simulate", "--scenario", str(p), "--no-plots", "-q", "-o", str(tmp_path / "o3")]) == 2


@pytest.mark.parametrize("args, expect", [
    (["--sensors", "none", "--fault", "garbage"], "expected SENSOR:KIND@T_START"),
    (["--fault", "pitot:trapped@10:magnitude=5"], "takes no magnitude"),
    (["--duration", "5", "--fault", "pitot:trapped@100"], "--fault: pitot:trapped@100: starts at 100 s"),
])
def test_fault_checks_with_and_without_sensors(tmp_path, capsys, args, expect):
    rc = main(["simulate", "--scenario", "paper-200s", "--duration", "10", *args, "--no-plots", "-q", "-o", str(tmp_path)])
    err = capsys.readouterr().err
    assert rc == 2 and expect in err and "Traceback" not in err


@pytest.mark.parametrize("body, expect", [
    ('dt = 0.004\nduration = 2.0\n', "sensors.imu.accel.sample_time"),
    ('duration = 2.0\n[sensors.imu.gyro]\ndelay_samples = 1\n', "share sample_time and delay"),
    ('duration = 2.0\n[sensors]\nstreams = ["imu", "gps", "mag"]\n[[faults]]\nsensor = "pitot"\nkind = "trapped"\n'
     't_start = 1.0\n', "pitot stream is switched off"),
    ('duration = 2.0\n[sensors.imu.accel]\nnoise_std = "big"\n', "expected a number or a list"),
])
def test_sensor_table_problems_are_caught_before_flying(tmp_path, capsys, body, expect):
    p = tmp_path / "s.toml"
    p.write_text('name = "s"\n' + body)
    rc = main(["simulate", "--scenario", str(p), "--no-plots", "-q", "-o", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2 and expect in err and "s.toml" in err and "Traceback" not in err


@pytest.mark.parametrize("argv, expect", [
    (["trim", "--delta-t", "-300"], "--delta-t"),
    (["trim", "--delta-t", "nan"], "--delta-t"),
    (["simulate", "--scenario", "paper-200s", "--duration", "2", "--seed", "-1", "-q", "--no-plots"], "--seed"),
    (["simulate", "--scenario", "paper-200s", "--duration", "2", "--sensors", "none", "--fault", "pitot:trapped@1",
      "-q", "--no-plots"], "no sensors are simulated"),
])
def test_more_bad_command_lines(tmp_path, capsys, argv, expect):
    if argv[0] == "simulate":
        argv = argv + ["-o", str(tmp_path / "o")]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert expect in err and "Traceback" not in err


@pytest.mark.parametrize("body, expect", [
    ('[initial]\ndate = "tomorrow"\n', "initial.date"),
    ('seed = -1\n', "seed must be >= 0"),
    ('sensors = 3\n', "sensors: expected a table"),
    ('faults = 3\n', "faults: expected an array of tables"),
    ('[sensors]\npreset = 5\n', "sensors.preset"),
])
def test_more_bad_scenario_tables(tmp_path, capsys, body, expect):
    p = tmp_path / "s.toml"
    p.write_text('name = "s"\nduration = 2.0\n' + body)
    assert main(["simulate", "--scenario", str(p), "-q", "--no-plots", "-o", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert expect in err and "Traceback" not in err


def test_a_folder_named_like_a_shipped_scenario_does_not_hide_it(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "paper-200s").mkdir()
    (tmp_path / "navion-nelson").mkdir()
    assert main(["simulate", "--scenario", "paper-200s", "--duration", "2", "-q", "--no-plots", "-o", "out"]) == 0
    assert main(["trim", "--aircraft", "navion-nelson"]) == 0


@pytest.mark.parametrize("cls, data, message", [
    ("EstimatorConfig", {"robust_kernel": "bisquare"}, "est.toml: robust_kernel: must be none or one of huber"),
    ("EstimatorConfig", {"pitot_sigma": 0.0}, "est.toml: pitot_sigma: must be > 0, got 0.0"),
    ("EstimatorConfig", {"gps_pos_sigma": [1.5, -1.0, 3.0]}, r"est.toml: gps_pos_sigma: must be > 0, got \(1.5, -1.0"),
    ("EstimatorConfig", {"lag": -2.0}, "est.toml: lag: must be > 0, got -2.0"),
    ("EstimatorConfig", {"relinearize_skip": 0}, "est.toml: relinearize_skip: must be >= 1, got 0"),
    ("EstimatorConfig", {"keyframe_rate": 100.0}, "est.toml: keyframe_rate: must be within 1..50 Hz, got 100.0"),
    ("MonitorConfig", {"ewma_lambda": 1.5}, "est.toml: ewma_lambda: must be in \\(0, 1\\), got 1.5"),
    ("MonitorConfig", {"whiten_scale": {"pitot": -1.0}}, "est.toml: whiten_scale.pitot: must be > 0, got -1.0"),
    ("MonitorConfig", {"whiten_phi": {"pitto": 0.1}}, "est.toml: whiten_phi.pitto: must be one of the sensor kinds"),
])
def test_estimator_and_monitor_settings_name_the_bad_field(cls, data, message):
    from airtwin.dynamics.config import build
    from airtwin.graph import config
    with pytest.raises(ConfigError, match=message):
        build(getattr(config, cls), data, "est.toml")


def test_a_monitor_table_replaces_only_the_kinds_it_names():
    from airtwin.dynamics.config import build
    from airtwin.graph.config import WHITEN_SCALE, MonitorConfig
    cfg = build(MonitorConfig, {"whiten_scale": {"pitot": 0.6}}, "monitor.toml")
    assert cfg.whiten_scale == {**WHITEN_SCALE, "pitot": 0.6}

"""The command line: outputs, JSON shape, and clear errors (exit 2, no traceback) on bad input."""
import json
import math

import numpy as np
import pytest

from airtwin.cli import main
from sensors.flightlog import read_meta, read_stream
from dynamics.simulate import TRUTH_COLUMNS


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
    from dynamics.scenario import load_scenario
    from dynamics.simulate import simulate
    from sensors.flightlog import decimals, quantize, write_flight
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


def test_list(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    assert "navion-seckel" in out and "paper-200s" in out

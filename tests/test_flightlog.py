"""The flight-log folder: exact round trips, clear errors, counted skips."""
import logging

import numpy as np
import pytest

from airtwin.sensors.faults import Fault
from airtwin.sensors.formats.flightlog import (
    FORMAT_VERSION,
    FlightLogError,
    StreamReport,
    read_faults,
    read_log,
    read_meta,
    read_stream,
    write_faults,
    write_meta,
    write_stream,
)


def test_write_read_round_trip(tmp_path):
    t = np.arange(5) * 0.1
    write_stream(tmp_path, "baro", {"t": t, "p": 101325.0 - t})
    back = read_stream(tmp_path, "baro", required=("t", "p"))
    assert np.allclose(back["t"], t) and np.allclose(back["p"], 101325.0 - t)


def test_writer_refuses_nan(tmp_path):
    with pytest.raises(ValueError, match="NaN"):
        write_stream(tmp_path, "baro", {"t": [0.0, 0.1], "p": [1e5, np.nan]})


@pytest.mark.parametrize("text, expect", [
    ("t,p\n0.0,100000.0\n0.1,abc\n0.2,100000.0\n", "row 3, column p: not a number"),
    ("t,p\n0.0,100000.0\n0.1,100000.0\n0.05,100000.0\n", "row 4, column t: time goes backwards"),
    ("t,p\n0.0,100000.0\n0.1\n0.2,100000.0\n", "row 3: 1 fields, expected 2"),
    ("p,t\n100000.0,0.0\n", "row 1: header must start with 't'"),
    ("t,q\n0.0,1.0\n", "missing column(s) p"),
    ("t,p,p\n0.0,1.0,1.0\n", "column(s) p appear twice"),
    ("t,p\n0.0,1013.2\n0.1,1013.1\n", "column p: 1013.2 is outside [10000, 120000] Pa (wrong unit?"),
])
def test_reader_errors_name_row_and_column(tmp_path, text, expect):
    (tmp_path / "baro.csv").write_text(text)
    with pytest.raises(FlightLogError) as e:
        read_stream(tmp_path, "baro", required=("t", "p"))
    assert "baro.csv" in str(e.value) and expect in str(e.value)


def test_nan_rows_repeated_times_and_a_truncated_last_line_are_skipped_and_counted(tmp_path, caplog):
    text = ("t,p\n0.00,100000.0\n0.02,nan\n0.04,100001.0\n0.04,100009.0\n0.06,inf\n"
            "0.08,100002.0\n0.10,1000")  # last line cut mid-number, no newline
    (tmp_path / "baro.csv").write_text(text)
    rep = StreamReport()
    with caplog.at_level(logging.WARNING, logger="airtwin.flightlog"):
        cols = read_stream(tmp_path, "baro", ("t", "p"), rep)
    # the last line has no newline: cut off mid-number (it would parse as 1000 Pa), so it is skipped
    assert list(cols["t"]) == [0.0, 0.04, 0.08]
    assert rep.skipped["truncated last line"] == [8]
    assert rep.skipped["rows with NaN or inf"] == [3, 6]
    assert rep.skipped["repeated times"] == [5]
    assert cols["p"][1] == 100001.0  # the first of two repeated times is kept
    assert "skipped" in caplog.text and "baro.csv" in caplog.text


def test_truncated_last_line_with_too_few_fields_is_skipped(tmp_path):
    (tmp_path / "imu.csv").write_text("t,ax,ay,az,gx,gy,gz\n" + "".join(
        f"{k * 0.01:.2f},0,0,-9.81,0,0,0\n" for k in range(20)) + "0.20,0,0,-9.8")
    rep = StreamReport()
    cols = read_stream(tmp_path, "imu", ("t", "ax"), rep)
    assert len(cols["t"]) == 20 and rep.skipped == {"truncated last line": [22]}


def test_wrong_units_are_caught(tmp_path):
    (tmp_path / "imu.csv").write_text("t,ax,ay,az,gx,gy,gz\n" + "".join(
        f"{k * 0.01:.2f},0,0,-1.0,0,0,0\n" for k in range(20)))  # specific force in g
    with pytest.raises(FlightLogError, match="not about 9.8 m/s\\^2"):
        read_stream(tmp_path, "imu")
    (tmp_path / "mag.csv").write_text("t,mx,my,mz\n" + "".join(f"{k * 0.02:.2f},0.2,0.05,-0.55\n" for k in range(20)))
    with pytest.raises(FlightLogError, match="gauss x 1e5"):
        read_stream(tmp_path, "mag")
    (tmp_path / "vanes.csv").write_text("t,alpha,beta\n0.0,2.0,0.1\n0.02,3.5,0.1\n")  # degrees
    with pytest.raises(FlightLogError, match="column alpha: 2 is outside"):
        read_stream(tmp_path, "vanes")


def test_missing_stream_and_meta(tmp_path):
    with pytest.raises(FlightLogError, match="stream 'imu' not found"):
        read_stream(tmp_path, "imu")
    with pytest.raises(FlightLogError, match="meta.toml: not found"):
        read_meta(tmp_path)
    write_meta(tmp_path, {})
    lg = read_log(tmp_path)
    with pytest.raises(FlightLogError, match="stream 'gps' is not in this log"):
        lg.stream("gps")


def test_meta_version_check(tmp_path):
    write_meta(tmp_path, {"aircraft": {"name": "x"}})
    assert read_meta(tmp_path)["format_version"] == FORMAT_VERSION
    (tmp_path / "meta.toml").write_text('format_version = "2.0"\n')
    with pytest.raises(FlightLogError, match="not readable"):
        read_meta(tmp_path)
    (tmp_path / "meta.toml").write_text('aircraft = "x"\n')
    with pytest.raises(FlightLogError, match="format_version missing"):
        read_meta(tmp_path)
    with pytest.raises(ValueError, match="NaN"):
        write_meta(tmp_path, {"x": float("nan")})


def test_faults_csv_round_trip(tmp_path):
    faults = [Fault("pitot", "trapped", 120.0), Fault("pitot_2", "bias", 60.0, 90.0, magnitude=3.0),
              Fault("mag", "disturbance", 30.0, 40.0, vector=(2000.0, 0.0, -500.0))]
    write_faults(tmp_path, faults)
    assert read_faults(tmp_path) == faults
    (tmp_path / "faults.csv").write_text("sensor,kind,t_start,t_end,parameters\npitot,melted,1.0,,\n")
    with pytest.raises(FlightLogError, match="row 2: .*unknown fault kind 'melted'"):
        read_faults(tmp_path)


def test_unit_heuristics(tmp_path):
    n = 50
    (tmp_path / "imu.csv").write_text("t,ax,ay,az,gx,gy,gz\n" + "".join(
        f"{k * 0.01:.2f},0,0,-9.81,5.0,-4.0,3.0\n" for k in range(n)))  # deg/s
    with pytest.raises(FlightLogError, match="not deg/s"):
        read_stream(tmp_path, "imu")
    (tmp_path / "imu.csv").write_text("t,ax,ay,az,gx,gy,gz\n" + "".join(
        f"{k * 0.01:.2f},0,0,-32.2,0,0,0\n" for k in range(n)))  # ft/s^2
    with pytest.raises(FlightLogError, match="ft/s"):
        read_stream(tmp_path, "imu")
    (tmp_path / "vanes.csv").write_text("t,alpha,beta\n" + "".join(f"{k * 0.02:.2f},0.9,0.0\n" for k in range(n)))
    with pytest.raises(FlightLogError, match="more than 20 deg"):
        read_stream(tmp_path, "vanes")


def test_gps_in_radians_is_caught_against_the_origin(tmp_path):
    write_meta(tmp_path, {"origin": {"lat_deg": -37.9, "lon_deg": 144.75, "alt": 500.0}})
    (tmp_path / "gps.csv").write_text("t,lat,lon,alt,vn,ve,vd\n" + "".join(
        f"{k * 0.25:.2f},-0.6615,2.5264,500,50,0,0\n" for k in range(10)))
    with pytest.raises(FlightLogError, match="deg from the log's origin"):
        read_log(tmp_path)


def test_a_new_run_replaces_the_old_streams(tmp_path):
    from airtwin.cli import main
    assert main(["simulate", "--scenario", "paper-200s", "--duration", "4", "-o", str(tmp_path), "-q", "--no-plots"]) == 0
    assert (tmp_path / "imu.csv").exists()
    assert main(["simulate", "--scenario", "paper-200s", "--duration", "2", "--sensors", "none", "-o", str(tmp_path),
                 "-q", "--no-plots"]) == 0
    assert set(read_log(tmp_path).streams) == {"truth"}


def test_faults_csv_parameters_are_exact(tmp_path):
    f = Fault("pitot", "bias", 10.0, magnitude=3.14159265358979)
    write_faults(tmp_path, [f])
    assert read_faults(tmp_path)[0].magnitude == 3.14159265358979
    (tmp_path / "faults.csv").write_text("sensor,kind,t_start,t_end,parameters\npitot,bias,1.0,,foo=2\n")
    with pytest.raises(FlightLogError, match="unknown parameter 'foo'"):
        read_faults(tmp_path)


def test_engine_stream_round_trip_and_its_errors(tmp_path):
    """engine.csv (format 1.2): one prop_speed column per engine [rad/s]; rpm written in its place is caught,
    and a file without a speed column is refused."""
    t = np.arange(20) * 0.02
    write_meta(tmp_path, {})
    write_stream(tmp_path, "engine", {"t": t, "prop_speed_1": 250.0 + t, "prop_speed_2": 248.0 - t})
    lg = read_log(tmp_path)
    assert np.allclose(lg.streams["engine"]["prop_speed_2"], 248.0 - t)
    from airtwin.sensors.formats.flightlog import units
    assert units("engine", "prop_speed_2") == "rad/s" == units("engine", "prop_speed")
    (tmp_path / "engine.csv").write_text("t,prop_speed\n0.00,2400\n0.02,2600\n0.04,2610\n")  # rpm
    with pytest.raises(FlightLogError, match="column prop_speed: 2600 is outside .* rad/s"):
        read_log(tmp_path)
    (tmp_path / "engine.csv").write_text("t,rpm\n0.0,250\n0.02,251\n")
    with pytest.raises(FlightLogError, match="no prop_speed column"):
        read_log(tmp_path)

"""The flight-log reader: problems are reported with file, row and column."""
import numpy as np
import pytest

from sensors.flightlog import FlightLogError, read_meta, read_stream, write_meta, write_stream


def test_write_read_round_trip(tmp_path):
    t = np.arange(5) * 0.1
    write_stream(tmp_path, "baro", {"t": t, "p": 101325.0 - t})
    back = read_stream(tmp_path, "baro", required=("t", "p"))
    assert np.allclose(back["t"], t) and np.allclose(back["p"], 101325.0 - t)


@pytest.mark.parametrize("text, expect", [
    ("t,p\n0.0,1.0\n0.1,abc\n", "row 3, column p: not a number"),
    ("t,p\n0.0,1.0\n0.1,2.0\n0.05,3.0\n", "row 4, column t: time does not increase"),
    ("t,p\n0.0,1.0\n0.0,2.0\n", "row 3, column t: time does not increase"),
    ("t,p\n0.0,1.0\n0.1", "row 3: 1 fields, expected 2 (truncated last line?)"),
    ("p,t\n1.0,0.0\n", "row 1: header must start with 't'"),
    ("t,q\n0.0,1.0\n", "missing column(s) p"),
    ("t,p\nnan,1.0\n", "row 2, column t: time is not finite"),
])
def test_reader_errors_name_row_and_column(tmp_path, text, expect):
    (tmp_path / "baro.csv").write_text(text)
    with pytest.raises(FlightLogError) as e:
        read_stream(tmp_path, "baro", required=("t", "p"))
    assert "baro.csv" in str(e.value) and expect in str(e.value)


def test_missing_stream_and_meta(tmp_path):
    with pytest.raises(FlightLogError, match="stream 'imu' not found"):
        read_stream(tmp_path, "imu")
    with pytest.raises(FlightLogError, match="meta.toml: not found"):
        read_meta(tmp_path)


def test_meta_version_check(tmp_path):
    write_meta(tmp_path, {"aircraft": {"name": "x"}})
    assert read_meta(tmp_path)["format_version"] == "1.0"
    (tmp_path / "meta.toml").write_text('format_version = "2.0"\n')
    with pytest.raises(FlightLogError, match="not readable"):
        read_meta(tmp_path)
    with pytest.raises(ValueError, match="NaN"):
        write_meta(tmp_path, {"x": float("nan")})

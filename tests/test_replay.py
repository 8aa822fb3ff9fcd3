"""airtwin replay: a flight log sent as X-Plane DATA packets over loopback, at the requested pace."""
import socket
import threading
import time

import numpy as np
import pytest

from airtwin.replay import parse_address, replay
from airtwin.sensors.formats.flightlog import FlightLogError
from airtwin.sensors.formats.xplane import decode, parse_data
from airtwin.sensors.pitot import calibrated_airspeed, impact_pressure, impact_pressure_from_cas


def test_calibrated_airspeed_is_tas_at_sea_level():
    # ISA sea level: CAS = TAS; CAS then inverts to the same impact pressure
    p0, a0 = 101325.0, 340.294
    for v in (20.0, 60.0, 150.0):
        qc = impact_pressure(p0, v / a0)
        assert calibrated_airspeed(qc) == pytest.approx(v, rel=1e-9)
        assert impact_pressure_from_cas(v) == pytest.approx(qc, rel=1e-12)
    # higher up the same CAS needs more TAS: at 3000 m ISA (p = 70121 Pa, a = 328.6 m/s, density ratio
    # 0.7423) 50 m/s CAS is about CAS / sqrt(sigma) = 58.0 m/s TAS (compressibility adds 0.1 %)
    qc = impact_pressure_from_cas(50.0)
    from airtwin.sensors.pitot import mach_from_qc
    assert mach_from_qc(qc, 70121.0) * 328.58 == pytest.approx(58.0, abs=0.1)


@pytest.fixture(scope="module")
def short_log(paper_20s_log):
    return paper_20s_log


@pytest.mark.parametrize("version", [11, 12])
def test_replay_over_loopback_is_paced_and_faithful(short_log, version):
    folder, flight = short_log
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(2.0)
    port = rx.getsockname()[1]
    got, arrival = [], []

    def listen():
        try:
            while True:
                got.append(rx.recv(4096))
                arrival.append(time.perf_counter())
        except socket.timeout:
            pass

    th = threading.Thread(target=listen)
    th.start()
    t0 = time.perf_counter()
    out = replay(folder, "127.0.0.1", port, version=version, rate=25.0, speed=10.0)
    th.join()
    rx.close()
    assert out["packets"] == len(got) == 501                  # 20 s at 25 Hz, both ends included
    # paced: 20 s of flight at 10x take 2 s, the last packet on time
    assert 1.9 < arrival[-1] - t0 < 4.0          # (a loaded machine only adds to the upper side)
    states = [decode(parse_data(p), version) for p in got]
    t = np.array([s.t for s in states])
    tr = flight.truth
    k = np.round((t - tr["t"][0]) / (tr["t"][1] - tr["t"][0])).astype(int)   # float32 times: the nearest row
    np.testing.assert_allclose(t, tr["t"][k], atol=1e-5)
    np.testing.assert_allclose([s.tas for s in states], tr["tas"][k], rtol=1e-6)
    np.testing.assert_allclose([s.alpha for s in states], tr["alpha"][k], atol=1e-6)
    np.testing.assert_allclose([s.omega for s in states], np.column_stack([tr["p"], tr["q"], tr["r"]])[k], atol=1e-6)
    np.testing.assert_allclose([s.v_ned for s in states], np.column_stack([tr["vn"], tr["ve"], tr["vd"]])[k], atol=1e-4)
    np.testing.assert_allclose([s.lat for s in states], tr["lat"][k], atol=5e-6)   # float32 in the packet
    np.testing.assert_allclose([s.f_body for s in states], np.column_stack([tr["fx"], tr["fy"], tr["fz"]])[k],
                               atol=1e-5)


def test_replay_refuses_a_log_without_truth(tmp_path):
    (tmp_path / "meta.toml").write_text('format_version = "1.3"\n')
    with pytest.raises(FlightLogError, match="no truth.csv"):
        replay(tmp_path, "127.0.0.1", 9, rate=10)


def test_address_parsing():
    assert parse_address("127.0.0.1:49005") == ("127.0.0.1", 49005)
    for bad in ("127.0.0.1", ":5", "h:0", "h:x", "h:70000"):
        with pytest.raises(ValueError):
            parse_address(bad)

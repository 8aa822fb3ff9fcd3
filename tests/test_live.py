"""airtwin live: X-Plane packets over loopback into the online smoother, against the offline run."""
import dataclasses
import json
import math
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from airtwin.live import LiveOptions, LiveRun
from airtwin.replay import replay, truth_states
from airtwin.sensors.formats.flightlog import read_log, read_stream
from airtwin.sensors.formats.xplane import build_data, encode

THROW = tuple(math.radians(x) for x in (25.0, 20.0, 25.0))


@pytest.fixture(scope="module")
def flight_log(paper_20s_log):
    return paper_20s_log


def _start(opts):
    run = LiveRun(opts)
    box, ev = {}, threading.Event()

    def ready(port):
        box["port"] = port
        ev.set()

    th = threading.Thread(target=lambda: box.__setitem__("summary", run.run(ready=ready)))
    th.start()
    assert ev.wait(30)
    return run, box, th


def test_live_run_matches_the_offline_online_run(flight_log, tmp_path):
    from airtwin.estimation import estimate_log

    folder, flight = flight_log
    jsock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    jsock.bind(("127.0.0.1", 0))
    jsock.settimeout(3.0)
    lines = []

    def collect():
        try:
            while True:
                lines.append(jsock.recv(65536))
        except socket.timeout:
            pass

    jt = threading.Thread(target=collect)
    jt.start()
    opts = LiveOptions(port=0, surface_throw=THROW, output=str(tmp_path / "out"), idle_exit=1.0, status=False,
                       json_to=f"127.0.0.1:{jsock.getsockname()[1]}", sensors="paper", seed=3)
    run, box, th = _start(opts)
    replay(folder, "127.0.0.1", box["port"], surface_throw=THROW, speed=4.0)
    th.join()
    jt.join()
    s = box["summary"]
    assert s["packets"] == 1001 and not s["rejected"] and s["lost_packets"] == 0
    out = tmp_path / "out"
    live_est = read_stream(out, "estimate")
    _, off, _, _ = estimate_log(out / "log", config=out / "estimator.toml", monitor=True)
    # no keyframe dropped: every keyframe of the offline grid, each solved once
    assert s["keyframes"] == len(off.columns["t"]) == len(live_est["t"])
    np.testing.assert_array_equal(live_est["t"], off.columns["t"])
    for c in ("tas", "alpha", "beta", "wn", "we", "wd"):
        np.testing.assert_allclose(live_est[c], off.columns[c], atol=1e-6, err_msg=c)
    # and the estimate is right: the paper's sensors' noise and biases on X-Plane's truth
    truth = np.interp(live_est["t"], flight.truth["t"], flight.truth["tas"])
    late = live_est["t"] > 5.0
    assert np.sqrt(np.mean((live_est["tas"][late] - truth[late]) ** 2)) < 0.5
    # one JSON line per keyframe, with the estimate's numbers: all but the last few (their data end with the
    # stream: the GPS delay, 0.25 s, and half a keyframe) while the stream ran, those at its end
    recs = [json.loads(x) for x in lines]
    assert len(recs) == s["keyframes"] and s["keyframes_emitted_live"] >= s["keyframes"] - 6
    assert recs[-1]["latency_ms"] is None and recs[0]["latency_ms"] > 0
    k = 100
    assert recs[k]["t"] == pytest.approx(live_est["t"][k], abs=1e-4)
    assert recs[k]["tas"] == pytest.approx(live_est["tas"][k], abs=1e-4)
    assert recs[k]["health"] == {}          # the fault monitor settles for its first 30 s: no test yet
    assert json.loads((out / "live.json").read_text())["latency_ms"]["p50"] > 0


def test_bad_lost_and_stopped_packets_are_counted_and_survived(flight_log, tmp_path):
    folder, flight = flight_log
    states = truth_states(read_log(folder, streams=("truth",)).stream("truth"), 50.0, THROW)[:400]
    run, box, th = _start(LiveOptions(port=0, surface_throw=THROW, output=str(tmp_path / "out"), idle_exit=0.7,
                                      status=False, json_to=None))
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    addr = ("127.0.0.1", box["port"])
    good = [build_data(encode(s, 12)) for s in states]
    for k, pkt in enumerate(good):
        if 200 <= k < 210:          # lost on the way
            continue
        tx.sendto(pkt, addr)
        if k == 50:
            tx.sendto(b"DATA*" + bytes(20), addr)                 # short
            tx.sendto(pkt[:-7], addr)                             # truncated record
            tx.sendto(b"RREF," + bytes(8), addr)                  # another kind of packet
            tx.sendto(b"DATA*" + bytes(36) * 200, addr)           # more bytes than a DATA packet can hold
            tx.sendto(good[10], addr)                             # an old packet again: time going backwards
            tx.sendto(build_data({999: (1.0,), **{1: (None, None, states[k].t + 0.001)}}), addr)  # only unknown rows
        time.sleep(0.002)
    # then the sender stops: idle_exit ends the run with the outputs written
    th.join(timeout=60)
    s = box["summary"]
    assert s["rejected"]["short"] == 1 and s["rejected"]["truncated"] == 1 and s["rejected"]["not DATA"] == 1
    assert s["rejected"]["oversized"] == 1 and s["rejected"]["time not increasing"] == 1
    assert s["unknown_rows"] == 1 and s["lost_packets"] == 10
    out = tmp_path / "out"
    assert (out / "estimate.csv").exists() and (out / "log" / "imu.csv").exists()
    est = read_stream(out, "estimate")
    assert est["t"][-1] == pytest.approx(states[399].t, abs=0.11)
    assert np.all(np.isfinite(est["tas"]))


def test_ctrl_c_ends_cleanly_with_the_outputs_written(flight_log, tmp_path):
    folder, _ = flight_log
    port = _free_port()
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1]))
    proc = subprocess.Popen([sys.executable, "-m", "airtwin.cli", "live", "--xplane", "--port", str(port),
                             "--json", "none", "-q", "-o", str(out)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(4.0)  # the process starts (imports gtsam)
    replay(folder, "127.0.0.1", port, speed=4.0, duration=8.0)
    time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert "(interrupted)" in err and "Traceback" not in err
    summary = json.loads((out / "live.json").read_text())
    assert summary["interrupted"] and summary["keyframes"] >= 70   # 8 s sent, at 10 keyframes a second
    assert (out / "estimate.csv").exists() and (out / "log" / "meta.toml").exists()


def _free_port():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    p = s.getsockname()[1]
    s.close()
    return p


def test_live_estimator_equals_the_offline_pass_across_an_imu_gap(flight_log):
    """graph.streaming fed sample by sample (realistic sensors: GPS delay, lags) against Estimator.run on the
    same data, with 0.3 s of IMU missing (grid times that snap to one sample make one keyframe)."""
    from airtwin.dynamics.aircraft import load_aircraft
    from airtwin.graph.config import EstimatorConfig
    from airtwin.graph.estimator import Estimator
    from airtwin.graph.streaming import StreamingEstimator
    from airtwin.sensors.formats.flightlog import FlightLog
    from airtwin.sensors.suite import load_suite, measure_flight

    _, flight = flight_log
    data = measure_flight(flight, load_suite("realistic"), [], seed=1)
    streams = {k: dict(v) for k, v in data.streams.items() if k not in ("tat",)}
    imu = streams["imu"]
    keep = (imu["t"] < 12.0) | (imu["t"] > 12.3)
    streams["imu"] = {k: v[keep] for k, v in imu.items()}
    meta = {"origin": {"lat_deg": math.degrees(flight.frame.lat0), "lon_deg": math.degrees(flight.frame.lon0),
                       "alt": flight.frame.alt0, "date": "2026-06-01T00:00:00Z"},
            "sensors": {"config": dataclasses.asdict(data.suite),
                        "lever_arms": {k: getattr(data.suite, k).lever_arm for k in ("imu", "gps", "pitot", "vanes")}}}
    ac = load_aircraft("navion-nelson")
    off = Estimator(FlightLog(Path("off"), meta, streams, [], {}), ac, EstimatorConfig()).run()
    live = StreamingEstimator(meta, ac, {k: list(v) for k, v in streams.items()}, EstimatorConfig())
    events = sorted(((float(t), n, k) for n, s in streams.items() for k, t in enumerate(s["t"])))
    cols = {n: np.column_stack(list(s.values())) for n, s in streams.items()}
    last = -1.0
    for t, n, k in events:
        live.push(n, cols[n][k])
        if t - last >= 0.05:
            live.poll()
            last = t
    est, error = live.close()
    assert error is None
    assert len(est.columns["t"]) == len(off.columns["t"]) < 201      # the gap's grid times merged
    np.testing.assert_array_equal(est.columns["t"], off.columns["t"])
    for c in ("tas", "alpha", "beta", "wn", "we", "wd", "tas_sigma"):
        np.testing.assert_allclose(est.columns[c], off.columns[c], atol=1e-7, err_msg=c)


@pytest.fixture(scope="module")
def turning_states():
    """X-Plane states of the paper's flight from 15 to 35 s (its 45 deg turn starts at 20 s), at 50 Hz."""
    import dataclasses as dc

    from airtwin.dynamics.scenario import load_scenario
    from airtwin.dynamics.simulate import simulate
    sc = load_scenario("paper-200s")
    sc = dc.replace(sc, duration=35.0, plan=tuple(s for s in sc.plan if s.t <= 35.0))
    tr = simulate(sc).truth
    return [s for s in truth_states(tr, 50.0, THROW) if s.t >= 15.0]


@pytest.mark.parametrize("declared,sent", [(0, 11), (12, 11)])
def test_the_version_is_told_or_checked_from_the_data(turning_states, tmp_path, declared, sent):
    run = LiveRun(LiveOptions(port=0, xplane_version=declared, surface_throw=THROW, output=str(tmp_path / "o"),
                              status=False, json_to=None, monitor=False))
    for s in turning_states:
        run.handle(build_data(encode(s, sent)), time.time())
    summary = run.finish(1.0, False)
    assert summary["xplane_version_from_data"] == 11
    if declared == 0:   # auto: held until the turn told, then every packet used with the right layout
        assert summary["xplane_version"] == 11 and not summary["notes"]
        est = read_stream(tmp_path / "o", "estimate")
        assert est["t"][0] == pytest.approx(15.0, abs=0.05)
        g = read_stream(tmp_path / "o" / "log", "imu")["gx"]
        assert np.max(np.abs(g)) < 1.0        # rad/s: read as X-Plane 11's, not 57 times too large
    else:               # declared 12 and sent 11: used as declared, and said so
        assert summary["xplane_version"] == 12
        assert any("look like X-Plane 11" in n for n in summary["notes"])


def _feed(run, states, version=12, every=None):
    for k, s in enumerate(states):
        run.handle(build_data(encode(s, version)), time.time())
        if every is not None:
            every(k)


def test_time_jumps_and_impossible_values_are_refused_not_fatal(flight_log, tmp_path):
    folder, _ = flight_log
    states = truth_states(read_log(folder, streams=("truth",)).stream("truth"), 50.0, THROW)
    run = LiveRun(LiveOptions(port=0, surface_throw=THROW, output=str(tmp_path / "o"), status=False, json_to=None,
                              monitor=False))
    _feed(run, states[:300])
    bad = [dataclasses.replace(states[300], t=states[300].t + 1e6),            # one packet far ahead
           dataclasses.replace(states[300], alt=60000.0),                       # above the atmosphere model
           dataclasses.replace(states[300], lat=95.0),
           dataclasses.replace(states[300], tas=float("nan")),
           dataclasses.replace(states[300], f_body=(1e30, 0.0, 0.0))]
    _feed(run, bad)
    _feed(run, states[300:600])
    c = run.counters.rejected
    assert c["time jump"] == 1 and c["implausible value (row 20)"] == 2
    assert c["implausible value (row 3)"] == 1 and c["implausible value (row 4)"] == 1
    # a new timeline (X-Plane reloaded its flight): refused, then after 50 packets the run ends, with outputs
    _feed(run, [dataclasses.replace(s, t=s.t - 11.0) for s in states[600:660]])
    assert run.stop and any("a new flight" in n for n in run.notes)
    summary = run.finish(1.0, False)
    est = read_stream(tmp_path / "o", "estimate")
    assert summary["keyframes"] == len(est["t"]) and est["t"][-1] == pytest.approx(states[599].t, abs=0.15)
    assert np.all(np.isfinite(est["tas"]))


def test_a_gps_outage_at_the_start_and_lost_packets_with_a_delayed_gps(flight_log, tmp_path):
    """The estimator waits for the first fix; across 1 s of lost packets no fix gets another's time (paper
    preset: the fix is reported one sample, 0.25 s, after it was measured)."""
    folder, flight = flight_log
    states = truth_states(read_log(folder, streams=("truth",)).stream("truth"), 50.0, THROW)
    run = LiveRun(LiveOptions(port=0, surface_throw=THROW, output=str(tmp_path / "o"), status=False, json_to=None,
                              monitor=False, sensors="paper", faults=("gps:outage@0-3",)))
    _feed(run, [s for s in states if not 10.0 < s.t < 11.0])
    run.finish(1.0, False)
    gps = read_stream(tmp_path / "o" / "log", "gps")
    assert gps["t"][0] > 3.0
    t_valid = gps["t"] - 0.25
    tr = flight.truth
    north = (gps["lat"] - tr["lat"][0]) * 111_000.0
    north_true = np.interp(t_valid, tr["t"], (tr["lat"] - tr["lat"][0]) * 111_000.0)
    assert np.max(np.abs(north - north_true)) < 12.0           # the paper's GPS noise, not a 40 m stale fix
    # the estimator started once the fix came (its first keyframes reach back to the first IMU sample, as
    # offline), and the live run is the offline one on the same folder
    from airtwin.estimation import estimate_log
    est = read_stream(tmp_path / "o", "estimate")
    _, off, _, _ = estimate_log(tmp_path / "o" / "log", config=tmp_path / "o" / "estimator.toml")
    np.testing.assert_array_equal(est["t"], off.columns["t"])
    np.testing.assert_allclose(est["tas"], off.columns["tas"], atol=1e-6)

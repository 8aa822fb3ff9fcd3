"""The validation's pieces: the windows a log is held out in, the samples without a window, and the log
cut for a replay (its air data gone over a window, every instance's; the log up to a time)."""
from pathlib import Path

import numpy as np
import pytest

from airtwin.identification import Samples, without_window
from airtwin.sensors.formats.flightlog import FlightLog
from airtwin.twin_validation import holdout_windows, until, without_air_data


def _log(span: float) -> FlightLog:
    t = np.arange(0.0, span + 1e-9, 0.1)
    streams = {"imu": {"t": t, "ax": np.zeros(len(t))},
               "pitot": {"t": t, "qc": np.ones(len(t))},
               "pitot_2": {"t": t[::2], "qc": np.ones(len(t[::2]))},
               "vanes": {"t": t, "alpha": np.zeros(len(t)), "beta": np.zeros(len(t))},
               "gps": {"t": t[::10], "vn": np.zeros(len(t[::10]))}}
    return FlightLog(Path("f"), {}, streams, [], {})


def test_the_windows_spread_from_a_minute_in_to_the_end_each_its_share_long():
    assert holdout_windows(_log(600.0), 0.3) == [(60.0, 240.0), (240.0, 420.0), (420.0, 600.0)]
    w = holdout_windows(_log(120.0), 0.3)   # 36 s each, overlapping where they do not fit side by side
    assert [a for a, _ in w] == pytest.approx([60.0, 72.0, 84.0]) and all(b - a == pytest.approx(36.0) for a, b in w)
    # no room for a minute's learning before the first: just the last 30 %, as with one window
    assert holdout_windows(_log(70.0), 0.3) == [pytest.approx((49.0, 70.0))]
    assert holdout_windows(_log(600.0), 0.3, count=1) == [pytest.approx((420.0, 600.0))]


def test_the_samples_without_a_window_lose_its_rows_and_start_a_segment_after_it():
    n = 100
    t = np.arange(n) * 1.0

    def s(draws=()):
        return Samples(t, np.full(n, 50.0), t * 0.001, np.zeros(n), np.ones(n), np.ones((n, 3)), np.zeros((n, 3)),
                       np.zeros((n, 3)), np.ones((n, 1)), np.zeros(n, dtype=int), draws=list(draws))
    out = without_window(s([s()]), 30.0, 49.5)
    assert len(out.t) == n - 20 and not np.any((out.t >= 30.0) & (out.t <= 49.5))
    assert out.alpha == pytest.approx(out.t * 0.001)          # each row kept whole
    before, after = out.segment[out.t < 30.0], out.segment[out.t > 49.5]
    assert len(set(before)) == 1 and len(set(after)) == 1 and before[0] != after[0]
    assert len(out.draws) == 1 and np.array_equal(out.draws[0].t, out.t)
    assert np.array_equal(out.draws[0].segment, out.segment)


def test_a_replayed_loss_cuts_every_air_data_instance_over_its_window_only():
    lg = _log(60.0)
    cut = without_air_data(lg, 10.0, 20.0)
    for name in ("pitot", "pitot_2", "vanes"):
        tc = cut.streams[name]["t"]
        assert not np.any((tc >= 10.0) & (tc < 20.0)) and np.any(tc < 10.0) and np.any(tc >= 20.0), name
        assert all(len(v) == len(tc) for v in cut.streams[name].values())
    assert cut.streams["gps"] is lg.streams["gps"] and cut.streams["imu"] is lg.streams["imu"]
    assert len(lg.streams["pitot"]["t"]) == 601     # the log itself unchanged
    assert np.all(without_air_data(lg, 10.0).streams["vanes"]["t"] < 10.0)   # to the end by default
    short = until(lg, 15.0)
    assert all(np.max(st["t"]) <= 15.0 and len(st["t"]) == len(next(iter(st.values()))) for st in short.streams.values())
    assert len(lg.streams["imu"]["t"]) == 601 and until(lg, float("inf")) is lg


def test_the_replays_pool_by_duration():
    """RMSEs pool as the rms of theirs weighted by duration, shares inside 2 sigma as the weighted mean;
    the largest TAS error is the largest of all."""
    from airtwin.twin_validation import TwinValidation, pooled, pooled_line
    a = TwinValidation("f", 60.0, 100.0, 1.0, 2.0, 0.1, 0.2, 1.0, 0.9, 0.8, 2.0, (1.0, 1.0, 1.0))
    b = TwinValidation("f", 240.0, 300.0, 3.0, 5.0, 0.1, 0.2, 0.6, 0.9, 0.8, 2.0, (1.0, 1.0, 1.0))
    p = pooled([a, b])
    assert p["tas_rmse"] == pytest.approx(np.sqrt(7.0)) and p["alpha_rmse_deg"] == pytest.approx(0.1)
    assert p["tas_in_2sigma"] == pytest.approx(0.7) and p["tas_max"] == 5.0 and p["duration_s"] == 400.0
    assert p["frozen_wind_tas_rmse"] == pytest.approx(2.0)
    assert "2 replays pooled" in pooled_line([a, b]) and "2.65 m/s" in pooled_line([a, b])

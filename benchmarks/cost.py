"""The online smoother's cost as the lag and the keyframe rate grow, and what they buy.

    python benchmarks/cost.py [--duration S] [--lags 2,5,10,20] [--rates 5,10,20]

Flight: the benchmarks' survey-20min cut to --duration (benchmarks/_flights.py), healthy sensors, the
estimator alone (no fault monitor: benchmarks/monitor.py measures its share). Each row is one online run
at 100 Hz IMU: the lag varied at 10 Hz keyframes, then the keyframe rate varied at a 5 s lag. Columns:
real-time factor (flight seconds per wall second, reading the log included), latency per keyframe update
(p50, p99), keyframes in the window, and the TAS / alpha / beta RMSE from 60 s, so the cost is read
against the accuracy. Run it alone: other jobs on the cores slow the timings.
"""
import argparse
import tempfile
import time

from _flights import describe, survey
from _machine import machine

from airtwin.graph.config import EstimatorConfig
from airtwin.graph.estimator import Estimator
from airtwin.metrics import estimate_metrics
from airtwin.sensors.formats.flightlog import read_log, write_flight

T_FROM = 60.0


def floats(text):
    return [float(x) for x in text.split(",") if x.strip()]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=240.0)
    ap.add_argument("--lags", type=floats, default=floats("2,5,10,20"), help="fixed-lag windows [s]")
    ap.add_argument("--rates", type=floats, default=floats("5,10,20"), help="keyframe rates [Hz]")
    ap.add_argument("--twin-seed", type=int, default=7)
    args = ap.parse_args()
    if args.duration <= T_FROM + 30:
        ap.error(f"--duration must exceed {T_FROM + 30:.0f} s (the figures start at {T_FROM:.0f} s)")
    print(f"machine: {machine()}")
    sc, flight, data, twin = survey(args.duration, args.twin_seed)
    print(f"\n{describe(sc, args.twin_seed)}\n")
    runs = [(lag, 10.0) for lag in args.lags] + [(5.0, rate) for rate in args.rates if rate != 10.0 or 5.0 not in args.lags]
    print("| lag [s] | keyframes [Hz] | keyframes in the window | real-time factor | latency p50 [ms] | p99 [ms] | "
          "TAS RMSE [m/s] | alpha [deg] | beta [deg] | numerical failures |\n|---|---|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as d:
        write_flight(d, flight, data)
        for lag, rate in runs:
            cfg = EstimatorConfig(lag=lag, keyframe_rate=rate)
            t0 = time.perf_counter()
            est = Estimator(read_log(d), twin, cfg).run()
            wall = time.perf_counter() - t0
            c = est.columns
            m = estimate_metrics(c, flight.truth, t_from=T_FROM)
            span = float(c["t"][-1] - c["t"][0])
            print(f"| {lag:g} | {rate:g} | {lag * rate:.0f} | {span / wall:.1f}x | {est.info['latency_p50_ms']:.1f} | "
                  f"{est.info['latency_p99_ms']:.1f} | {m['tas_rmse']:.3f} | {m['alpha_rmse_deg']:.3f} | "
                  f"{m['beta_rmse_deg']:.3f} | {est.info['numerical_failures']} |", flush=True)


if __name__ == "__main__":
    main()

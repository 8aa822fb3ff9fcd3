"""The fault monitor on a healthy flight: its whitening fit, its margins, and its cost online.

    python benchmarks/monitor.py [--duration S] [--twin-seed N] [--turbulence light|moderate|severe]

Flight: survey-20min (turns, climbs and descents, 8 m/s wind veering with height), realistic sensors, no
fault; the twin is navion-nelson with its coefficients 10-20 % off (seed 7) and its mass 3 % off, as in
benchmarks/estimator.py. Prints:

1. the AR(1) fit of each sensor's normalised innovation r = nu / sqrt(S) per channel (the twin's, and
   `:kinematic`) (phi: lag-1 autocorrelation, s: the scale that makes z = (r - phi r_prev) / (s sqrt(1 -
   phi^2)) unit-variance), beside the shipped floors in graph.config.MonitorConfig (the channels learn
   their own on the flight: docs/monitor.md);
2. per sensor, channel and test, the largest statistic over the flight as a fraction of its threshold,
   with the defaults, once armed (below 1: no alarm; the margin a longer or rougher flight has);
3. the cost: the online estimator with and without the monitor (real-time factor, latency p50 / p99).

The detection figures are the campaigns' (campaigns/*.toml, `airtwin campaign`). Run it alone: other jobs
on the cores slow the timings.
"""
import argparse
import dataclasses
import tempfile
import time

import numpy as np
from _machine import machine

from airtwin.dynamics.scenario import load_scenario
from airtwin.dynamics.simulate import simulate
from airtwin.graph.config import EstimatorConfig, MonitorConfig
from airtwin.graph.estimator import Estimator
from airtwin.graph.monitor import Monitor, sensor_kind
from airtwin.sensors.formats.flightlog import read_log, write_flight
from airtwin.sensors.suite import load_suite, measure_flight


def fit_ar1(r: np.ndarray) -> tuple[float, float]:
    """(phi, s) of an AR(1) model of r: phi = lag-1 autocorrelation, s = std of r."""
    r = r - r.mean()
    phi = float(np.dot(r[1:], r[:-1]) / np.dot(r, r))
    return phi, float(r.std())


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=1200.0)
    ap.add_argument("--twin-seed", type=int, default=7)
    ap.add_argument("--turbulence", default=None, help="override the scenario's (moderate)")
    args = ap.parse_args()
    print(f"machine: {machine()}")
    sc = load_scenario("survey-20min")
    sc = dataclasses.replace(sc, duration=args.duration, plan=tuple(s for s in sc.plan if s.t <= args.duration))
    if args.turbulence:
        sc = dataclasses.replace(sc, turbulence=dataclasses.replace(sc.turbulence, intensity=args.turbulence))
    flight = simulate(sc)
    data = measure_flight(flight, load_suite("realistic"), [], seed=sc.seed)
    twin = flight.aircraft.perturbed(args.twin_seed)
    cfg = EstimatorConfig()
    mcfg = MonitorConfig()
    print(f"\nflight: {sc.name}, {args.duration:.0f} s, turbulence {sc.turbulence.intensity}, no fault; twin: "
          f"coefficients 10-20 % off (seed {args.twin_seed}), mass 3 % off\n")
    with tempfile.TemporaryDirectory() as d:
        write_flight(d, flight, data)
        timing = {}
        for label, with_monitor in (("estimator alone", False), ("estimator + monitor", True)):
            t0 = time.perf_counter()
            mon = Monitor(mcfg, cfg.keyframe_rate, record_innovations=True) if with_monitor else None
            est = Estimator(read_log(d), twin, cfg, monitor=mon).run()
            wall = time.perf_counter() - t0
            span = float(est.columns["t"][-1] - est.columns["t"][0])
            timing[label] = (span, wall, est.info["latency_p50_ms"], est.info["latency_p99_ms"])
    by_sensor: dict[str, list] = {}  # "pitot_1" (the twin's channel), "pitot_1:kinematic", ...
    for t, s, nu, S in mon.innovations:
        by_sensor.setdefault(s, []).append((t, nu, S))

    print(f"1. whitening: AR(1) fit of r = nu / sqrt(S) after the {mcfg.settle_time:.0f} s settle time")
    print("| sensor | keyframes | phi (fit) | s (fit) | phi (default) | s (default) |\n|---|---|---|---|---|---|")
    for s, rows in sorted(by_sensor.items()):
        a = np.array(rows)
        phi, scale = fit_ar1(a[:, 1] / np.sqrt(a[:, 2]))
        k = sensor_kind(s.split(":")[0])
        print(f"| {s} | {len(a)} | {phi:.3f} | {scale:.3f} | {mcfg.whiten_phi.get(k, 0.0):.2f} | "
              f"{mcfg.whiten_scale.get(k, 1.0):.2f} |")

    print("\n2. margins with the defaults: each sensor's largest statistic / threshold over the flight, per "
          f"channel and test, once armed (false alarms raised: {sum(1 for e in mon.events if e.event == 'failed')}; "
          f"twin degraded: {sum(1 for e in mon.events if e.sensor == 'twin' and e.event == 'degraded')})")
    worst: dict[str, dict[str, float]] = {}
    for t, sensor, test, value, thr, state in mon.health:
        if state != "not armed" and sensor != "twin" and thr > 0:
            w = worst.setdefault(sensor, {})
            w[test] = max(w.get(test, 0.0), value / thr)
    names = sorted({n for w in worst.values() for n in w})
    print("| sensor | " + " | ".join(names) + " |\n|---|" + "---|" * len(names))
    for s_, w in sorted(worst.items()):
        print(f"| {s_} | " + " | ".join(f"{w[n]:.2f}" if n in w else "-" for n in names) + " |")

    print("\n3. cost online (10 Hz keyframes, 100 Hz IMU, 5 s lag; wall includes reading the log)")
    print("| run | flight [s] | wall [s] | real-time factor | latency p50 [ms] | p99 [ms] |\n|---|---|---|---|---|---|")
    for label, (span, wall, p50, p99) in timing.items():
        print(f"| {label} | {span:.0f} | {wall:.1f} | {span / wall:.1f}x | {p50:.1f} | {p99:.1f} |")


if __name__ == "__main__":
    main()

"""Memory of a one-hour online run: the resident set of the process while the estimator (with the fault
monitor) runs through cruise-1h, its keyframes pushed one at a time and sampled as it goes.

    python benchmarks/memory.py [--scenario cruise-1h] [--duration S]

Prints RSS [MB] at 10 % steps of the flight and its growth from 10 % to the end (the fixed-lag window,
the monitor's bank and the outputs' rows are all that should grow; the target: < 50 MB over an hour).
"""
import argparse
import dataclasses
import tempfile
import time

from _machine import machine

from airtwin.dynamics.scenario import load_scenario
from airtwin.dynamics.simulate import simulate
from airtwin.graph.config import EstimatorConfig, MonitorConfig
from airtwin.graph.estimator import Estimator
from airtwin.graph.monitor import Monitor
from airtwin.sensors.formats.flightlog import read_log, write_flight
from airtwin.sensors.suite import load_suite, measure_flight


def rss_mb() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenario", default="cruise-1h")
    ap.add_argument("--duration", type=float, default=None)
    args = ap.parse_args()
    print(f"machine: {machine()}")
    sc = load_scenario(args.scenario)
    if args.duration:
        sc = dataclasses.replace(sc, duration=args.duration, plan=tuple(s for s in sc.plan if s.t <= args.duration))
    flight = simulate(sc)
    data = measure_flight(flight, load_suite("realistic"), [], seed=sc.seed)
    with tempfile.TemporaryDirectory() as d:
        write_flight(d, flight, data)
        log = read_log(d)
    del flight, data
    cfg = EstimatorConfig()
    est = Estimator(log, log_aircraft(log), cfg, monitor=Monitor(MonitorConfig(), cfg.keyframe_rate))
    kfs = est.keyframes()
    samples = []
    n = len(kfs)
    every = max(1, n // 100)

    t0 = time.perf_counter()
    for kf in kfs:
        for k in est.push([kf]):
            if k % every == 0:
                samples.append((k / n, kfs[min(k, n - 1)].t, rss_mb()))
    samples.append((1.0, kfs[-1].t, rss_mb()))
    out = est.close()
    wall = time.perf_counter() - t0
    span = float(out.columns["t"][-1] - out.columns["t"][0])
    print(f"\n{sc.name}: {span:.0f} s online with the monitor in {wall:.0f} s ({span / wall:.1f}x real time)\n")
    print("| flight done | t [s] | RSS [MB] |\n|---|---|---|")
    shown = []
    for frac in [i / 10 for i in range(1, 11)]:
        s = min(samples, key=lambda x: abs(x[0] - frac))
        shown.append(s)
        print(f"| {frac * 100:.0f} % | {s[1]:.0f} | {s[2]:.1f} |")
    growth = shown[-1][2] - shown[0][2]
    print(f"\ngrowth from 10 % to the end: {growth:.1f} MB (target: < 50 MB over an hour): "
          f"{'pass' if growth < 50 else 'FAIL'}")


def log_aircraft(log):
    from airtwin.dynamics.aircraft import load_aircraft
    return load_aircraft(log.meta.get("aircraft", {}).get("name", "navion-nelson")).perturbed(7)


if __name__ == "__main__":
    main()

"""The estimator against truth (issue 4): accuracy, the air-data outage with and without the twin,
calibration, speed.

    python benchmarks/estimator.py [--duration S] [--twin-seed N] [--skip-batch]

Flight: survey-20min (turns and climbs, moderate turbulence, 8 m/s wind veering with height), realistic
sensors; the estimator's twin is navion-nelson with every aerodynamic coefficient off by a seeded random
10-20 % and the mass by 3 % (Aircraft.perturbed). Prints one table per acceptance item.
"""
import argparse
import dataclasses
import tempfile
import time

import numpy as np
from _machine import machine

from airtwin.metrics import estimate_metrics
from dynamics.scenario import load_scenario
from dynamics.simulate import simulate
from graph.smoother import Estimator, EstimatorConfig
from sensors.flightlog import read_log, write_flight
from sensors.suite import load_suite, measure_flight


def cut(log, streams, t_cut):
    for s in streams:
        cols = log.streams[s]
        keep = cols["t"] < t_cut
        log.streams[s] = {k: v[keep] for k, v in cols.items()}


def run(folder, twin, cfg, outage=None):
    lg = read_log(folder)
    if outage is not None:
        cut(lg, ("pitot", "vanes"), outage)
    t0 = time.perf_counter()
    est = Estimator(lg, twin, cfg).run()
    return lg, est, time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=1200.0)
    ap.add_argument("--twin-seed", type=int, default=7)
    ap.add_argument("--skip-batch", action="store_true")
    args = ap.parse_args()
    print(f"machine: {machine()}")
    sc = load_scenario("survey-20min")
    sc = dataclasses.replace(sc, duration=args.duration, plan=tuple(s for s in sc.plan if s.t <= args.duration))
    flight = simulate(sc)
    data = measure_flight(flight, load_suite("realistic"), [], seed=sc.seed)
    twin = flight.aircraft.perturbed(args.twin_seed)
    with tempfile.TemporaryDirectory() as d:
        write_flight(d, flight, data)
        truth = flight.truth
        print(f"\nflight: {sc.name}, {args.duration:.0f} s, turbulence {sc.turbulence.intensity}, wind table "
              f"{sc.wind.table_speed} m/s; twin: coefficients 10-20 % off (seed {args.twin_seed}), mass 3 % off\n")
        lg, est, wall = run(d, twin, EstimatorConfig())
        m = estimate_metrics(est.columns, truth, t_from=60.0)
        span = est.columns["t"][-1] - est.columns["t"][0]
        print("1. air data healthy, online (from 60 s)")
        print("| quantity | RMSE | target |\n|---|---|---|")
        for label, key, unit, target in (("TAS", "tas_rmse", "m/s", 0.3), ("alpha", "alpha_rmse_deg", "deg", 0.3),
                                         ("beta", "beta_rmse_deg", "deg", 0.3), ("wind north", "wn_rmse", "m/s", 0.5),
                                         ("wind east", "we_rmse", "m/s", 0.5), ("wind down", "wd_rmse", "m/s", 0.5),
                                         ("roll", "roll_rmse_deg", "deg", 0.5), ("pitch", "pitch_rmse_deg", "deg", 0.5),
                                         ("yaw", "yaw_rmse_deg", "deg", 0.5), ("v north", "vn_rmse", "m/s", 0.1),
                                         ("v east", "ve_rmse", "m/s", 0.1), ("v down", "vd_rmse", "m/s", 0.1),
                                         ("altitude", "alt_rmse", "m", None)):
            v = m[key]
            ok = "" if target is None else ("pass" if v <= target else "FAIL")
            print(f"| {label} | {v:.3f} {unit} | {'' if target is None else f'<= {target} {unit}'} {ok} |")
        print("\n3. calibration: truth inside the 2-sigma band (target >= 90 %)")
        print("| quantity | inside 2 sigma |\n|---|---|")
        for c in ("tas", "alpha", "beta", "wn", "we", "wd"):
            print(f"| {c} | {m[f'{c}_inside_2sigma'] * 100:.1f} % |")
        print("\n4. speed, online (10 Hz keyframes, 100 Hz IMU, 5 s lag, all factors)")
        print("| flight [s] | wall [s] | real-time factor | latency p50 [ms] | p99 [ms] | target |\n|---|---|---|---|---|---|")
        rt = span / wall
        print(f"| {span:.0f} | {wall:.1f} | {rt:.1f}x | {est.info['latency_p50_ms']:.1f} | "
              f"{est.info['latency_p99_ms']:.1f} | >= 10x: {'pass' if rt >= 10 else 'FAIL'} |")
        print(f"numerical failures: {est.info['numerical_failures']}, restarts: {est.info['restarts']}")
        print("\n2. all air data (Pitot and vanes) lost from t = 60 s: RMSE over the outage")
        print("| run | TAS [m/s] | alpha [deg] | beta [deg] | wind n/e/d [m/s] | target |\n|---|---|---|---|---|---|")
        for label, cfg in (("airtwin (twin + kinematics)", EstimatorConfig()),
                           ("--no-twin (kinematics only)", EstimatorConfig(use_twin=False))):
            _, e2, _ = run(d, twin, cfg, outage=60.0)
            m2 = estimate_metrics(e2.columns, truth, t_from=60.0)
            print(f"| {label} | {m2['tas_rmse']:.3f} | {m2['alpha_rmse_deg']:.3f} | {m2['beta_rmse_deg']:.3f} | "
                  f"{m2['wn_rmse']:.2f}/{m2['we_rmse']:.2f}/{m2['wd_rmse']:.2f} | TAS <= 1.0, alpha, beta <= 0.5 |")
        if not args.skip_batch:
            _, eb, wb = run(d, twin, EstimatorConfig(mode="batch"))
            mb = estimate_metrics(eb.columns, truth, t_from=60.0)
            print("\n4b. offline (batch) over the flight")
            print("| wall [s] | of which online pass [s] | TAS RMSE [m/s] | target |\n|---|---|---|---|")
            print(f"| {wb:.1f} | {eb.info['online_seconds']:.1f} | {mb['tas_rmse']:.3f} | <= 60 s: "
                  f"{'pass' if wb <= 60 else 'FAIL'} |")


if __name__ == "__main__":
    main()

"""The estimator against truth: accuracy, the air-data outage with and without the twin,
calibration, speed online and offline.

    python benchmarks/estimator.py [--duration S] [--twin-seed N] [--skip-batch]

Flight: survey-20min (turns and climbs, moderate turbulence, 8 m/s wind veering with height), realistic
sensors; the estimator's twin is navion-nelson with every aerodynamic coefficient off by a seeded random
10-20 % and the mass by 3 % (Aircraft.perturbed). Prints one table per question, each with its target. Timings are wall
clock on this machine (printed first); run it alone, other jobs on the cores slow it.
"""
import argparse
import tempfile
import time

import numpy as np
from _flights import describe, survey
from _machine import machine

from airtwin.graph.config import EstimatorConfig
from airtwin.graph.estimator import Estimator
from airtwin.metrics import estimate_errors, estimate_metrics
from airtwin.sensors.formats.flightlog import read_log, write_flight

T_FROM = 60.0  # convergence allowance before the figures [s]

# the paper's navigation filter on its flight profile (section V): errors in the climb, and before convergence
PAPER = {"horizontal velocity in the climb": (0.15, "m/s"), "vertical velocity in the climb": (1.0, "m/s"),
         "pitch": (1.0, "deg (1 to 2)"), "altitude before convergence": (100.0, "m")}


def cut(log, streams, t_cut):
    for s in streams:
        cols = log.streams[s]
        keep = cols["t"] < t_cut
        log.streams[s] = {k: v[keep] for k, v in cols.items()}


def run(folder, twin, cfg, outage=None):
    """(log, estimate, wall seconds of read + estimate)."""
    t0 = time.perf_counter()
    lg = read_log(folder)
    if outage is not None:
        cut(lg, ("pitot", "vanes"), outage)
    est = Estimator(lg, twin, cfg).run()
    return lg, est, time.perf_counter() - t0


def fmt(v, target=None, unit=""):
    if target is None:
        return f"{v:.3f} {unit}"
    return f"{v:.3f} {unit} | <= {target} {unit} {'pass' if v <= target else 'FAIL'}"


def navigation_vs_paper(est, truth):
    """Our errors on the paper filter's figures: velocity in the climbs and descents (altitude changing by
    more than 0.8 m/s over 10 s; the plan climbs at 1.2 to 2.5 m/s, turbulence alone moves vd by 0.5), pitch, altitude."""
    err = estimate_errors(est.columns, truth)
    t = est.columns["t"]
    tt = truth["t"]
    rate = (np.interp(t + 5.0, tt, truth["alt"]) - np.interp(t - 5.0, tt, truth["alt"])) / 10.0
    climb = (np.abs(rate) > 0.8) & (t >= T_FROM)
    rms = lambda x: float(np.sqrt(np.mean(x ** 2)))  # noqa: E731
    return {"horizontal velocity in the climb": rms(np.hypot(err["vn"][climb], err["ve"][climb])),
            "vertical velocity in the climb": rms(err["vd"][climb]),
            "pitch": float(np.degrees(rms(err["pitch"][t >= T_FROM]))),
            "altitude before convergence": float(np.max(np.abs(err["alt"][t < T_FROM])))}, int(climb.sum())


def calibration_rows(label, m):
    return f"| {label} | " + " | ".join(f"{m[f'{c}_inside_2sigma'] * 100:.1f} %" for c in ("tas", "alpha", "beta")) + " |"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=1200.0)
    ap.add_argument("--twin-seed", type=int, default=7)
    ap.add_argument("--skip-batch", action="store_true")
    args = ap.parse_args()
    print(f"machine: {machine()}")
    sc, flight, data, twin = survey(args.duration, args.twin_seed)
    with tempfile.TemporaryDirectory() as d:
        write_flight(d, flight, data)
        truth = flight.truth
        print(f"\n{describe(sc, args.twin_seed)}\n")
        lg, est, wall = run(d, twin, EstimatorConfig())
        m = estimate_metrics(est.columns, truth, t_from=T_FROM)
        span = est.columns["t"][-1] - est.columns["t"][0]
        print(f"1. air data healthy, online (from {T_FROM:.0f} s)")
        print("| quantity | RMSE | target |\n|---|---|---|")
        for label, key, unit, target in (("TAS", "tas_rmse", "m/s", 0.3), ("alpha", "alpha_rmse_deg", "deg", 0.3),
                                         ("beta", "beta_rmse_deg", "deg", 0.3), ("wind north", "wn_rmse", "m/s", 0.5),
                                         ("wind east", "we_rmse", "m/s", 0.5), ("wind down", "wd_rmse", "m/s", 0.5),
                                         ("roll", "roll_rmse_deg", "deg", 0.5), ("pitch", "pitch_rmse_deg", "deg", 0.5),
                                         ("yaw", "yaw_rmse_deg", "deg", 0.5), ("v north", "vn_rmse", "m/s", 0.1),
                                         ("v east", "ve_rmse", "m/s", 0.1), ("v down", "vd_rmse", "m/s", 0.1),
                                         ("altitude", "alt_rmse", "m", None)):
            print(f"| {label} | {fmt(m[key], target, unit)} |")
        nav, n_climb = navigation_vs_paper(est, truth)
        print(f"\n1b. against the paper's navigation filter (climbs and descents: {n_climb} keyframes)")
        print("| figure | airtwin | paper's EKF | better |\n|---|---|---|---|")
        for k, (ref, unit) in PAPER.items():
            print(f"| {k} | {nav[k]:.3f} | {ref} {unit} | {'yes' if nav[k] < ref else 'NO'} |")

        print("\n4. speed, online (10 Hz keyframes, 100 Hz IMU, 5 s lag, all factors; wall includes reading the log)")
        print("| flight [s] | wall [s] | real-time factor | latency p50 [ms] | p99 [ms] | target |\n|---|---|---|---|---|---|")
        rt = span / wall
        print(f"| {span:.0f} | {wall:.1f} | {rt:.1f}x | {est.info['latency_p50_ms']:.1f} | "
              f"{est.info['latency_p99_ms']:.1f} | >= 10x: {'pass' if rt >= 10 else 'FAIL'} |")
        print(f"numerical failures: {est.info['numerical_failures']}, restarts: {est.info['restarts']}")

        print(f"\n2. all air data (Pitot and vanes) lost from t = {T_FROM:.0f} s: RMSE over the outage")
        print("| run | TAS [m/s] | alpha [deg] | beta [deg] | wind n/e/d [m/s] | numerical failures | target |\n"
              "|---|---|---|---|---|---|---|")
        outage = {}
        for label, cfg in (("airtwin (twin + kinematics)", EstimatorConfig()),
                           ("--no-twin (kinematics only)", EstimatorConfig(use_twin=False))):
            _, e2, _ = run(d, twin, cfg, outage=T_FROM)
            m2 = outage[label] = estimate_metrics(e2.columns, truth, t_from=T_FROM)
            ok = m2["tas_rmse"] <= 1.0 and m2["alpha_rmse_deg"] <= 0.5 and m2["beta_rmse_deg"] <= 0.5
            print(f"| {label} | {m2['tas_rmse']:.3f} | {m2['alpha_rmse_deg']:.3f} | {m2['beta_rmse_deg']:.3f} | "
                  f"{m2['wn_rmse']:.2f}/{m2['we_rmse']:.2f}/{m2['wd_rmse']:.2f} | {e2.info['numerical_failures']} | "
                  "TAS <= 1.0, alpha, beta <= 0.5: "
                  f"{'pass' if ok else 'FAIL'} |")

        print("\n3. calibration: truth inside the 2-sigma band (target >= 90 %)")
        print("| run | TAS | alpha | beta |\n|---|---|---|---|")
        print(calibration_rows("healthy, online", m))
        print(calibration_rows("outage from 60 s, online", outage["airtwin (twin + kinematics)"]))
        if not args.skip_batch:
            _, eb, wb = run(d, twin, EstimatorConfig(mode="batch"))
            mb = estimate_metrics(eb.columns, truth, t_from=T_FROM)
            print(calibration_rows("healthy, batch", mb))
            i = eb.info
            print("\n4b. offline (batch) over the flight (wall includes reading the log)")
            print("| wall [s] | first pass [s] | Gauss-Newton + covariances [s] | TAS / alpha / beta RMSE | target |"
                  "\n|---|---|---|---|---|")
            print(f"| {wb:.1f} | {i['online_seconds']:.1f} | {i['batch_seconds']:.1f} | {mb['tas_rmse']:.3f} m/s / "
                  f"{mb['alpha_rmse_deg']:.3f} / {mb['beta_rmse_deg']:.3f} deg | <= 60 s: "
                  f"{'pass' if wb <= 60 else 'FAIL'} |")
            print("Gauss-Newton cost per iteration: " + ", ".join(f"{c:.1f}" for c in i["batch_cost_history"])
                  + f" -> {i['batch_error']:.1f}")


if __name__ == "__main__":
    main()

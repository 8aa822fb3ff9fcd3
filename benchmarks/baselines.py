"""airtwin beside its baselines: navigation against the paper's EKF, airspeed through an air-data
outage against the synthetic airspeeds and --no-twin, and the EKF's speed.

    python benchmarks/baselines.py [--duration S] [--outage-from S] [--twin-seed N]

Flight: survey-20min (turns, climbs and descents, moderate turbulence, an 8 m/s wind veering with height),
realistic sensors; the twin (and the synthetic airspeeds' trim tables) from navion-nelson 10-20 % off
(seed 7), as in benchmarks/estimator.py. Tables:

1. navigation RMSE from 60 s: the airtwin smoother (online) and the paper's EKF (airtwin/baselines/ekf.py);
2. the Pitot and vanes lost from --outage-from: TAS, alpha, beta RMSE over the outage for airtwin (twin
   and kinematics), --no-twin, groundspeed minus the last wind (airtwin's wind at the loss, frozen), the
   pitch table and the thrust table (airtwin/baselines/synthetic_airspeed.py);
3. speed: real-time factor and per-epoch latency of the EKF and of airtwin online.
Run it alone: other jobs on the cores slow the timings.
"""
import argparse
import tempfile
import time

import numpy as np
from _flights import describe, survey
from _machine import machine

from airtwin.baselines.ekf import NavEkf
from airtwin.baselines.synthetic_airspeed import groundspeed_minus_wind, table_airspeeds
from airtwin.graph.config import EstimatorConfig
from airtwin.graph.estimator import Estimator
from airtwin.metrics import estimate_errors
from airtwin.sensors.formats.flightlog import read_log, write_flight

T_FROM = 60.0


def rms(x):
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x ** 2))) if len(x) else float("nan")


def nav_rows(est, truth):
    err = estimate_errors(est, truth)
    sel = est["t"] >= T_FROM
    return {"v north [m/s]": rms(err["vn"][sel]), "v east [m/s]": rms(err["ve"][sel]),
            "v down [m/s]": rms(err["vd"][sel]), "roll [deg]": np.degrees(rms(err["roll"][sel])),
            "pitch [deg]": np.degrees(rms(err["pitch"][sel])), "yaw [deg]": np.degrees(rms(err["yaw"][sel])),
            "altitude [m]": rms(err["alt"][sel])}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=1200.0)
    ap.add_argument("--outage-from", type=float, default=60.0)
    ap.add_argument("--twin-seed", type=int, default=7)
    args = ap.parse_args()
    print(f"machine: {machine()}")
    sc, flight, data, twin = survey(args.duration, args.twin_seed)
    truth = flight.truth
    print(f"\n{describe(sc, args.twin_seed)} (the trim tables are the twin's)\n")
    with tempfile.TemporaryDirectory() as d:
        write_flight(d, flight, data)
        t0 = time.perf_counter()
        ekf = NavEkf(read_log(d)).run()
        ekf_wall = time.perf_counter() - t0
        t0 = time.perf_counter()
        at = Estimator(read_log(d), twin, EstimatorConfig()).run()
        at_wall = time.perf_counter() - t0
        out = {}
        for label, cfg in (("airtwin (twin + kinematics)", EstimatorConfig()),
                           ("--no-twin (kinematics only)", EstimatorConfig(use_twin=False))):
            lg = read_log(d)
            for s in ("pitot", "vanes"):
                keep = lg.streams[s]["t"] < args.outage_from
                lg.streams[s] = {k: v[keep] for k, v in lg.streams[s].items()}
            out[label] = Estimator(lg, twin, cfg).run().columns
        lg = read_log(d)
        nav = ekf.columns
    span = float(at.columns["t"][-1] - at.columns["t"][0])

    print(f"1. navigation RMSE from {T_FROM:.0f} s, healthy air data")
    a, e = nav_rows(at.columns, truth), nav_rows(ekf.columns, truth)
    print("| quantity | airtwin smoother | the paper's EKF | airtwin at least as good |\n|---|---|---|---|")
    for k in a:
        print(f"| {k} | {a[k]:.3f} | {e[k]:.3f} | {'yes' if a[k] <= e[k] else 'NO'} |")

    print(f"\n2. the Pitot and vanes lost from {args.outage_from:.0f} s: RMSE over the outage")
    print("| airspeed source | TAS [m/s] | alpha [deg] | beta [deg] |\n|---|---|---|---|")
    k_of = lambda t: np.clip(np.searchsorted(truth["t"], t - 1e-9), 0, len(truth["t"]) - 1)  # noqa: E731
    rows = {}
    for label, c in out.items():
        k = k_of(c["t"])
        sel = c["t"] >= args.outage_from
        rows[label] = rms((c["tas"] - truth["tas"][k])[sel])
        print(f"| {label} | {rows[label]:.3f} | {np.degrees(rms((c['alpha'] - truth['alpha'][k])[sel])):.3f} | "
              f"{np.degrees(rms((c['beta'] - truth['beta'][k])[sel])):.3f} |")
    c_at = at.columns
    wind = np.column_stack([c_at["wn"], c_at["we"]])
    k = k_of(nav["t"])
    sel = nav["t"] >= args.outage_from
    w_at = np.column_stack([np.interp(nav["t"], c_at["t"], wind[:, 0]), np.interp(nav["t"], c_at["t"], wind[:, 1])])
    synth = {"groundspeed minus the last wind (airtwin's, frozen at the loss)":
             groundspeed_minus_wind(nav, w_at, args.outage_from)}
    synth.update({f"{n.replace('_', ' ')} (trims of the twin)": v for n, v in table_airspeeds(lg, nav, twin).items()})
    for label, v in synth.items():
        rows[label] = rms((v - truth["tas"][k])[sel])
        print(f"| {label} | {rows[label]:.3f} | - | - |")
    gs = rows["groundspeed minus the last wind (airtwin's, frozen at the loss)"]
    ratio = gs / rows["airtwin (twin + kinematics)"]
    print(f"\nairtwin's TAS error is {ratio:.1f} x smaller than groundspeed minus the last wind "
          f"(target: >= 2x): {'pass' if ratio >= 2 else 'FAIL'}")

    print("\n3. speed (10 Hz epochs, 100 Hz IMU; wall includes reading the log)")
    print("| estimator | flight [s] | wall [s] | real-time factor | latency p50 [ms] | p99 [ms] |\n|---|---|---|---|---|---|")
    for label, est, wall in (("the paper's EKF", ekf, ekf_wall), ("airtwin online", at, at_wall)):
        print(f"| {label} | {span:.0f} | {wall:.1f} | {span / wall:.0f}x | {est.info['latency_p50_ms']:.2f} | "
              f"{est.info['latency_p99_ms']:.2f} |")


if __name__ == "__main__":
    main()

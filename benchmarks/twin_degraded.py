"""A twin far off on a healthy flight: is it reported as degraded, does it isolate nothing, and does the
monitor cost the estimate nothing?

    python benchmarks/twin_degraded.py [--duration S] [--errors 0.15,0.3] [--seeds 1,2,3] [--jobs 2]

Flight: survey-20min (turns, climbs and descents, moderate turbulence, 8 m/s wind veering with height) cut
to --duration, realistic sensors, no fault. Twins: navion-nelson with every aerodynamic term off by
exactly the given fraction (a seeded random sign per term; 0.15: the benchmarks' usual 10-20 %, 0.3: the
"30 % off on every coefficient" case) and the mass by 3 %. Each is run with the monitor and with
--no-monitor; the table gives the sensors' failures (false: the flight is healthy), the twin-degraded
events, and TAS, alpha and beta RMSE from 30 s on with and without the monitor.
"""
import argparse
import dataclasses
import tempfile
from concurrent.futures import ProcessPoolExecutor

from _machine import machine

from airtwin.dynamics.scenario import load_scenario
from airtwin.dynamics.simulate import simulate
from airtwin.graph.config import EstimatorConfig, MonitorConfig
from airtwin.graph.estimator import Estimator
from airtwin.graph.monitor import Monitor
from airtwin.metrics import estimate_metrics
from airtwin.sensors.formats.flightlog import read_log, write_flight
from airtwin.sensors.suite import load_suite, measure_flight


def one(job):
    duration, error, seed = job
    sc = load_scenario("survey-20min")
    sc = dataclasses.replace(sc, duration=duration, plan=tuple(s for s in sc.plan if s.t <= duration))
    flight = simulate(sc)
    data = measure_flight(flight, load_suite("realistic"), [], seed=sc.seed)
    twin = flight.aircraft.perturbed(seed, low=error, high=error)
    cfg = EstimatorConfig()
    out = {"error": error, "seed": seed}
    with tempfile.TemporaryDirectory() as d:
        write_flight(d, flight, data)
        for label, mon in (("monitor", Monitor(MonitorConfig(), cfg.keyframe_rate)), ("none", None)):
            est = Estimator(read_log(d), twin, cfg, monitor=mon).run()
            m = estimate_metrics(est.columns, flight.truth, t_from=30.0)
            out[label] = (m["tas_rmse"], m["alpha_rmse_deg"], m["beta_rmse_deg"])
            if mon is not None:
                out["failed"] = [f"{e.sensor} {e.t:.1f} s" for e in mon.events if e.event == "failed"]
                out["degraded"] = sum(1 for e in mon.events if e.sensor == "twin" and e.event == "degraded")
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=600.0)
    ap.add_argument("--errors", default="0.15,0.3")
    ap.add_argument("--seeds", default="1,2,3")
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args()
    jobs = [(args.duration, float(e), int(s)) for e in args.errors.split(",") for s in args.seeds.split(",")]
    print(f"machine: {machine()}\n")
    print(f"survey-20min, {args.duration:.0f} s, healthy; twin: every aero term off by the fraction (seeded "
          "signs), mass 3 %\n")
    print("| twin off | seed | failures | twin degraded | TAS RMSE [m/s] monitor / none | alpha [deg] | beta [deg] |")
    print("|---|---|---|---|---|---|---|")
    with ProcessPoolExecutor(args.jobs) as ex:
        for r in ex.map(one, jobs):
            a, b = r["monitor"], r["none"]
            print(f"| {r['error']:.0%} | {r['seed']} | {', '.join(r['failed']) or 0} | {r['degraded']} | "
                  f"{a[0]:.3f} / {b[0]:.3f} | {a[1]:.3f} / {b[1]:.3f} | {a[2]:.3f} / {b[2]:.3f} |")


if __name__ == "__main__":
    main()

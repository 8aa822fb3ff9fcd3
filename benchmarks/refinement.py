"""Online refinement of the twin before a fault: with a twin 20 % off, does
learning its coefficient corrections while the air data are healthy improve the airspeed through a
later air-data outage?

    python benchmarks/refinement.py [--duration S] [--outage-from S] [--twin-seeds 7,8]

Flight: the benchmarks' survey-20min cut to --duration (turns, climbs, moderate turbulence, wind veering
with height), realistic sensors. The twin: navion-nelson with every aerodynamic term off by exactly 20 %
of a seeded random sign and the mass by 3 %. All air data (Pitot, vanes) end at --outage-from. Rows:
the twin learning its corrections before the loss (the default), the same twin frozen (corrections'
prior 1e-6 of the twin's: nothing learned), and the simulator's own aircraft as the twin (the floor).
Prints TAS, alpha and beta RMSE over the outage.
"""
import argparse
import tempfile
import time

from _flights import describe, survey
from _machine import machine

from airtwin.campaign import cut_air_data
from airtwin.graph.config import EstimatorConfig
from airtwin.graph.estimator import Estimator
from airtwin.metrics import estimate_metrics
from airtwin.sensors.formats.flightlog import read_log, write_flight


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=600.0)
    ap.add_argument("--outage-from", type=float, default=180.0)
    ap.add_argument("--twin-seeds", default="7,8")
    args = ap.parse_args()
    print(f"machine: {machine()}")
    sc, flight, data, _ = survey(args.duration)
    truth = flight.truth
    print(f"\n{describe(sc, 0).split('; twin')[0]}; all air data lost from {args.outage_from:.0f} s\n")
    print("| twin | before the loss | TAS RMSE [m/s] | alpha [deg] | beta [deg] | wall [s] |\n|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as d:
        write_flight(d, flight, data)
        cases = [("the simulator's aircraft", flight.aircraft, "learns", EstimatorConfig())]
        for seed in (int(s) for s in args.twin_seeds.split(",")):
            twin = flight.aircraft.perturbed(seed, low=0.2, high=0.2)
            cases += [(f"20 % off (seed {seed})", twin, "learns its corrections", EstimatorConfig()),
                      (f"20 % off (seed {seed})", twin, "frozen (nothing learned)",
                       EstimatorConfig(twin_uncertainty=1e-6))]
        for label, twin, how, cfg in cases:
            t0 = time.perf_counter()
            lg = read_log(d)
            cut_air_data(lg, args.outage_from)
            est = Estimator(lg, twin, cfg).run()
            m = estimate_metrics(est.columns, truth, t_from=args.outage_from)
            print(f"| {label} | {how} | {m['tas_rmse']:.3f} | {m['alpha_rmse_deg']:.3f} | {m['beta_rmse_deg']:.3f} | "
                  f"{time.perf_counter() - t0:.0f} |", flush=True)


if __name__ == "__main__":
    main()

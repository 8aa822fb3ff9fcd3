"""A twin identified on one JSBSim flight, tested on another through an air-data outage: JSBSim is a
flight model nobody here wrote.

    python benchmarks/jsbsim_twin.py [--model c172p|c172x|DHC6] [--duration S] [--turbulence light,moderate]
                                     [--training excitation|identification] [--test-seed 5] [--no-validate]
                                     [--twins identified,prior,none] [--twin-out FILE]

Training: the `excitation` flight (240 s, still air, 1000 m, doublets and 3-2-1-1s on every axis, seed 1)
flown by JSBSim, realistic sensors, `airtwin identify` (its validation: three windows of 30 % held out
in turn and replayed; --no-validate: as `airtwin identify --no-validate`) with the shipped prior
jsbsim-<model> (mass, inertia, geometry from JSBSim; structure from a textbook Cessna 172; thrust from the
propellers' measured speeds, C_T(J) from the thruster table). Test: survey-20min (turns, climbs 500-800 m, a wind table
veering with height, seed 5) in each turbulence, all air data (Pitot, vanes) lost from 60 s. Rows: the
identified twin, the prior as the twin (corrected online before the loss), and --no-twin; TAS, alpha
and beta RMSE over the outage.
"""
import argparse
import dataclasses
import tempfile
import time

from _machine import machine

from airtwin.campaign import cut_air_data
from airtwin.dynamics.aircraft import load_aircraft
from airtwin.dynamics.jsbsim_engine import simulate_jsbsim
from airtwin.dynamics.scenario import load_scenario
from airtwin.graph.config import EstimatorConfig
from airtwin.graph.estimator import Estimator
from airtwin.identification import IdentifyConfig, write_aircraft
from airtwin.twin_validation import identify_validated
from airtwin.metrics import estimate_metrics
from airtwin.sensors.formats.flightlog import read_log, write_flight
from airtwin.sensors.suite import load_suite, measure_flight

T_LOSS = 60.0


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--model", default="c172p")
    ap.add_argument("--duration", type=float, default=1200.0)
    ap.add_argument("--turbulence", default="light,moderate")
    ap.add_argument("--test-seed", type=int, default=5, help="the test flight's seed (turbulence, sensors)")
    ap.add_argument("--training", default="excitation", help="the training flight's scenario (identification: "
                                                               "two speeds, throttle doublets)")
    ap.add_argument("--no-validate", action="store_true", help="identify without the validation's replay")
    ap.add_argument("--twins", default="identified,prior,none", help="the rows: identified, prior, none")
    ap.add_argument("--twin-out", help="write the identified twin's aircraft file here (for jsbsim_derivatives.py)")
    args = ap.parse_args()
    unknown = set(args.twins.split(",")) - {"identified", "prior", "none"}
    if unknown:
        ap.error(f"--twins: unknown row(s) {', '.join(sorted(unknown))}; choose from identified, prior, none")
    print(f"machine: {machine()}")
    prior = load_aircraft(f"jsbsim-{args.model}")
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        train = simulate_jsbsim(dataclasses.replace(load_scenario(args.training), seed=1), args.model)
        write_flight(d, train, measure_flight(train, load_suite("realistic"), [], seed=1))
        twin, fits, vals, scale = identify_validated([read_log(d)], prior, IdentifyConfig(),
                                                     holdout=0.0 if args.no_validate else 0.3)
        if args.twin_out:
            write_aircraft(args.twin_out, twin, fits,
                           [f"benchmarks/jsbsim_twin.py {args.training} flight, {args.model}"])
        print(f"\ntraining: {args.training} flown by JSBSim {args.model}, identified in {time.perf_counter() - t0:.0f} s; R^2 "
              + ", ".join(f"{k} {v:.3f}" for f in fits for k, v in f.r2.items()))
        for v in vals:
            print(f"validation: {v.line()}")
        if vals:
            print(f"validation: model error scaled by {scale[0]:.2f} / {scale[1]:.2f} (longitudinal / lateral); "
                  f"the flight's own gusts chosen: {twin.validation['gust_from_flight'] > 0.5} (validation "
                  f"flight's horizontal gust rms {twin.validation.get('gust_sigma_h', float('nan')):.2f} m/s)")
    print(f"\ntest: survey-20min ({args.duration:.0f} s, seed {args.test_seed}), all air data lost from {T_LOSS:.0f} s; RMSE over the outage\n")
    print("| turbulence | twin | TAS [m/s] | alpha [deg] | beta [deg] | outage's gusts | numerical failures | wall [s] |\n"
          "|---|---|---|---|---|---|---|---|")
    for turb in args.turbulence.split(","):
        sc = load_scenario("survey-20min")
        sc = dataclasses.replace(sc, duration=args.duration, plan=tuple(s for s in sc.plan if s.t <= args.duration),
                                 seed=args.test_seed, turbulence=dataclasses.replace(sc.turbulence, intensity=turb))
        fl = simulate_jsbsim(sc, args.model)
        with tempfile.TemporaryDirectory() as d:
            write_flight(d, fl, measure_flight(fl, load_suite("realistic"), [], seed=args.test_seed))
            rows = {"identified": ("identified", twin, EstimatorConfig()),
                    "prior": ("textbook prior", prior, EstimatorConfig()),
                    "none": ("--no-twin", twin, EstimatorConfig(use_twin=False))}
            for label, ac, cfg in (rows[r] for r in args.twins.split(",")):
                t0 = time.perf_counter()
                lg = read_log(d)
                cut_air_data(lg, T_LOSS)
                est = Estimator(lg, ac, cfg).run()
                m = estimate_metrics(est.columns, fl.truth, t_from=T_LOSS)
                print(f"| {turb} | {label} | {m['tas_rmse']:.3f} | {m['alpha_rmse_deg']:.3f} | {m['beta_rmse_deg']:.3f} | "
                      f"{est.info['wind_gust_outage']} | {est.info['numerical_failures']} | {time.perf_counter() - t0:.0f} |", flush=True)
    print("\ntarget: TAS <= 1.5 m/s, alpha and beta <= 1 deg with the identified twin")


if __name__ == "__main__":
    main()

"""airtwin identify against the simulator's own coefficients.

    python benchmarks/identify.py [--scenario identification] [--turbulence none,light] [--seeds 1,2]

Each flight: the scenario (doublets and 3-2-1-1s on every axis; `identification`: at two speeds),
realistic sensors, simulated with navion-nelson; identified with navion-nelson as the prior (its mass,
inertia, geometry and model structure; its coefficients are not used). Prints, per flight, seven key
derivatives (CL0, CL_alpha, Cm_alpha, Cm_de, CY_beta, Cl_beta, Cn_beta): the identified value's error
against the simulator's [%] and in its own reported 1-sigma (an honest sigma puts most within +-2), and
each equation's R^2.
"""
import argparse
import dataclasses
import tempfile
import time

import numpy as np
from _machine import machine

from airtwin.dynamics.aircraft import load_aircraft
from airtwin.dynamics.scenario import load_scenario
from airtwin.dynamics.simulate import simulate
from airtwin.identification import IdentifyConfig, identify, samples_from_log
from airtwin.sensors.formats.flightlog import read_log, write_flight
from airtwin.sensors.suite import load_suite, measure_flight

KEY = ("CL.1", "CL.alpha", "Cm.alpha", "Cm.de", "CY.beta", "Cl.beta", "Cn.beta")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenario", default="identification")
    ap.add_argument("--turbulence", default="none,light")
    ap.add_argument("--seeds", default="1,2")
    ap.add_argument("--dt", type=float, default=None, help="simulation step [s] (default: the scenario's, 0.01)")
    ap.add_argument("--no-compensation", action="store_true", help="plain least squares (no errors-in-variables "
                    "correction), for comparison")
    args = ap.parse_args()
    print(f"machine: {machine()}")
    truth = load_aircraft("navion-nelson")
    print(f"\n{args.scenario}: identified with navion-nelson's structure and mass"
          + (", plain least squares" if args.no_compensation else ", bias-compensated")
          + (f", simulation step {args.dt} s" if args.dt else "") + "; error [%] (error / reported sigma)\n")
    print("| turbulence | seed | " + " | ".join(KEY) + " | R^2 Z, X, CY, Cl, Cm, Cn | wall [s] |")
    print("|---|---|" + "---|" * len(KEY) + "---|---|")
    worst = 0.0
    zs = []
    for turb in args.turbulence.split(","):
        for seed in (int(s) for s in args.seeds.split(",")):
            t0 = time.perf_counter()
            sc = dataclasses.replace(load_scenario(args.scenario), seed=seed)
            if args.dt:
                sc = dataclasses.replace(sc, dt=args.dt)
            sc = dataclasses.replace(sc, turbulence=dataclasses.replace(sc.turbulence, intensity=turb))
            fl = simulate(sc)
            data = measure_flight(fl, load_suite("realistic"), [], seed=seed)
            with tempfile.TemporaryDirectory() as d:
                write_flight(d, fl, data)
                s = samples_from_log(read_log(d), truth, IdentifyConfig())
            ident, fits = identify(s, truth, compensate=not args.no_compensation)
            cells = []
            for nm in KEY:
                fit = next(f for f in fits if nm in f.names)
                i = fit.names.index(nm)
                tv = truth.coefficient(*nm.split("."))
                err = (fit.theta[i] - tv) / tv
                worst = max(worst, abs(err))
                zs.append((fit.theta[i] - tv) / fit.sigma[i])
                cells.append(f"{err * 100:+.1f} ({zs[-1]:+.1f})")
            r2 = ", ".join(f"{v:.3f}" for f in fits for v in f.r2.values())
            print(f"| {turb} | {seed} | " + " | ".join(cells) + f" | {r2} | {time.perf_counter() - t0:.0f} |", flush=True)
    print(f"\nlargest error of the seven: {worst * 100:.1f} % (target: <= 5 %)")
    z = np.abs(zs)
    print(f"error / reported sigma over all {len(z)}: RMS {np.sqrt(np.mean(z ** 2)):.2f}, largest {z.max():.1f}, "
          f"within 2 sigma {np.mean(z <= 2) * 100:.0f} %, within 3 sigma {np.mean(z <= 3) * 100:.0f} % "
          "(N(0, 1): 1, -, 95 %, 99.7 %)")


if __name__ == "__main__":
    main()

"""Simulator speed: one hour of flight (cruise-1h: moderate turbulence, sheared wind) on this machine.

    python benchmarks/sim_speed.py [--duration S]

Target: at least 50x real time (1 h of flight in at most 72 s).
Also times writing truth.csv (not part of the simulation figure).
"""
import argparse
import tempfile
import time

from _machine import machine

from airtwin.dynamics.scenario import load_scenario
from airtwin.dynamics.simulate import simulate
from airtwin.sensors.formats.flightlog import write_flight


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=3600.0)
    args = ap.parse_args()
    print(f"machine: {machine()}")
    sc = load_scenario("cruise-1h")
    fl = simulate(sc, duration=args.duration)
    steps = len(fl.truth["t"])
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as d:
        write_flight(d, fl)
    t_write = time.perf_counter() - t0
    rt = args.duration / fl.wall_time
    print("| scenario | flight time [s] | steps (RK4, 100 Hz) | wall time [s] | real-time factor | "
          "per step [us] | writing truth.csv [s] | target |")
    print("|---|---|---|---|---|---|---|---|")
    print(f"| cruise-1h | {args.duration:.0f} | {steps} | {fl.wall_time:.1f} | {rt:.0f}x | "
          f"{fl.wall_time / steps * 1e6:.0f} | {t_write:.1f} | >= 50x: {'pass' if rt >= 50 else 'FAIL'} |")


if __name__ == "__main__":
    main()

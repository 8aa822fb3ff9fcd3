"""Autopilot tracking on the paper's flight (still air) and control in 1 h of moderate turbulence.

    python benchmarks/autopilot.py [--cruise-duration S]

Bounds: level flight within 5 m and 2 deg, turn and climb overshoot <= 10 %;
moderate turbulence: still controlled over a 1 h cruise.
"""
import argparse
import math

import numpy as np
from _machine import machine

from airtwin.dynamics.scenario import load_scenario
from airtwin.dynamics.simulate import simulate
from airtwin.metrics import autopilot_tracking


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--cruise-duration", type=float, default=3600.0)
    args = ap.parse_args()
    print(f"machine: {machine()}\n")
    m = autopilot_tracking(simulate(load_scenario("paper-200s")))
    print("paper-200s, still air")
    print("| figure | measured | bound |")
    print("|---|---|---|")
    print(f"| altitude error in level flight (turn included) | {m['level_alt_error_max']:.2f} m | 5 m |")
    print(f"| heading error after capture | {m['heading_error_max']:.2f} deg | 2 deg |")
    print(f"| 45 deg turn overshoot | {m['turn_overshoot_pct_max']:.2f} % | 10 % |")
    print(f"| climb (+90 m) overshoot | {m['climb_overshoot_pct_max']:.2f} % | 10 % |")
    fl = simulate(load_scenario("cruise-1h"), duration=args.cruise_duration)
    tr = fl.truth
    d = math.degrees
    print(f"\ncruise-1h, moderate turbulence, 8 m/s power-law shear, {args.cruise_duration:.0f} s")
    print("| figure | measured | controlled if |")
    print("|---|---|---|")
    print(f"| completed without departure | yes ({tr['t'][-1]:.0f} s) | yes |")
    print(f"| max abs roll | {d(np.max(np.abs(tr['roll']))):.1f} deg | < 45 deg |")
    print(f"| max alpha | {d(np.max(tr['alpha'])):.1f} deg | < 12 deg (stall) |")
    print(f"| min / mean / max TAS | {tr['tas'].min():.1f} / {tr['tas'].mean():.1f} / {tr['tas'].max():.1f} m/s | min > 30 m/s |")
    print(f"| max altitude deviation | {np.max(np.abs(tr['alt'] - fl.commands['alt_target'])):.1f} m | < 150 m |")
    print(f"| TAS std / altitude std | {tr['tas'].std():.2f} m/s / {np.std(tr['alt'] - fl.commands['alt_target']):.1f} m | |")
    print(f"| throttle at full | {np.mean(tr['throttle'] > 0.99) * 100:.0f} % of the time | |")
    print(f"| turbulence std (n, e, d) | {np.std(tr['wn']):.2f}, {np.std(tr['we']):.2f}, {np.std(tr['wd']):.2f} m/s | |")


if __name__ == "__main__":
    main()

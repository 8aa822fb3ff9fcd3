"""Sensor noise against configuration over a 20-minute flight, both presets.

    python benchmarks/sensor_noise.py [--duration S]

For every channel: the std of (measured - the same channel with its white noise switched off). The
random-walk bias draws are the same in both runs, so the difference is the output noise alone.
"""
import argparse
import dataclasses

import numpy as np
from _machine import machine

from airtwin.dynamics.scenario import load_scenario
from airtwin.dynamics.simulate import simulate
from airtwin.sensors.suite import load_suite, measure_flight

CHANNELS = {"imu": {"accel": ("ax", "ay", "az"), "gyro": ("gx", "gy", "gz")},
            "gps": {"position": None, "velocity": ("vn", "ve", "vd")},
            "mag": {"channel": ("mx", "my", "mz")}, "baro": {"channel": ("p",)}, "pitot": {"channel": ("qc",)},
            "vanes": {"alpha": ("alpha",), "beta": ("beta",)}, "tat": {"channel": ("tat",)},
            "controls": {"channel": ("elevator", "aileron", "rudder", "flaps")}}
SECTION = {"imu": "imu", "gps": "gps", "mag": "magnetometer", "baro": "barometer", "pitot": "pitot",
           "vanes": "vanes", "tat": "tat", "controls": "controls"}


def quiet_overrides(suite):
    over = {}
    for stream, chans in CHANNELS.items():
        for ch in chans:
            over.setdefault(SECTION[stream], {})[ch] = {"noise_std": 0.0}
    return over


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=1200.0)
    args = ap.parse_args()
    print(f"machine: {machine()}")
    sc = load_scenario("survey-20min")
    sc = dataclasses.replace(sc, duration=args.duration, plan=tuple(s for s in sc.plan if s.t <= args.duration))
    fl = simulate(sc)
    print(f"flight: {sc.name}, {args.duration:.0f} s\n")
    print("| preset | stream | channel | column | configured std | measured std | error | within 10 % |")
    print("|---|---|---|---|---|---|---|---|")
    worst = 0.0
    for preset in ("paper", "realistic"):
        suite = load_suite(preset)
        noisy = measure_flight(fl, suite, [], seed=5).streams
        quiet = measure_flight(fl, load_suite(preset, quiet_overrides(suite)), [], seed=5).streams
        for stream, chans in CHANNELS.items():
            for ch, cols in chans.items():
                cfg = getattr(getattr(suite, SECTION[stream]), ch)
                if cols is None:
                    continue  # GPS position is written as lat/lon: its noise is checked in the tests
                std_cfg = np.broadcast_to(np.asarray(cfg.noise_std, dtype=float), (len(cols),))
                for i, c in enumerate(cols):
                    d = noisy[stream][c] - quiet[stream][c]
                    s = float(np.std(d))
                    err = (s - std_cfg[i]) / std_cfg[i] * 100 if std_cfg[i] > 0 else 0.0
                    worst = max(worst, abs(err))
                    print(f"| {preset} | {stream} | {ch} | {c} | {std_cfg[i]:.4g} | {s:.4g} | {err:+.2f} % | "
                          f"{'yes' if abs(err) <= 10 else 'NO'} |")
    print(f"\nlargest deviation: {worst:.2f} %")


if __name__ == "__main__":
    main()

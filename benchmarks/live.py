"""The live path over loopback: `airtwin replay` sends a flight as X-Plane DATA packets at
real-time pace, `airtwin live` estimates in real time; then the offline online-mode run on the folder
live wrote.

    python benchmarks/live.py [--duration S] [--sensors PRESET] [--version 11|12] [--speed X] [--lose N]

Flight: paper-200s (200 s: turns, a climb), X-Plane's true state at 50 Hz; the instruments read it
through the sensor preset (default paper). Two processes, as a user runs them: the receiver starts
first, the sender after it. --lose N drops every N-th packet at the sender (lost on the way).

Prints: packets sent/received/rejected/lost, keyframes live against the offline run's, the end-to-end
latency (kernel receive timestamp of the packet that completed a keyframe's data -> its estimate out:
p50, p99, max), and the largest difference between live and offline estimates. Run it alone: other
jobs on the cores add latency.
"""
import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from _machine import machine

ROOT = Path(__file__).resolve().parents[1]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=200.0)
    ap.add_argument("--sensors", default="paper")
    ap.add_argument("--version", type=int, default=12, choices=(11, 12))
    ap.add_argument("--speed", type=float, default=1.0)
    ap.add_argument("--lose", type=int, default=0, help="drop every N-th packet at the sender (0: none)")
    a = ap.parse_args()
    print(f"machine: {machine()}")
    tmp = Path(tempfile.mkdtemp(prefix="airtwin-live-"))
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    run = lambda *args, **kw: subprocess.run([sys.executable, "-m", "airtwin.cli", *args], env=env, check=True, **kw)  # noqa: E731
    run("simulate", "--scenario", "paper-200s", "--duration", str(a.duration), "--sensors", "none", "-o",
        str(tmp / "sim"), "-q", "--no-plots", stdout=subprocess.DEVNULL)
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    throw = "25,20,25"
    live = subprocess.Popen([sys.executable, "-m", "airtwin.cli", "live", "--xplane", "--port", str(port),
                             "--xplane-version", str(a.version), "--sensors", a.sensors, "--surface-throw-deg", throw,
                             "--idle-exit", "2", "--json", "none", "-q", "-o", str(tmp / "live")],
                            env=env, stderr=subprocess.PIPE, text=True)
    time.sleep(4.0)
    if a.lose:  # the sender in this process, with every N-th datagram not sent
        import math
        sys.path.insert(0, str(ROOT))
        from airtwin.replay import replay
        orig, count = socket.socket.sendto, {"n": 0}

        def lossy(self, data, addr):
            count["n"] += 1
            return len(data) if count["n"] % a.lose == 0 else orig(self, data, addr)

        socket.socket.sendto = lossy
        try:
            out = replay(tmp / "sim", "127.0.0.1", port, version=a.version, speed=a.speed,
                         surface_throw=tuple(math.radians(float(x)) for x in throw.split(",")))
        finally:
            socket.socket.sendto = orig
        print(f"sent {out['packets'] - count['n'] // a.lose} of {out['packets']} packets ({count['n'] // a.lose} lost)")
    else:
        run("replay", str(tmp / "sim"), "--xplane-to", f"127.0.0.1:{port}", "--xplane-version", str(a.version),
            "--surface-throw-deg", throw, "--speed", str(a.speed), "-q")
    _, err = live.communicate(timeout=600)
    if live.returncode:
        print(err)
        sys.exit(1)
    summary = json.loads((tmp / "live" / "live.json").read_text())
    sys.path.insert(0, str(ROOT))
    from airtwin.estimation import estimate_log
    from airtwin.sensors.formats.flightlog import read_stream
    _, off, _, _ = estimate_log(tmp / "live" / "log", config=tmp / "live" / "estimator.toml",
                                monitor=True)
    est = read_stream(tmp / "live", "estimate")
    same_grid = len(est["t"]) == len(off.columns["t"]) and np.array_equal(est["t"], off.columns["t"])
    diff = {c: float(np.nanmax(np.abs(est[c] - off.columns[c]))) if same_grid else float("nan")
            for c in ("tas", "alpha", "beta", "wn", "we", "wd")}
    lat = summary["latency_ms"]
    print(f"\nflight {a.duration:.0f} s at {a.speed:g}x real time, X-Plane {a.version} packets at 50 Hz, sensors {a.sensors}\n")
    print("| packets received | rejected | lost (detected) | keyframes live | offline | same keyframes | "
          "latency p50 [ms] | p99 [ms] | max [ms] |")
    print("|---|---|---|---|---|---|---|---|---|")
    print(f"| {summary['packets']} | {sum(summary['rejected'].values())} | {summary['lost_packets']} | "
          f"{summary['keyframes']} | {len(off.columns['t'])} | {'yes' if same_grid else 'NO'} | {lat['p50']:.1f} | "
          f"{lat['p99']:.1f} | {lat['max']:.1f} |")
    print("\nlargest |live - offline|: " + ", ".join(
        f"{c} {v:.2e}" + (" rad" if c in ("alpha", "beta") else " m/s") for c, v in diff.items()))
    print(f"outputs: {tmp}")


if __name__ == "__main__":
    main()

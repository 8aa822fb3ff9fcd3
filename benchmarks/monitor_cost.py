"""Does the monitor cost a healthy flight's estimate anything? Each fault-free run of a campaign estimated
with the monitor and with --no-monitor, from the same log and twin.

    python benchmarks/monitor_cost.py CAMPAIGN.toml [--jobs 2] [--limit N] [--cache DIR]

CAMPAIGN: a campaign file (e.g. campaigns/generalization-quick.toml); its runs with fault "none" are taken,
flown, measured and logged as the campaign does (airtwin.campaign: plan, wind, instruments, log without
the sensor table or propeller speeds, twin kind). --cache: a folder for identified twins (a campaign's
output `identified/` can be given). The table gives TAS, alpha and beta RMSE from the settle time on with
the monitor and without, their ratio (worst of the three), and the monitor's failures (a healthy flight:
every one is false).
"""
import argparse
import math
from concurrent.futures import ProcessPoolExecutor

import numpy as np
from _machine import machine

from airtwin.campaign import fly, load_campaign, make_twin, measure_and_log, run_scenario
from airtwin.dynamics.config import build
from airtwin.graph.config import MonitorConfig
from airtwin.graph.estimator import Estimator
from airtwin.graph.monitor import Monitor
from airtwin.metrics import estimate_metrics


def one(spec: dict) -> dict:
    flight = fly(run_scenario(spec), spec)
    _, log = measure_and_log(flight, spec, [])
    twin, cfg, info = make_twin(spec, flight, spec.get("cache"))
    mcfg = build(MonitorConfig, spec["monitor"], "campaign monitor settings")
    out = {"model": spec.get("model") or spec["scenario"], "twin": spec["twin"], "seed": spec["seed"],
           "turbulence": spec["turbulence"]}
    for label, mon in (("monitor", Monitor(mcfg, cfg.keyframe_rate)), ("none", None)):
        est = Estimator(log, twin, cfg, monitor=mon).run()
        m = estimate_metrics(est.columns, flight.truth, t_from=mcfg.settle_time)
        out[label] = (m["tas_rmse"], m["alpha_rmse_deg"], m["beta_rmse_deg"])
        if mon is not None:
            out["failed"] = [f"{e.sensor} {e.t:.1f} s" for e in mon.events if e.event == "failed"]
            out["degraded"] = any(e.sensor == "twin" and e.event == "degraded" for e in mon.events)
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("campaign")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--limit", type=int, default=None)
    ap.add_argument("--cache", default=None)
    args = ap.parse_args()
    camp = load_campaign(args.campaign)
    specs = [s for s in camp.runs() if s["fault"] == "none"][:args.limit]
    for s in specs:
        s["cache"] = args.cache
    print(f"machine: {machine()}\n")
    print(f"campaign {camp.name}: {len(specs)} fault-free runs, with the monitor and with --no-monitor\n")
    print("| model | twin | seed | turbulence | failures | twin degraded | TAS RMSE [m/s] monitor / none | "
          "alpha [deg] | beta [deg] | worst ratio |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    worst = []
    with ProcessPoolExecutor(args.jobs) as ex:
        for r in ex.map(one, specs):
            a, b = r["monitor"], r["none"]
            ratio = max(x / y if y > 0 else math.inf for x, y in zip(a, b))
            worst.append(ratio)
            print(f"| {r['model']} | {r['twin']} | {r['seed']} | {r['turbulence']} | {', '.join(r['failed']) or 0} | "
                  f"{'yes' if r['degraded'] else 'no'} | {a[0]:.3f} / {b[0]:.3f} | {a[1]:.3f} / {b[1]:.3f} | "
                  f"{a[2]:.3f} / {b[2]:.3f} | {ratio:.3f} |")
    if worst:
        print(f"\nworst ratio (monitor / none, of TAS, alpha and beta RMSE) over the runs: {max(worst):.3f}; "
              f"median {float(np.median(worst)):.3f}")


if __name__ == "__main__":
    main()

"""The demo: the source paper's 200 s flight of the Ryan Navion with realistic instruments and a Pitot that
ices over (ram port and drain blocked) at the start of the climb, and airtwin's estimate through it, with a
digital twin 10-20 % off the aircraft and the fault monitor on. `airtwin demo` prints what these return.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from airtwin.graph.config import EstimatorConfig, MonitorConfig
from airtwin.graph.estimator import Estimator
from airtwin.graph.monitor import Monitor
from airtwin.outputs import EstimateOutputs, write_estimate
from airtwin.sensors.formats.flightlog import read_log
from airtwin.sensors.pitot import tas_from_qc
from airtwin.simulation import fly, measure, write_simulation

SCENARIO, FAULT, T_ICING = "paper-200s", "pitot:trapped@120", 120.0   # the icing's start [s]
TWIN_SEED = 7                # the twin: the simulator's aircraft, coefficients 10-20 % off (seeded), mass 3 %
REPORT_TIMES = (110.0, 125.0, 150.0, 180.0, 200.0)   # [s]
TITLES = ("airtwin demo: the paper's flight (cruise north, 45 deg turn at 20 s, climb 120-180 s)",
          "airtwin demo: realistic sensors; the Pitot's ram port and drain block at 120 s (shaded): indicated "
          "airspeed climbs with the aircraft")


@dataclass
class DemoFlight:
    flight: object
    data: object
    folder: Path


@dataclass
class DemoResult:
    outputs: EstimateOutputs
    rows: list[tuple[float, float, float, float]]  # (t [s], Pitot-alone TAS error, airtwin's, its 1-sigma) [m/s]
    rmse_after: float        # airtwin's TAS RMSE from the icing on [m/s]
    max_after: float         # ... and its largest error [m/s]
    pitot_end: float         # the iced Pitot's own TAS error at the end [m/s]


def demo_flight(out: str | Path, progress=None) -> DemoFlight:
    """The flight simulated, measured and written to out (flight-log folder, flight.png, sensors.png)."""
    flight, suite, faults = fly(SCENARIO, preset="realistic", fault_specs=[FAULT], progress=progress)
    data = measure(flight, "realistic", suite, faults)
    folder, _ = write_simulation(out, flight, data, command="demo", titles=TITLES)
    return DemoFlight(flight, data, folder)


def demo_estimate(demo: DemoFlight, progress=None) -> DemoResult:
    """The estimate of the demo's log (read as written: the flight-log folder is the interface) with the
    monitor, its outputs beside the log, and the airspeed errors against truth."""
    flight, data, out = demo.flight, demo.data, demo.folder
    # what the iced Pitot alone says (its impact pressure with the true static pressure and temperature)
    p = data.streams["pitot"]
    tr = flight.truth
    kp = np.clip(np.searchsorted(tr["t"], p["t"]), 0, len(tr["t"]) - 1)
    pitot_tas = tas_from_qc(p["qc"], tr["p_static"][kp], tr["temperature"][kp])
    log = read_log(out)
    twin = flight.aircraft.perturbed(TWIN_SEED)
    cfg = EstimatorConfig()
    monitor = Monitor(MonitorConfig(), cfg.keyframe_rate)
    t0 = time.perf_counter()
    est = Estimator(log, twin, cfg, monitor=monitor).run(progress=progress)
    wall = time.perf_counter() - t0
    isolated = [e.t for e in monitor.events if e.event == "isolated"]
    events = [(T_ICING, "Pitot ices")] + [(t, "isolated") for t in isolated[:1]]
    outputs = write_estimate(out, log, est, cfg, wall,
                             "airtwin demo: the Pitot ices at 120 s; the monitor isolates it, the twin carries the "
                             "airspeed", overlays={"tas": (p["t"], pitot_tas, "iced Pitot alone")}, events=events)
    c = est.columns
    k = np.clip(np.searchsorted(tr["t"], c["t"] - 1e-9), 0, len(tr["t"]) - 1)
    est_err = c["tas"] - tr["tas"][k]
    pit_err = pitot_tas - tr["tas"][kp]
    rows = []
    for tt in REPORT_TIMES:
        i = min(int(np.searchsorted(p["t"], tt - 1e-9)), len(pit_err) - 1)
        j = min(int(np.searchsorted(c["t"], tt - 1e-9)), len(est_err) - 1)
        rows.append((c["t"][j], pit_err[i], est_err[j], c["tas_sigma"][j]))
    after = c["t"] >= T_ICING
    return DemoResult(outputs, rows, float(np.sqrt(np.mean(est_err[after] ** 2))), float(np.abs(est_err[after]).max()),
                      float(pit_err[-1]))

"""airtwin command line: demo, simulate, convert, estimate, live, replay, campaign, report, identify, trim,
list. A thin layer over the library: each command parses its options, calls the library and prints what it
returns; every module it needs is imported when the command runs, so `airtwin --version` starts at once.

Every command turns bad input into one clear line on stderr and exit status 2, never a traceback.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import sys
import time
from pathlib import Path

from airtwin.errors import AirtwinError, ConfigError


def _progress_bar(desc: str, enabled: bool):
    """(update(k, n), close) of a tqdm bar on stderr; no-ops when not enabled."""
    if not enabled:
        return None, lambda: None
    from tqdm import tqdm

    bar = tqdm(total=100, desc=desc, unit="%", leave=False, file=sys.stderr, mininterval=0.5,
               bar_format="{desc}: {percentage:3.0f}%|{bar}| {elapsed}<{remaining}")

    def update(k, n):
        pct = int(100 * k / max(n, 1))
        if pct > bar.n:
            bar.update(pct - bar.n)

    return update, bar.close


def _with_progress(desc: str, enabled: bool, job):
    """job(progress) under a progress bar."""
    update, close = _progress_bar(desc, enabled)
    try:
        return job(update)
    finally:
        close()


def _print_estimate(outputs) -> None:
    for note in outputs.notes:
        print(f"airtwin: warning: {note}", file=sys.stderr)
    print("\n".join(outputs.lines()))


def cmd_simulate(args) -> int:
    from airtwin.simulation import flight_summary, fly, measure, write_simulation

    if args.aircraft and args.engine != "jsbsim":
        raise ConfigError("--aircraft", "", "names a JSBSim model and needs --engine jsbsim (the airtwin engine flies "
                                            "the scenario's aircraft)")
    flight, suite, faults = _with_progress(f"simulating {args.scenario}", not args.quiet, lambda p: fly(
        args.scenario, args.seed, args.duration, args.sensors, args.fault, args.engine, args.aircraft, p))
    data = measure(flight, args.sensors, suite, faults)
    out, written = write_simulation(args.output, flight, data, plots=not args.no_plots)
    print("\n".join(flight_summary(flight)))
    if data is not None:
        print(f"  sensors: preset {data.suite.preset}, {len(data.faults)} fault(s) injected"
              + "".join(f"\n    {f.sensor}:{f.kind} from {f.t_start:g} s"
                        + (f" to {f.t_end:g} s" if f.t_end is not None else "") for f in data.faults))
    print(f"wrote {out}/: " + ", ".join(written))
    return 0


def cmd_demo(args) -> int:
    from airtwin.demo import demo_estimate, demo_flight
    from airtwin.simulation import flight_summary

    print("airtwin demo: the source paper's 200 s flight of the Ryan Navion, a Pitot that ices over (ram port")
    print("and drain blocked) at the start of the climb, and airtwin's estimate through it: the fault monitor")
    print("finds the Pitot lying, stops fusing it, and the digital twin (10-20 % off the aircraft) carries on")
    demo = _with_progress("simulating paper-200s", not args.quiet, lambda p: demo_flight(Path(args.output), p))
    print("\n".join(flight_summary(demo.flight)))
    res = _with_progress("estimating (online, fault monitor on)", not args.quiet, lambda p: demo_estimate(demo, p))
    _print_estimate(res.outputs)
    print("  airspeed error [m/s]    Pitot alone   airtwin (1 sigma)")
    for t, pitot, est, sigma in res.rows:
        print(f"    at {t:5.0f} s            {pitot:+8.2f}      {est:+6.2f} ({sigma:.2f})")
    print(f"  after the icing: airtwin TAS RMSE {res.rmse_after:.2f} m/s, max {res.max_after:.2f} m/s; the Pitot "
          f"alone ends {res.pitot_end:+.1f} m/s off")
    out = demo.folder
    print(f"wrote {out}/ (truth, {len(demo.data.streams)} sensor streams, faults.csv, meta.toml, estimate.csv, "
          f"health.csv, events.csv, metrics.json), plots {out / 'flight.png'}, {out / 'sensors.png'} and "
          f"{out / 'estimate.png'}")
    return 0


def cmd_convert(args) -> int:
    rep = _convert(args.file, args.output, _convert_options(args, args.aircraft), args.quiet)
    print(f"wrote {rep.folder}/ (flight-log folder, docs/flight-log.md)")
    return 0


def _convert(path, folder, options, quiet=False):
    from airtwin.sensors.formats.conversion import convert

    rep = convert(path, folder, options)
    if not quiet:
        print("\n".join(rep.lines()))
    return rep


def _convert_options(args, aircraft=None):
    from airtwin.sensors.formats.conversion import ConvertOptions

    throw = None
    if getattr(args, "surface_throw_deg", None):
        try:
            throw = tuple(math.radians(float(x)) for x in args.surface_throw_deg.split(","))
        except ValueError:
            throw = ()
        if len(throw) != 3 or not all(0.0 < x < math.radians(90.0) for x in throw):
            raise ConfigError("--surface-throw-deg", "", "give three deflections ELEV,AIL,RUD in degrees, "
                              f"each in (0, 90), got {args.surface_throw_deg!r}")
    date = getattr(args, "date", None)
    if date:
        from airtwin.sensors.magnetometer import decimal_year
        try:
            decimal_year(date)
        except ValueError:
            raise ConfigError("--date", "", f"not an ISO 8601 date-time: {date!r}") from None
    return ConvertOptions(surface_throw=throw, date=date, aircraft=aircraft,
                          sensors=getattr(args, "sensors", None))


def cmd_replay(args) -> int:
    from airtwin.replay import parse_address, replay

    try:
        host, port = parse_address(args.xplane_to)
    except ValueError as exc:
        raise ConfigError("--xplane-to", "", str(exc)) from None
    update, close = _progress_bar(f"replaying to {host}:{port}", not args.quiet)
    try:
        out = replay(args.logdir, host, port, version=args.xplane_version, rate=args.rate, speed=args.speed,
                     duration=args.duration, progress=update, surface_throw=_convert_options(args).surface_throw)
    except ValueError as exc:
        if isinstance(exc, AirtwinError):
            raise
        raise ConfigError("replay", "", str(exc)) from None
    finally:
        close()
    print(f"sent {out['packets']} X-Plane {args.xplane_version} DATA packets to {host}:{port} in "
          f"{out['seconds']:.1f} s (at most {out['late_max_ms']:.1f} ms behind schedule)")
    return 0


def _ms(x) -> str:
    return "n/a" if x is None else f"{x:.1f} ms"


def cmd_live(args) -> int:
    from airtwin.dynamics.config import load_toml
    from airtwin.live import LiveOptions, LiveRun

    if not args.xplane:
        raise ConfigError("live", "", "give the source: --xplane (X-Plane 11/12 DATA packets over UDP)")
    if not 0 < args.port < 65536:
        raise ConfigError("--port", "", f"must be 1..65535, got {args.port}")
    json_to = None if args.json == "none" else args.json
    if json_to not in (None, "-"):
        from airtwin.replay import parse_address
        try:
            host, port = parse_address(json_to)
            import socket
            socket.getaddrinfo(host, port, socket.AF_INET, socket.SOCK_DGRAM)
        except (ValueError, OSError) as exc:
            raise ConfigError("--json", "", str(exc)) from None
    opts = LiveOptions(address=args.address, port=args.port,
                       xplane_version=0 if args.xplane_version == "auto" else int(args.xplane_version),
                       aircraft=args.aircraft, sensors=args.sensors, seed=args.seed,
                       surface_throw=_convert_options(args).surface_throw, json_to=json_to, output=args.output,
                       idle_exit=args.idle_exit, duration=args.duration, status=not args.quiet,
                       monitor=not args.no_monitor, date=args.date, faults=tuple(args.fault or ()),
                       config=load_toml(args.config) if args.config else {})
    try:
        run = LiveRun(opts)
    except ValueError as exc:
        raise ConfigError("live", "", str(exc)) from None
    s = run.run()
    if run.outputs is not None:   # stdout may carry the JSON lines: the summary goes to stderr
        print("\n".join(run.outputs.notes + run.outputs.lines()), file=sys.stderr)
    lat = s["latency_ms"]
    print(f"live: {s['packets']} packets ({sum(s['rejected'].values())} rejected, {s['lost_packets']} lost), "
          f"{s['keyframes']} keyframes, latency p50 {_ms(lat['p50'])}, p99 {_ms(lat['p99'])}"
          + (" (interrupted)" if s["interrupted"] else ""), file=sys.stderr)
    for note in s["notes"]:
        print(f"live: note: {note}", file=sys.stderr)
    return 0


def cmd_estimate(args) -> int:
    from airtwin.estimation import estimate_log
    from airtwin.outputs import write_estimate

    if Path(args.logdir).is_file():  # a PX4 ULog or ArduPilot DataFlash file: convert next to the outputs
        folder = Path(args.output) / "log"
        _convert(args.logdir, folder, _convert_options(args, args.aircraft), args.quiet)
        args.logdir = str(folder)
    t0 = time.perf_counter()
    run = _with_progress("estimating", not args.quiet, lambda p: estimate_log(
        args.logdir, args.aircraft, args.config, args.mode, args.no_air_data, args.no_twin,
        monitor=not args.no_monitor, monitor_config=args.monitor_config, progress=p))
    wall = time.perf_counter() - t0
    for note in run.notes:
        print(f"airtwin: note: {note}", file=sys.stderr)
    title = (f"airtwin {run.config.mode} estimate of {Path(args.logdir).name}"
             + (" (no air data)" if args.no_air_data else "") + (" (no twin)" if args.no_twin else ""))
    _print_estimate(write_estimate(args.output, run.log, run.estimate, run.config, wall, title,
                                   plots=not args.no_plots))
    return 0


def cmd_campaign(args) -> int:
    from airtwin.campaign import load_campaign, run_campaign

    camp = load_campaign(args.file)
    if args.jobs is not None and args.jobs < 1:
        raise ConfigError("--jobs", "", f"must be >= 1, got {args.jobs}")
    n = len(camp.runs()) if not args.limit else min(args.limit, len(camp.runs()))
    where = f"the Dask scheduler {args.scheduler}" if args.scheduler else f"{args.jobs or os.cpu_count()} local process(es)"
    print(f"campaign {camp.name}: {n} runs on {where}")
    t0 = time.perf_counter()
    results = run_campaign(camp, args.output, jobs=args.jobs, scheduler=args.scheduler, progress=not args.quiet,
                           limit=args.limit)
    print(f"{len(results)} runs in {time.perf_counter() - t0:.0f} s")
    print((Path(args.output) / "summary.md").read_text())
    print(f"wrote {args.output}/: runs.csv, runs/*.json, summary.csv, summary.md")
    return 0


def cmd_report(args) -> int:
    from airtwin.report import write_report

    path = write_report(args.folder, args.output)
    print(f"wrote {path} and {path.with_suffix('.html')} (plots beside them)")
    return 0


def _positive_int(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {n}")
    return n


def _window(text: str) -> tuple[float, float]:
    try:
        a, b = (float(x) for x in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected T0:T1 in seconds, got {text!r}") from None
    if not b > a:
        raise argparse.ArgumentTypeError(f"the window {text!r} must end after it starts")
    return a, b


def cmd_identify(args) -> int:
    from airtwin.dynamics.aircraft import load_aircraft
    from airtwin.graph.config import EstimatorConfig
    from airtwin.identification import IdentifyConfig, excitation_summary, fit_report, write_aircraft
    from airtwin.sensors.formats.flightlog import read_log
    from airtwin.twin_validation import identify_validated, pooled_line

    logs = [read_log(d) for d in args.logdirs]
    name = args.aircraft or logs[0].meta.get("aircraft", {}).get("name")
    if not name:
        raise ConfigError(str(args.logdirs[0]), "aircraft", "the log does not name its aircraft: give --aircraft "
                                                            "(its mass, inertia, geometry and model structure)")
    prior = load_aircraft(name)
    validate = [read_log(d) for d in args.validate] if args.validate else None
    if validate or not args.no_validate:
        what = ("the flights given with --validate" if validate else "the last log held out" if len(logs) > 1
                else f"{args.holdout_windows} window(s) of the log held out in turn")
        print(f"validation: {what}, an air-data loss replayed on each with the twin (--no-validate to skip)",
              flush=True)
    ident, fits, vals, scale = identify_validated(
        logs, prior, IdentifyConfig(exclude=tuple(args.exclude or ())), validate=validate,
        holdout=0.0 if args.no_validate else 0.3, windows=args.holdout_windows,
        on_log=lambda lg: print(f"{lg.folder}: the air data without the twin (batch smoother) ...", flush=True))
    if args.name:
        ident = dataclasses.replace(ident, name=args.name)
    out = write_aircraft(args.output, ident, fits, [str(d) for d in args.logdirs])
    truth = load_aircraft(args.truth) if args.truth else None
    rep_dir = Path(args.report) if args.report else out.with_name(out.stem + "-fit")
    fit_report(fits, truth, rep_dir, vals, pooled_line(vals) if len(vals) > 1 else None)
    print("| parameter | estimate | 1-sigma |\n|---|---|---|")
    for fit in fits:
        for nm, th, sg in zip(fit.names, fit.theta, fit.sigma):
            print(f"| {nm} | {th:.5g} | {sg:.3g} |")
    for fit in fits:
        print(f"{fit.equation}: R^2 " + ", ".join(f"{k} {v:.3f}" for k, v in fit.r2.items())
              + f" over {fit.rows} keyframes ({fit.dropped} outliers dropped)")
    for w in (w for fit in fits for w in fit.warnings):
        print(f"warning: {w}")
    for a in excitation_summary(fits):
        print(f"unexcited: {a}")
    for v in vals:
        print(f"validation: {v.line()}")
    if len(vals) > 1:
        print(f"validation: {pooled_line(vals)}")
    for v in (v for v in vals if v.verdict()):
        print(f"warning: {v.verdict()}")
    if vals:
        own = ident.validation.get("gust_from_flight", 0.0) > 0.5
        gust = ident.validation.get("gust_sigma_h")
        where = ("" if gust is None else f", in air like the replay's (horizontal gusts up to "
                 f"{EstimatorConfig().wind_gust_alike:g} x {gust:.2f} m/s rms; rougher: the configured ones)")
        print("validation: without air data the wind's gusts are " + ("the flight's own (rms while air data were "
              "fused)" + where if own else "the configured ones") + ": the replay's better of the two")
        print(f"validation: the twin's model error scaled by {scale[0]:.2f} (longitudinal) and {scale[1]:.2f} "
              "(lateral) so that its outage sigmas cover what the replay measured")
    print(f"wrote {out} and {rep_dir}/fit.md, fit.png")
    return 0


def cmd_trim(args) -> int:
    from airtwin.dynamics.aircraft import load_aircraft
    from airtwin.dynamics.atmosphere import Atmosphere
    from airtwin.dynamics.trim import TrimCondition, linearize, modes, trim
    from airtwin.outputs import json_safe

    ac = load_aircraft(args.aircraft)
    ref = ac.reference_condition
    tas = args.speed if args.speed is not None else ref.get("tas", 50.0)
    alt = args.altitude if args.altitude is not None else ref.get("alt", 0.0)
    for name, v in (("--speed", tas), ("--altitude", alt), ("--climb-rate", args.climb_rate),
                    ("--turn-rate", args.turn_rate)):
        if not math.isfinite(v):
            raise ConfigError(name, "", f"must be a finite number, got {v}")
    if abs(args.climb_rate) >= tas:
        raise ConfigError("--climb-rate", "", f"|climb rate| must be below the airspeed ({tas} m/s)")
    try:
        atm = Atmosphere(args.delta_t)
        atm.at(alt)
    except ValueError as exc:
        raise ConfigError("--delta-t/--altitude", "", str(exc)) from None
    cond = TrimCondition(tas, alt, math.asin(args.climb_rate / tas), math.radians(args.turn_rate))
    tr = trim(ac, cond, atm)
    ms = modes(linearize(ac, tr, atm, args.assumptions), tas)
    if args.json:
        print(json.dumps(json_safe({"aircraft": ac.name, "assumptions": args.assumptions, "trim": tr.as_dict(),
                                     "modes": [m.as_dict() for m in ms]}), indent=2, allow_nan=False))
        return 0
    d = math.degrees
    print(f"{ac.name}: trim at TAS {tas:.2f} m/s, altitude {alt:.0f} m, climb {args.climb_rate:.2f} m/s, "
          f"turn {args.turn_rate:.2f} deg/s (ISA{args.delta_t:+.0f} K)")
    print(f"  alpha {d(tr.alpha):7.3f} deg   pitch {d(tr.theta):7.3f} deg   bank {d(tr.phi):7.3f} deg")
    print(f"  elevator {d(tr.elevator):7.3f} deg   aileron {d(tr.aileron):7.3f} deg   rudder {d(tr.rudder):7.3f} deg")
    print(f"  throttle {tr.throttle:6.3f}   thrust {tr.thrust:7.1f} N   CL {tr.cl:.4f}")
    print(f"linear modes ({args.assumptions} model):")
    print(f"  {'mode':14s} {'eigenvalue':>22s} {'wn [rad/s]':>11s} {'zeta':>7s} {'tau [s]':>9s} {'period [s]':>10s}")
    for m in ms:
        lam = f"{m.eigenvalue.real:.4f} {'+' if m.eigenvalue.imag >= 0 else '-'} {abs(m.eigenvalue.imag):.4f}i"
        per = f"{m.period:.2f}" if m.period else "-"
        print(f"  {m.name:14s} {lam:>22s} {m.wn:11.4f} {m.zeta:7.3f} {m.tau:9.3f} {per:>10s}")
    return 0


def cmd_list(args) -> int:
    from airtwin.dynamics.aircraft import available_aircraft, load_aircraft
    from airtwin.dynamics.scenario import available_scenarios, load_scenario
    from airtwin.simulation import SCENARIO_SECTIONS

    print("aircraft:")
    for n in available_aircraft():
        print(f"  {n:16s} {load_aircraft(n).description}")
    print("scenarios:")
    for n in available_scenarios():
        print(f"  {n:16s} {load_scenario(n, extra_sections=SCENARIO_SECTIONS).description}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="airtwin", description=__doc__.splitlines()[0])
    from airtwin import __version__
    p.add_argument("--version", action="version", version=f"airtwin {__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    d = sub.add_parser("demo", help="simulate the paper's flight and write plots")
    d.add_argument("-o", "--output", default="airtwin-demo", help="output folder (default: airtwin-demo)")
    d.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    d.set_defaults(func=cmd_demo)

    s = sub.add_parser("simulate", help="simulate a scenario and write a flight-log folder")
    s.add_argument("--scenario", required=True, help="built-in scenario name or a scenario .toml file")
    s.add_argument("--seed", type=int, help="random seed (turbulence and sensors)")
    s.add_argument("--duration", type=float, help="override the scenario's duration [s]")
    s.add_argument("-o", "--output", required=True, help="output folder")
    s.add_argument("--sensors", choices=("paper", "realistic", "none"), default=None,
                   help="sensor preset (default: the scenario's [sensors] table, else realistic); "
                        "none writes the truth only")
    s.add_argument("--fault", action="append", metavar="SPEC",
                   help="inject a fault: SENSOR:KIND@T_START[-T_END][:key=value,...], e.g. pitot:trapped@120 "
                        "(repeatable; see docs/faults.md)")
    s.add_argument("--engine", choices=("airtwin", "jsbsim"), default="airtwin",
                   help="flight model: the project's 6-DOF (default) or JSBSim (pip install 'airtwin[jsbsim]')")
    s.add_argument("--aircraft", help="with --engine jsbsim: the JSBSim model (default c172p; DHC6, the Twin "
                                      "Otter; a model with JSBSim's own autopilot, c172x, flies with that one)")
    s.add_argument("--no-plots", action="store_true", help="do not write the plots")
    s.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    s.set_defaults(func=cmd_simulate)

    t = sub.add_parser("trim", help="trim an aircraft and print its linear modes")
    t.add_argument("--aircraft", default="navion-nelson", help="aircraft name or .toml file")
    t.add_argument("--speed", type=float, help="true airspeed [m/s] (default: the file's reference)")
    t.add_argument("--altitude", type=float, help="altitude [m] (default: the file's reference)")
    t.add_argument("--climb-rate", type=float, default=0.0, help="vertical speed [m/s], climb > 0")
    t.add_argument("--turn-rate", type=float, default=0.0, help="turn rate [deg/s], right > 0")
    t.add_argument("--delta-t", type=float, default=0.0, help="ISA temperature offset [K]")
    t.add_argument("--assumptions", choices=("full", "nelson"), default="full",
                   help="full 6-DOF model, or Nelson's simplifications (thrust independent of speed, Zq = 0)")
    t.add_argument("--json", action="store_true", help="print JSON")
    t.set_defaults(func=cmd_trim)

    cv = sub.add_parser("convert", help="convert a PX4 ULog (.ulg) or ArduPilot DataFlash (.bin) log into a "
                                         "flight-log folder")
    cv.add_argument("file", help="the autopilot's log file (format told by its first bytes)")
    cv.add_argument("-o", "--output", required=True, help="output folder")
    cv.add_argument("--aircraft", help="aircraft name or .toml to record in meta.toml (the estimator's twin)")
    cv.add_argument("--surface-throw-deg", metavar="ELEV,AIL,RUD",
                    help="full-scale deflections [deg] of a normalised command of 1: writes controls.csv")
    cv.add_argument("--date", help="UTC date-time of the log's start, ISO 8601 (default: from the GPS)")
    cv.add_argument("--sensors", metavar="PRESET",
                    help="sensor preset name or .toml with the instruments' lever arms, GPS delay and lags "
                         "(docs/sensors.md), recorded for the estimator")
    cv.add_argument("-q", "--quiet", action="store_true", help="print only the output folder")
    cv.set_defaults(func=cmd_convert)

    rpl = sub.add_parser("replay", help="send a flight log's true state as X-Plane DATA packets at real-time pace")
    rpl.add_argument("logdir", help="flight-log folder with truth.csv (airtwin simulate)")
    rpl.add_argument("--xplane-to", required=True, metavar="HOST:PORT", help="where to send, e.g. 127.0.0.1:49005")
    rpl.add_argument("--xplane-version", type=int, choices=(11, 12), default=12,
                     help="packet layout to imitate (angular velocities differ; default 12)")
    rpl.add_argument("--rate", type=float, default=50.0, help="packets per second of flight (default 50)")
    rpl.add_argument("--speed", type=float, default=1.0, help="pace: 1 = real time (default), 2 = twice as fast")
    rpl.add_argument("--duration", type=float, help="send only the first N seconds")
    rpl.add_argument("--surface-throw-deg", metavar="ELEV,AIL,RUD",
                     help="send the control surfaces in row 11 as commands of this full-scale deflection [deg]")
    rpl.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    rpl.set_defaults(func=cmd_replay)

    lv = sub.add_parser("live", help="estimate in real time from X-Plane's UDP DATA packets")
    lv.add_argument("--xplane", action="store_true", help="the source: X-Plane 11/12 Data Output, 'Network via UDP'")
    lv.add_argument("--port", type=int, default=49005, help="UDP port to listen on (default 49005)")
    lv.add_argument("--address", default="127.0.0.1", help="address to listen on (default 127.0.0.1; 0.0.0.0: all)")
    lv.add_argument("--xplane-version", choices=("11", "12", "auto"), default="12",
                    help="the sender's version (its angular velocities differ; default 12, checked against the "
                         "attitude's rates); auto: told from the data once the aircraft turns")
    lv.add_argument("--aircraft", default="navion-nelson", help="the digital twin: aircraft name or .toml")
    lv.add_argument("--sensors", metavar="PRESET", help="add a sensor preset's noise and biases to the readings")
    lv.add_argument("--seed", type=int, default=0, help="seed of that noise")
    lv.add_argument("--surface-throw-deg", metavar="ELEV,AIL,RUD",
                    help="full-scale deflections [deg] of row 11's commands: gives the twin its controls")
    lv.add_argument("--json", default="-", metavar="-|HOST:PORT|none",
                    help="where the JSON lines go: stdout (default), a UDP address, or none")
    lv.add_argument("-o", "--output", default="airtwin-live", help="output folder written on exit")
    lv.add_argument("--idle-exit", type=float, help="end after this many seconds without a packet")
    lv.add_argument("--duration", type=float, help="end after this many seconds of simulation time")
    lv.add_argument("--fault", action="append", metavar="SPEC",
                    help="inject a fault into the readings, in simulation time: SENSOR:KIND@T0[-T1][:key=value,...] "
                         "(repeatable; one Pitot probe; docs/faults.md)")
    lv.add_argument("--no-monitor", action="store_true", help="no fault monitor")
    lv.add_argument("--config", help="estimator settings TOML")
    lv.add_argument("--date", help="UTC date of the flight, ISO 8601 (the magnetic model's epoch; default: now)")
    lv.add_argument("-q", "--quiet", action="store_true", help="no status line")
    lv.set_defaults(func=cmd_live)

    e = sub.add_parser("estimate", help="estimate airspeed, alpha, beta and wind from a flight-log folder")
    e.add_argument("logdir", help="flight-log folder (docs/flight-log.md), or a PX4 .ulg / ArduPilot .bin file "
                                  "(converted into OUTPUT/log first)")
    e.add_argument("--surface-throw-deg", metavar="ELEV,AIL,RUD",
                   help="with a .ulg/.bin file: the surfaces' full-scale deflections [deg] (see convert)")
    e.add_argument("--date", help="with a .ulg/.bin file: the log's UTC start, ISO 8601 (see convert)")
    e.add_argument("--sensors", metavar="PRESET", help="with a .ulg/.bin file: the instruments' preset (see convert)")
    e.add_argument("-o", "--output", required=True, help="output folder")
    e.add_argument("--mode", choices=("online", "batch"), help="online fixed-lag smoother (default) or batch")
    e.add_argument("--aircraft", help="the digital twin: aircraft name or .toml (default: the log's aircraft)")
    e.add_argument("--config", help="estimator settings TOML (graph.config.EstimatorConfig fields)")
    e.add_argument("--no-air-data", action="store_true", help="do not fuse the Pitot and vanes")
    e.add_argument("--no-twin", action="store_true", help="do not use the digital-twin factors (kinematics only)")
    e.add_argument("--no-plots", action="store_true", help="do not write estimate.png")
    e.add_argument("--no-monitor", action="store_true",
                   help="fuse every air-data sensor throughout (no fault detection, no health.csv)")
    e.add_argument("--monitor-config", help="fault-monitor settings TOML (graph.config.MonitorConfig fields)")
    e.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    e.set_defaults(func=cmd_estimate)

    cp = sub.add_parser("campaign", help="run an evaluation campaign (scenarios x faults x magnitudes x seeds)")
    cp.add_argument("file", help="campaign TOML (see campaigns/ and airtwin/campaign.py)")
    cp.add_argument("-o", "--output", required=True, help="output folder (runs.csv, summary.csv, summary.md)")
    cp.add_argument("--jobs", type=int, help="local worker processes (default: every core)")
    cp.add_argument("--scheduler", help="a Dask scheduler address (tcp://host:8786): run there instead")
    cp.add_argument("--limit", type=int, help="only the first N runs (a quick look)")
    cp.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    cp.set_defaults(func=cmd_campaign)

    rp = sub.add_parser("report", help="turn a campaign or estimate folder into report.md and report.html")
    rp.add_argument("folder", help="an `airtwin campaign` or `airtwin estimate` output folder")
    rp.add_argument("-o", "--output", help="where to write the report (default: the folder itself)")
    rp.set_defaults(func=cmd_report)

    idp = sub.add_parser("identify", help="fit the twin's aerodynamic and thrust model to flight logs (least squares)")
    idp.add_argument("logdirs", nargs="+", metavar="LOGDIR", help="flight-log folders with healthy air data")
    idp.add_argument("-o", "--output", required=True, help="the identified aircraft .toml to write")
    idp.add_argument("--aircraft", help="prior aircraft (mass, inertia, geometry, model structure; default: the log's)")
    idp.add_argument("--exclude", action="append", type=_window, metavar="T0:T1",
                     help="leave out this window of every log [s] (repeatable), e.g. where air data were faulty")
    idp.add_argument("--name", help="name of the identified aircraft (default: the prior's)")
    idp.add_argument("--truth", help="an aircraft to compare with in the fit report (simulated logs)")
    idp.add_argument("--report", help="fit report folder (default: next to the output, <name>-fit/)")
    idp.add_argument("--validate", action="append", metavar="LOGDIR",
                     help="another flight to replay an air-data loss on with the twin (repeatable); default: the "
                          "last log held out, or with one log windows of 30 %% of it, each held out in turn")
    idp.add_argument("--holdout-windows", type=_positive_int, default=3, metavar="N",
                     help="with one log: how many windows of it the validation holds out in turn (default 3; "
                          "each costs a fit and a replay; 1: its last 30 %%)")
    idp.add_argument("--no-validate", action="store_true", help="skip the validation (faster)")
    idp.set_defaults(func=cmd_identify)

    ls = sub.add_parser("list", help="list the shipped aircraft and scenarios")
    ls.set_defaults(func=cmd_list)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except AirtwinError as exc:
        print(f"airtwin: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("airtwin: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. `airtwin trim --json | head`
        sys.stderr.close()
        return 0


if __name__ == "__main__":
    sys.exit(main())

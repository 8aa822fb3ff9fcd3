"""`airtwin live --xplane`: X-Plane's DATA packets in, the online smoother in real time, estimates out.

Packets are read from a UDP socket (127.0.0.1 unless another address is given) into a fixed buffer of
sensors.formats.xplane.MAX_PACKET + 1 bytes; each is parsed (sensors.formats.xplane.parse_data), turned
into instrument readings (sensors.formats.xplane.Instruments, optionally with a sensor preset's noise and
biases), pushed into graph.streaming.StreamingEstimator, which solves every keyframe whose data are
complete. Each solved keyframe goes out as one JSON line (stdout or UDP); a status line on stderr shows
airspeed, alpha, beta, wind and the fault monitor's view of each air-data sensor. On exit (Ctrl-C, SIGTERM, --duration,
or a sender silent for --idle-exit seconds) the rest is solved and the output folder written: the
received flight as a flight-log folder (log/), estimate.csv, metrics.json, live.json (counters,
latencies), health.csv, events.csv and the plots.

Latency is measured end to end: from the kernel's receive timestamp of the packet that completed a
keyframe's data (SO_TIMESTAMPNS; the time recv returned where the platform lacks it) to the moment its
estimate is written out.
"""
from __future__ import annotations

import dataclasses
import json
import math
import signal
import socket
import struct
import sys
import threading
import time
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import tomli_w

from airtwin.dynamics.aircraft import load_aircraft
from airtwin.dynamics.config import build
from airtwin.dynamics.earth import LocalFrame
from airtwin.errors import AirtwinError, FlightLogError, PacketError
from airtwin.graph.config import LIVE_SETTINGS, EstimatorConfig, MonitorConfig
from airtwin.graph.keyframes import reference_field
from airtwin.graph.monitor import Monitor
from airtwin.graph.streaming import StreamingEstimator
from airtwin.outputs import json_safe, write_estimate
from airtwin.replay import parse_address
from airtwin.sensors.faults import parse_fault
from airtwin.sensors.formats.flightlog import FlightLog, quantize, units, write_faults, write_meta, write_stream
from airtwin.sensors.formats.xplane import (
    KNOWN_ROWS,
    LIVE_COLUMNS,
    MAX_PACKET,
    Instruments,
    VersionCheck,
    decode,
    parse_data,
)
from airtwin.sensors.suite import load_suite

REQUIRED_ROWS = (1, 4, 16, 17, 20, 21)   # time, loads, rates, attitude, position, velocity
MAX_TIME_JUMP = 2.0                       # a step of simulation time above this is refused [s]
JUMP_PACKETS = 50                         # packets in a row on another timeline end the run
HOLD_PACKETS = 1500                       # --xplane-version auto: packets held until the data tell (30 s at 50 Hz)
RECEIVE_BUFFER = 1 << 22                  # bytes of socket buffer asked for (the kernel may give less)
SO_TIMESTAMPNS = getattr(socket, "SO_TIMESTAMPNS", 35 if sys.platform.startswith("linux") else None)


@dataclass
class LiveOptions:
    """Settings of a live run (the CLI's options; units SI)."""

    address: str = "127.0.0.1"
    port: int = 49005
    xplane_version: int = 12            # 11, 12, or 0: told from the data (sensors.formats.xplane.VersionCheck)
    aircraft: str = "navion-nelson"
    sensors: str | None = None          # preset name or file: noise and biases; None: exact readings
    seed: int = 0
    surface_throw: tuple[float, float, float] | None = None   # [rad]: controls from row 11
    json_to: str | None = "-"           # "-" stdout, HOST:PORT over UDP, None: no JSON
    output: str = "airtwin-live"
    idle_exit: float | None = None      # end after this long without a packet [s] (None: wait)
    duration: float | None = None       # end after this much simulation time [s]
    status: bool = True
    monitor: bool = True
    date: str | None = None             # ISO 8601 UTC of the flight (WMM epoch); default: now
    faults: tuple[str, ...] = ()        # fault specs (docs/faults.md), simulation time [s]
    config: dict = field(default_factory=dict)   # graph.config.EstimatorConfig fields


@dataclass
class Counters:
    packets: int = 0
    bytes: int = 0
    rejected: dict = field(default_factory=dict)   # reason -> packets
    unknown_rows: int = 0
    lost: int = 0                                   # packets missing by the simulation time's steps
    silences: int = 0                               # gaps of more than 1 s between packets
    readings: dict = field(default_factory=dict)    # stream -> samples pushed
    json_errors: int = 0                            # JSON lines that could not be sent

    def reject(self, reason: str):
        self.rejected[reason] = self.rejected.get(reason, 0) + 1


class LiveRun:
    def __init__(self, opts: LiveOptions):
        self.opts = opts
        self.aircraft = load_aircraft(opts.aircraft)
        # the live defaults (graph.config.LIVE_SETTINGS: latency over throughput); a --config wins
        self.settings = {**LIVE_SETTINGS, **opts.config, "mode": "online"}
        self.cfg = build(EstimatorConfig, self.settings, "estimator settings")
        self.suite = None
        if opts.sensors:
            self.suite = load_suite(opts.sensors, source="--sensors")
        self.faults = [parse_fault(f) for f in opts.faults]   # ValueError names a bad spec
        self.counters = Counters()
        self.version = opts.xplane_version or None   # 0: auto, from the data
        self.version_said = None
        self.vcheck = VersionCheck()
        self.held: list = []
        self.notes: list[str] = []
        self.other_t, self.other_run = None, 0   # a timeline the packets jumped to (_time_ok)
        self.sender = None
        self.interrupted = False
        self.receive_buffer = None
        if opts.monitor and not self.cfg.covariance:
            raise ValueError("the fault monitor needs covariance = true (or give --no-monitor)")
        self.live = None
        self.outputs = None    # what the output folder holds, once the run has ended (airtwin.outputs)
        self.instruments = None
        self.latencies: list[float] = []
        self.rows_out = 0
        self.stop = False
        self.last_t = None
        self.dt_packets: list[float] = []
        self.t_first = None
        self.json_sock = None
        self.json_addr = None
        self.last_health: dict = {}

    # ------------------------------------------------------------ set-up on the first complete packet

    def _meta(self, s) -> dict:
        date = self.opts.date or datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
        sens = {"lever_arms": {k: [0.0, 0.0, 0.0] for k in ("imu", "gps", "pitot", "vanes")}, "pitot_count": 1}
        if self.suite is not None:  # what the readings apply: noise, biases, sample times, the GPS delay
            cfg = dataclasses.asdict(self.suite)
            for part in ("imu", "gps", "pitot", "vanes"):
                cfg[part]["lever_arm"] = [0.0, 0.0, 0.0]
            cfg["vanes"]["upwash"] = cfg["vanes"]["sidewash"] = 0.0
            for path in (("imu", "accel"), ("imu", "gyro"), ("gps", "position"), ("gps", "velocity"),
                         ("magnetometer", "channel"), ("barometer", "channel"), ("pitot", "channel"),
                         ("vanes", "alpha"), ("vanes", "beta"), ("tat", "channel"), ("controls", "channel"),
                         ("tachometer", "channel")):
                ch = cfg[path[0]][path[1]]
                ch["bandwidth"], ch["bias_rw"] = math.inf, 0.0
                if path[0] != "gps":
                    ch["delay_samples"] = 0
            sens.update(preset=self.suite.preset, seed=self.opts.seed, config=cfg)
        return {"created_by": "airtwin live",
                "origin": {"lat_deg": s.lat, "lon_deg": s.lon, "alt": s.alt, "date": date},
                "aircraft": {"name": self.aircraft.name}, "sensors": sens,
                "source": {"kind": "x-plane", "version": self.version,
                           "address": f"{self.opts.address}:{self.opts.port}"}}

    def _begin(self, s):

        meta = self._meta(s)
        frame = LocalFrame(math.radians(s.lat), math.radians(s.lon), s.alt)
        scale, direction = reference_field(FlightLog(Path(self.opts.output), meta, {}, [], {}), frame)
        engine = self.aircraft.propulsion.needs_prop_speed
        self.instruments = Instruments(scale * direction, self.suite, self.opts.seed, self.opts.surface_throw, engine,
                                       faults=self.faults)
        cols = {k: v for k, v in LIVE_COLUMNS.items()
                if (k != "controls" or self.opts.surface_throw is not None) and (k != "engine" or engine)}
        mon = Monitor(MonitorConfig(), self.cfg.keyframe_rate) if self.opts.monitor else None
        self.live = StreamingEstimator(meta, self.aircraft, cols, self.cfg, monitor=mon, folder=self.opts.output)
        self.meta = meta

    # ------------------------------------------------------------ one packet

    def handle(self, packet: bytes, received: float) -> None:
        c = self.counters
        c.packets += 1
        c.bytes += len(packet)
        try:
            rows = parse_data(packet)
        except PacketError as exc:
            c.reject(exc.reason)
            return
        c.unknown_rows += sum(1 for r in rows if r not in KNOWN_ROWS)
        r1 = rows.get(1)
        t = float(r1[2]) if r1 and math.isfinite(r1[2]) and r1[2] != -999.0 else None
        if t is None:
            c.reject("no time row (1)")
            return
        bad = implausible(rows)
        if bad:
            c.reject(f"implausible value (row {bad})")
            return
        if not self._time_ok(t):
            return
        said = self.vcheck.add(rows, t)
        if said is not None and self.version_said is None:
            self._version_decided(said)
        if self.version is None:  # --xplane-version auto: held until the data tell (at most HOLD_PACKETS)
            self.held.append(rows)
            if len(self.held) >= HOLD_PACKETS:
                self.version = 12
                self.notes.append(f"the data did not tell X-Plane 11 from 12 in {HOLD_PACKETS} packets "
                                  "(no turn): 12 assumed")
                self._release()
            return
        self._process(rows, received)

    def _time_ok(self, t: float) -> bool:
        """The packet's simulation time against the last one's: lost packets counted; a time not after the
        last one's, or a jump of more than MAX_TIME_JUMP, refused (counted). When JUMP_PACKETS packets in a
        row agree on another timeline (X-Plane reloaded a flight, or its clock jumped), the run ends."""
        c = self.counters
        if self.last_t is not None:
            dt = t - self.last_t
            if not 0.0 < dt <= MAX_TIME_JUMP:
                c.reject("time not increasing" if dt <= 0 else "time jump")
                if self.other_t is not None and 0.0 < t - self.other_t <= MAX_TIME_JUMP:
                    self.other_run += 1
                else:
                    self.other_run = 1
                self.other_t = t
                if self.other_run >= JUMP_PACKETS:
                    self.notes.append(f"the simulation time went from {self.last_t:.2f} s to {t:.2f} s and "
                                      f"stayed there for {JUMP_PACKETS} packets (a new flight?): the run ends")
                    self.stop = True
                return False
            self.other_run, self.other_t = 0, None
            if len(self.dt_packets) >= 20:
                med = float(np.median(self.dt_packets[-50:]))
                if dt > 1.5 * med:
                    c.lost += int(round(dt / med)) - 1
            self.dt_packets.append(dt)
            del self.dt_packets[:-200]
        self.last_t = t
        return True

    def _version_decided(self, v: int) -> None:
        self.version_said = v
        if self.version is None:
            self.version = v
            self._release()
        elif v != self.version:
            msg = (f"the packets look like X-Plane {v}'s, not {self.version}'s (row 16 against the attitude's "
                   f"rates: rms {self.vcheck.residuals[self.version]:.3f} against {self.vcheck.residuals[v]:.3f} rad/s): "
                   f"give --xplane-version {v}")
            self.notes.append(msg)
            sys.stderr.write(f"\nairtwin live: warning: {msg}\n")

    def _release(self) -> None:
        """The packets held while the version was told, in order (their keyframes count no latency)."""
        held, self.held = self.held, []
        for rows in held:
            self._process(rows, None)

    def _process(self, rows: dict, received: float | None) -> None:
        c = self.counters
        s = decode(rows, self.version)
        if self.live is None:
            missing = [r for r in REQUIRED_ROWS if r not in rows]
            if missing or s.lat is None or s.v_ned is None or s.f_body is None or s.omega is None or s.euler is None:
                c.reject("missing rows " + ",".join(map(str, missing or REQUIRED_ROWS)))
                return
            self._begin(s)
            self.t_first = s.t
        for stream, row in self.instruments.readings(s).items():
            if stream not in self.live.buffers:
                continue
            q = quantize(stream, dict(zip(LIVE_COLUMNS[stream], row)))
            if self.live.push(stream, [float(v[()]) for v in q.values()]):
                c.readings[stream] = c.readings.get(stream, 0) + 1
        solved = self.live.poll()
        if solved:
            now = time.time()
            for k in solved:
                lat = None if received is None else now - received
                if lat is not None:
                    self.latencies.append(lat)
                self._emit(k, lat)
        if self.opts.duration is not None and s.t - self.t_first >= self.opts.duration:
            self.stop = True

    def _health(self) -> dict:
        mon = self.live.est.monitor if self.live is not None and self.live.est is not None else None
        if mon is None:
            return {}
        return {name: ("ok" if h.fused else "isolated") for name, h in mon.sensors.items()}

    def _emit(self, k: int, latency: float | None):
        """One keyframe's estimate as a JSON line (latency None: solved after the stream ended)."""
        row = self.live.row(k)
        self.rows_out += 1
        self.last_row = row
        if self.opts.json_to is None:
            return
        out = {"t": _r(row["t"]), "tas": _r(row["tas"]), "tas_sigma": _r(row["tas_sigma"]),
               "alpha_deg": _r(math.degrees(row["alpha"])), "beta_deg": _r(math.degrees(row["beta"])),
               "alpha_sigma_deg": _r(math.degrees(row["alpha_sigma"])), "beta_sigma_deg": _r(math.degrees(row["beta_sigma"])),
               "wind_ned": [_r(row["wn"]), _r(row["we"]), _r(row["wd"])], "lat": _r(row["lat"], 8),
               "lon": _r(row["lon"], 8),
               "alt": _r(row["alt"]), "health": self._health(),
               "latency_ms": None if latency is None else round(latency * 1e3, 2)}
        line = json.dumps(out, allow_nan=False)
        try:
            if self.json_sock is not None:
                self.json_sock.sendto(line.encode() + b"\n", self.json_addr)
            else:
                sys.stdout.write(line + "\n")
                sys.stdout.flush()
        except OSError:  # a reader that went away (a closed pipe, an unreachable host): counted, not fatal
            self.counters.json_errors += 1

    def status_line(self) -> str:
        c = self.counters
        bad = sum(c.rejected.values())
        head = f"packets {c.packets} (rejected {bad}, lost {c.lost})"
        if self.version_said is not None and self.version is not None and self.version_said != self.version:
            head += f"  VERSION? the data look like X-Plane {self.version_said}"
        if self.version is None:
            head += f"  (telling the X-Plane version: {len(self.held)} packets held)"
        if self.live is None or not self.rows_out:
            return f"airtwin live: listening on {self.opts.address}:{self.opts.port}, {head}"
        r = self.last_row
        w = math.hypot(r["wn"], r["we"])
        wdir = (math.degrees(math.atan2(-r["we"], -r["wn"])) % 360.0) if w > 0.1 else 0.0
        health = " ".join(f"{k}:{v}" for k, v in self._health().items()) or (
            "monitor settling" if self.opts.monitor else "no monitor")
        p99 = np.percentile(self.latencies[-500:], 99) * 1e3 if self.latencies else float("nan")
        return (f"t {r['t']:7.1f} s  TAS {r['tas']:5.1f}+-{r['tas_sigma']:.2f} m/s  alpha {math.degrees(r['alpha']):5.2f} "
                f"beta {math.degrees(r['beta']):5.2f} deg  wind {w:4.1f} m/s from {wdir:03.0f}  {health}  {head}  "
                f"p99 {p99:.0f} ms")

    # ------------------------------------------------------------ the loop

    def run(self, ready=None) -> dict:
        o = self.opts
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sock.bind((o.address, o.port))
        except OSError as exc:
            sock.close()
            raise FlightLogError(f"cannot listen on {o.address}:{o.port} ({exc.strerror or exc})") from None
        sock.settimeout(0.1)
        try:  # room for packets while a slow keyframe is solved (a byte count, not a packet's say)
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER)
        except OSError:
            pass
        self.receive_buffer = sock.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF)  # what the kernel granted
        kernel_ts = False
        if SO_TIMESTAMPNS is not None:
            try:
                sock.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
                kernel_ts = True
            except OSError:
                pass
        if o.json_to not in (None, "-"):
            self.json_addr = parse_address(o.json_to)
            self.json_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        # SIGTERM and the first Ctrl-C end the loop between packets (never inside a solve); a second Ctrl-C
        # interrupts at once
        main = _main_thread()
        old_term = signal.signal(signal.SIGTERM, self._on_term) if main else None
        old_int = signal.signal(signal.SIGINT, self._on_int) if main else None
        if ready is not None:
            ready(sock.getsockname()[1])
        wall0 = time.perf_counter()
        last_packet = None
        last_status = 0.0
        interrupted = False
        try:
            while not self.stop:
                try:
                    data, anc, flags, addr = sock.recvmsg(MAX_PACKET + 1, socket.CMSG_SPACE(16) if kernel_ts else 0)
                except socket.timeout:
                    now = time.perf_counter()
                    if last_packet is not None and o.idle_exit is not None and now - last_packet > o.idle_exit:
                        break
                    continue
                received = _kernel_time(anc) if kernel_ts else None
                if received is None:
                    received = time.time()
                now = time.perf_counter()
                if last_packet is not None and now - last_packet > 1.0:
                    self.counters.silences += 1
                last_packet = now
                if flags & getattr(socket, "MSG_TRUNC", 0):
                    self.counters.packets += 1
                    self.counters.reject("oversized")
                    continue
                if self.sender is None:
                    self.sender = addr[0]
                elif addr[0] != self.sender:  # one simulator per run: another host's packets are not ours
                    self.counters.packets += 1
                    self.counters.reject("another sender")
                    continue
                try:
                    self.handle(data, received)
                # the run ends with its outputs on any error of the estimator (GTSAM's numerical failures are
                # RuntimeErrors; numbers no check caught, Value/ArithmeticErrors) and says why
                except (AirtwinError, RuntimeError, ValueError, ArithmeticError, OSError) as exc:
                    # the estimator cannot go on: stop with what it solved, say why
                    self.notes.append(f"stopped at packet {self.counters.packets}: {type(exc).__name__}: {exc}")
                    sys.stderr.write(f"\nairtwin live: {self.notes[-1]}\n")
                    break
                if o.status and now - last_status > 0.5:
                    last_status = now
                    self._status()
        except KeyboardInterrupt:
            self.interrupted = True
        finally:
            sock.close()
            if old_term is not None:
                signal.signal(signal.SIGTERM, old_term)
                signal.signal(signal.SIGINT, old_int)
        interrupted = self.interrupted
        if o.status:
            sys.stderr.write("\n")
        return self.finish(time.perf_counter() - wall0, interrupted)

    def _status(self):
        if self.opts.status:
            sys.stderr.write("\r" + self.status_line()[:200].ljust(120))
            sys.stderr.flush()

    def _on_term(self, *_):
        self.stop = True

    def _on_int(self, *_):
        self.stop = self.interrupted = True
        signal.signal(signal.SIGINT, signal.default_int_handler)   # a second Ctrl-C: at once

    def finish(self, wall: float, interrupted: bool) -> dict:
        """End the run (wall: its wall time [s]): solve what is left, write the output folder (the received
        log, the estimate's outputs in self.outputs, live.json, estimator.toml); the summary (live.json's).
        FlightLogError when the estimator never started."""
        out = Path(self.opts.output)
        if self.version is None:  # auto, and the stream ended before the data told
            self.version = 12
            self.notes.append("the data did not tell X-Plane 11 from 12 before the stream ended: 12 assumed")
            self._release()
        c = self.counters
        summary = {"packets": c.packets, "bytes": c.bytes, "rejected": c.rejected, "unknown_rows": c.unknown_rows,
                   "lost_packets": c.lost, "silences": c.silences, "readings": c.readings,
                   "json_errors": c.json_errors, "receive_buffer_bytes": self.receive_buffer,
                   "interrupted": interrupted, "wall_seconds": wall, "xplane_version": self.version,
                   "xplane_version_from_data": self.version_said,
                   "xplane_version_residuals": {str(k): v for k, v in self.vcheck.residuals.items()},
                   "notes": self.notes}
        if self.live is None or self.live.est is None:
            out.mkdir(parents=True, exist_ok=True)
            summary["keyframes"] = 0
            (out / "live.json").write_text(json.dumps(json_safe(summary), indent=2) + "\n")
            raise FlightLogError(f"no estimate: {c.packets} packet(s) received, the estimator never started "
                                 "(it needs DATA rows " + ", ".join(map(str, REQUIRED_ROWS)) + ", half a second of "
                                 f"them and a GPS fix); counters in {out / 'live.json'}")
        emitted_live = self.rows_out
        est, exc = self.live.close()   # a second Ctrl-C, or the last keyframes cannot be solved: what was
        if exc is not None and not isinstance(exc, KeyboardInterrupt):
            self.notes.append(f"the last keyframes were not solved: {type(exc).__name__}: {exc}")
        for k in range(self.rows_out, len(est.columns["t"])):  # the last keyframes, solved at the stream's end
            self._emit(k, None)
        logdir = out / "log"
        self.write_log(logdir)
        log = FlightLog(logdir, self.meta, {}, [], {})   # no truth: the outputs need only the meta
        lat = np.asarray(self.latencies) * 1e3
        summary.update(keyframes=len(est.columns["t"]), keyframes_emitted_live=emitted_live,
                       latency_ms={"p50": _pct(lat, 50), "p99": _pct(lat, 99), "max": float(lat.max()) if len(lat) else None},
                       refused_samples=self.live.refused)
        self.outputs = write_estimate(out, log, est, self.cfg, wall, f"airtwin live (X-Plane {self.version})")
        (out / "live.json").write_text(json.dumps(json_safe(summary), indent=2) + "\n")
        # the settings, for the same run offline: airtwin estimate OUT/log --config OUT/estimator.toml
        settings = dict(self.settings, imu_period=self.live.dt_imu)   # the IMU period it snapped to
        (out / "estimator.toml").write_text(tomli_w.dumps(settings))
        return summary

    def write_log(self, folder: Path) -> None:
        """The received flight as a flight-log folder (exactly the samples the estimator used)."""
        folder.mkdir(parents=True, exist_ok=True)
        index = {}
        for name, buf in self.live.buffers.items():
            (folder / f"{name}.csv").unlink(missing_ok=True)
            if not buf.n:
                continue
            cols = buf.columns_view()
            write_stream(folder, name, cols)
            tt = cols["t"]
            index[name] = {"file": f"{name}.csv", "rows": int(buf.n),
                           "rate": round(float(1.0 / np.median(np.diff(tt))), 6) if buf.n > 1 else 0.0,
                           "columns": list(cols), "units": [units(name, k) for k in cols]}
        meta = dict(self.meta)
        meta["streams"] = index
        write_faults(folder, self.faults)   # the injected faults' truth, as a simulation writes it
        meta["faults"] = {"file": "faults.csv", "count": len(self.faults)}
        write_meta(folder, meta)


# physical bounds of the DATA rows' values (in the packet's units): beyond them a packet is refused
PLAUSIBLE = {3: ((0, 2), -10.0, 700.0),               # IAS, TAS [kt]
             4: ((4, 5, 6), -20.0, 20.0),             # loads [g]
             11: ((0, 1, 2), -1.5, 1.5),              # control commands
             16: ((0, 1, 2), -2000.0, 2000.0),        # rates [rad/s or deg/s]
             17: ((0, 1), -180.0, 180.0),             # pitch, roll [deg]
             18: ((0, 1), -90.0, 90.0),               # alpha, beta [deg]
             20: ((0,), -90.0, 90.0),                 # latitude [deg]
             21: ((3, 4, 5), -700.0, 700.0),          # velocities [m/s]
             25: ((0,), -0.5, 1.5),                   # throttle
             38: ((0,), 0.0, 30000.0)}                # propeller [rpm]
ALT_FT = (-1000.0, 150000.0)                          # row 20 [2] [ft]: the ISA model's range, -300 .. 45 700 m
LON_DEG = (-180.0, 360.0)


def implausible(rows: dict) -> int | None:
    """The first DATA row with a value outside its physical bounds (-999, "no value", passes), or None."""
    for idx, (pos, lo, hi) in PLAUSIBLE.items():
        r = rows.get(idx)
        if r is not None and any(r[i] != -999.0 and not (lo <= r[i] <= hi) for i in pos):
            return idx
    r = rows.get(20)
    if r is not None and ((r[1] != -999.0 and not LON_DEG[0] <= r[1] <= LON_DEG[1])
                          or (r[2] != -999.0 and not ALT_FT[0] <= r[2] <= ALT_FT[1])):
        return 20
    return None


def _r(x, digits: int = 5):
    return None if x is None or not math.isfinite(x) else round(float(x), digits)


def _pct(a, q):
    return float(np.percentile(a, q)) if len(a) else None


def _kernel_time(anc) -> float | None:
    for level, kind, data in anc:
        if level == socket.SOL_SOCKET and kind == SO_TIMESTAMPNS and len(data) >= 16:
            sec, nsec = struct.unpack("qq", data[:16])
            return sec + nsec * 1e-9
    return None


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()

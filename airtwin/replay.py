"""`airtwin replay`: a flight log sent as X-Plane DATA packets at real-time pace, so the live path can be
tested over loopback without X-Plane. The packets carry what X-Plane sends: the aircraft's true state
(truth.csv), sampled at `rate`, in X-Plane's units and frames (sensors.formats.xplane)."""
from __future__ import annotations

import math
import socket
import time
from pathlib import Path

import numpy as np

from airtwin.sensors.formats.flightlog import FlightLogError, read_log
from airtwin.sensors.formats.xplane import XPlaneState, build_data, encode
from airtwin.sensors.pitot import calibrated_airspeed, impact_pressure
from airtwin.sensors.tachometer import truth_prop_speeds

NEEDED = ("t", "lat", "lon", "alt", "vn", "ve", "vd", "roll", "pitch", "yaw", "p", "q", "r", "fx", "fy", "fz",
          "tas", "alpha", "beta", "mach", "p_static")


def truth_states(truth: dict, rate: float, surface_throw=None) -> list[XPlaneState]:
    """XPlaneStates of the truth rows nearest every 1/rate [s]; IAS is the CAS of the true impact pressure;
    with surface_throw (elevator, aileron, rudder [rad]) row 11 carries the surfaces as normalised commands."""
    t = truth["t"]
    times = np.arange(t[0], t[-1] + 1e-9, 1.0 / rate)
    i = np.clip(np.searchsorted(t, times), 1, len(t) - 1)
    idx = np.unique(i - ((times - t[i - 1]) < (t[i] - times)))   # the nearest row
    cas = calibrated_airspeed(impact_pressure(truth["p_static"], truth["mach"]))
    props = truth_prop_speeds(truth)
    out = []
    for k in idx:
        out.append(XPlaneState(
            t=float(t[k]), ias=float(cas[k]), tas=float(truth["tas"][k]),
            f_body=(float(truth["fx"][k]), float(truth["fy"][k]), float(truth["fz"][k])),
            omega=(float(truth["p"][k]), float(truth["q"][k]), float(truth["r"][k])),
            euler=(float(truth["roll"][k]), float(truth["pitch"][k]), float(truth["yaw"][k])),
            alpha=float(truth["alpha"][k]), beta=float(truth["beta"][k]),
            lat=float(truth["lat"][k]), lon=float(truth["lon"][k]), alt=float(truth["alt"][k]),
            v_ned=(float(truth["vn"][k]), float(truth["ve"][k]), float(truth["vd"][k])),
            throttle=float(truth["throttle"][k]) if "throttle" in truth else None,
            prop_speed=float(truth[props[0]][k]) if props else None,
            controls=None if surface_throw is None else (  # + = nose up, right roll, right yaw (sensors.formats.xplane)
                -float(truth["elevator"][k]) / surface_throw[0], -float(truth["aileron"][k]) / surface_throw[1],
                -float(truth["rudder"][k]) / surface_throw[2])))
    return out


def parse_address(text: str) -> tuple[str, int]:
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(f"expected HOST:PORT, got {text!r}")
    return host, int(port)


def replay(folder, host: str, port: int, version: int = 12, rate: float = 50.0, speed: float = 1.0,
           duration: float | None = None, progress=None, surface_throw=None, stop=None) -> dict:
    """Send the log's truth as DATA packets to host:port, paced at `speed` times real time; returns
    {"packets", "seconds", "late_max_ms"} (the worst lag behind the schedule)."""
    if not (math.isfinite(rate) and 0 < rate <= 1000):
        raise ValueError(f"rate must be in (0, 1000] Hz, got {rate}")
    if not (math.isfinite(speed) and speed > 0):
        raise ValueError(f"speed must be > 0, got {speed}")
    log = read_log(folder, streams=("truth",)) if (Path(folder) / "truth.csv").exists() else None
    if log is None:
        raise FlightLogError(f"{folder}: no truth.csv: replay sends the aircraft's true state, as X-Plane does "
                             "(a converted autopilot log has none)")
    truth = log.stream("truth")
    missing = [c for c in NEEDED if c not in truth]
    if missing:
        raise FlightLogError(f"{folder}/truth.csv: missing column(s) {', '.join(missing)}")
    if duration is not None:
        truth = {k: v[truth["t"] <= truth["t"][0] + duration] for k, v in truth.items()}
    try:  # an address that does not resolve is an error before the first packet, not a traceback at it
        addr = socket.getaddrinfo(host, port, socket.AF_INET, socket.SOCK_DGRAM)[0][4]
    except OSError as exc:
        raise ValueError(f"cannot send to {host}:{port} ({exc.strerror or exc})") from None
    states = truth_states(truth, rate, surface_throw)
    packets = [build_data(encode(s, version)) for s in states]
    t0 = states[0].t
    late = 0.0
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        start = time.perf_counter()
        for k, (s, pkt) in enumerate(zip(states, packets)):
            if stop is not None and stop(k):
                break
            due = start + (s.t - t0) / speed
            wait = due - time.perf_counter()
            if wait > 0:
                time.sleep(wait)
            late = max(late, time.perf_counter() - due)
            try:
                sock.sendto(pkt, addr)
            except OSError as exc:  # e.g. no route: the receiver is told by its silence, the sender says why
                raise ValueError(f"sending to {host}:{port} failed at packet {k} ({exc.strerror or exc})") from None
            if progress is not None and k % 50 == 0:
                progress(k, len(packets))
    return {"packets": len(packets), "seconds": time.perf_counter() - start, "late_max_ms": late * 1e3}

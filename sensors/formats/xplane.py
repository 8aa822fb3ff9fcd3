"""X-Plane 11/12 UDP "DATA" packets: parse, build, and their rows in SI units and the project's frames.

A DATA packet is a 5-byte header ("DATA" and one byte that differs between versions) and 36-byte
records, each an int32 row index and 8 float32 values, little-endian; -999 means "no value". The rows
used (X-Plane's Data Output screen numbers them; docs/live.md):

| row | values used | unit in the packet -> here |
|---|---|---|
| 1 | [2] simulation time | s |
| 3 | [0] IAS, [2] TAS | kt -> m/s |
| 4 | [4] normal, [5] axial, [6] side load | g -> specific force FRD m/s^2: (axial, side, -normal) g0 |
| 16 | angular velocities | X-Plane 11: [0] Q, [1] P, [2] R rad/s; X-Plane 12: [0] P, [1] Q, [2] R deg/s -> (p, q, r) rad/s |
| 17 | [0] pitch, [1] roll, [2] true heading | deg -> rad (yaw in (-pi, pi]) |
| 18 | [0] alpha, [1] beta | deg -> rad |
| 20 | [0] latitude, [1] longitude, [2] altitude MSL | deg, ft -> m |
| 21 | [3..5] vx, vy, vz (OpenGL: east = x, up = y, south = z) | m/s -> NED (-vz, vx, -vy) |
| 25 | [0] throttle command | 0..1 |
| 11 | [0] elevator, [1] aileron, [2] rudder commands (as ArduPilot's X-Plane bridge writes them) | -1..1, + = nose up, right roll, right yaw |
| 38 | [0] propeller speed | rpm -> rad/s |

Parsing never sizes anything by a packet's content: a packet is at most MAX_PACKET bytes (what the
receiver reads), and its records are read by offset up to MAX_RECORDS; a malformed packet raises
PacketError with the reason, which the receiver counts. The packet's float32 holds latitude to
4e-6 deg (0.4 m) and the simulation time to 1 ms after 2.3 h.
"""
from __future__ import annotations

import math
import struct
from dataclasses import dataclass

import numpy as np

from airtwin.dynamics.atmosphere import Atmosphere
from airtwin.dynamics.rotations import euler_to_dcm_array
from airtwin.errors import PacketError
from airtwin.sensors.faults import PneumaticLines, SignalFaults
from airtwin.sensors.pitot import impact_pressure, impact_pressure_from_cas

HEADER = b"DATA"
RECORD = struct.Struct("<i8f")        # 36 bytes
NO_VALUE = -999.0
MAX_PACKET = 4096                     # bytes read per datagram (X-Plane sends 5 + 36 n, n <= ~100)
MAX_RECORDS = 100
KNOT = 1852.0 / 3600.0                # m/s
FOOT = 0.3048                         # m
G0 = 9.80665                          # m/s^2
XPLANE_PORT = 49000                   # X-Plane listens here (RREF requests)
RREF = struct.Struct("<4sxii400s")    # "RREF\0", frequency [Hz], client index, dataref name (413 bytes)
KNOWN_ROWS = frozenset({1, 3, 4, 11, 16, 17, 18, 20, 21, 25, 37, 38})


def parse_data(packet: bytes) -> dict[int, tuple[float, ...]]:
    """{row index: 8 values} of a DATA packet. Raises PacketError: "not DATA" (another header, e.g. RREF),
    "short" (no whole record), "truncated" (a partial record at the end), "too many records"."""
    if len(packet) > MAX_PACKET:
        raise PacketError("oversized", f"{len(packet)} bytes")
    if packet[:4] != HEADER:
        raise PacketError("not DATA", repr(bytes(packet[:4])))
    body = len(packet) - 5
    if body < RECORD.size:
        raise PacketError("short", f"{len(packet)} bytes")
    if body % RECORD.size:
        raise PacketError("truncated", f"{body % RECORD.size} bytes of a partial record")
    n = body // RECORD.size
    if n > MAX_RECORDS:
        raise PacketError("too many records", str(n))
    rows = {}
    for k in range(n):
        vals = RECORD.unpack_from(packet, 5 + k * RECORD.size)
        rows[vals[0]] = vals[1:]
    return rows


def build_data(rows: dict[int, tuple[float, ...]], version_byte: bytes = b"*") -> bytes:
    """A DATA packet of the given rows (8 values each; None or a missing value = -999)."""
    out = bytearray(HEADER + version_byte[:1])
    for idx, vals in rows.items():
        v = [NO_VALUE if x is None else float(x) for x in vals] + [NO_VALUE] * (8 - len(vals))
        out += RECORD.pack(int(idx), *v[:8])
    return bytes(out)


def rref_request(dataref: str, frequency: int = 1, index: int = 0) -> bytes:
    """An RREF subscription (413 bytes): X-Plane replies "RREF" + (int32 index, float32 value) pairs."""
    return RREF.pack(b"RREF", frequency, index, dataref.encode()[:399])


def parse_rref(packet: bytes) -> dict[int, float]:
    if packet[:4] != b"RREF" or (len(packet) - 5) % 8 or len(packet) > MAX_PACKET:
        raise PacketError("not RREF")
    return {i: v for i, v in struct.iter_unpack("<if", packet[5:])}


def _ok(x) -> bool:
    return x is not None and math.isfinite(x) and x != NO_VALUE


@dataclass
class XPlaneState:
    """One packet's content in SI units and the project's frames (None where the packet lacks a row)."""

    t: float | None = None                  # simulation time [s]
    ias: float | None = None                # indicated airspeed [m/s]
    tas: float | None = None                # true airspeed [m/s]
    f_body: tuple | None = None             # specific force, body FRD [m/s^2]
    omega: tuple | None = None              # body rates p, q, r [rad/s]
    euler: tuple | None = None              # roll, pitch, yaw (true heading) [rad]
    alpha: float | None = None              # [rad]
    beta: float | None = None               # [rad]
    lat: float | None = None                # [deg]
    lon: float | None = None                # [deg]
    alt: float | None = None                # MSL [m]
    v_ned: tuple | None = None              # ground velocity NED [m/s]
    throttle: float | None = None           # 0..1
    controls: tuple | None = None           # row 11: elevator, aileron, rudder commands, -1..1 (+ nose up, right roll, right yaw)
    prop_speed: float | None = None         # [rad/s]


def decode(rows: dict[int, tuple[float, ...]], version: int) -> XPlaneState:
    """The rows of a DATA packet as an XPlaneState; version 11 or 12 (the angular velocities differ)."""
    if version not in (11, 12):
        raise ValueError(f"X-Plane version must be 11 or 12, got {version}")
    s = XPlaneState()
    r = rows.get(1)
    if r and _ok(r[2]):
        s.t = float(r[2])
    r = rows.get(3)
    if r:
        s.ias = r[0] * KNOT if _ok(r[0]) else None
        s.tas = r[2] * KNOT if _ok(r[2]) else None
    r = rows.get(4)
    if r and all(_ok(x) for x in r[4:7]):
        s.f_body = (r[5] * G0, r[6] * G0, -r[4] * G0)
    r = rows.get(16)
    if r and all(_ok(x) for x in r[:3]):
        if version == 11:
            s.omega = (float(r[1]), float(r[0]), float(r[2]))
        else:
            s.omega = tuple(math.radians(x) for x in r[:3])
    r = rows.get(17)
    if r and all(_ok(x) for x in r[:3]):
        # the true heading in (-pi, pi], the flight-log format's yaw
        s.euler = (math.radians(r[1]), math.radians(r[0]), math.remainder(math.radians(r[2]), 2.0 * math.pi))
    r = rows.get(18)
    if r and _ok(r[0]) and _ok(r[1]):
        s.alpha, s.beta = math.radians(r[0]), math.radians(r[1])
    r = rows.get(20)
    if r and all(_ok(x) for x in r[:3]):
        s.lat, s.lon, s.alt = float(r[0]), float(r[1]), r[2] * FOOT
    r = rows.get(21)
    if r and all(_ok(x) for x in r[3:6]):
        s.v_ned = (-r[5], r[3], -r[4])
    r = rows.get(25)
    if r and _ok(r[0]):
        s.throttle = float(r[0])
    r = rows.get(11)
    if r and all(_ok(x) for x in r[:3]):
        s.controls = (float(r[0]), float(r[1]), float(r[2]))
    r = rows.get(38)
    if r and _ok(r[0]):
        s.prop_speed = r[0] * 2.0 * math.pi / 60.0
    return s


def encode(state: XPlaneState, version: int) -> dict[int, tuple[float, ...]]:
    """The DATA rows X-Plane would send for a state (the inverse of decode, for `airtwin replay`)."""
    if version not in (11, 12):
        raise ValueError(f"X-Plane version must be 11 or 12, got {version}")
    N = None
    rows: dict[int, tuple] = {}
    if state.t is not None:
        rows[1] = (N, N, state.t, N, N, N, N, N)
    if state.ias is not None or state.tas is not None:
        rows[3] = (None if state.ias is None else state.ias / KNOT, N,
                   None if state.tas is None else state.tas / KNOT, N, N, N, N, N)
    if state.f_body is not None:
        fx, fy, fz = state.f_body
        rows[4] = (N, N, N, N, -fz / G0, fx / G0, fy / G0, N)
    if state.omega is not None:
        p, q, r = state.omega
        rows[16] = ((q, p, r) if version == 11 else tuple(math.degrees(x) for x in (p, q, r))) + (N,) * 5
    if state.euler is not None:
        roll, pitch, yaw = state.euler
        rows[17] = (math.degrees(pitch), math.degrees(roll), math.degrees(yaw) % 360.0, N, N, N, N, N)
    if state.alpha is not None:
        rows[18] = (math.degrees(state.alpha), math.degrees(state.beta), N, N, N, N, N, N)
    if state.lat is not None:
        rows[20] = (state.lat, state.lon, state.alt / FOOT, N, N, N, N, N)
    if state.v_ned is not None:
        vn, ve, vd = state.v_ned
        rows[21] = (N, N, N, ve, -vd, -vn, N, N)
    if state.throttle is not None:
        rows[25] = (state.throttle, N, N, N, N, N, N, N)
    if state.controls is not None:
        rows[11] = (*state.controls, N, N, N, N, N)
    if state.prop_speed is not None:
        rows[38] = (state.prop_speed * 60.0 / (2.0 * math.pi), N, N, N, N, N, N, N)
    return rows


# ------------------------------------------------------------------ X-Plane's state as instrument readings

#: each stream's columns (t first), as the live estimator buffers them (sensors.formats.flightlog names)
LIVE_COLUMNS = {"imu": ["t", "ax", "ay", "az", "gx", "gy", "gz"], "gps": ["t", "lat", "lon", "alt", "vn", "ve", "vd"],
                "mag": ["t", "mx", "my", "mz"], "baro": ["t", "p"], "pitot": ["t", "qc"],
                "vanes": ["t", "alpha", "beta"],
                "controls": ["t", "elevator", "aileron", "rudder", "throttle", "flaps"],
                "engine": ["t", "prop_speed"]}
IDEAL_PERIODS = {"imu": 0.0, "gps": 0.2, "mag": 0.0, "baro": 0.0, "pitot": 0.0, "vanes": 0.0, "controls": 0.0,
                 "engine": 0.0}   # [s]; 0: every packet


class Instruments:
    """X-Plane's true state turned into the flight-log streams' samples, at the CG (no lever arms):

        imu      f_body, omega                           gps   lat, lon, alt, v_ned (X-Plane MSL = ellipsoid)
        mag      R(euler)^T B_WMM(origin, date) + hard iron   baro  p_ISA(alt)
        pitot    qc = p0 [(1 + 0.2 (IAS/a0)^2)^3.5 - 1]  (IAS as CAS)   vanes  alpha, beta
        controls row 11's normalised commands x throw (if a throw is given), throttle     engine  row 38

    suite (a sensors.suite.SensorSuite) adds each channel's white noise and turn-on bias per sample and
    sets the sample times and the GPS delay; without it the readings are exact, GPS at 5 Hz and the
    rest at every packet. A sample is taken at the first packet at or after its due time. faults
    (sensors.faults.Fault, one Pitot probe) act as in a simulation: the static and total lines stepped
    at every packet (sensors.faults.PneumaticLines), signal faults on the output samples.
    """

    def __init__(self, field_ned, suite=None, seed: int = 0, surface_throw=None, engine: bool = False,
                 faults=()):
        self._isa = Atmosphere()
        self.field = np.asarray(field_ned, dtype=float)
        self.suite, self.throw, self.engine = suite, surface_throw, engine
        self.rng = np.random.default_rng(seed)
        self.period = dict(IDEAL_PERIODS)
        self.gps_delay = 0
        self.noise: dict[str, tuple] = {}
        if suite is not None:
            ch = {"imu": (suite.imu.accel, suite.imu.gyro), "gps": (suite.gps.position, suite.gps.velocity),
                  "mag": (suite.magnetometer.channel,), "baro": (suite.barometer.channel,),
                  "pitot": (suite.pitot.channel,), "vanes": (suite.vanes.alpha, suite.vanes.beta),
                  "controls": (suite.controls.channel,), "engine": (suite.tachometer.channel,)}
            for name, chans in ch.items():
                self.period[name] = chans[0].sample_time
                self.noise[name] = tuple((np.asarray(c.noise_std, float), np.asarray(c.bias, float)) for c in chans)
            self.gps_delay = suite.gps.position.delay_samples
            self.hard_iron = np.asarray(suite.magnetometer.hard_iron, float)
        else:
            self.hard_iron = np.zeros(3)
        self.next_due = {name: -math.inf for name in LIVE_COLUMNS}
        self._gps_queue: list = []
        self.gps_dropped = 0          # fixes overtaken by a later one across lost packets
        self._t_last, self._dt_packet = None, math.inf
        faults = list(faults)
        bad = [f"{f.sensor}:{f.kind}" for f in faults if f.sensor not in ("pitot", "pitot_1", "static", "alpha_vane",
                                                                           "beta_vane", "gps", "mag")]
        if bad:
            raise ValueError(f"faults {', '.join(bad)}: the live readings have one Pitot probe (pitot, pitot_1)")
        self.faults = faults
        frng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(99,)))
        self.lines = PneumaticLines(faults)
        self.sig = {name: SignalFaults([f for f in faults if f.applies_to(sensor)], frng)
                    for name, sensor in (("pitot", "pitot_1"), ("alpha", "alpha_vane"), ("beta", "beta_vane"))}

    def _due(self, name: str, t: float) -> bool:
        """Is a sample of the stream due at t? Samples fall on a grid of its period (restarted after a gap)."""
        p = self.period[name]
        if p <= 0:
            return True
        nd = self.next_due[name]
        # the packet nearest the grid time takes the sample (from half a packet interval before it): X-Plane's
        # float32 clock and its frame pacing put packets off the grid (a 1e-9 tolerance lost 3-5 % of 50 Hz samples)
        if math.isfinite(nd) and t < nd - 0.5 * min(self._dt_packet, p):
            return False
        nd = t + p if not math.isfinite(nd) else nd + p
        self.next_due[name] = nd if nd > t else t + p
        return True

    def _noisy(self, name: str, parts):
        """parts: per channel an array of values; adds that channel's bias and noise."""
        out = []
        for j, v in enumerate(parts):
            v = np.asarray(v, dtype=float)
            if name in self.noise:
                std, bias = self.noise[name][j]
                v = v + bias + std * self.rng.standard_normal(v.shape)
            out.append(v)
        return np.concatenate([np.atleast_1d(x) for x in out])

    def readings(self, s: XPlaneState) -> dict[str, list[float]]:
        """{stream: [t, values...]} for the streams due at this state (a state without time gives none)."""
        out = {}
        if s.t is None:
            return out
        t = s.t
        if self._t_last is not None and t > self._t_last:   # the packet interval, smoothed
            self._dt_packet = min(self._dt_packet, t - self._t_last) if self._dt_packet == math.inf else \
                0.9 * self._dt_packet + 0.1 * (t - self._t_last)
        self._t_last = t
        if s.f_body is not None and s.omega is not None and self._due("imu", t):
            out["imu"] = [t, *self._noisy("imu", (s.f_body, s.omega))]
        if s.lat is not None and s.v_ned is not None and self._due("gps", t):
            fix = [s.lat, s.lon, s.alt, *s.v_ned]
            outage = any(f.sensor == "gps" and f.kind == "outage" and f.active(np.array([t]))[0] for f in self.faults)
            if "gps" in self.noise:  # metres of noise on lat, lon: through the local radii (small)
                (sp, bp), (sv, bv) = self.noise["gps"]
                dn, de, dd = bp + sp * self.rng.standard_normal(3)
                r = 6378137.0
                fix[0] += math.degrees(dn / r)
                fix[1] += math.degrees(de / (r * math.cos(math.radians(s.lat))))
                fix[2] -= dd
                fix[3:] = list(np.asarray(fix[3:]) + bv + sv * self.rng.standard_normal(3))
            if not outage:   # a fix measured in an outage is never reported
                self._gps_queue.append((t, fix))
        # a fix is reported its delay after it was measured, stamped then (its validity time is the stamp
        # minus the delay, what the estimator takes); across lost packets it is reported late, never with
        # another fix's time
        delay = self.gps_delay * self.period["gps"]
        due = []
        while self._gps_queue and self._gps_queue[0][0] + delay <= t + 1e-9:
            due.append(self._gps_queue.pop(0))
        if due:   # several due at once (after lost packets): the newest is reported, the others counted
            t_meas, fix = due[-1]
            out["gps"] = [t_meas + delay, *fix]
            self.gps_dropped += len(due) - 1
        if s.euler is not None and self._due("mag", t):
            R = euler_to_dcm_array(np.array([s.euler[0]]), np.array([s.euler[1]]), np.array([s.euler[2]]))[0]
            dist = sum((np.asarray(f.vector, float) for f in self.faults
                        if f.sensor == "mag" and f.active(np.array([t]))[0]), np.zeros(3))
            out["mag"] = [t, *self._noisy("mag", (R.T @ self.field + self.hard_iron + dist,))]
        if s.alt is not None:
            _, p_true, _, a = self._isa.at(s.alt)
            qc_true = float(impact_pressure_from_cas(s.ias)) if s.ias is not None else 0.0
            ps, pt = self.lines.step(t, p_true, qc_true)   # the lines, stepped at every packet
            if self._due("baro", t):
                out["baro"] = [t, *self._noisy("baro", (ps,))]
            if s.ias is not None and self._due("pitot", t):
                qc = float(self._noisy("pitot", (pt - ps,))[0])
                V = s.tas if s.tas is not None else s.ias

                def bias_to_qc(b):  # b m/s of TAS too fast
                    return float(impact_pressure(p_true, (V + b) / a) - impact_pressure(p_true, V / a))

                out["pitot"] = [t, self.sig["pitot"].apply(t, qc, bias_to_qc)]
        if s.alpha is not None and self._due("vanes", t):
            va, vb = self._noisy("vanes", (s.alpha, s.beta))
            out["vanes"] = [t, self.sig["alpha"].apply(t, va), self.sig["beta"].apply(t, vb)]
        if self.throw is not None and s.controls is not None and s.throttle is not None and self._due("controls", t):
            e, a, r = s.controls
            te, ta, tr = self.throw
            vals = self._noisy("controls", (np.array([-te * e, -ta * a, -tr * r, s.throttle, 0.0]),))
            vals[3] = min(max(vals[3], 0.0), 1.0)
            out["controls"] = [t, *vals]
        if self.engine and s.prop_speed is not None and self._due("engine", t):
            out["engine"] = [t, max(0.0, float(self._noisy("engine", (s.prop_speed,))[0]))]
        return out


# ------------------------------------------------------------------ which version is talking (row 16)

class VersionCheck:
    """Tells X-Plane 11 from 12 by the physics of the packets: the body rates of row 16 read either way
    (11: Q, P, R in rad/s; 12: P, Q, R in deg/s) against the rates the attitude of row 17 implies,

        p = phi' - psi' sin(theta),  q = theta' cos(phi) + psi' cos(theta) sin(phi),
        r = -theta' sin(phi) + psi' cos(theta) cos(phi)

    (Euler rates by central differences). It decides once the aircraft has turned enough (an rms
    rate above min_rate) and one reading fits three times better than the other."""

    def __init__(self, min_rate: float = 0.03, min_samples: int = 50):
        self.min_rate, self.min_samples = min_rate, min_samples
        self.rows: list[tuple] = []
        self.version: int | None = None
        self.residuals: dict[int, float] = {}

    def add(self, rows: dict[int, tuple[float, ...]], t: float | None) -> int | None:
        """Feed one packet's rows; returns the version once decided (then ignores further packets)."""
        if self.version is not None:
            return self.version
        r16, r17 = rows.get(16), rows.get(17)
        if t is None or not r16 or not r17 or not all(_ok(x) for x in (*r16[:3], *r17[:3])):
            return None
        self.rows.append((t, math.radians(r17[1]), math.radians(r17[0]), math.radians(r17[2]), *r16[:3]))
        del self.rows[:-400]
        if len(self.rows) >= self.min_samples and len(self.rows) % 10 == 0:
            self._decide()
        return self.version

    def _decide(self):
        a = np.array(self.rows)
        t, phi, th, psi = a[:, 0], a[:, 1], a[:, 2], np.unwrap(a[:, 3])
        d = lambda x: np.gradient(x, t)  # noqa: E731
        dphi, dth, dpsi = d(phi), d(th), d(psi)
        p = dphi - dpsi * np.sin(th)
        q = dth * np.cos(phi) + dpsi * np.cos(th) * np.sin(phi)
        r = -dth * np.sin(phi) + dpsi * np.cos(th) * np.cos(phi)
        kin = np.column_stack([p, q, r])[1:-1]
        if np.sqrt(np.mean(np.sum(kin ** 2, axis=1))) < self.min_rate:
            return
        x11 = np.column_stack([a[:, 5], a[:, 4], a[:, 6]])[1:-1]
        x12 = np.radians(a[:, 4:7])[1:-1]
        self.residuals = {v: float(np.sqrt(np.mean(np.sum((x - kin) ** 2, axis=1)))) for v, x in ((11, x11), (12, x12))}
        best, other = sorted(self.residuals, key=self.residuals.get)
        if self.residuals[best] * 3.0 < self.residuals[other]:
            self.version = best

"""From a flight-log folder to keyframes: the times the graph has states at, and what each keyframe sees.

Keyframes sit on a regular grid (rate, default 10 Hz) on IMU sample times, so the IMU is preintegrated
exactly between them. A GPS fix is valid at its report time less the receiver's delay (meta.toml); it is
moved to the nearest keyframe along its own velocity, z_k = z + v_gps (t_k - t_fix): over |t_k - t_fix|
<= h/2 = 0.05 s the error of that step is 1/2 a dt^2, a few millimetres. Each keyframe averages the
air-data samples (Pitot, vanes, barometer, TAT, controls, propeller speeds) over its window [t_k - h/2, t_k + h/2)
(h = 1/rate), each sample (but the TAT's) moved back by its channel's lag (1 / bandwidth of a first-order channel, from
meta.toml; a 10 Hz vane reports alpha 16 ms late, which took CL_alpha 1.6 % off in identification), and
takes the IMU at its instant: the smoother stacks them in one factor per keyframe, with noise
sigma / sqrt(n) (and, for Pitot and vanes, a floor: see EstimatorConfig).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from airtwin.dynamics.aircraft import Aircraft
from airtwin.dynamics.atmosphere import GAMMA_AIR, R_AIR
from airtwin.dynamics.earth import LocalFrame
from airtwin.sensors.formats.flightlog import FlightLog, FlightLogError
from airtwin.sensors.magnetometer import decimal_year, wmm_field_ned
from airtwin.sensors.pitot import static_temperature_from_tat
from airtwin.sensors.tachometer import engine_columns


@dataclass
class Keyframe:
    t: float
    imu_index: int                      # index of the IMU sample at t
    gps: dict | None = None             # {"ned": (3,), "vel": (3,)} valid at t
    pitot: dict = field(default_factory=dict)   # column -> mean qc [Pa]
    n_pitot: int = 0
    alpha: float | None = None
    beta: float | None = None
    n_vanes: int = 0
    p: float | None = None              # static pressure [Pa]
    n_baro: int = 0
    tat: float | None = None            # [K]
    mag: np.ndarray | None = None       # body field [nT]
    n_mag: int = 0
    f_imu: np.ndarray | None = None     # specific force at t [m/s^2] (the IMU sample)
    omega: np.ndarray | None = None     # body rate at t [rad/s] (the gyro sample)
    omega_dot: np.ndarray | None = None  # gyro slope at t [rad/s^2] (fit over +-0.05 s)
    controls: tuple | None = None       # (de, da, dr, throttle, flaps)
    prop_speed: tuple | None = None     # each propeller's speed [rad/s] (the engine stream)
    # air-data column (qc, qc_2, alpha, beta, p) -> (samples in the window equal to the one before, samples in
    # the window, the run of such samples ending at the window's last, the time since the value last
    # changed [s]): the frozen-output check's evidence
    unchanged: dict = field(default_factory=dict)
    # the IMU samples since the previous keyframe, for preintegration: (t (n+1,) [s], specific force (n, 3)
    # [m/s^2], rate (n, 3) [rad/s]), sample i held over t[i] .. t[i+1]; None on a build's first keyframe
    imu: tuple | None = None


def _window_means(t_s, cols, edges):
    """Mean of each column over each window [edges[k], edges[k+1]) and the sample counts."""
    idx = np.searchsorted(t_s, edges)
    counts = np.diff(idx)
    out = {}
    for name, v in cols.items():
        csum = np.concatenate([[0.0], np.cumsum(v)])
        with np.errstate(invalid="ignore", divide="ignore"):
            out[name] = (csum[idx[1:]] - csum[idx[:-1]]) / counts
    return out, counts


def _window_repeats(t_s, v, edges):
    """Per window [edges[k], edges[k+1]): samples equal to their predecessor, the run of them ending at the
    window's last sample, and the time since the value last changed [s] (-1 where the window is empty)."""
    v = np.asarray(v)
    same = np.zeros(len(v), bool)
    same[1:] = v[1:] == v[:-1]
    last_change = np.maximum.accumulate(np.where(same, 0, np.arange(len(v))))
    idx = np.searchsorted(t_s, edges)
    csum = np.concatenate([[0], np.cumsum(same)])
    repeats = csum[idx[1:]] - csum[idx[:-1]]
    last = np.clip(idx[1:] - 1, 0, max(len(v) - 1, 0))
    empty = np.diff(idx) == 0
    if not len(v):
        return repeats, np.full(len(repeats), -1), np.full(len(repeats), -1.0)
    run = np.where(empty, -1, last - last_change[last])
    held = np.where(empty, -1.0, t_s[last] - t_s[last_change[last]])
    return repeats, run, held


def gps_delay(meta: dict) -> float:
    """The receiver's report delay [s] from meta.toml (0 when the log does not say)."""
    try:
        pos = meta["sensors"]["config"]["gps"]["position"]
        return float(pos.get("delay_samples", 0)) * float(pos["sample_time"])
    except (KeyError, TypeError, ValueError):
        return float(meta.get("gps_delay", 0.0))


# meta.toml's sensor configuration path of each stream's channel(s), for channel_lag (the IMU's two
# channels by their own names: airtwin identify reads each at its lag)
_CHANNELS = {"pitot": (("pitot", "channel"),), "vanes": (("vanes", "alpha"), ("vanes", "beta")),
             "baro": (("barometer", "channel"),), "controls": (("controls", "channel"),),
             "accel": (("imu", "accel"),), "gyro": (("imu", "gyro"),), "engine": (("tachometer", "channel"),)}


def channel_config(meta: dict, path: tuple[str, ...]) -> dict | None:
    """The channel table at `path` under meta.toml's sensors.config (e.g. ("vanes", "alpha")); None when the
    log does not have it."""
    c = meta.get("sensors", {}).get("config") if isinstance(meta.get("sensors"), dict) else None
    for key in path:
        if not isinstance(c, dict) or key not in c:
            return None
        c = c[key]
    return c if isinstance(c, dict) else None


def channel_lag(meta: dict, stream: str) -> float:
    """The output lag [s] of a stream's channel: 1 / bandwidth [rad/s] of its first-order lag (at low
    frequency) plus its delay_samples x sample_time, from meta.toml's sensor configuration (the mean over
    the stream's channels; 0 when the log does not say). Pitot, vanes, barometer, controls, and the IMU's
    accel and gyro: the TAT's slow probe (0.3 s in the realistic preset) is left as it is, the temperature
    barely moving in that."""
    tau, delay = channel_lag_parts(meta, stream)
    return tau + delay


def channel_lag_parts(meta: dict, stream: str) -> tuple[float, float]:
    """(tau, delay) [s] of a stream's channel: the first-order lag's time constant 1 / bandwidth and the
    pure output delay (means over the stream's channels; (0, 0) when the log does not say)."""
    parts = []
    for path in _CHANNELS.get(stream, ()):
        c = channel_config(meta, path)
        try:
            bw = float(c["bandwidth"])
            delay = float(c.get("delay_samples", 0)) * float(c.get("sample_time", 0.0))
        except (KeyError, TypeError, ValueError, AttributeError):
            continue
        parts.append((1.0 / bw if bw > 0 and math.isfinite(bw) else 0.0, delay))
    return tuple(float(x) for x in np.mean(parts, axis=0)) if parts else (0.0, 0.0)


def reference_field(log: FlightLog, frame: LocalFrame) -> tuple[float, np.ndarray]:
    """The World Magnetic Model's field at the log's origin on its date (meta.toml origin.date):
    (strength [nT], unit vector NED)."""
    o = log.meta.get("origin", {})
    try:
        year = decimal_year(str(o.get("date", "2026-01-01T00:00:00Z")))
    except ValueError:
        raise FlightLogError(f"{log.folder}/meta.toml: origin.date {o.get('date')!r} is not an ISO 8601 "
                             "date-time") from None
    m = wmm_field_ned(math.degrees(frame.lat0), math.degrees(frame.lon0), frame.alt0, year)
    scale = float(np.linalg.norm(m))
    return scale, m / scale


def log_frame(log: FlightLog) -> LocalFrame:
    """The log's local NED frame: meta.toml's origin, else the first GPS fix."""
    gps = log.stream("gps")
    o = log.meta.get("origin", {})
    if not len(gps["t"]):
        raise FlightLogError(f"{log.folder}: gps.csv has no fix: the estimator needs GPS to start")
    try:
        return LocalFrame(math.radians(float(o["lat_deg"])), math.radians(float(o["lon_deg"])), float(o["alt"]))
    except KeyError:
        return LocalFrame(math.radians(gps["lat"][0]), math.radians(gps["lon"][0]), float(gps["alt"][0]))
    except (TypeError, ValueError):
        raise FlightLogError(f"{log.folder}/meta.toml: origin.lat_deg, lon_deg and alt must be numbers") from None


def imu_period(t: np.ndarray) -> float:
    """The IMU's sample period [s]: the median step, to 10 us. Rounded so that a live run, which sees only
    the first samples, takes the period the offline run takes from the whole log when the rate holds
    (a simulator's float32 clock jitters by a few us)."""
    return round(float(np.median(np.diff(t))), 5)


def keyframe_grid(t0: float, rate: float, i0: int, i1: int) -> np.ndarray:
    """Nominal keyframe times i0 .. i1-1 of a grid starting at t0 [s], element for element what
    np.arange(t0, ..., 1/rate) gives (graph.streaming builds the grid piece by piece)."""
    h = 1.0 / rate
    delta = (t0 + h) - t0
    i = np.arange(i0, i1, dtype=float)
    out = t0 + i * delta
    if i0 <= 1 < i1:
        out[1 - i0] = t0 + h
    return out


def imu_stream(log: FlightLog) -> dict:
    """The log's IMU stream; FlightLogError if it has fewer than 10 samples."""
    imu = log.stream("imu")
    if len(imu["t"]) < 10:
        raise FlightLogError(f"{log.folder}: the IMU stream has {len(imu['t'])} samples: too short to estimate")
    return imu


def build_keyframes(log: FlightLog, rate: float = 10.0, t_end: float | None = None,
                    dt_imu: float | None = None) -> tuple[list[Keyframe], LocalFrame]:
    """Keyframes over the IMU's time span (or up to t_end) and the log's local frame; dt_imu [s]: the IMU
    period to snap to (default imu_period of the log's IMU)."""
    frame = log_frame(log)
    ti = imu_stream(log)["t"]
    dt_imu = dt_imu or imu_period(ti)
    h = 1.0 / rate
    t0, t1 = ti[0], ti[-1] if t_end is None else min(ti[-1], t_end)
    times = np.arange(t0, t1 + 1e-9, h)
    return keyframes_at(log, frame, times, dt_imu, h, span=(t0, t1)), frame


def keyframes_at(log: FlightLog, frame: LocalFrame, times: np.ndarray, dt_imu: float, h: float,
                 imu_offset: int = 0, span: tuple[float, float] | None = None) -> list[Keyframe]:
    """Keyframes at the nominal times (snapped to IMU samples), each with its window's measurements.
    The log may hold only a piece of a flight (graph.streaming): imu_offset is the global index of its first
    IMU sample; the first and last keyframes then lack a neighbour and are the caller's to discard.
    GPS fixes valid within span (default: the first and last nominal time) +- h/2 are used."""
    imu = log.stream("imu")
    gps = log.stream("gps")
    ti = imu["t"]
    delay = gps_delay(log.meta)
    tg = gps["t"] - delay
    t0, t1 = span if span is not None else (times[0], times[-1])
    okg = (tg >= t0 - h / 2) & (tg <= t1 + h / 2)
    # snap to IMU samples and drop duplicates
    ii = np.clip(np.searchsorted(ti, times - 0.5 * dt_imu), 0, len(ti) - 1)
    ii = np.unique(ii)
    times = ti[ii]
    edges = np.concatenate([[times[0] - h / 2], 0.5 * (times[1:] + times[:-1]), [times[-1] + h / 2]])
    # windows are at most h wide, centred on the keyframe
    lo = np.maximum(edges[:-1], times - h / 2)
    hi = np.minimum(edges[1:], times + h / 2)
    win = np.concatenate([lo, [hi[-1]]])
    kfs = [Keyframe(float(t), int(i)) for t, i in zip(times, ii)]

    def fill(stream, cols, setter):
        if stream not in log.streams:
            return
        s = log.streams[stream]
        ts = s["t"] - channel_lag(log.meta, stream)
        means, counts = _window_means(ts, {c: s[c] for c in cols}, win)
        for k, kf in enumerate(kfs):
            if counts[k] > 0:
                setter(kf, {c: float(means[c][k]) for c in cols}, int(counts[k]))
        if stream in ("pitot", "vanes", "baro"):
            for c in cols:
                rep, run, held = _window_repeats(ts, s[c], win)
                for k in np.flatnonzero(counts > 0):
                    kfs[k].unchanged[c] = (int(rep[k]), int(counts[k]), int(run[k]), float(held[k]))

    if "pitot" in log.streams:
        pcols = [c for c in log.streams["pitot"] if c.startswith("qc")]
        fill("pitot", pcols, lambda kf, m, n: (kf.pitot.update(m), setattr(kf, "n_pitot", n)))
    fill("vanes", ["alpha", "beta"], lambda kf, m, n: (setattr(kf, "alpha", m["alpha"]),
                                                         setattr(kf, "beta", m["beta"]), setattr(kf, "n_vanes", n)))
    fill("baro", ["p"], lambda kf, m, n: (setattr(kf, "p", m["p"]), setattr(kf, "n_baro", n)))
    fill("tat", ["tat"], lambda kf, m, n: setattr(kf, "tat", m["tat"]))
    fill("mag", ["mx", "my", "mz"], lambda kf, m, n: (setattr(kf, "mag", np.array([m["mx"], m["my"], m["mz"]])),
                                                     setattr(kf, "n_mag", n)))
    fill("controls", ["elevator", "aileron", "rudder", "throttle", "flaps"],
         lambda kf, m, n: setattr(kf, "controls", (m["elevator"], m["aileron"], m["rudder"], m["throttle"], m["flaps"])))
    if "engine" in log.streams:
        ecols = engine_columns(log.streams["engine"])
        fill("engine", ecols, lambda kf, m, n: setattr(kf, "prop_speed", tuple(m[c] for c in ecols)))
    # The IMU at the keyframe's instant, not its window mean: in turbulence the air-relative state changes
    # within a window (moderate turbulence: 0.15 deg of alpha between the instant and the 0.1 s mean), and the
    # accelerometer sees it at once (the twin turns specific force into alpha and airspeed), so the twin
    # compares the instant's state with the instant's specific force and rate; the rate's slope is a least-
    # squares fit over +-0.05 s (shorter fits pass more gyro noise, longer ones smooth the rate's own
    # changes: on the paper's IMU in moderate turbulence +-0.05 s errs least, 0.02-0.04 rad/s^2).
    f = np.column_stack([imu["ax"], imu["ay"], imu["az"]])
    g = np.column_stack([imu["gx"], imu["gy"], imu["gz"]])
    n_imu = len(ti)
    hw = max(2, int(round(0.05 / dt_imu)))
    for kf in kfs:
        i = kf.imu_index
        a2, b2 = max(0, i - hw), min(n_imu, i + hw + 1)
        kf.f_imu = f[i].copy()
        kf.omega = g[i].copy()
        tt = ti[a2:b2] - ti[a2:b2].mean()
        den = float(tt @ tt)
        kf.omega_dot = (tt @ (g[a2:b2] - g[a2:b2].mean(axis=0))) / den if den > 0 else np.zeros(3)
    for prev, kf in zip(kfs, kfs[1:]):  # views of the build's arrays, not copies
        i0, i1 = prev.imu_index, kf.imu_index
        kf.imu = (ti[i0:i1 + 1], f[i0:i1], g[i0:i1])
    # GPS at its validity time
    ned = frame.to_ned(np.radians(gps["lat"]), np.radians(gps["lon"]), gps["alt"])
    pos = np.column_stack(ned)
    vel = np.column_stack([gps["vn"], gps["ve"], gps["vd"]])
    kt = np.array([kf.t for kf in kfs])
    for j in np.flatnonzero(okg):
        k = int(np.argmin(np.abs(kt - tg[j])))
        if kfs[k].gps is None or abs(kt[k] - tg[j]) < abs(kfs[k].gps["dt"]):
            d = kt[k] - tg[j]
            kfs[k].gps = {"ned": pos[j] + vel[j] * d, "vel": vel[j], "dt": d}
    if imu_offset:
        for kf in kfs:
            kf.imu_index += imu_offset
    return kfs


def check_prop_speeds(flight_log: FlightLog, aircraft: Aircraft) -> None:
    """The engine stream against an aircraft whose thrust comes from the propellers' speeds: there is one,
    with one speed column per engine, and speeds a propeller can turn (tip below Mach 1.2: rpm written as
    rad/s is 9.5 times that). FlightLogError if not."""
    prop = aircraft.propulsion
    if "engine" not in flight_log.streams:
        raise FlightLogError(f"{flight_log.folder}: the aircraft {aircraft.name!r} takes its thrust from the "
                             "propellers' measured speeds (propulsion kind 'propeller'), and the log has no "
                             "engine.csv (a flight-log format before 1.2, or a logger without a tachometer): "
                             "give an aircraft file with a 'power' or 'thrust' propulsion (for JSBSim's "
                             "models: --aircraft jsbsim-<model>-power), or run without the twin")
    eng = flight_log.streams["engine"]
    cols = engine_columns(eng)
    if len(cols) != prop.engines:
        raise FlightLogError(f"{flight_log.folder}/engine.csv: {len(cols)} propeller speed column(s), the aircraft "
                             f"has {prop.engines} engine(s) (propulsion.engines)")
    limit = 1.2 * 340.3 / (0.5 * prop.diameter)  # [rad/s]
    for c in cols:
        top = float(np.max(eng[c])) if len(eng[c]) else 0.0
        if top > limit:
            raise FlightLogError(f"{flight_log.folder}/engine.csv: column {c}: {top:g} rad/s puts the tip of a "
                                 f"{prop.diameter:g} m propeller beyond Mach 1.2 (wrong unit? this column is in "
                                 "rad/s: rpm x 2 pi / 60)")


def start_fix(kfs: list[Keyframe], folder, who: str) -> tuple[Keyframe, np.ndarray]:
    """The first keyframe with a GPS fix and the first magnetometer reading: what a navigation filter
    needs to start (position, and heading by TRIAD); a clear error naming `who` without either."""
    first = next((kf for kf in kfs if kf.gps is not None), None)
    if first is None:
        raise FlightLogError(f"{folder}: no GPS fix in the log: the {who} needs one to start")
    mag = next((kf.mag for kf in kfs if kf.mag is not None), None)
    if mag is None:
        raise FlightLogError(f"{folder}: no magnetometer stream: heading cannot be initialised")
    return first, mag


def static_temperature(kf: Keyframe, recovery: float = 1.0, speed: float | None = None) -> float | None:
    """Static air temperature [K] from the TAT probe, with Mach from `speed` [m/s]; None without a TAT
    (the smoother then takes the ISA temperature at the pressure altitude)."""
    if kf.tat is None:
        return None
    if speed is None:
        return kf.tat
    # T = TAT / (1 + 0.2 r M^2) with M = V / sqrt(gamma R T): one fixed-point step from T = TAT is enough
    T = kf.tat
    for _ in range(2):
        T = float(static_temperature_from_tat(kf.tat, speed / math.sqrt(GAMMA_AIR * R_AIR * T), recovery))
    return T

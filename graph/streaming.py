"""The online estimator on measurements that arrive while it runs (airtwin live).

Measurements are pushed one sample at a time into growing stream buffers (their size follows the
number of samples, never a packet's content). poll() builds every keyframe whose data are complete and
pushes it into the estimator (graph.estimator.Estimator.push); close() ends the stream. A keyframe k is built once the data reach

    t_k+1 + h/2 + max(GPS delay, air-data lag) + 2 dt_imu

so that it is the keyframe an offline run (graph.keyframes.build_keyframes over the finished log) builds:
the same snapping to IMU samples (grid times that snap to one sample, across an IMU gap, make one
keyframe), window means, GPS assignment and IMU slope. Pieces are built with one keyframe of margin on
each side, which is thrown away (it lacks a neighbour). The
offline run takes the IMU period as the whole log's median, the live one as the first second's: the
keyframes agree while the IMU's rate holds.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from airtwin.dynamics.aircraft import Aircraft
from airtwin.errors import AirtwinError, FlightLogError
from airtwin.graph.config import EstimatorConfig
from airtwin.graph.estimator import Estimator
from airtwin.graph.keyframes import (
    build_keyframes,
    channel_lag_parts,
    gps_delay,
    imu_period,
    keyframe_grid,
    keyframes_at,
)
from airtwin.graph.monitor import Monitor
from airtwin.graph.outputs import Estimate
from airtwin.sensors.formats.flightlog import STREAM_UNITS, FlightLog

START_SECONDS = 0.5   # data before the smoother starts: its IMU period and first fix come from these [s]


class StreamBuffer:
    """One stream's samples as a float array grown by doubling; views of it are handed out."""

    def __init__(self, columns: list[str], capacity: int = 1024):
        if columns[0] != "t":
            raise ValueError("the first column must be t")
        self.columns = list(columns)
        self.data = np.empty((capacity, len(columns)))
        self.n = 0

    def append(self, row) -> bool:
        """Add one sample (t first); a sample whose t does not increase is refused (False)."""
        if self.n and row[0] <= self.data[self.n - 1, 0]:
            return False
        if self.n == len(self.data):
            grown = np.empty((2 * len(self.data), self.data.shape[1]))
            grown[:self.n] = self.data[:self.n]
            self.data = grown
        self.data[self.n] = row
        self.n += 1
        return True

    def columns_view(self, i0: int = 0, i1: int | None = None) -> dict[str, np.ndarray]:
        i1 = self.n if i1 is None else i1
        return {c: self.data[i0:i1, j] for j, c in enumerate(self.columns)}

    @property
    def t(self) -> np.ndarray:
        return self.data[:self.n, 0]


class StreamingEstimator:
    """graph.estimator.Estimator fed sample by sample.

    meta: the flight-log meta.toml content the run describes (origin, aircraft, sensors); columns: each
    stream's columns, t first (sensors.formats.flightlog.STREAM_UNITS names).
    """

    def __init__(self, meta: dict, aircraft: Aircraft, columns: dict[str, list[str]],
                 cfg: EstimatorConfig = EstimatorConfig(), monitor: Monitor | None = None, folder: str = "live"):
        if cfg.mode != "online":
            raise ValueError("live estimation runs the online mode")
        for name in columns:
            if name not in STREAM_UNITS:
                raise ValueError(f"unknown stream {name!r}")
        self.meta, self.aircraft, self.cfg, self.monitor = meta, aircraft, cfg, monitor
        self.folder = Path(folder)
        self.buffers = {name: StreamBuffer(cols) for name, cols in columns.items()}
        self.refused = {name: 0 for name in columns}   # samples whose time did not increase
        self.h = 1.0 / cfg.keyframe_rate
        self.est: Estimator | None = None
        self.n_built = 0                               # keyframes pushed into the estimator
        self.n_solved = 0                              # keyframes it has solved
        self.kept_nominal: list[float] = []
        self.kept_imu: list[int] = []
        lags = [channel_lag_parts(meta, s) for s in ("pitot", "vanes", "baro", "tat", "controls", "engine")]
        self._wait = max([gps_delay(meta)] + [tau + d for tau, d in lags]) + 1e-6

    # ------------------------------------------------------------ data in

    def push(self, stream: str, row) -> bool:
        """One sample of a stream (t first, its columns' order); a sample whose t does not increase is
        refused (False, counted in refused)."""
        ok = self.buffers[stream].append(row)
        if not ok:
            self.refused[stream] += 1
        return ok

    def latest(self) -> float:
        """The newest sample time over the streams [s] (-inf before any)."""
        return max((b.data[b.n - 1, 0] for b in self.buffers.values() if b.n), default=-math.inf)

    def flight_log(self, i0: dict | None = None) -> FlightLog:
        """The data so far (from row i0[stream] on) as a FlightLog of views."""
        streams = {name: b.columns_view((i0 or {}).get(name, 0)) for name, b in self.buffers.items() if b.n}
        return FlightLog(self.folder, self.meta, streams, [], {})

    # ------------------------------------------------------------ running

    def _ready_to_start(self) -> bool:
        imu, gps = self.buffers.get("imu"), self.buffers.get("gps")
        mag = self.buffers.get("mag")
        if imu is None or gps is None or mag is None or imu.n < 10 or not gps.n or not mag.n:
            return False
        return self.latest() >= self._start_end() + self._wait + self.h

    def _start_end(self) -> float:
        """Where the first build ends [s]: START_SECONDS after the first IMU sample, or later, past the first
        GPS fix's validity time (a log that starts in a GPS outage), so that its keyframes hold a fix."""
        imu, gps = self.buffers["imu"], self.buffers["gps"]
        return max(float(imu.t[0]) + START_SECONDS, float(gps.t[0]) - gps_delay(self.meta) + 2 * self.h)

    def _start(self) -> list[int]:
        imu = self.buffers["imu"]
        log = self.flight_log()
        self.t0 = float(imu.t[0])
        self.dt_imu = self.cfg.imu_period or imu_period(imu.t)
        self.hw = max(2, int(round(0.05 / self.dt_imu)))   # graph.keyframes: the IMU slope's half window
        t_end = self._start_end()
        self.est = Estimator(log, self.aircraft, self.cfg, monitor=self.monitor)
        kfs = build_keyframes(log, self.cfg.keyframe_rate, t_end, self.dt_imu)[0]
        # the grid's keyframes as the offline run keeps them: one per IMU sample snapped to (a gap in the
        # IMU makes several grid times snap to one sample); nominal time and IMU index of each
        self.kept_nominal, self.kept_imu = [], []
        self.grid_next = 0
        self._register(self._grid_count(min(float(imu.t[-1]), t_end)))
        if [kf.imu_index for kf in kfs] != self.kept_imu:  # the offline build must agree
            raise RuntimeError("live keyframes disagree with the estimator's first build")
        kfs.pop()   # the last keyframe has no right neighbour yet: rebuilt with the next piece
        if not kfs:
            raise FlightLogError(f"{self.folder}: no keyframe in the first {START_SECONDS:.1f} s")
        return self._push(kfs)

    def _push(self, kfs) -> list[int]:
        # a stream that starts after the others counts from its first sample on, as in the offline log
        self.est.add_streams(name for name, b in self.buffers.items() if b.n)
        self.n_built += len(kfs)
        return self.est.push(kfs)

    def _register(self, g_end: int) -> None:
        """Grid times up to g_end (exclusive) snapped to IMU samples; a new sample makes a keyframe."""
        if g_end <= self.grid_next:
            return
        nominal = self._nominal(self.grid_next, g_end)
        ti = self.buffers["imu"].t
        ii = np.clip(np.searchsorted(ti, nominal - 0.5 * self.dt_imu), 0, len(ti) - 1)
        for t, i in zip(nominal, ii):
            if not self.kept_imu or i != self.kept_imu[-1]:
                self.kept_nominal.append(float(t))
                self.kept_imu.append(int(i))
        self.grid_next = g_end

    def _grid_count(self, t_last: float) -> int:
        """len(np.arange(t0, t_last + 1e-9, h)), without building it (a long session's grid is long)."""
        n = max(0, math.ceil((t_last + 1e-9 - self.t0) / self.h))
        while n > 0 and self._nominal(n - 1, n)[0] >= t_last + 1e-9:   # numpy's exact end rule
            n -= 1
        while self._nominal(n, n + 1)[0] < t_last + 1e-9:
            n += 1
        return n

    def _nominal(self, i0: int, i1: int) -> np.ndarray:
        return keyframe_grid(self.t0, self.cfg.keyframe_rate, i0, i1)

    def _build(self, a: int, b: int, final: bool) -> list:
        """Keyframes a .. b-1 of the kept list (built with a margin keyframe each side; none on the right
        when final)."""
        lo = max(a - 1, 0)
        hi = b if final else b + 1
        times = np.asarray(self.kept_nominal[lo:hi])
        t_from = times[0] - self.h - self._wait - 1.0
        i0 = {name: int(np.searchsorted(buf.t, t_from)) for name, buf in self.buffers.items()}
        log = self.flight_log(i0)
        span = (times[0], float(self.buffers["imu"].t[-1])) if final else None
        kfs = keyframes_at(log, self.est.frame, times, self.dt_imu, self.h, imu_offset=i0["imu"], span=span)
        if [kf.imu_index for kf in kfs] != self.kept_imu[lo:hi]:
            raise RuntimeError(f"keyframes {lo}..{hi - 1}: snapped to other IMU samples than registered")
        return kfs[a - lo:b - lo]

    def poll(self, final: bool = False) -> list[int]:
        """Build every keyframe whose data are complete (all remaining ones when final) and push them into
        the estimator; returns the keyframe indices solved now."""
        solved = []
        if self.est is None:
            if not self._ready_to_start() and not (final and self._can_start_at_all()):
                return []
            solved += self._start()
        imu_t = self.buffers["imu"].t
        n_grid = self._grid_count(float(imu_t[-1]))   # the offline run's grid
        if final:
            self._register(n_grid)
            b = len(self.kept_imu)
        else:
            # grid times whose snap and data are complete: nominal + h/2 + wait + 2 dt_imu <= latest
            limit = self.latest() - self.h / 2 - self._wait - 2 * self.dt_imu
            g = int(math.floor((limit - self.t0) / self.h)) + 1 if limit >= self.t0 else 0
            while g > 0 and self._nominal(g - 1, g)[0] > limit:
                g -= 1
            self._register(min(g, n_grid))
            b = len(self.kept_imu) - 1   # the last known keyframe is the right margin
            # ... and the keyframes built need their IMU slope's samples after them (after a gap, a few more)
            while b > self.n_built and self.kept_imu[b - 1] + self.hw >= len(imu_t):
                b -= 1
        if b > self.n_built:
            solved += self._push(self._build(self.n_built, b, final))
        self.n_solved += len(solved)
        return solved

    def _can_start_at_all(self) -> bool:
        imu, gps, mag = (self.buffers.get(s) for s in ("imu", "gps", "mag"))
        return bool(imu is not None and gps is not None and mag is not None and imu.n >= 10 and gps.n and mag.n
                    and imu.t[-1] - imu.t[0] > START_SECONDS + self.h)

    def row(self, k: int) -> dict[str, float]:
        """Keyframe k's output (OUTPUT_COLUMNS -> value)."""
        return self.est.row(k)

    def close(self) -> tuple[Estimate, BaseException | None]:
        """End the stream: solve what is left; (the Estimate, None), or, when that fails or is interrupted
        (an error, a second Ctrl-C), (the Estimate of the keyframes solved before, the exception)."""
        if self.est is None:
            raise FlightLogError(f"{self.folder}: the stream ended before the estimator could start (it needs "
                                 f"{START_SECONDS:.0f} s of IMU with a GPS fix and a magnetometer sample)")
        error = None
        try:
            self.poll(final=True)
        except (KeyboardInterrupt, AirtwinError, RuntimeError, ValueError, ArithmeticError) as exc:
            error = exc   # GTSAM's numerical failures are RuntimeErrors; bad numbers, Value/ArithmeticErrors
        return self.est.close(), error

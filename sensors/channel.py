"""The generic instrument channel every sensor is built from (the paper's chain, section IV.B):

    y(t_k) = lag_BW[ truth ](t_k - delay) + b(t_k) + n_k,     t_k = k Ts  (exact sample times)

- lag_BW: first-order lag x' = BW (u - x), integrated exactly for a truth that is piecewise linear
  between its samples (first-order hold), at the truth's own rate; BW = inf passes the truth through;
- b: turn-on bias plus a random walk, b_k = b_0 + sum sigma_rw sqrt(Ts) w_i  [unit, unit/sqrt(s)];
- n: white noise of standard deviation noise_std at the output samples (the datasheet figure);
- zero-order hold: the output is the value at t_k, held until t_{k+1}; Ts must be a whole number of
  truth steps;
- delay: the sample taken at t_{k - delay_samples} is reported at t_k (GPS: one sample).

Departures from the paper: its white noise and bias pass through the lag; here both are added at the
output, so that noise_std is what the instrument's output shows (for the slowly varying bias the lag
makes no difference). Everything is numpy over the whole flight.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class ChannelConfig:
    """One channel's error model; units are those of the quantity measured."""

    noise_std: float | tuple[float, ...] = 0.0  # white output noise, 1 sigma [unit]; per axis or one for all
    bias: float | tuple[float, ...] = 0.0       # turn-on bias [unit]
    bias_rw: float | tuple[float, ...] = 0.0    # bias random-walk intensity [unit/sqrt(s)]
    bandwidth: float = field(default=math.inf, metadata={"allow_inf": True})  # lag [rad/s]; inf: none
    sample_time: float = 0.01   # [s]
    delay_samples: int = 0      # output delay in samples

    def __post_init__(self):
        if np.any(np.asarray(self.noise_std) < 0) or np.any(np.asarray(self.bias_rw) < 0):
            raise ValueError("noise_std and bias_rw must be >= 0")
        if not self.bandwidth > 0:
            raise ValueError("bandwidth must be positive (inf for none)")
        if not self.sample_time > 0:
            raise ValueError("sample_time must be positive")
        if self.delay_samples < 0:
            raise ValueError("delay_samples must be >= 0")

    def check_axes(self, n: int, label: str) -> "ChannelConfig":
        """ValueError unless every per-axis list has n values (a single number serves every axis)."""
        for name in ("noise_std", "bias", "bias_rw"):
            v = getattr(self, name)
            if isinstance(v, tuple) and len(v) != n:
                raise ValueError(f"{label}.{name} has {len(v)} values, the channel has {n} axis/axes")
        return self


def first_order_lag(u: np.ndarray, dt: float, bandwidth: float, y0: np.ndarray | None = None) -> np.ndarray:
    """Exact response of x' = BW (u - x) to u linear between samples (rows), starting at y0 (default u[0])."""
    u = np.asarray(u, dtype=float)
    if not math.isfinite(bandwidth):
        return u.copy()
    a = math.exp(-bandwidth * dt)
    c_slope = 1.0 - (1.0 - a) / (bandwidth * dt)
    y = np.empty_like(u)
    y[0] = u[0] if y0 is None else y0
    # y_{k+1} = a y_k + (1 - a) u_k + c (u_{k+1} - u_k): a linear recursion, done with scipy's filter
    # (imported here: scipy.signal takes over a second to import, and only the simulator needs it)
    from scipy.signal import lfilter
    drive = (1.0 - a) * u[:-1] + c_slope * (u[1:] - u[:-1])
    if len(u) > 1:
        zi = (a * y[0])[None, ...] if np.ndim(y[0]) else np.array([a * y[0]])
        out, _ = lfilter([1.0], [1.0, -a], drive, axis=0, zi=zi)
        y[1:] = out
    return y


def decimation(dt: float, sample_time: float) -> int:
    """Truth steps per sample; ValueError unless sample_time is a whole multiple of dt."""
    m = sample_time / dt
    n = int(round(m))
    if n < 1 or abs(m - n) > 1e-6 * n:
        raise ValueError(f"sample time {sample_time} s is not a whole multiple of the simulation step {dt} s")
    return n


@dataclass
class Measured:
    """A channel's output: sample times [s], values (rows), and the true bias at each sample."""

    t: np.ndarray
    y: np.ndarray
    bias: np.ndarray
    lagged: np.ndarray  # lag_BW[truth] at the reported samples (what y scatters around, less the bias)


def measure(t: np.ndarray, truth: np.ndarray, cfg: ChannelConfig, rng: np.random.Generator) -> Measured:
    """Run the chain on a truth series sampled at the uniform times t (rows; columns are axes)."""
    t = np.asarray(t, dtype=float)
    truth = np.asarray(truth, dtype=float)
    dt = float(t[1] - t[0]) if len(t) > 1 else cfg.sample_time
    m = decimation(dt, cfg.sample_time)
    lagged = first_order_lag(truth, dt, cfg.bandwidth)[::m]
    ts = t[::m]
    shape = lagged.shape
    n = shape[0]
    steps = rng.standard_normal(shape) * (np.asarray(cfg.bias_rw) * math.sqrt(cfg.sample_time))
    steps[0] = 0.0
    bias = np.asarray(cfg.bias) + np.cumsum(steps, axis=0)
    noise = rng.standard_normal(shape) * np.asarray(cfg.noise_std)
    d = cfg.delay_samples
    y = lagged + bias + noise
    if d:
        keep = max(n - d, 0)
        y, bias, lagged = y[:keep], bias[:keep], lagged[:keep]
        ts = ts[d:]
    return Measured(ts, y, bias, lagged)

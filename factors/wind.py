"""The wind's process model: gusts that revert to a slowly varying mean wind.

The wind state W(k) is 6-vector [w, w_m]: the wind NED [m/s] that every air-relative row sees, and the
mean wind NED [m/s] it reverts to. Per axis the gust w - w_m is a first-order Gauss-Markov process of
1-sigma sigma_g and time constant tau, and the mean wind a random walk of q [m/s/sqrt(s)]:

    W_k = F W_k-1 + n,   F = [[Phi, I - Phi], [0, I]],   Phi = diag(exp(-dt / tau)),
    n ~ N(0, diag(sigma_g^2 (1 - Phi^2), q^2 dt))                                            [m/s]

Over a short dt the wind walks at sigma_g sqrt(2 / tau) per sqrt(s) (it follows the gusts); over a long
one it stays within sigma_g of the mean. So without air data its uncertainty grows only as the mean's,
and the vertical wind returns to the mean's (near zero) instead of random-walking.

One 6-vector key per keyframe, not a second key: a mean-wind key of its own was eliminated apart from
its keyframe's, and every update of the fixed-lag smoother then re-eliminated the whole window. The
factor is linear: a JacobianFactor in a LinearContainerFactor (no Python callback).
"""
from __future__ import annotations

import gtsam
import numpy as np

#: where in the wind state W the wind and the mean wind are
WIND, MEAN = slice(0, 3), slice(3, 6)


def gust_time_constant(sigma: float, rate: float) -> float:
    """tau [s] of a Gauss-Markov gust of 1-sigma sigma [m/s] that walks at rate [m/s/sqrt(s)] over short
    intervals: sigma^2 (1 - exp(-2 dt / tau)) -> 2 sigma^2 dt / tau = rate^2 dt."""
    return 2.0 * sigma * sigma / (rate * rate)


def wind_transition(sigma_g, tau, q, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(F (6x6), the step's noise 1-sigma (6,)) for a step of dt [s]; sigma_g [m/s], tau [s] and q
    [m/s/sqrt(s)] per axis (3,)."""
    sigma_g, tau, q = (np.asarray(x, dtype=float) for x in (sigma_g, tau, q))
    dt = max(float(dt), 1e-6)
    phi = np.exp(-dt / tau)
    F = np.eye(6)
    F[WIND, WIND] = np.diag(phi)
    F[WIND, MEAN] = np.diag(1.0 - phi)
    sig = np.concatenate([sigma_g * np.sqrt(np.maximum(1.0 - phi * phi, 1e-12)), q * np.sqrt(dt)])
    return F, sig


def wind_row(w0: np.ndarray, w1: np.ndarray, F: np.ndarray):
    """e = W_k - F W_k-1 [m/s] (6,) and its Jacobians wrt W_k-1 (-F) and W_k (I)."""
    return np.asarray(w1) - F @ np.asarray(w0), -F, np.eye(6)


def wind_factor(kw0: int, kw1: int, F: np.ndarray, sigma: np.ndarray) -> gtsam.LinearContainerFactor:
    """The wind's process step between two keyframes' wind keys (wind_transition's F and sigma)."""
    jf = gtsam.JacobianFactor(kw0, -np.asarray(F, dtype=float), kw1, np.eye(6), np.zeros(6),
                              gtsam.noiseModel.Diagonal.Sigmas(np.asarray(sigma, dtype=float)))
    at = gtsam.Values()   # linear: about zero, so that the factor's delta is the state itself
    at.insert(kw0, np.zeros(6))
    at.insert(kw1, np.zeros(6))
    return gtsam.LinearContainerFactor(jf, at)

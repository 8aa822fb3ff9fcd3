"""Safe Python factors.

gtsam.CustomFactor crashes the interpreter when a callback hands back a Jacobian of the wrong shape, so
every airtwin factor goes through `checked_factor`, which checks the error and every Jacobian and raises
ValueError instead.
"""
from __future__ import annotations

from typing import Callable, Sequence

import gtsam
import numpy as np


def checked_factor(noise, keys: Sequence[int], dims: Sequence[int],
                   fn: Callable[[gtsam.Values, bool], tuple[np.ndarray, list[np.ndarray]]]) -> gtsam.CustomFactor:
    """A CustomFactor whose callback fn(values, want_jacobians) -> (error (m,), [H_i (m, dims[i])])."""
    m = noise.dim()
    keys, dims = list(keys), list(dims)
    if len(keys) != len(dims):
        raise ValueError("one dimension per key")

    def callback(this, values, H):
        e, Js = fn(values, H is not None)
        e = np.asarray(e, dtype=float)
        if e.shape != (m,):
            raise ValueError(f"factor error has shape {e.shape}, expected ({m},)")
        if H is not None:
            if len(Js) != len(keys):
                raise ValueError(f"factor returned {len(Js)} Jacobians for {len(keys)} keys")
            for i, (J, d) in enumerate(zip(Js, dims)):
                J = np.asarray(J, dtype=float)
                if J.shape != (m, d):
                    raise ValueError(f"Jacobian {i} has shape {J.shape}, expected ({m}, {d})")
                H[i] = J
        return e

    return gtsam.CustomFactor(noise, keys, callback)

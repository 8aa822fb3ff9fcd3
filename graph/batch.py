"""Batch mode: Gauss-Newton over the whole log's factors, from the online pass's estimates, and the
keyframes' marginals by the chain recursion (graph.marginals).

Gauss-Newton runs from Python (GTSAM's optimizers copy the Values into every Python callback), with a
backtracking line search; the covariances come from the last linearisation (at the iterate before the
converged step).
"""
from __future__ import annotations

import logging
import time

import gtsam
import numpy as np

from airtwin.graph.config import EstimatorConfig
from airtwin.graph.marginals import chain_marginals
from airtwin.graph.smoother import keys

log = logging.getLogger("airtwin.graph")


def gauss_newton(graph: gtsam.NonlinearFactorGraph, vals: gtsam.Values, cfg: EstimatorConfig, counters: dict):
    """(values, last linearisation or None, where it was taken: "current" | "previous" | "none") after at
    most cfg.batch_iterations Gauss-Newton steps; counters get the cost history and timings."""
    tic = time.perf_counter
    timers = {"linearize": 0.0, "solve": 0.0, "error": 0.0}

    def error(v):
        t1 = tic()
        e = graph.error(v)
        timers["error"] += tic() - t1
        return e

    lin, lin_at = None, None
    iterations, history = 0, []
    for _ in range(cfg.batch_iterations):
        t1 = tic()
        lin, lin_at = graph.linearize(vals), "current"
        t2 = tic()
        delta = lin.optimize()
        timers["linearize"] += t2 - t1
        timers["solve"] += tic() - t2
        iterations += 1
        # the cost at vals is the linearisation's at delta = 0 (no separate evaluation), and the linear
        # model's decrease says when Gauss-Newton has converged, before any trial step is spent
        err = lin.error(delta.scale(0.0))
        history.append(float(err))
        predicted = err - lin.error(delta)
        if predicted < cfg.batch_tolerance * max(err, 1.0):
            break
        step, trial = 1.0, vals.retract(delta)
        e2 = error(trial)
        while e2 > err and step > 1.0 / 16:
            step *= 0.5
            trial = vals.retract(delta.scale(step))
            e2 = error(trial)
        if e2 > err:  # no descent along the Gauss-Newton step: keep the current values
            break
        improved = err - e2
        vals, err, lin_at = trial, e2, "previous"
        if improved < cfg.batch_tolerance * max(err, 1.0):
            break
    counters.update({"batch_error": float(err) if lin is not None else float("nan"),
                     "batch_iterations": iterations, "batch_cost_history": history,
                     **{f"batch_{k}_seconds": v for k, v in timers.items()}})
    return vals, lin, lin_at or "none"


def keyframe_marginals(lin, graph, vals, n_keyframes: int, n_corr: int, counters: dict):
    """Each keyframe's joint covariance of pose, velocity and wind (12x12) from the linearisation lin
    (None: linearised at vals), or None when the chain recursion fails (counted)."""
    t1 = time.perf_counter()
    blocks = [list(keys(k)) for k in range(n_keyframes)]
    dims = dict(zip(keys(0), (6, 3, 6, 6, 2, 3, n_corr)))
    dims = {key: dims[blocks[0][i]] for b in blocks for i, key in enumerate(b)}
    covs = None
    try:
        covs = chain_marginals(lin if lin is not None else graph.linearize(vals), blocks, dims, [0, 1, 3])
    except (RuntimeError, ValueError) as exc:
        log.warning("batch marginals failed: %s", exc)
        counters["batch_marginals_failed"] = 1
    counters["batch_marginals_seconds"] = time.perf_counter() - t1
    return covs


NAN_COV = np.full((12, 12), np.nan)

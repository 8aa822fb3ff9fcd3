"""Marginal covariances of a chain of keyframes, in linear time.

The batch smoother's linear system is a chain: every factor touches one keyframe or two neighbours. With
the variables eliminated keyframe by keyframe (sequential elimination, keyframe 0 first), keyframe k's
conditionals form one block

    R_k x_k + S_k x_{k+1} = d_k      (whitened: unit noise; R_k upper triangular, S_k on keyframe k+1)

and the marginals follow backwards, as in a Rauch-Tung-Striebel smoother:

    Sigma_last = R^-1 R^-T,   Sigma_k = R_k^-1 R_k^-T + G_k Sigma_{k+1} G_k^T,   G_k = -R_k^-1 S_k

This costs O(n d^3) for n keyframes of dimension d. gtsam.Marginals gives the same numbers, but on a
long chain each of its queries walks the Bayes tree: its cost grows with the log's length (1.7 ms a query
at 3000 keyframes, 3.8 ms at 6000), so a whole log's covariances take quadratic time.
"""
from __future__ import annotations

import gtsam
import numpy as np
from scipy.linalg import solve_triangular


class NotAChain(ValueError):
    """A conditional links keyframes that are not neighbours."""


def chain_marginals(lin: gtsam.GaussianFactorGraph, blocks: list[list[int]], dims: dict[int, int],
                    wanted: list[int]) -> np.ndarray:
    """Joint covariances (n, m, m) of the keys blocks[k][i] for i in `wanted`, for every keyframe k.

    blocks: each keyframe's keys, in the same order for every keyframe, with dims[key] their tangent
    dimensions; the joint covariance of the wanted keys comes stacked in that order."""
    n = len(blocks)
    order = gtsam.Ordering()
    pos: dict[int, tuple[int, int]] = {}
    offsets = np.cumsum([0] + [dims[key] for key in blocks[0]])
    d = int(offsets[-1])
    for b, keys in enumerate(blocks):
        for key, off in zip(keys, offsets[:-1]):
            order.push_back(key)
            pos[key] = (b, int(off))
    idx = np.concatenate([np.arange(offsets[i], offsets[i + 1]) for i in wanted])
    bn = lin.eliminateSequential(order)
    R = np.zeros((n, d, d))
    S = np.zeros((n, d, d))
    for i in range(bn.size()):
        c = bn.at(i)
        keys = c.keys()
        b, off = pos[keys[0]]
        dim = dims[keys[0]]
        model = c.get_model()
        if model is not None and not np.allclose(model.sigmas(), 1.0):
            raise ValueError("chain_marginals expects whitened conditionals (unit sigmas)")
        R[b, off:off + dim, off:off + dim] = c.R()
        Sm, col = c.S(), 0
        for key in keys[1:]:
            pb, poff = pos[key]
            pd = dims[key]
            if pb == b:
                R[b, off:off + dim, poff:poff + pd] = Sm[:, col:col + pd]
            elif pb == b + 1:
                S[b, off:off + dim, poff:poff + pd] = Sm[:, col:col + pd]
            else:
                raise NotAChain(f"a conditional of keyframe {b} depends on keyframe {pb}")
            col += pd
    out = np.empty((n, len(idx), len(idx)))
    eye = np.eye(d)
    Ri = solve_triangular(R[n - 1], eye)
    sigma = Ri @ Ri.T
    out[n - 1] = sigma[np.ix_(idx, idx)]
    for b in range(n - 2, -1, -1):
        Ri = solve_triangular(R[b], eye)
        G = -Ri @ S[b]
        sigma = Ri @ Ri.T + G @ sigma @ G.T
        out[b] = sigma[np.ix_(idx, idx)]
    return out

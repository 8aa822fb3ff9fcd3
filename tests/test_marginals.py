"""graph.marginals.chain_marginals against GTSAM's own Marginals on random chains (batch mode)."""
import gtsam
import numpy as np
import pytest
from gtsam.symbol_shorthand import V, W, X

from airtwin.graph.marginals import NotAChain, chain_marginals


def _chain(rng, n):
    """A random nonlinear chain: Pose3 X, Vector3 V, Vector3 W per keyframe, priors, between factors and
    a per-keyframe factor coupling X and V; linearised at a random point."""
    g, vals = gtsam.NonlinearFactorGraph(), gtsam.Values()
    for k in range(n):
        vals.insert(X(k), gtsam.Pose3(gtsam.Rot3.Expmap(rng.normal(0, 0.3, 3)), rng.normal(0, 5, 3)))
        vals.insert(V(k), rng.normal(0, 2, 3))
        vals.insert(W(k), rng.normal(0, 2, 3))
    g.add(gtsam.PriorFactorPose3(X(0), vals.atPose3(X(0)), gtsam.noiseModel.Isotropic.Sigma(6, 0.5)))
    g.add(gtsam.PriorFactorVector(W(0), np.zeros(3), gtsam.noiseModel.Isotropic.Sigma(3, 3.0)))
    for k in range(n):
        g.add(gtsam.PriorFactorVector(V(k), rng.normal(0, 2, 3), gtsam.noiseModel.Diagonal.Sigmas(rng.uniform(0.1, 1, 3))))
        g.add(gtsam.GPSFactorArm(X(k), rng.normal(0, 5, 3), rng.normal(0, 1, 3), gtsam.noiseModel.Isotropic.Sigma(3, 1.0)))
        if k:
            g.add(gtsam.BetweenFactorPose3(X(k - 1), X(k), gtsam.Pose3(gtsam.Rot3.Expmap(rng.normal(0, 0.1, 3)),
                                                                       rng.normal(0, 1, 3)),
                                           gtsam.noiseModel.Diagonal.Sigmas(rng.uniform(0.05, 0.5, 6))))
            g.add(gtsam.BetweenFactorVector(W(k - 1), W(k), np.zeros(3), gtsam.noiseModel.Isotropic.Sigma(3, 0.3)))
            g.add(gtsam.BetweenFactorVector(V(k - 1), V(k), rng.normal(0, 1, 3), gtsam.noiseModel.Isotropic.Sigma(3, 0.2)))
    return g.linearize(vals), vals


@pytest.mark.parametrize("seed", range(3))
def test_chain_marginals_equal_gtsams(seed):
    rng = np.random.default_rng(seed)
    n = 40
    lin, vals = _chain(rng, n)
    blocks = [[X(k), V(k), W(k)] for k in range(n)]
    dims = {key: (6 if gtsam.Symbol(key).chr() == ord("x") else 3) for b in blocks for key in b}
    got = chain_marginals(lin, blocks, dims, [0, 2])  # X and W of every keyframe, jointly
    marg = gtsam.Marginals(lin, vals)
    for k in (0, 1, n // 2, n - 2, n - 1):
        want = marg.jointMarginalCovariance([X(k), W(k)]).fullMatrix()
        assert np.allclose(got[k], want, rtol=1e-8, atol=1e-12), k


def test_a_factor_across_two_keyframes_is_refused():
    rng = np.random.default_rng(5)
    lin, vals = _chain(rng, 6)
    g = gtsam.NonlinearFactorGraph()
    g.add(gtsam.BetweenFactorVector(W(1), W(4), np.zeros(3), gtsam.noiseModel.Isotropic.Sigma(3, 1.0)))
    lin.push_back(g.linearize(vals))
    blocks = [[X(k), V(k), W(k)] for k in range(6)]
    dims = {key: (6 if gtsam.Symbol(key).chr() == ord("x") else 3) for b in blocks for key in b}
    with pytest.raises(NotAChain):
        chain_marginals(lin, blocks, dims, [2])

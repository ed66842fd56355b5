"""Stage 2 (OPCET, paper Algorithm 2): losses, basis, constraints, optimiser, variants, alignment."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import yaml

from catalyst_cli.config.opcet_settings import OpcetSettings
from catalyst_cli.core.excitation.optimise import JointLimits, _solve_start, optimize_opcet
from catalyst_cli.core.excitation._basis import HarmonicBasis, LossGrid
from catalyst_cli.core.trajectories import time_grid
from catalyst_cli.core.excitation.losses import (LossWeights, TargetMixture, decorrelation_loss,
                                                 gmm_losses, isotropy_loss, opcet_objective,
                                                 range_loss, volume_loss)
from catalyst_cli.core.excitation._problem import FullGrid, GroupProblem
from catalyst_cli.core.excitation._starts import tour_order
from catalyst_cli.core.excitation.targets import (align_rmse, density_alignment, ill_centered_setup,
                                             ill_centered_targets, mixture_samples)
from catalyst_cli.errors import BadInput

CONF = Path(__file__).resolve().parents[1] / "conf" / "trajectory"
CATALYST = yaml.safe_load((CONF / "catalyst.yaml").read_text())
LIM = JointLimits(np.full(3, -1.5), np.full(3, 1.5), np.full(3, 5.0), np.full(3, 30.0))


def _targets(C=4, seed=0):
    rng = np.random.default_rng(seed)
    means = rng.uniform(-0.9, 0.9, size=(C, 2))
    covs = np.array([np.diag(rng.uniform(0.04, 0.09, 2)) for _ in range(C)])
    return np.full(C, 1.0 / C), means, covs, np.array([1, 2])


def _tiny(**kw) -> OpcetSettings:
    base = dict(t_fin=20.0, dt=0.01, n_sinu=6, harmonics_extra=[10, 14], n_grid=400, n_starts=1,
                max_iter=150)
    return OpcetSettings.from_mapping({**CATALYST, **base, **kw})


def _fd_check(f, X, grad, h=1e-6, n_probe=25, seed=0):
    """Central differences at n_probe random entries of X against the analytic grad."""
    rng = np.random.default_rng(seed)
    idx = [tuple(rng.integers(0, s) for s in X.shape) for _ in range(n_probe)]
    for i in idx:
        Xp, Xm = X.copy(), X.copy()
        Xp[i] += h
        Xm[i] -= h
        num = (f(Xp) - f(Xm)) / (2 * h)
        assert num == pytest.approx(grad[i], rel=1e-5, abs=1e-7 * max(1.0, np.abs(grad).max()))


@pytest.fixture(scope="module")
def samples():
    rng = np.random.default_rng(3)
    n = 300
    Q = rng.uniform(-1.2, 1.2, size=(n, 3))
    QD = rng.standard_normal((n, 3))
    QDD = 3.0 * rng.standard_normal((n, 3)) + 0.5 * QD
    return Q, QD, QDD


def _correlated_targets(C=4, d=3, sd=(0.15, 0.3), seed=1):
    """Full, correlated covariances (random rotations of random spreads) in d dimensions."""
    rng = np.random.default_rng(seed)
    covs = []
    for _ in range(C):
        R = np.linalg.qr(rng.standard_normal((d, d)))[0]
        covs.append((R * rng.uniform(*sd, d) ** 2) @ R.T)
    return np.full(C, 1.0 / C), rng.uniform(-0.9, 0.9, (C, d)), np.array(covs), np.arange(d)


@pytest.mark.parametrize("term", ["l_mu", "l_l2", "l_nll"])
@pytest.mark.parametrize("targets", [_targets(C=5), _correlated_targets()], ids=["diag", "full3"])
def test_gmm_term_gradients(samples, term, targets):
    target = TargetMixture.build(*targets)
    Q = samples[0][:, -target.means.shape[1]:].copy()
    grad = gmm_losses(Q, target, 1e-6)[term][1]
    _fd_check(lambda X: gmm_losses(X, target, 1e-6)[term][0], Q, grad)


@pytest.mark.parametrize("sd", [(0.15, 0.3), (1e-3, 3e-3)], ids=["broad", "narrow"])
def test_gmm_nll_against_scipy_with_full_covariances(sd):
    """l_nll against SciPy's multivariate normal (full, correlated 3-D covariances; the narrow
    case has 1e-3 rad spreads, where an expanded quadratic form loses the most)."""
    from scipy.special import logsumexp
    from scipy.stats import multivariate_normal

    w, mu, cov, dep = _correlated_targets(sd=sd)
    rng = np.random.default_rng(2)
    Q = mu[rng.integers(0, len(w), 400)] + rng.normal(0.0, 2 * sd[1], (400, 3))
    logp = logsumexp(np.column_stack([np.log(w[k]) + multivariate_normal(mu[k], cov[k]).logpdf(Q)
                                      for k in range(len(w))]), axis=1)
    got = gmm_losses(Q, TargetMixture.build(w, mu, cov, dep), 1e-6)["l_nll"][0]
    assert got == pytest.approx(-np.mean(logp), rel=1e-9)


def test_ls_and_lr_gradients(samples):
    Q, QD, QDD = (a.copy() for a in samples)
    _, gd, gdd = volume_loss(QD, QDD, 1e-6)
    _fd_check(lambda X: volume_loss(X, QDD, 1e-6)[0], QD, gd)
    _fd_check(lambda X: volume_loss(QD, X, 1e-6)[0], QDD, gdd)
    _, gd, gdd = isotropy_loss(QD, QDD, 1e-6)
    _fd_check(lambda X: isotropy_loss(X, QDD, 1e-6)[0], QD, gd)
    _fd_check(lambda X: isotropy_loss(QD, X, 1e-6)[0], QDD, gdd)
    _, gq, gd, gdd = decorrelation_loss(Q, QD, QDD)
    _fd_check(lambda X: decorrelation_loss(X, QD, QDD)[0], Q, gq)
    _fd_check(lambda X: decorrelation_loss(Q, X, QDD)[0], QD, gd)
    _fd_check(lambda X: decorrelation_loss(Q, QD, X)[0], QDD, gdd)
    lo, hi = LIM.q_min, LIM.q_max
    _, g = range_loss(Q, lo, hi)
    # Only the arg-max/arg-min samples carry gradient; probe exactly those.
    for j in range(3):
        for i in (Q[:, j].argmax(), Q[:, j].argmin()):
            Xp, Xm = Q.copy(), Q.copy()
            Xp[i, j] += 1e-7
            Xm[i, j] -= 1e-7
            num = (range_loss(Xp, lo, hi)[0] - range_loss(Xm, lo, hi)[0]) / 2e-7
            assert num == pytest.approx(g[i, j], rel=1e-5)
    assert np.count_nonzero(g) == 6


def test_volume_gradient_with_fixed_joints(samples):
    """l_vol of a block with earlier joints held fixed: value over the joint cov, gradient for the block."""
    Q, QD, QDD = (a.copy() for a in samples)
    fixed = (QD[:, :1], QDD[:, :1])
    val, gd, gdd = volume_loss(QD[:, 1:], QDD[:, 1:], 1e-6, fixed)
    assert val == pytest.approx(volume_loss(QD, QDD, 1e-6)[0])
    _fd_check(lambda X: volume_loss(X, QDD[:, 1:], 1e-6, fixed)[0], QD[:, 1:].copy(), gd)
    _fd_check(lambda X: volume_loss(QD[:, 1:], X, 1e-6, fixed)[0], QDD[:, 1:].copy(), gdd)


def test_loss_values_against_direct_formulas(samples):
    """Eqs. 9-14 written out naively, sample by sample, against the vectorised terms."""
    Q, QD, QDD = samples
    w, mu, cov, _ = _targets(C=3)
    target = TargetMixture.build(w, mu, cov, [1, 2])
    X = Q[:, 1:]
    dens = np.array([[w[k] * np.exp(-0.5 * (x - mu[k]) @ np.linalg.solve(cov[k], x - mu[k]))
                      / (2 * np.pi * np.sqrt(np.linalg.det(cov[k]))) for k in range(3)] for x in X])
    h = dens / dens.sum(axis=1, keepdims=True)
    mu_hat = (h.T @ X) / (h.sum(axis=0)[:, None] + 1e-6)
    out = gmm_losses(X, target, 1e-6)
    assert out["l_mu"][0] == pytest.approx(np.mean(np.sum((mu_hat - mu) ** 2, axis=1)))
    assert out["l_nll"][0] == pytest.approx(-np.mean(np.log(dens.sum(axis=1))))
    assert out["l_l2"][0] == pytest.approx(np.sum((X.mean(0) - w @ mu) ** 2))
    Z = np.hstack([QD, QDD])
    assert volume_loss(QD, QDD, 1e-6)[0] == pytest.approx(
        -np.linalg.slogdet(np.cov(Z.T, bias=True) + 1e-6 * np.eye(6))[1])
    v1, v2 = QD.var(axis=0), QDD.var(axis=0)
    assert isotropy_loss(QD, QDD, 1e-6)[0] == pytest.approx(np.sum(((v1 - v2) / (v1 + v2 + 1e-6)) ** 2))
    rho = [np.corrcoef(Q[:, j], QD[:, j])[0, 1] ** 2 + np.corrcoef(Q[:, j], QDD[:, j])[0, 1] ** 2
           for j in range(3)]
    assert decorrelation_loss(Q, QD, QDD)[0] == pytest.approx(np.sum(rho))


def test_objective_gradient_in_parameters():
    """The whole chain phi -> (q, qd, qdd) on the loss grid -> Eq. 8, against finite differences."""
    s = _tiny()
    basis = HarmonicBasis(s.t_fin, s.harmonic_k)
    grid = FullGrid(basis, time_grid(s.t_fin, s.dt))
    target = TargetMixture.build(*_targets()[:3], [0, 1])
    problem = GroupProblem(basis, s, JointLimits(*(a[[1, 2]] for a in LIM)), target, grid)
    x = 0.05 * np.random.default_rng(0).standard_normal(2 * basis.n_z)
    f0, g = problem.fun(x)
    for i in range(0, len(x), 3):
        e = np.zeros_like(x)
        e[i] = 1e-6
        num = (problem.fun(x + e)[0] - problem.fun(x - e)[0]) / 2e-6
        assert num == pytest.approx(g[i], rel=1e-4, abs=1e-6)


def test_objective_gradient_with_the_guard_active_and_joints_held_fixed():
    """Finite differences where the limit guard is on (samples past the tightened limits) and
    l_vol's cov(Z_va) includes a joint solved before (``fixed_va``)."""
    s = _tiny()
    basis = HarmonicBasis(s.t_fin, s.harmonic_k)
    grid = FullGrid(basis, time_grid(s.t_fin, s.dt))
    lim = JointLimits(*(a[[1, 2]] for a in LIM))
    rng = np.random.default_rng(4)
    held = LossGrid(basis, s.n_grid).evaluate(0.3 * rng.standard_normal((1, basis.n_z)))
    fixed = (held[1], held[2])                     # joint 0's qd, qdd on the loss grid
    target = TargetMixture.build(*_targets()[:3], [0, 1])
    problem = GroupProblem(basis, s, lim, target, grid, fixed)
    x = 3.0 * rng.standard_normal(2 * basis.n_z)   # large: far past the rate limits
    Q, QD, QDD = problem.loss_grid.evaluate(x.reshape(2, -1))
    assert np.abs(QD).max() > lim.qd_max.max()     # the guard is active
    bare = opcet_objective(Q, QD, QDD, s.weights, lim.q_min, lim.q_max, target, fixed)[0]
    f0, g = problem.fun(x)
    assert f0 > bare + 1.0
    for i in range(0, len(x), 3):
        e = np.zeros_like(x)
        e[i] = 1e-6
        num = (problem.fun(x + e)[0] - problem.fun(x - e)[0]) / 2e-6
        assert num == pytest.approx(g[i], rel=1e-4, abs=1e-6 * max(1.0, abs(f0)))


def test_fft_loss_grid_matches_dense():
    basis = HarmonicBasis(20.0, np.array([1, 2, 3, 5, 8, 13, 40]))
    fft = LossGrid(basis, 256)
    assert fft.fft
    rng = np.random.default_rng(2)
    Z = rng.standard_normal((2, basis.n_z))
    for o, got in enumerate(fft.evaluate(Z)):
        np.testing.assert_allclose(got, basis.design(fft.t, o) @ Z.T, atol=1e-10)
    G = rng.standard_normal((3, 256, 2))
    dense = sum(G[o].T @ basis.design(fft.t, o) for o in range(3))
    np.testing.assert_allclose(fft.gradient(*G), dense, atol=1e-9)
    assert not LossGrid(basis, 64).fft        # 40 >= 64 / 2: the dense path


def test_tour_order_is_a_permutation():
    pts = np.random.default_rng(0).uniform(-1, 1, size=(12, 2))
    order = tour_order(pts, np.random.default_rng(1))
    assert sorted(order.tolist()) == list(range(12))
    loop = np.vstack([[0, 0], pts[order], [0, 0]])
    rand = np.vstack([[0, 0], pts, [0, 0]])
    assert np.linalg.norm(np.diff(loop, axis=0), axis=1).sum() < np.linalg.norm(
        np.diff(rand, axis=0), axis=1).sum()


def test_basis_end_conditions_and_derivatives():
    basis = HarmonicBasis(20.0, np.arange(1, 9))
    Z = np.random.default_rng(1).standard_normal((3, basis.n_z))
    t = time_grid(20.0, 0.001)
    q, qd, qdd = basis.evaluate(basis.phi(Z), t)
    for a in (q, qd, qdd):
        assert np.abs(a[[0, -1]]).max() < 1e-9
    assert basis.n_z == 2 * 8 + 1 - 3
    # Analytic derivatives against central differences of the samples.
    np.testing.assert_allclose(np.gradient(q, t, axis=0)[1:-1], qd[1:-1], atol=1e-3 * np.abs(qd).max())
    np.testing.assert_allclose(np.gradient(qd, t, axis=0)[1:-1], qdd[1:-1], atol=1e-3 * np.abs(qdd).max())


@pytest.fixture(scope="module")
def tiny_catalyst():
    return optimize_opcet(_tiny(), LIM, _targets(), seed=0)


def _assert_feasible(res, lim=LIM):
    assert res.q.shape == (2001, 3) and res.t[-1] == pytest.approx(20.0)
    assert np.all(np.abs(res.qd) <= lim.qd_max) and np.all(np.abs(res.qdd) <= lim.qdd_max)
    assert np.all(res.q <= lim.q_max) and np.all(res.q >= lim.q_min)
    for a in (res.q, res.qd, res.qdd):
        assert np.abs(a[[0, -1]]).max() <= 1e-9
    assert res.margins["end"] <= 1e-9
    assert min(res.margins["qd"], res.margins["qdd"], res.margins["q"]) >= 0


def test_catalyst_feasible_and_lowers_l_mu(tiny_catalyst):
    res = tiny_catalyst
    _assert_feasible(res)
    assert res.losses["l_mu"] < 0.2 * res.start_losses["l_mu"]
    assert res.losses["total"] < res.start_losses["total"]


def test_tight_rate_limits_stay_feasible():
    """Rate limits that bind, and a row cap that stops the exchange early: every output sample
    still obeys the limits (the final check repairs what the exchange left)."""
    lim = JointLimits(LIM.q_min, LIM.q_max, np.full(3, 0.8), np.full(3, 1.5))
    res = optimize_opcet(_tiny(), lim, _targets(), seed=1)
    _assert_feasible(res, lim)
    capped = optimize_opcet(_tiny(max_rows=3), lim, _targets(), seed=1)
    _assert_feasible(capped, lim)
    assert capped.n_constraints <= 3 * 2       # two blocks (dependent joints, joint 1)
    assert max(res.margins["qd_per_joint"][0], res.margins["qdd_per_joint"][0]) < 0.05


def test_determinism(tiny_catalyst):
    again = optimize_opcet(_tiny(), LIM, _targets(), seed=0)
    np.testing.assert_array_equal(again.phi, tiny_catalyst.phi)
    other = optimize_opcet(_tiny(), LIM, _targets(), seed=1)
    assert other.start_losses["total"] != tiny_catalyst.start_losses["total"]   # other starts


def test_spread_has_no_l_m():
    s = _tiny(name="spread", uses_stage1=False, lambda_mu=0.0, lambda_l2=0.0, lambda_nll=0.0)
    res = optimize_opcet(s, LIM, None, seed=0)
    _assert_feasible(res)
    assert all(np.isnan(res.losses[k]) for k in ("l_mu", "l_l2", "l_nll"))
    # Handing it targets changes nothing: with the lambdas at zero l_m does not enter.
    with_targets = optimize_opcet(s, LIM, _targets(), seed=0)
    np.testing.assert_array_equal(with_targets.phi, res.phi)
    rng = np.random.default_rng(0)
    Q, QD, QDD = rng.standard_normal((3, 200, 3))
    a = opcet_objective(Q, QD, QDD, s.weights, LIM.q_min, LIM.q_max, TargetMixture.build(*_targets()))
    b = opcet_objective(Q, QD, QDD, s.weights, LIM.q_min, LIM.q_max, None)
    assert a[0] == b[0]
    for ga, gb in zip(a[2], b[2]):
        np.testing.assert_array_equal(ga, gb)


def test_ill_centered_targets():
    lo, hi = np.array([-1.5, -1.0]), np.array([1.5, 2.0])
    w, mu, cov = ill_centered_targets(lo, hi, 27, np.random.default_rng(4), spread=0.2, sigma=0.1)
    assert w.shape == (27,) and mu.shape == (27, 2) and cov.shape == (27, 2, 2)
    assert np.all(mu >= lo) and np.all(mu <= hi) and w.sum() == pytest.approx(1.0)
    np.testing.assert_allclose(cov[5], 0.01 * np.eye(2))
    assert np.all(mu.std(axis=0) < 0.15 * (hi - lo))      # concentrated in one region
    w2, mu2, _ = ill_centered_targets(lo, hi, 27, np.random.default_rng(4), spread=0.2, sigma=0.1)
    np.testing.assert_array_equal(mu, mu2)
    s = _tiny(name="ill_centered", uses_stage1=False, ill_n_targets=5, ill_spread=0.1)
    targets = ill_centered_setup(s, LIM.q_min, LIM.q_max, np.random.default_rng(0))
    assert targets[1].shape == (5, 3) and targets[3].tolist() == [0, 1, 2]
    res = optimize_opcet(s, LIM, targets, seed=0)
    _assert_feasible(res)
    assert res.q.std(axis=0).min() > 0.1       # l_r and l_s still spread it over the range


def test_infeasible_and_bad_inputs():
    # core raises plain ValueError (not the CLI's BadInput); the config layer raises BadInput
    with pytest.raises(ValueError, match="infeasible"):
        optimize_opcet(_tiny(), JointLimits(LIM.q_min, LIM.q_max, np.full(3, 1e-3),
                                       np.full(3, 1e-3)), _targets(), seed=0)
    with pytest.raises(ValueError, match="q_min < 0 < q_max"):
        optimize_opcet(_tiny(), JointLimits(np.zeros(3), LIM.q_max, LIM.qd_max, LIM.qdd_max),
                       _targets())
    with pytest.raises(ValueError, match="no target"):
        optimize_opcet(_tiny(), LIM, None)
    with pytest.raises(ValueError, match="positive"):
        optimize_opcet(_tiny(), JointLimits(LIM.q_min, LIM.q_max, np.zeros(3), LIM.qdd_max),
                       _targets())
    with pytest.raises(ValueError, match="whole number"):
        optimize_opcet(_tiny(dt=0.003), LIM, _targets())
    with pytest.raises(BadInput, match="unknown trajectory key"):
        OpcetSettings.from_mapping({"lambda_muu": 1.0})
    with pytest.raises(BadInput, match="trajectory.w_s"):
        _tiny(w_s=-1.0)
    for bad in (0.0, -0.01, float("inf")):
        with pytest.raises(BadInput, match="trajectory.hessian_init must be positive and finite"):
            _tiny(hessian_init=bad)
    with pytest.raises(BadInput, match="lacks"):
        OpcetSettings.from_mapping({"w_s": 0.2})
    # the weights carry their own checks (one copy: OpcetParams builds them)
    good = dict(lambda_mu=1.0, lambda_l2=1.0, lambda_nll=1.0, lambda_iso=1.0, lambda_decol=1.0,
                w_r=1.0, w_s=0.2, eps=1e-6, eps_iso=1e-6)
    for key, bad in (("lambda_nll", -1.0), ("w_r", np.inf), ("eps_iso", 0.0)):
        with pytest.raises(ValueError, match=f"^{key} must"):
            LossWeights(**{**good, key: bad})


def test_align_rmse_recovers_a_known_mixture():
    rng = np.random.default_rng(0)
    means = np.array([[-1.0, -1.0], [1.0, -1.0], [0.0, 1.0], [1.2, 1.2]])
    X = np.concatenate([m + 0.1 * rng.standard_normal((1000, 2)) for m in means])
    X = X[rng.permutation(len(X))]
    out = align_rmse(X, means[::-1], seed=0, n_init=2, max_samples=2000)
    assert out["n_samples"] == 2000
    assert out["align_rmse"] < 0.02 and out["align_rmse_target_init"] < 0.02
    shifted = align_rmse(X, means + [0.3, 0.0], seed=0, n_init=2, max_samples=2000)
    assert shifted["align_rmse"] == pytest.approx(0.3, abs=0.02)


def test_mixture_samples_stay_in_the_box_and_follow_the_weights():
    means = np.array([[-0.5, 0.0], [0.5, 0.0]])
    covs = np.stack([0.2**2 * np.eye(2)] * 2)
    X = mixture_samples([0.8, 0.2], means, covs, [-1.0, -1.0], [1.0, 1.0], 5000,
                        np.random.default_rng(0))
    assert X.shape == (5000, 2) and np.all(np.abs(X) <= 1.0)
    assert np.mean(X[:, 0] < 0) == pytest.approx(0.8, abs=0.03)


def test_density_alignment_is_low_for_compact_targets_and_high_for_overlapping_ones():
    means = np.array([[-1.0, -1.0], [1.0, -1.0], [0.0, 1.0], [-1.0, 1.0]])
    compact = density_alignment(np.full(4, 0.25), means, np.stack([0.05**2 * np.eye(2)] * 4),
                              [-1.5, -1.5], [1.5, 1.5], n_samples=2000, n_init=2)
    broad = density_alignment(np.full(4, 0.25), means, np.stack([0.8**2 * np.eye(2)] * 4),
                            [-1.5, -1.5], [1.5, 1.5], n_samples=2000, n_init=2)
    assert compact["align_rmse"] < 0.02
    assert broad["align_rmse"] > 10 * compact["align_rmse"]


@pytest.mark.parametrize("name", ["catalyst", "spread", "ill_centered"])
def test_yaml_configs_build(name):
    # composed, since spread and ill_centered extend catalyst.yaml
    from catalyst_cli.config import compose
    from catalyst_cli.configured import plain

    s = OpcetSettings.from_mapping(plain(compose((f"trajectory={name}",)).trajectory))
    assert s.name == name and s.family == "opcet"
    assert s.uses_stage1 == (name == "catalyst")
    assert s.weights.uses_targets == (name != "spread")
    assert s.w_s == 0.2
    assert len(time_grid(s.t_fin, s.dt)) == 180_001


class _Quadratic:
    """A hand case for _solve_start: f = a/2 |x|^2 - b'x under one row x_0 <= u, whose minimiser
    is b/a with its first entry clipped to u (closed form). add_rows records what it is given."""

    def __init__(self, a, b, u, hessian_init):
        self.a, self.b, self.u = a, np.asarray(b, float), u
        self.dof, self.n_z = 1, len(b)
        self.seen = []
        self.settings = SimpleNamespace(hessian_init=hessian_init, max_iter=200, ftol=1e-12,
                                        max_exchange=1)

    def fun(self, x):
        return 0.5 * self.a * x @ x - self.b @ x, self.a * x - self.b

    def constraint(self, scale=1.0):
        G = np.zeros((1, self.n_z))
        G[0, 0] = scale
        return [{"type": "ineq", "fun": lambda y: self.u - G @ y, "jac": lambda y: -G}]

    def add_rows(self, Z):
        self.seen.append(Z.copy())
        return 0


@pytest.mark.parametrize("a", [0.01, 100.0])
def test_solve_start_bfgs_begins_at_hessian_init(a):
    """SLSQP's BFGS starts from hessian_init * I: with the true curvature a it takes the Newton
    step at once; from SLSQP's own identity it needs more iterations. Both end at the closed form."""
    b, u = np.array([3.0, -2.0, 1.0, 0.5]) * a, 1.0
    expect = b / a
    expect[0] = min(expect[0], u)
    its = {}
    for h0 in (a, 1.0):
        problem = _Quadratic(a, b, u, h0)
        Z, obj, its[h0], _, _ = _solve_start(problem, np.zeros((1, 4)))
        np.testing.assert_allclose(Z.ravel(), expect, atol=1e-6)
        np.testing.assert_allclose(problem.seen[0].ravel(), expect, atol=1e-6)  # x, not y
        assert obj == pytest.approx(0.5 * a * expect @ expect - b @ expect, rel=1e-9)
    assert its[a] <= 3 < its[1.0]

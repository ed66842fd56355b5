"""Stage 1 numerics (paper Algorithm 1, Eq. 7): sampling, vec_u M, the fit, AIC and the sweep."""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest
from scipy.special import logsumexp
from scipy.stats import multivariate_normal, norm

from catalyst_cli.core import centres as stage1
from catalyst_cli.core.centres import _objective as obj
from catalyst_cli.core.centres._fit import loglik_regression
from catalyst_cli.core.mixture import conditional_mean


def sine_example(n=256, seed=0):
    """The paper's 1-DoF example, Eq. 5: M(q) = sin q + 1.5, over one period."""
    q = stage1.sample_configurations([-np.pi], [np.pi], n, seed)
    return q, np.sin(q) + 1.5


@pytest.fixture(scope="module")
def sine_fits():
    q, Y = sine_example()
    return q, Y, stage1.sweep(q, Y, 1, 3, seed=0, n_jobs=1, max_iter=100)


def random_gates(rng, C, dq):
    P = np.triu(0.3 * rng.normal(size=(C, dq, dq)))
    for k in range(C):
        P[k][np.diag_indices(dq)] = np.exp(0.3 * rng.normal(size=dq))
    return obj.pack(rng.normal(size=C), rng.normal(size=(C, dq)), P)


# --- sampling and vec_u M ---------------------------------------------------------------------

@pytest.mark.parametrize("method", ["sobol", "lhs"])
def test_samples_fill_the_box_and_are_seeded(method):
    lo, hi = np.array([-1.5, -1.0]), np.array([1.5, 0.5])
    q = stage1.sample_configurations(lo, hi, 64, 3, method)
    assert q.shape == (64, 2)
    assert np.all(q >= lo) and np.all(q <= hi)
    np.testing.assert_array_equal(q, stage1.sample_configurations(lo, hi, 64, 3, method))
    assert not np.array_equal(q, stage1.sample_configurations(lo, hi, 64, 4, method))
    # Both designs are stratified: each of the 64 equal slices of every axis holds one point.
    bins = np.floor((q - lo) / (hi - lo) * 64).astype(int)
    for j in range(2):
        np.testing.assert_array_equal(np.sort(bins[:, j]), np.arange(64))


def test_sobol_takes_any_n_as_a_prefix_of_the_sequence():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        q = stage1.sample_configurations([0.0], [1.0], 10, 0)
    np.testing.assert_array_equal(q, stage1.sample_configurations([0.0], [1.0], 16, 0)[:10])


def test_sampler_rejects_bad_arguments():
    with pytest.raises(ValueError, match="q_min"):
        stage1.sample_configurations([1.0], [0.0], 8, 0)
    with pytest.raises(ValueError, match="method"):
        stage1.sample_configurations([0.0], [1.0], 8, 0, method="grid")


def test_upper_triangle_names_and_values():
    M = np.arange(2 * 9, dtype=float).reshape(2, 3, 3)
    Y, names = stage1.upper_triangle(M, joints=[2, 3, 4])
    assert names == ["M22", "M23", "M24", "M33", "M34", "M44"]
    np.testing.assert_array_equal(Y[1], [9, 10, 11, 13, 14, 17])
    assert stage1.upper_triangle(np.zeros((1, 10, 10)))[1][9] == "M1_10"


def test_constant_entries_are_dropped_and_never_fitted():
    rng = np.random.default_rng(0)
    q = rng.uniform(-1.5, 1.5, size=(64, 1))
    M = np.zeros((64, 3, 3))
    M[:, 0, 0] = 1.0 + 0.3 * np.cos(q[:, 0])
    M[:, 1, 1] = 0.4 + 0.1 * np.cos(q[:, 0])
    M[:, 1, 2] = M[:, 2, 1] = 0.05 + 0.05 * np.cos(q[:, 0])
    M[:, 2, 2] = 0.05 + 1e-17 * rng.normal(size=64)  # constant up to round-off
    M[:, 0, 1] = M[:, 1, 0] = 1e-18 * rng.normal(size=64)  # zero up to round-off
    Y, names = stage1.upper_triangle(M)
    kept, dropped = stage1.drop_constant_entries(Y, names)
    assert dropped == ["M12", "M13", "M33"]
    assert [names[i] for i in kept] == ["M11", "M22", "M23"]
    with pytest.raises(ValueError, match="constant"):
        stage1.fit_one(q, Y[:, [0, 1]], 2, seed=0)  # M12 left in


# --- the cost, its gradient, the rebuilt mixture ----------------------------------------------

@pytest.mark.parametrize("dq,m,C", [(1, 1, 3), (2, 2, 3)])
def test_gradient_matches_finite_differences(dq, m, C):
    rng = np.random.default_rng(1)
    u = rng.normal(size=(150, dq))
    V = np.sin(u).sum(axis=1, keepdims=True) * rng.normal(size=(1, m)) + 0.1 * u[:, :1] ** 2
    theta = random_gates(rng, C, dq)
    feat = obj.quad_features(u)
    _, grad, W = obj.reduced_cost(theta, u, V, C, 1e-8, feat)
    _, grad_fixed = obj.cost_at(theta, u, V, W, C, feat)
    h = 1e-6
    fd = np.empty_like(theta)
    fd_fixed = np.empty_like(theta)
    for i in range(theta.size):
        d = np.zeros_like(theta)
        d[i] = h
        fd[i] = (obj.reduced_cost(theta + d, u, V, C, 1e-8, feat)[0]
                 - obj.reduced_cost(theta - d, u, V, C, 1e-8, feat)[0]) / (2 * h)
        fd_fixed[i] = (obj.cost_at(theta + d, u, V, W, C, feat)[0]
                       - obj.cost_at(theta - d, u, V, W, C, feat)[0]) / (2 * h)
    scale = np.abs(grad).max()
    np.testing.assert_allclose(grad, fd, atol=1e-6 * scale)
    np.testing.assert_allclose(grad_fixed, fd_fixed, atol=1e-6 * scale)
    np.testing.assert_allclose(grad, grad_fixed, atol=1e-12 * scale)  # envelope theorem


def test_gauss_newton_matrix_is_exact_at_zero_residual():
    rng = np.random.default_rng(2)
    dq, m, C = 2, 2, 3
    u = rng.normal(size=(120, dq))
    theta = random_gates(rng, C, dq)
    feat = obj.quad_features(u)
    V = obj.design(u, obj.gates(feat, obj.unpack(theta, C, dq))) @ rng.normal(size=(C * 3, m))
    _, grad, JtJ, _ = obj.gauss_newton_system(theta, u, V, C, 1e-12, feat)
    np.testing.assert_allclose(grad, obj.reduced_cost(theta, u, V, C, 1e-12, feat)[1],
                               atol=1e-12)

    def residual(t):
        _, _, W = obj.reduced_cost(t, u, V, C, 1e-12, feat)
        return (obj.design(u, obj.gates(feat, obj.unpack(t, C, dq))) @ W - V).ravel()

    h = 1e-6
    J = np.stack([(residual(theta + h * e) - residual(theta - h * e)) / (2 * h)
                  for e in np.eye(theta.size)], axis=1)
    np.testing.assert_allclose(JtJ, J.T @ J, atol=1e-7 * np.abs(JtJ).max())


@pytest.mark.parametrize("method", ["lm", "lbfgs"])
def test_minimisation_lowers_e_below_em(method):
    q, Y = sine_example()
    fit = stage1.fit_one(q, Y, 4, seed=0, max_iter=150, method=method,
                         em_engine="fast" if method == "lm" else "sklearn")
    assert fit.n_iter > 0
    assert fit.e < 0.1 * fit.e_em


def test_rebuilt_mixture_predicts_exactly_what_the_optimiser_optimised():
    # Stage 2 targets the rebuilt joint GMM's means, so its GMR must be the gate optimiser's own
    # predictor sum_k h_k(u) [1, u] W_k, not merely close to it (measured: 1.8e-14 relative).
    rng = np.random.default_rng(11)
    dq, C = 2, 4  # 2-D q, 3 outputs (the columns of V), 4 gates
    u = rng.normal(size=(200, dq))
    V = np.column_stack([np.sin(u[:, 0]), np.cos(u[:, 1]), u[:, 0] * u[:, 1]])
    theta = random_gates(rng, C, dq)
    feat = obj.quad_features(u)
    _, _, W = obj.reduced_cost(theta, u, V, C, 1e-12, feat)
    optimiser = obj.design(u, obj.gates(feat, obj.unpack(theta, C, dq))) @ W
    w, means, cov = obj.rebuild_mixture(theta, u, V, W, C, 1e-6)
    np.testing.assert_allclose(conditional_mean(w, means, cov, u, dq), optimiser,
                               rtol=1e-10, atol=1e-12 * np.abs(optimiser).max())


def test_aic_parameter_count_by_hand():
    # C - 1 weights, C d means, C d (d + 1) / 2 covariance entries: for the paper's 3-DoF arm
    # (d = 2 joints + 3 entries of vec_u M) and C = 27: 26 + 135 + 405 = 566.
    assert stage1.n_params(27, 5) == 566
    assert stage1.n_params(1, 2) == 0 + 2 + 3


def test_result_is_a_valid_gmm_in_physical_units():
    q = stage1.sample_configurations([-1.5, -1.5], [1.5, 1.5], 256, 0)
    Y = np.column_stack([2.0 + np.cos(q[:, 0]) * np.cos(q[:, 1]), 0.01 * np.sin(q[:, 1])])
    fit = stage1.fit_one(q, Y, 5, seed=np.random.SeedSequence(7), max_iter=60)
    assert fit.weights.shape == (5,) and fit.means.shape == (5, 4)
    assert np.all(fit.weights >= 0) and np.isclose(fit.weights.sum(), 1.0)
    np.testing.assert_array_equal(fit.covariances, np.transpose(fit.covariances, (0, 2, 1)))
    assert np.all(np.linalg.eigvalsh(fit.covariances) > 0)
    assert fit.e < fit.e_em
    # Joint log-likelihood against a direct mixture density in physical units.
    Z = np.hstack([q, Y])
    log_dens = []
    for w, mu, S in zip(fit.weights, fit.means, fit.covariances):
        diff = Z - mu
        maha = np.einsum("ni,ni->n", diff, np.linalg.solve(S, diff.T).T)
        log_dens.append(np.log(w) - 0.5 * (maha + np.linalg.slogdet(2 * np.pi * S)[1]))
    np.testing.assert_allclose(fit.loglik_joint, logsumexp(log_dens, axis=0).sum(), rtol=1e-8)
    assert fit.n_params == 4 + 5 * 4 + 5 * 10
    assert fit.aic_joint == pytest.approx(2 * fit.n_params - 2 * fit.loglik_joint)
    assert fit.aic_regression == pytest.approx(2 * fit.n_params - 2 * fit.loglik_regression)


def test_regression_loglik_is_pooled_gaussian():
    r = np.random.default_rng(4).normal(size=(50, 3)) * [1.0, 0.1, 0.01]
    e = float(np.sum(r ** 2))
    expected = norm(0, np.sqrt(e / r.size)).logpdf(r).sum()
    assert loglik_regression(e, 50, 3) == pytest.approx(expected, rel=1e-12)


# --- GMR conditional mean ---------------------------------------------------------------------

def test_gmr_mean_matches_per_sample_conditioning_and_gmr_library():
    gmr = pytest.importorskip("gmr")
    rng = np.random.default_rng(5)
    C, d, n_q = 3, 4, 2
    A = rng.normal(size=(C, d, d))
    cov = A @ np.transpose(A, (0, 2, 1)) + 0.5 * np.eye(d)
    means = rng.normal(size=(C, d))
    w = np.array([0.2, 0.5, 0.3])
    q = rng.normal(size=(7, n_q))
    got = conditional_mean(w, means, cov, q, n_q)
    ref = gmr.GMM(C, priors=w, means=means, covariances=cov).predict(np.arange(n_q), q)
    np.testing.assert_allclose(got, ref, rtol=1e-10)
    for i in range(len(q)):  # slow, obviously correct: Eqs. 2-3 one sample at a time
        dens = np.array([w[k] * multivariate_normal(means[k, :n_q], cov[k, :n_q, :n_q]).pdf(q[i])
                         for k in range(C)])
        h = dens / dens.sum()
        local = [means[k, n_q:] + cov[k, n_q:, :n_q] @ np.linalg.solve(
            cov[k, :n_q, :n_q], q[i] - means[k, :n_q]) for k in range(C)]
        np.testing.assert_allclose(got[i], h @ np.array(local), rtol=1e-10)


# --- sweep and C* -----------------------------------------------------------------------------

def test_both_aic_curves_recorded_and_boundary_minimum_flagged(sine_fits):
    _, _, fits = sine_fits
    assert [f.C for f in fits] == [1, 2, 3]
    for crit in stage1.CRITERIA:
        assert np.all(np.isfinite([getattr(f, f"aic_{crit}") for f in fits]))
    # A sine over a full period: each added component cuts e by far more than AIC's penalty, so
    # the regression AIC falls all the way to c_max and the minimum must be flagged.
    e = [f.e for f in fits]
    assert e[0] > 10 * e[1] > 10 * e[2]
    aic = [f.aic_regression for f in fits]
    assert aic[0] > aic[1] > aic[2]
    assert stage1.select_c_star(fits, "regression") == (3, True)
    c_joint, boundary_joint = stage1.select_c_star(fits, "joint")
    assert boundary_joint == (c_joint in (1, 3))
    assert stage1.select_c_star(fits, "regression", pinned=2) == (2, False)
    with pytest.raises(ValueError, match="pinned C"):
        stage1.select_c_star(fits, "regression", pinned=9)


def test_interior_minimum_is_not_flagged(sine_fits):
    _, _, fits = sine_fits
    fake = [dataclasses.replace(fits[0], C=C, aic_regression=a, aic_joint=-a)
            for C, a in [(5, 3.0), (6, 1.0), (7, 2.0)]]
    assert stage1.select_c_star(fake, "regression") == (6, False)
    assert stage1.select_c_star(fake, "joint") == (5, True)
    tie = [dataclasses.replace(f, aic_regression=1.0) for f in fake]
    assert stage1.select_c_star(tie, "regression")[0] == 5
    with pytest.raises(ValueError, match="criterion"):
        stage1.select_c_star(fake, "bic")


def test_sweep_results_do_not_depend_on_n_jobs(sine_fits):
    q, Y, serial = sine_fits
    parallel = stage1.sweep(q, Y, 1, 3, seed=0, n_jobs=2, max_iter=100)
    for a, b in zip(serial, parallel):
        assert a.C == b.C
        for field in ("weights", "means", "covariances"):
            np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
        assert (a.e, a.e_em, a.aic_joint, a.n_iter) == (b.e, b.e_em, b.aic_joint, b.n_iter)


def test_c_min_above_c_max_is_rejected():
    q, Y = sine_example(32)
    with pytest.raises(ValueError, match=r"c_min \(5\) must not exceed c_max \(3\)"):
        stage1.sweep(q, Y, 5, 3, seed=0)


def test_lbfgs_moves_from_a_start_projected_onto_the_width_bound():
    # Six dependent joints (the Panda): EM's narrow gates are clipped onto std_min, and the SVD
    # returns their widths a few ulps past it. A projected point must count as feasible, or
    # L-BFGS sees an infinite cost at its start and stops after 0 iterations.
    from catalyst_cli.core.centres._minimise import Problem, minimise_lbfgs

    rng = np.random.default_rng(3)
    C, dq = 4, 6
    u = rng.normal(size=(300, dq))
    V = np.column_stack([np.sin(u @ rng.normal(size=dq)), u[:, 0] * u[:, 1]])
    pb = Problem(u=u, V=V, C=C, ridge=1e-9, feat=obj.quad_features(u), lo=u.min(0), hi=u.max(0),
                 std_min=0.6114083385737449, std_max=100.0)
    starts = []
    for _ in range(20):
        theta = random_gates(rng, C, dq)
        theta[C + C * dq:] += 1.5  # log-diagonals up: widths below std_min, to be clipped
        projected = pb.project(theta)
        widths = 1.0 / obj.gate_precision_sv(projected, C, dq)
        assert widths.min() == pytest.approx(pb.std_min, rel=1e-12)  # on the bound
        assert pb.feasible(projected)
        starts.append(theta)
    _, n_iter, history = minimise_lbfgs(pb, starts[0], 1e-6, 20)
    assert n_iter > 0 and history[-1] < history[0]

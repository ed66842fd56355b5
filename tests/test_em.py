"""The fast EM engine against scikit-learn's GaussianMixture, iterate by iterate.

Oracle: scikit-learn itself. A fit with ``max_iter=k, tol=0`` stops after exactly k iterations,
so it gives scikit-learn's parameters after iteration k through the public API only.
"""

from __future__ import annotations

import warnings
from types import SimpleNamespace

import numpy as np
import pytest
from numpy.testing import assert_allclose
from sklearn.exceptions import ConvergenceWarning
from sklearn.mixture import GaussianMixture
from threadpoolctl import threadpool_limits

from catalyst_cli.core.mixture import _em_fast as em_fast
from catalyst_cli.core.mixture import _em_onepass as em_onepass
from catalyst_cli.core.mixture.em import fit_gaussian_mixture

LB_RTOL = 1e-10
PARAM_RTOL = 1e-8


@pytest.fixture(autouse=True)
def one_thread():
    """On these tiny problems OpenMP and BLAS threads only add waiting (k-means most of all)."""
    with threadpool_limits(limits=1):
        yield


def blobs(seed: int, n: int, d: int, C: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    centres = rng.normal(scale=3.0, size=(C, d))
    scales = rng.uniform(0.3, 1.5, size=C)
    labels = rng.integers(C, size=n)
    return centres[labels] + scales[labels, None] * rng.normal(size=(n, d))


def near_singular(seed: int) -> np.ndarray:
    """Two ordinary blobs, 40 copies of one point and 60 collinear points, in 3-D.

    Only reg_covar keeps the covariances of the last two positive definite. The line is kept
    short (variance ~0.02 along it, so cond ~ 2e4 with reg_covar 1e-6): the log-determinant of
    a covariance moves by ~cond * eps under a change of summation order alone, and a longer line
    would put that rounding noise near the 1e-10 tolerance.
    """
    rng = np.random.default_rng(seed)
    line = np.array([4.0, -2.0, 1.0]) + np.outer(rng.uniform(-1, 1, 60), [0.1, 0.2, -0.1])
    return np.vstack([rng.normal(size=(150, 3)), rng.normal(size=(150, 3)) + [6.0, 0.0, 0.0],
                      np.tile([[-5.0, 5.0, 5.0]], (40, 1)), line])


def sk_fit(X, C, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        return GaussianMixture(C, covariance_type="full", **kw).fit(X)


def assert_params(fit, gm):
    """fit: a MixtureFit or EMState; gm: a fitted GaussianMixture, or another of ours."""
    if not hasattr(gm, "weights_"):
        gm = SimpleNamespace(weights_=gm.weights, means_=gm.means, covariances_=gm.covariances)
    for ours, theirs in ((fit.weights, gm.weights_), (fit.means, gm.means_),
                         (fit.covariances, gm.covariances_)):
        scale = np.abs(theirs).max()
        assert_allclose(ours, theirs, rtol=PARAM_RTOL, atol=PARAM_RTOL * scale)


CASES = [  # (data, n_components, reg_covar)
    (lambda: blobs(0, 400, 2, 3), 3, 1e-6),
    (lambda: blobs(1, 500, 4, 5), 5, 1e-6),
    (lambda: blobs(2, 300, 6, 4), 6, 1e-3),
    (lambda: near_singular(3), 4, 1e-6),
    (lambda: near_singular(4), 5, 1e-6),
]


@pytest.mark.parametrize("case", range(len(CASES)))
@pytest.mark.parametrize("seed", [0, 7])
def test_same_iterates_as_sklearn(case, seed):
    make, C, reg = CASES[case]
    X = make()
    K = 8
    history = []
    em_fast.fit(X, C, reg_covar=reg, max_iter=K, tol=0.0, n_init=1, random_state=seed,
                means_init=None, n_workers=2, block=64,
                callback=lambda init, it, lb, s: history.append((lb, s.means.copy())))
    assert len(history) == K
    gm = sk_fit(X, C, reg_covar=reg, max_iter=K, tol=0.0, random_state=seed)
    if hasattr(gm, "lower_bounds_"):  # scikit-learn >= 1.7 keeps the whole history
        assert_allclose([lb for lb, _ in history], gm.lower_bounds_, rtol=LB_RTOL)
    for k in (1, 2, 3, 5, K):
        gm_k = gm if k == K else sk_fit(X, C, reg_covar=reg, max_iter=k, tol=0.0,
                                        random_state=seed)
        fit_k = fit_gaussian_mixture(X, C, reg_covar=reg, max_iter=k, tol=0.0,
                                     random_state=seed, engine="fast")
        assert fit_k.n_iter == gm_k.n_iter_ == k
        assert_allclose(fit_k.lower_bound, gm_k.lower_bound_, rtol=LB_RTOL)
        assert_allclose(history[k - 1][0], gm_k.lower_bound_, rtol=LB_RTOL)
        assert_params(fit_k, gm_k)


def test_near_singular_component_is_held_by_reg_covar():
    X = near_singular(3)
    for reg in (1e-6, 1e-2):
        fit = fit_gaussian_mixture(X, 4, reg_covar=reg, max_iter=30, random_state=0,
                                   engine="fast")
        gm = sk_fit(X, 4, reg_covar=reg, max_iter=30, random_state=0)
        assert_params(fit, gm)
        assert fit.n_iter == gm.n_iter_
        eig_min = np.linalg.eigvalsh(fit.covariances).min(axis=1)
        # the duplicated points make one component a point mass: its covariance is reg * I
        assert eig_min.min() == pytest.approx(reg, rel=1e-6)
        assert np.all(eig_min >= reg * (1 - 1e-9))


def test_zero_reg_covar_on_duplicates_fails_like_sklearn():
    X = np.vstack([np.tile([[1.0, 2.0]], (30, 1)), blobs(5, 100, 2, 2)])
    with pytest.raises(ValueError, match="ill-defined"):
        sk_fit(X, 3, reg_covar=0.0, random_state=0)
    with pytest.raises(ValueError, match="ill-defined"):
        fit_gaussian_mixture(X, 3, reg_covar=0.0, random_state=0, engine="fast")


@pytest.mark.parametrize("max_iter, tol", [
    (100, 1e-3),
    (300, 1e-6),   # a long run of iterates must stay together
    (150, 1e-6),
    (5, 1e-3),
    (4, 0.0),      # tol = 0 never converges: exactly max_iter iterations
])
def test_convergence_and_max_iter_as_sklearn(max_iter, tol):
    # scikit-learn's behaviour is the oracle, not iteration counts that depend on its version's
    # KMeans: the same iteration count, convergence flag, bound and parameters.
    rng = np.random.default_rng(0)  # five overlapping blobs: EM converges slowly
    X = rng.normal(size=(5, 3))[rng.integers(5, size=600)] + rng.normal(size=(600, 3))
    fit = fit_gaussian_mixture(X, 5, max_iter=max_iter, tol=tol, random_state=2, engine="fast")
    gm = sk_fit(X, 5, max_iter=max_iter, tol=tol, random_state=2)
    assert (fit.n_iter, fit.converged) == (gm.n_iter_, gm.converged_)
    assert_allclose(fit.lower_bound, gm.lower_bound_, rtol=LB_RTOL)
    assert_params(fit, gm)
    assert (fit.n_iter < max_iter) if fit.converged else (fit.n_iter == max_iter)
    if tol == 0.0:
        assert not fit.converged and fit.n_iter == max_iter


def test_n_init_keeps_the_best_start_as_sklearn():
    X = blobs(12, 500, 2, 6)
    finals = {}
    res = em_fast.fit(X, 6, reg_covar=1e-6, max_iter=100, tol=1e-3, n_init=4, random_state=3,
                      means_init=None, callback=lambda i, it, lb, s: finals.__setitem__(i, lb))
    assert len(finals) == 4 and len(set(finals.values())) > 1  # the starts differ
    assert res.lower_bound == max(finals.values())
    fit = fit_gaussian_mixture(X, 6, max_iter=100, n_init=4, random_state=3, engine="fast")
    gm = sk_fit(X, 6, max_iter=100, n_init=4, random_state=3)
    assert (fit.n_iter, fit.converged) == (gm.n_iter_, gm.converged_)
    assert_allclose(fit.lower_bound, gm.lower_bound_, rtol=LB_RTOL)
    assert_params(fit, gm)


def test_means_init_as_sklearn():
    X = blobs(13, 500, 3, 4)
    means_init = np.random.default_rng(0).normal(scale=3.0, size=(4, 3))
    for max_iter in (0, 1, 50):
        fit = fit_gaussian_mixture(X, 4, max_iter=max_iter, means_init=means_init,
                                   random_state=1, engine="fast")
        gm = sk_fit(X, 4, max_iter=max_iter, means_init=means_init, random_state=1)
        assert (fit.n_iter, fit.converged) == (gm.n_iter_, gm.converged_)
        assert fit.lower_bound == pytest.approx(gm.lower_bound_, rel=LB_RTOL)  # -inf at 0
        assert_params(fit, gm)
    assert_allclose(fit_gaussian_mixture(X, 4, max_iter=0, means_init=means_init,
                                         engine="fast").means, means_init)


def test_generator_seed_gives_the_same_fit_in_both_engines():
    X = blobs(14, 300, 2, 3)
    a = fit_gaussian_mixture(X, 3, random_state=np.random.default_rng(5), engine="fast")
    b = fit_gaussian_mixture(X, 3, random_state=np.random.default_rng(5), engine="sklearn")
    assert a.n_iter == b.n_iter
    assert_allclose(a.means, b.means, rtol=PARAM_RTOL)


def test_result_does_not_depend_on_worker_count():
    X = blobs(15, 700, 4, 5)
    runs = [em_fast.fit(X, 5, reg_covar=1e-6, max_iter=20, tol=0.0, n_init=1, random_state=0,
                        means_init=None, n_workers=w, block=50) for w in (1, 2, 3)]
    for r in runs[1:]:
        assert r.lower_bound == runs[0].lower_bound
        assert np.array_equal(r.state.covariances, runs[0].state.covariances)


@pytest.mark.parametrize("kwargs, match", [
    ({"engine": "gpu"}, "engine"),
    ({"reg_covar": -1.0}, "reg_covar"),
    ({"max_iter": -1}, "max_iter"),
    ({"n_init": 0}, "n_init"),
    ({"means_init": np.zeros((2, 2))}, "means_init"),
])
def test_bad_arguments_name_the_value(kwargs, match):
    X = blobs(16, 50, 2, 3)
    with pytest.raises(ValueError, match=match):
        fit_gaussian_mixture(X, 3, **{"engine": "fast", **kwargs})


def test_too_few_samples():
    with pytest.raises(ValueError, match="n_samples"):
        fit_gaussian_mixture(np.zeros((3, 2)), 4, engine="fast")


def zero_resp_rows(X, state):
    """Rows on which some component's responsibility underflows to exactly zero."""
    ws = em_fast._Workspace(X, len(state.weights), 1)
    em_fast.e_step(ws, state)
    return (ws.resp == 0).any(axis=0)


def test_support_only_and_blocked_scatter_agree(monkeypatch):
    """Components summed over their non-zero rows only give the blocked pass's covariances."""
    X = near_singular(6)  # the duplicated points: responsibilities exactly zero elsewhere
    runs = []
    for fraction in (0.0, 1.0):  # every component blocked; every component on its support
        monkeypatch.setattr(em_fast, "_SPARSE_FRACTION", fraction)
        runs.append(em_fast.fit(X, 5, reg_covar=1e-6, max_iter=10, tol=0.0, n_init=1,
                                random_state=1, means_init=None, n_workers=2, block=64))
    assert np.count_nonzero(zero_resp_rows(X, runs[0].state)) > 0
    assert_allclose(runs[1].lower_bound, runs[0].lower_bound, rtol=LB_RTOL)
    assert_params(runs[1].state, runs[0].state)


# --- engine="onepass": the fused one-pass iteration against the exact engine ---------------------
# Oracle: `_em_fast` (itself held to scikit-learn above). The one-pass engine computes the same
# iterates in the expanded quadratic form, whose rounding is larger (about 1e-9 here), so it is held
# to the speed work's criterion instead: the same iteration count and convergence, and the final
# log-likelihood per sample within 1e-5 relative (parameters: 1e-5 of their scale).
ONEPASS_RTOL = 1e-5


def trajectory_like(n: int, seed: int) -> np.ndarray:
    """z-scored [q, qd, qdd, tau] (n, 12) of a 3-joint multi-sine at 1 kHz: data on a curve, where
    most responsibilities are exactly zero, like the PPLM's training data."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / 1000.0
    cols = []
    for _ in range(3):
        amp, w = rng.normal(0.0, 0.5, 4) / np.arange(1, 5), 2 * np.pi * 0.2 * np.arange(1, 5)
        phase = rng.uniform(0, 2 * np.pi, 4)
        cols.append([np.sum(amp * f(w * t[:, None] + phase) * w**p, axis=1)
                     for p, f in ((0, np.sin), (1, np.cos), (2, lambda x: -np.sin(x)))])
    q, qd, qdd = (np.column_stack([c[p] for c in cols]) for p in range(3))
    tau = qdd * [1.0, 0.8, 0.2] + 4.9 * np.cos(q) + 0.01 * rng.normal(size=q.shape)
    Z = np.hstack([q, qd, qdd, tau])
    return (Z - Z.mean(axis=0)) / Z.std(axis=0)


def assert_onepass_agrees(a, b):
    """a: the one-pass engine's result, b: the exact engine's (MixtureFit or RunResult)."""
    sa, sb = getattr(a, "state", a), getattr(b, "state", b)
    assert (a.n_iter, a.converged) == (b.n_iter, b.converged)
    assert_allclose(a.lower_bound, b.lower_bound, rtol=ONEPASS_RTOL)
    for ours, theirs in ((sa.weights, sb.weights), (sa.means, sb.means),
                         (sa.covariances, sb.covariances)):
        assert_allclose(ours, theirs, rtol=0, atol=ONEPASS_RTOL * np.abs(theirs).max())


@pytest.mark.parametrize("case", range(len(CASES)))
def test_onepass_agrees_with_the_exact_engine(case):
    make, C, reg = CASES[case]
    X = make()
    for max_iter, tol in ((100, 1e-3), (300, 1e-6)):
        kw = dict(reg_covar=reg, max_iter=max_iter, tol=tol, n_init=1, random_state=3)
        a = fit_gaussian_mixture(X, C, engine="onepass", **kw)
        b = fit_gaussian_mixture(X, C, engine="fast", **kw)
        assert_onepass_agrees(a, b)


def test_onepass_n_init_keeps_the_same_start():
    """Starts whose final likelihoods differ (not mere relabellings): the same one wins."""
    X = blobs(12, 500, 2, 6)
    kw = dict(max_iter=100, n_init=4, random_state=3)
    assert_onepass_agrees(fit_gaussian_mixture(X, 6, engine="onepass", **kw),
                          fit_gaussian_mixture(X, 6, engine="fast", **kw))


def test_onepass_agrees_on_trajectory_data():
    """The PPLM's setting at a reduced size: 12 columns on a curve, many narrow components."""
    X = trajectory_like(30_000, seed=1)
    kw = dict(reg_covar=1e-6, max_iter=200, tol=1e-3, n_init=1, random_state=0)
    a = fit_gaussian_mixture(X, 12, engine="onepass", **kw)
    b = fit_gaussian_mixture(X, 12, engine="fast", **kw)
    assert a.n_iter > 10  # a long enough path for rounding differences to grow, if they did
    assert_onepass_agrees(a, b)


def test_onepass_iterates_track_the_exact_engine():
    """Every iterate, not only the last: lower bounds of the same start, iteration by iteration."""
    X = trajectory_like(8_000, seed=2)
    runs = {}
    for name, module in (("fast", em_fast), ("onepass", em_onepass)):
        history = []
        module.fit(X, 8, reg_covar=1e-6, max_iter=40, tol=0.0, n_init=1, random_state=4,
                   means_init=None, callback=lambda i, it, lb, s, h=history: h.append(lb))
        runs[name] = np.array(history)
    assert len(runs["onepass"]) == len(runs["fast"]) == 40
    assert_allclose(runs["onepass"], runs["fast"], rtol=1e-8)


def test_onepass_result_does_not_depend_on_worker_count():
    X = trajectory_like(5_000, seed=3)
    runs = [em_onepass.fit(X, 6, reg_covar=1e-6, max_iter=15, tol=0.0, n_init=1, random_state=0,
                           means_init=None, n_workers=w, block=256) for w in (1, 2, 3)]
    for r in runs[1:]:
        assert r.lower_bound == runs[0].lower_bound
        assert np.array_equal(r.state.covariances, runs[0].state.covariances)


def test_onepass_means_init_and_zero_iterations_as_sklearn():
    X = blobs(13, 500, 3, 4)
    means_init = np.random.default_rng(0).normal(scale=3.0, size=(4, 3))
    for max_iter in (0, 1, 50):
        fit = fit_gaussian_mixture(X, 4, max_iter=max_iter, means_init=means_init,
                                   random_state=1, engine="onepass")
        gm = sk_fit(X, 4, max_iter=max_iter, means_init=means_init, random_state=1)
        assert (fit.n_iter, fit.converged) == (gm.n_iter_, gm.converged_)
        assert fit.lower_bound == pytest.approx(gm.lower_bound_, rel=ONEPASS_RTOL)  # -inf at 0
        assert_allclose(fit.means, gm.means_, atol=ONEPASS_RTOL * np.abs(gm.means_).max())


def test_onepass_on_duplicates_fails_like_sklearn():
    X = np.vstack([np.tile([[1.0, 2.0]], (30, 1)), blobs(5, 100, 2, 2)])
    with pytest.raises(ValueError, match="ill-defined"):
        fit_gaussian_mixture(X, 3, reg_covar=0.0, random_state=0, engine="onepass")


# ------------------------------------------------------------------ coarse_stride
@pytest.mark.parametrize("engine", ["fast", "onepass", "sklearn"])
def test_coarse_start_is_sklearn_on_the_subsample_then_on_every_row(engine):
    """Oracle: scikit-learn run twice by hand, on every 4th row from its k-means start, then on
    every row from those parameters (weights_init, means_init, precisions_init)."""
    X = blobs(5, 2000, 3, 4)
    ours = fit_gaussian_mixture(X, 4, random_state=2, tol=1e-4, max_iter=200, engine=engine,
                                coarse_stride=4)
    sub = sk_fit(X[::4], 4, random_state=2, tol=1e-4, max_iter=200)
    full = sk_fit(X, 4, tol=1e-4, max_iter=200, weights_init=sub.weights_, means_init=sub.means_,
                  precisions_init=sub.precisions_)
    assert ours.n_iter_start == sub.n_iter_ and ours.n_iter == full.n_iter_
    assert ours.converged == full.converged_
    assert_allclose(ours.lower_bound, full.lower_bound_, rtol=LB_RTOL)
    assert_allclose(ours.means, full.means_, rtol=PARAM_RTOL, atol=1e-10)
    assert_allclose(ours.covariances, full.covariances_, rtol=PARAM_RTOL, atol=1e-10)


def test_coarse_start_restarts_each_run_both_fits_and_the_best_on_every_row_wins():
    """n_init = 2: each restart (k-means seeded by random_state, then by RandomState's first draw)
    is scikit-learn on the subsample and then on every row; the higher final bound wins."""
    X = blobs(7, 1600, 2, 3)  # 6 components on 3 blobs: the restarts end apart, the second higher
    ours = fit_gaussian_mixture(X, 6, random_state=4, tol=1e-4, max_iter=200, engine="onepass",
                                coarse_stride=4, n_init=2)
    bounds = []
    for state in (4, int(np.random.RandomState(4).randint(2**31 - 1))):
        sub = sk_fit(X[::4], 6, random_state=state, tol=1e-4, max_iter=200)
        bounds.append(sk_fit(X, 6, tol=1e-4, max_iter=200, weights_init=sub.weights_,
                             means_init=sub.means_, precisions_init=sub.precisions_).lower_bound_)
    assert bounds[1] > bounds[0] + 1e-4  # the second restart wins, so the choice is tested
    assert_allclose(ours.lower_bound, max(bounds), rtol=LB_RTOL)


def test_coarse_start_meets_the_convergence_rule_on_every_row():
    """One more EM iteration on every row (scikit-learn's, from our result) gains less than tol:
    the fit is converged on all the data, not only on the subsample."""
    X = blobs(6, 3000, 2, 5)
    ours = fit_gaussian_mixture(X, 5, random_state=0, tol=1e-3, max_iter=200, engine="onepass",
                                coarse_stride=8)
    assert ours.converged and ours.n_iter_start > 0
    prec = np.linalg.inv(ours.covariances)
    more = sk_fit(X, 5, tol=0, max_iter=2, weights_init=ours.weights, means_init=ours.means,
                  precisions_init=prec)
    plain = sk_fit(X, 5, tol=0, max_iter=1, weights_init=ours.weights, means_init=ours.means,
                   precisions_init=prec)
    assert abs(more.lower_bound_ - plain.lower_bound_) < 1e-3


@pytest.mark.parametrize("kwargs, match", [
    ({"coarse_stride": 0}, "coarse_stride"),
    ({"coarse_stride": 2.5}, "coarse_stride"),
    ({"coarse_stride": 2, "labels_init": np.arange(40) % 3}, "coarse_stride must be 1"),
    ({"coarse_stride": 20}, "leaves 2 of 40 rows"),
])
def test_coarse_stride_is_checked(kwargs, match):
    with pytest.raises(ValueError, match=match):
        fit_gaussian_mixture(blobs(0, 40, 2, 3), 3, random_state=0, **kwargs)


def test_pplm_checks_coarse_stride():
    from catalyst_cli.core.mixture.gmr import PPLM

    X = blobs(1, 60, 3, 2)
    with pytest.raises(ValueError, match="coarse_stride"):
        PPLM(2, coarse_stride=0).fit(X[:, :2], X[:, 2])

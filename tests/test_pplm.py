"""PPLM (paper Sec. II-B, Eqs. 1-4): oracle, analytic, round-trip and estimator-contract tests."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from numpy.testing import assert_allclose
from sklearn.exceptions import NotFittedError
from sklearn.utils.estimator_checks import parametrize_with_checks

from catalyst_cli.core.mixture import conditional_mean
from catalyst_cli.core.mixture.gmr import PPLM, FlooredCovarianceWarning


def random_mixture(rng, C=4, dx=3, dy=2, col_scales=None):
    """Well-conditioned random mixture over [x, y]; columns optionally in very different units."""
    D = dx + dy
    weights = rng.dirichlet(np.full(C, 3.0))
    means = rng.normal(0.0, 2.0, (C, D))
    W = rng.normal(size=(C, D, D))
    cov = W @ W.transpose(0, 2, 1) / D + 0.2 * np.eye(D)
    if col_scales is not None:
        s = np.asarray(col_scales, dtype=float)
        means = means * s
        cov = cov * s[:, None] * s[None, :]
    return weights, means, cov


def sample_inputs(rng, weights, means, cov, dx, n):
    k = rng.choice(len(weights), size=n, p=weights)
    L = np.linalg.cholesky(cov[:, :dx, :dx])
    return means[k, :dx] + np.einsum("nij,nj->ni", L[k], rng.normal(size=(n, dx)))


def reference_conditioning(weights, means, cov, dx, X):
    """Eqs. 2-4 sample by sample with an explicit inverse per component (slow, plain)."""
    C, D = means.shape
    dy = D - dx
    mean = np.empty((len(X), dy))
    covs = np.empty((len(X), dy, dy))
    gates = np.empty((len(X), C))
    for i, x in enumerate(X):
        logp = np.empty(C)
        y_k = np.empty((C, dy))
        S_k = np.empty((C, dy, dy))
        for k in range(C):
            Sxx_inv = np.linalg.inv(cov[k, :dx, :dx])
            diff = x - means[k, :dx]
            _, logdet = np.linalg.slogdet(cov[k, :dx, :dx])
            logp[k] = (np.log(weights[k])
                       - 0.5 * (dx * np.log(2 * np.pi) + logdet + diff @ Sxx_inv @ diff))
            A = cov[k, dx:, :dx] @ Sxx_inv
            y_k[k] = means[k, dx:] + A @ diff
            S_k[k] = cov[k, dx:, dx:] - A @ cov[k, :dx, dx:]
        h = np.exp(logp - logp.max())
        h /= h.sum()
        gates[i] = h
        mean[i] = h @ y_k
        r = y_k - mean[i]
        covs[i] = np.einsum("k,kij->ij", h, S_k) + np.einsum("k,ki,kj->ij", h, r, r)
    return mean, covs, gates


def close(actual, desired, rtol):
    """Relative to the size of the reference, column by column (outputs may cross zero)."""
    ref = np.abs(desired).reshape(len(desired), -1).max(axis=0)
    err = np.abs(actual - desired).reshape(len(desired), -1).max(axis=0)
    assert np.all(err <= rtol * ref), (err / ref).max()


@pytest.fixture(scope="module")
def model_and_inputs():
    rng = np.random.default_rng(0)
    dx, dy = 3, 2
    w, mu, cov = random_mixture(rng, C=5, dx=dx, dy=dy, col_scales=[1.0, 30.0, 400.0, 2.0, 50.0])
    X = sample_inputs(rng, w, mu, cov, dx, 4500)  # more rows than one kernel block
    X[:3] = mu[0, :dx] + np.array([[8.0, 0, 0], [0, -300.0, 0], [0, 0, 9000.0]])  # far away
    return PPLM.from_arrays(w, mu, cov, dx), X


def test_predict_matches_per_sample_conditioning(model_and_inputs):
    model, X = model_and_inputs
    ref_mean, ref_cov, ref_gates = reference_conditioning(
        model.weights_, model.means_, model.covariances_, model.n_inputs_, X)
    close(model.predict(X), ref_mean, 1e-10)
    mean, cov = model.predict(X, return_cov=True)
    close(mean, ref_mean, 1e-10)
    close(cov, ref_cov, 1e-9)
    assert_allclose(model.gates(X), ref_gates, rtol=1e-9, atol=1e-12)


def test_whole_array_equals_sample_by_sample(model_and_inputs):
    model, X = model_and_inputs
    whole = model.predict(X[:200])
    ones = np.vstack([model.predict_one(x) for x in X[:200]])
    close(ones, whole, 1e-12)
    # predict() on one row takes the one-row path; both against the readable oracle
    # (mixture.conditional_mean, the path Stage 1 scores with), not against each other
    oracle = conditional_mean(model.weights_, model.means_, model.covariances_, X[:200],
                              model.n_inputs_)
    close(ones, oracle, 1e-10)
    close(np.vstack([model.predict(X[i : i + 1]) for i in range(0, 200, 20)]), oracle[::20],
          1e-10)


def test_matches_gmr_package(model_and_inputs):
    gmr = pytest.importorskip("gmr")
    model, X = model_and_inputs
    ref = gmr.GMM(n_components=model.weights_.size, priors=model.weights_, means=model.means_,
                  covariances=model.covariances_).predict(np.arange(model.n_inputs_), X[3:])
    close(model.predict(X[3:]), ref, 1e-9)


def test_local_models_recover_linear_pieces():
    rng = np.random.default_rng(1)
    centres = np.array([[-6.0, 0.0], [0.0, 5.0], [6.0, 0.0]])
    A_true = np.array([[[2.0, -1.0], [0.5, 0.0]], [[-1.0, 0.3], [0.0, 2.0]],
                       [[0.0, 1.5], [-2.0, 1.0]]])
    B_true = np.array([[1.0, -2.0], [3.0, 0.0], [-1.0, 4.0]])
    piece = rng.integers(0, 3, 3000)
    X = centres[piece] + rng.uniform(-1.0, 1.0, (3000, 2))
    Y = np.einsum("nij,nj->ni", A_true[piece], X) + B_true[piece] + rng.normal(0, 1e-3, (3000, 2))
    model = PPLM(n_components=3, random_state=0).fit(X, Y)
    order = [int(np.argmin(np.linalg.norm(model.means_[:, :2] - c, axis=1))) for c in centres]
    assert sorted(order) == [0, 1, 2]
    assert_allclose(model.A_[order], A_true, atol=5e-3)
    assert_allclose(model.B_[order], B_true, atol=5e-3)
    inner = np.abs(X - centres[piece]).max(axis=1) < 0.8  # away from nothing but noise
    assert np.sqrt(np.mean((model.predict(X[inner]) - Y[inner]) ** 2)) < 5e-3


def test_save_load_round_trip_is_exact(tmp_path):
    rng = np.random.default_rng(2)
    X = rng.normal(size=(600, 3)) * [1.0, 10.0, 100.0]
    Y = np.c_[np.sin(X[:, 0]) + 0.01 * X[:, 1], X[:, 2] * 0.1 - X[:, 0]]
    model = PPLM(n_components=3, random_state=0).fit(X, Y)
    path = tmp_path / "model.npz"
    model.save(path)
    with np.load(path, allow_pickle=False) as data:
        assert sorted(data.files) == ["covariances", "means", "n_inputs", "weights"]
        assert data["n_inputs"].shape == () and int(data["n_inputs"]) == 3
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        loaded = PPLM.load(path)
    for name in ("weights_", "means_", "covariances_", "A_", "B_"):
        assert np.array_equal(getattr(loaded, name), getattr(model, name)), name
    assert loaded.n_inputs_ == 3 and loaded.n_outputs_ == 2
    assert np.array_equal(loaded.predict(X), model.predict(X))
    assert np.array_equal(loaded.predict_one(X[5]), model.predict_one(X[5]))
    assert np.array_equal(loaded.predict(X, return_cov=True)[1], model.predict(X, return_cov=True)[1])


def _bad_files():
    w, mu, cov = random_mixture(np.random.default_rng(3), C=2, dx=2, dy=1)
    good = {"weights": w, "means": mu, "covariances": cov, "n_inputs": np.int64(2)}
    asym = cov.copy()
    asym[0, 0, 1] += 1e-3
    not_pd = cov.copy()
    not_pd[1] = -np.eye(3)
    nan_means = mu.copy()
    nan_means[1, 2] = np.nan
    return {
        "missing key": ({k: v for k, v in good.items() if k != "n_inputs"}, "missing ['n_inputs']"),
        "extra key": ({**good, "labels": np.arange(2)}, "unexpected ['labels']"),
        "means shape": ({**good, "means": mu[:, :2]}, "covariances must have shape"),
        "not finite": ({**good, "means": nan_means}, "means[1, 2] is not finite"),
        "simplex": ({**good, "weights": w * 1.1}, "sum to 1"),
        "negative": ({**good, "weights": np.array([1.5, -0.5])}, "non-negative"),
        "asymmetric": ({**good, "covariances": asym}, "covariances[0] is not symmetric"),
        "not PD": ({**good, "covariances": not_pd}, "covariances[1] is not positive definite"),
        "n_inputs": ({**good, "n_inputs": np.int64(3)}, "n_inputs (3) must lie in"),
        "n_inputs float": ({**good, "n_inputs": np.float64(1.5)}, "scalar integer"),
    }


@pytest.mark.parametrize("case", list(_bad_files()))
def test_load_rejects_invalid_files(tmp_path, case):
    arrays, message = _bad_files()[case]
    path = tmp_path / "bad_model.npz"
    np.savez(path, **arrays)
    with pytest.raises(ValueError, match="bad_model.npz") as info:
        PPLM.load(path)
    assert message in str(info.value)


def test_load_rejects_unreadable_file(tmp_path):
    path = tmp_path / "model.npz"
    path.write_text("not a zip archive")
    with pytest.raises(ValueError, match="cannot read model file .*model.npz"):
        PPLM.load(path)
    with pytest.raises(ValueError, match="cannot read model file"):
        PPLM.load(tmp_path / "absent.npz")


@parametrize_with_checks([PPLM(n_components=2, random_state=0)])
def test_sklearn_estimator_contract(estimator, check):
    # No check is expected to fail: PPLM supports 1-D and 2-D targets (single and multi-output
    # tags), rejects NaN/inf, sparse and complex input, and keeps n_features_in_ after load.
    # check_array_api_input skips itself unless SCIPY_ARRAY_API is set.
    check(estimator)


def test_non_finite_input_names_the_column():
    rng = np.random.default_rng(4)
    X, Y = rng.normal(size=(100, 3)), rng.normal(size=(100, 2))
    bad = X.copy()
    bad[17, 2] = np.nan
    with pytest.raises(ValueError, match=r"X column 2 contains NaN or infinity \(first at row 17"):
        PPLM(n_components=2).fit(bad, Y)
    badY = Y.copy()
    badY[3, 1] = -np.inf
    with pytest.raises(ValueError, match="y column 1 contains NaN or infinity"):
        PPLM(n_components=2).fit(X, badY)
    model = PPLM(n_components=2, random_state=0).fit(X, Y)
    query = X[:5].copy()
    query[4, 1] = np.inf
    with pytest.raises(ValueError, match="X column 1 contains NaN or infinity"):
        model.predict(query)
    with pytest.raises(ValueError, match="column 1"):
        model.predict(query[4:5])
    with pytest.raises(ValueError, match="x column 1"):
        model.predict_one(query[4])


def test_near_singular_input_block_is_floored_and_reported(tmp_path):
    w, mu, cov = random_mixture(np.random.default_rng(5), C=3, dx=3, dy=1)
    # Component 1: x_2 = x_1 + 1e-7 * e exactly, so corr(x_1, x_2) = 1 - O(1e-14).
    T = np.eye(4)
    T[1] = [1.0, 1e-7, 0, 0]
    cov[1] = T @ cov[1] @ T.T
    with pytest.warns(FlooredCovarianceWarning, match=r"component\(s\) \[1\]"):
        model = PPLM.from_arrays(w, mu, cov, 3)
    assert model.floored_components_ == [1]
    S = model.covariances_[1, :3, :3]
    d = np.sqrt(np.diag(S))
    assert np.linalg.eigvalsh(S / np.outer(d, d)).min() >= model.eig_floor
    assert np.array_equal(model.covariances_[[0, 2]], cov[[0, 2]])
    assert np.array_equal(model.covariances_[1, 3:, :], cov[1, 3:, :])  # only the x block moved
    np.linalg.cholesky(model.covariances_[1])  # the joint stays positive definite
    X = sample_inputs(np.random.default_rng(6), w, mu, cov, 3, 200)
    assert np.all(np.isfinite(model.predict(X)))
    model.save(tmp_path / "model.npz")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # flooring is idempotent: no second warning on load
        PPLM.load(tmp_path / "model.npz")


def test_fit_reports_floored_components_from_collinear_inputs():
    rng = np.random.default_rng(7)
    x1 = rng.normal(size=(400, 1))
    X = np.hstack([x1, x1 + 1e-6 * rng.normal(size=(400, 1)), rng.normal(size=(400, 1))])
    Y = X @ [[1.0], [2.0], [3.0]]
    Y += 0.01 * rng.normal(size=Y.shape)
    with pytest.warns(FlooredCovarianceWarning):
        model = PPLM(n_components=1, reg_covar=0.0, random_state=0).fit(X, Y)
    assert model.floored_components_ == [0]
    assert np.sqrt(np.mean((model.predict(X) - Y) ** 2)) < 0.02


def test_return_cov_shape_psd_and_single_component_value(model_and_inputs):
    model, X = model_and_inputs
    mean, cov = model.predict(X[:300], return_cov=True)
    assert mean.shape == (300, 2) and cov.shape == (300, 2, 2)
    assert np.array_equal(cov, cov.transpose(0, 2, 1)) or np.allclose(cov, cov.transpose(0, 2, 1))
    assert np.linalg.eigvalsh(cov).min() > 0
    w, mu, S = model.weights_[:1] / model.weights_[0], model.means_[:1], model.covariances_[:1]
    one = PPLM.from_arrays(w, mu, S, 3)
    _, cov1 = one.predict(X[:10], return_cov=True)
    expected = S[0, 3:, 3:] - S[0, 3:, :3] @ np.linalg.solve(S[0, :3, :3], S[0, :3, 3:])
    assert_allclose(cov1, np.broadcast_to(expected, (10, 2, 2)), rtol=1e-10)


def test_standardisation_is_undone_exactly():
    rng = np.random.default_rng(8)
    X = np.vstack([rng.normal(-3, 1, (300, 2)), rng.normal(3, 0.5, (300, 2))])
    Y = np.sin(X[:, :1]) + 0.1 * X[:, 1:]
    units = np.array([1e-3, 50.0, 200.0])  # the same data in other units
    a = PPLM(n_components=2, random_state=0).fit(X, Y)
    b = PPLM(n_components=2, random_state=0).fit(X * units[:2], Y * units[2])
    order = np.argsort(a.means_[:, 0]), np.argsort(b.means_[:, 0])
    assert_allclose(b.means_[order[1]], a.means_[order[0]] * units, rtol=1e-7, atol=1e-9)
    assert_allclose(b.covariances_[order[1]],
                    a.covariances_[order[0]] * units[:, None] * units[None, :], rtol=1e-6)
    assert_allclose(b.loglik_, a.loglik_ - np.log(units).sum(), rtol=1e-9)
    assert_allclose(b.predict(X * units[:2]), a.predict(X) * units[2], rtol=1e-6)


def test_loglik_is_the_mean_training_log_likelihood():
    from scipy.stats import multivariate_normal

    rng = np.random.default_rng(9)
    X = rng.normal(size=(300, 2)) * [1.0, 20.0]
    Y = X[:, :1] ** 2
    model = PPLM(n_components=3, random_state=0).fit(X, Y)
    Z = np.hstack([X, Y])
    dens = sum(w * multivariate_normal(m, c).pdf(Z)
               for w, m, c in zip(model.weights_, model.means_, model.covariances_))
    assert_allclose(model.loglik_, np.log(dens).mean(), rtol=1e-10)
    assert model.n_iter_ >= 1 and isinstance(model.converged_, bool)


def test_zero_weight_component_has_zero_gate(model_and_inputs):
    model, X = model_and_inputs
    w = model.weights_.copy()
    w[0] = 0.0
    w /= w.sum()
    zeroed = PPLM.from_arrays(w, model.means_, model.covariances_, 3)
    dropped = PPLM.from_arrays(w[1:], model.means_[1:], model.covariances_[1:], 3)
    assert np.all(zeroed.gates(X[:50])[:, 0] == 0.0)
    close(zeroed.predict(X[:50]), dropped.predict(X[:50]), 1e-12)


def test_argument_and_state_errors(model_and_inputs):
    model, X = model_and_inputs
    with pytest.raises(NotFittedError):
        PPLM().predict(X)
    with pytest.raises(ValueError, match="3 features"):
        model.predict(X[:, :2])
    with pytest.raises(ValueError, match=r"x must have shape \(3,\)"):
        model.predict_one(X[0, :2])
    with pytest.raises(ValueError, match=r"n_components \(0\) must be an integer >= 1"):
        PPLM(n_components=0).fit(X, X[:, :1])
    with pytest.raises(ValueError, match=r"reg_covar \(-1\.0\)"):
        PPLM(reg_covar=-1.0).fit(X, X[:, :1])
    with pytest.raises(ValueError, match="n_samples = 3"):
        PPLM(n_components=4).fit(X[:3], X[:3, :1])


def test_one_dimensional_target_gives_one_dimensional_prediction():
    rng = np.random.default_rng(10)
    X = rng.normal(size=(200, 2))
    y = X[:, 0] - 2 * X[:, 1]
    model = PPLM(n_components=2, random_state=0).fit(X, y)
    assert model.predict(X).shape == (200,)
    assert model.predict(X[:1]).shape == (1,)
    mean, cov = model.predict(X[:4], return_cov=True)
    assert mean.shape == (4,) and cov.shape == (4, 1, 1)
    assert_allclose(model.predict(X), y, atol=1e-3)

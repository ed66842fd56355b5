"""Support diagnostics: the GMR predictive std against the law of total variance and
Monte Carlo, the out-of-support measure on in- and out-of-support states, the diagnose stage in
the tiny reproduction, and its bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from numpy.testing import assert_allclose
from scipy.stats import multivariate_normal, norm

from reliability_tools import TINY, copy_store, error_lines, run_cli

from catalyst_cli.core.diagnostics import slow_fraction, support_ratio, support_reference
from catalyst_cli.core.mixture.gmr import PPLM


# -- predictive std -----------------------------------------------------------------------------
def test_std_one_component_is_the_gaussian_conditional_std():
    cov = np.array([[[2.0, 0.6], [0.6, 0.5]]])
    model = PPLM.from_arrays(np.ones(1), np.array([[1.0, -2.0]]), cov, 1)
    X = np.array([[-3.0], [0.0], [1.0], [4.0]])
    mean, std = model.predict(X, return_std=True)
    assert_allclose(mean[:, 0], -2.0 + 0.3 * (X[:, 0] - 1.0), rtol=1e-12)
    assert_allclose(std[:, 0], np.sqrt(0.5 - 0.6 ** 2 / 2.0), rtol=1e-12)


def test_std_two_components_adds_the_between_component_spread():
    # Same x-marginal: the gates are 1/2 everywhere; y means 0 and 10, within variance 0.01.
    # Total variance = 0.01 + 0.5 * 5^2 + 0.5 * 5^2 = 25.01, whatever x is.
    cov = np.array([[[1.0, 0.0], [0.0, 0.01]]] * 2)
    model = PPLM.from_arrays(np.array([0.5, 0.5]), np.array([[0.0, 0.0], [0.0, 10.0]]), cov, 1)
    mean, std = model.predict(np.array([[-1.0], [0.0], [2.5]]), return_std=True)
    assert_allclose(mean[:, 0], 5.0, rtol=1e-12)
    assert_allclose(std[:, 0], np.sqrt(25.01), rtol=1e-12)
    # Without the between term it would be 0.1: the test fails if only the within part is kept.


def test_std_two_components_unequal_gates_by_hand():
    w = np.array([0.3, 0.7])
    mu = np.array([[-1.0, 2.0], [1.5, -1.0]])
    cov = np.array([[[1.0, 0.4], [0.4, 0.3]], [[0.5, -0.2], [-0.2, 0.2]]])
    model = PPLM.from_arrays(w, mu, cov, 1)
    x = 0.4
    lik = w * norm.pdf(x, mu[:, 0], np.sqrt(cov[:, 0, 0]))
    h = lik / lik.sum()
    m_k = mu[:, 1] + cov[:, 1, 0] / cov[:, 0, 0] * (x - mu[:, 0])
    v_k = cov[:, 1, 1] - cov[:, 1, 0] ** 2 / cov[:, 0, 0]
    y_hat = h @ m_k
    expected = np.sqrt(h @ (v_k + (m_k - y_hat) ** 2))
    mean, std = model.predict(np.array([[x]]), return_std=True)
    assert_allclose([mean[0, 0], std[0, 0]], [y_hat, expected], rtol=1e-10)


def test_std_matches_monte_carlo_of_the_conditional_mixture():
    rng = np.random.default_rng(3)
    C, dx, dy = 3, 3, 2
    D = dx + dy
    w = rng.dirichlet(np.full(C, 2.0))
    mu = rng.normal(0.0, 1.0, (C, D))
    W = rng.normal(size=(C, D, D))
    cov = W @ W.transpose(0, 2, 1) / D + 0.3 * np.eye(D)
    model = PPLM.from_arrays(w, mu, cov, dx)
    x = mu[:, :dx].mean(axis=0)
    # The conditional mixture, assembled with scipy (gates) and plain linear algebra.
    lik = np.array([w[k] * multivariate_normal(mu[k, :dx], cov[k, :dx, :dx]).pdf(x)
                    for k in range(C)])
    h = lik / lik.sum()
    n = 400_000
    ks = rng.choice(C, size=n, p=h)
    draws = np.empty((n, dy))
    for k in range(C):
        sel = ks == k
        A = cov[k, dx:, :dx] @ np.linalg.inv(cov[k, :dx, :dx])
        m = mu[k, dx:] + A @ (x - mu[k, :dx])
        S = cov[k, dx:, dx:] - A @ cov[k, :dx, dx:]
        draws[sel] = rng.multivariate_normal(m, S, size=int(sel.sum()))
    mean, std = model.predict(x[None, :], return_std=True)
    # Standard error of a sample std is about std / sqrt(2n) ~ 0.1 %; allow 1 %.
    assert_allclose(std[0], draws.std(axis=0), rtol=0.01)
    assert_allclose(mean[0], draws.mean(axis=0), atol=0.01 * std[0].max())


def test_return_std_shapes_and_exclusive_with_return_cov():
    rng = np.random.default_rng(0)
    X = rng.normal(size=(500, 2))
    model = PPLM(n_components=2, random_state=0).fit(X, X[:, 0] + 0.1 * rng.normal(size=500))
    mean, std = model.predict(X[:7], return_std=True)
    assert mean.shape == (7,) and std.shape == (7,) and np.all(std > 0)
    assert_allclose(mean, model.predict(X[:7]), rtol=1e-10)
    with pytest.raises(ValueError, match="at most one"):
        model.predict(X[:7], return_cov=True, return_std=True)


# -- support ------------------------------------------------------------------------------------
def _trajectory(n=20_000, seed=0):
    """A smooth 3-D multi-sine state trajectory (q, qd, qdd of one joint), sampled densely."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 60.0, n)
    k = np.arange(1, 8)
    a = rng.normal(0, 1, k.size) / k
    ph = rng.uniform(0, 2 * np.pi, k.size)
    w = 2 * np.pi * k / 15.0
    q = (a * np.sin(np.outer(t, w) + ph)).sum(axis=1)
    qd = (a * w * np.cos(np.outer(t, w) + ph)).sum(axis=1)
    qdd = -(a * w ** 2 * np.sin(np.outer(t, w) + ph)).sum(axis=1)
    return np.column_stack([q, qd, qdd])


def test_states_from_the_training_data_are_in_support_and_shifted_ones_are_not():
    train = _trajectory()
    scale = np.ones(3)
    rng = np.random.default_rng(1)
    rows = rng.choice(len(train), 3000, replace=False)
    inside = train[rows] + rng.normal(0, 1e-4, (3000, 3))
    ratio = support_ratio(train, inside, scale)
    assert np.mean(ratio > 1) < 0.01
    ref = support_reference(train, scale)
    shifted = train[rows] + np.array([0.0, 0.0, 1.0]) * 20 * ref.threshold
    assert np.mean(ref.ratio(shifted) > 1) > 0.9


def test_the_threshold_is_the_training_sets_own_quantile():
    train = _trajectory(n=4000)
    ref = support_reference(train, np.ones(3), n_blocks=4, stride=1, quantile=0.5)
    # Independent recomputation: brute force, each block against the other three.
    edges = [0, 1000, 2000, 3000, 4000]
    own = []
    for a, b in zip(edges[:-1], edges[1:]):
        rest = np.vstack([train[:a], train[b:]])
        d = np.sqrt(((train[a:b, None, :] - rest[None, :, :]) ** 2).sum(-1)).min(axis=1)
        own.append(d)
    assert_allclose(ref.threshold, np.median(np.concatenate(own)), rtol=1e-12)


def test_slow_fraction_hand_case():
    qd = np.array([[0.1, 1.0], [0.2, 0.1], [0.5, 0.0], [0.0, 0.0]])
    qdd = np.array([[1.0, 0.0], [3.0, 2.5], [0.0, 0.0], [1.9, 2.0]])
    assert_allclose(slow_fraction(qd, qdd), [0.5, 0.25])


# -- the stage ----------------------------------------------------------------------------------
def test_the_paper_report_has_no_diagnostics_and_table_diagnostics_adds_them(tiny_reference,
                                                                             tmp_path):
    from catalyst_cli.stages.diagnose import COLUMNS

    # The paper's report (the default): no diagnose artifact, no section (beyond the paper).
    assert not (tiny_reference.root / "diagnose").exists()
    paper = (tiny_reference.root / "report" / "latest" / "REPORT.md").read_text()
    assert "## Support diagnostics" not in paper
    root = copy_store(tiny_reference.root, tmp_path / "store")
    out = run_cli(["reproduce", TINY, "table.diagnostics=true", "--quiet"], root)
    assert out.returncode == 0, out.stderr
    dirs = [p.name for p in (root / "diagnose").iterdir()
            if p.is_dir() and not p.name.startswith(".")]
    assert len(dirs) == 10  # 5 datasets x 2 cases x 1 seed
    for key in dirs:
        frame = pd.read_parquet(root / "diagnose" / key / "diagnostics.parquet")
        assert list(frame.columns) == list(COLUMNS) and len(frame) == 9  # 3 references x 3 joints
        for col in ("oos_fraction", "oos_fraction_9d", "slow_test", "slow_train"):
            assert frame[col].between(0, 1).all()
        assert (frame.std_rms > 0).all() and np.isfinite(frame.torque_nrmse).all()
    report = (root / "report" / "latest" / "REPORT.md").read_text()
    assert "## Support diagnostics" in report and "Spearman" in report
    assert (root / "report" / "latest" / "diag_error_case1.png").stat().st_size > 0
    # The rest of the report is the paper's, unchanged: the same tables, byte for byte.
    for name in ("table1.csv", "table2.csv", "per_joint.csv", "pairs.csv"):
        assert (root / "report" / "latest" / name).read_bytes() == (
            tiny_reference.root / "report" / "latest" / name).read_bytes(), name


def test_diagnose_writes_figures(tiny_reference, tmp_path):
    root = copy_store(tiny_reference.root, tmp_path / "store")
    out = run_cli(["diagnose", TINY, "trajectory=cubic", "evaluate=case2",
                   "diagnose.figures=true", "--quiet"], root)
    assert out.returncode == 0, out.stderr
    folder = Path(out.stdout.strip().splitlines()[-1].split()[-1])
    for name in ("coverage", "error", "std"):
        assert (folder / f"{name}.png").stat().st_size > 0


@pytest.mark.parametrize("args", [["evaluate=case1"], ["trajectory=nonexistent"]],
                         ids=["missing", "unknown"])
def test_diagnose_without_a_known_trajectory_is_bad_input(tmp_path, args):
    out = run_cli(["diagnose", TINY, *args], tmp_path)
    assert out.returncode == 2, out.stderr
    assert len(error_lines(out.stderr)) == 1 and "trajectory" in out.stderr
    assert "Traceback" not in out.stderr
    assert not any(tmp_path.iterdir())

"""CATALYST+ switch 1: `stage1.gate_ratio`, Stage 1 centres that EM can recover.

The oracle for "recoverable" is scikit-learn's GaussianMixture (not the project's EM engines) on
draws from psi_opt's own q-marginal, matched to psi_opt's centres; the structure is a synthetic
M(q) that is affine on each of 3 x 3 known cells, so the centres the fit should find are one per
cell. The paper's path (gate_ratio null) is checked bit for bit against digests recorded with
the code before the switch existed.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment
from sklearn.mixture import GaussianMixture

from catalyst_cli.core import centres as s1
from catalyst_cli.core.centres._minimise import Problem
from catalyst_cli.core.centres._objective import pack, unpack
from catalyst_cli.core.excitation.targets import mixture_samples

LO, HI = np.array([-1.0, -1.0]), np.array([1.0, 1.0])
EDGES = np.array([-1.0 / 3.0, 1.0 / 3.0])  # the cells' breakpoints, in both coordinates
KAPPA = 0.3
# EM must place every centre within a tenth of a cell's width (2/3) of its own, on average.
TOLERANCE = 0.067


def _piecewise_target(q):
    """A stand-in for vec_u M(q): a different affine map on each of the 3 x 3 cells (jumps at
    the breakpoints), so that local linear models are exact inside a cell and nowhere across."""
    rng = np.random.default_rng(123)
    A, b = rng.normal(size=(9, 2, 3)), 2.0 * rng.normal(size=(9, 3))
    cell = _cell(q)
    return np.einsum("nd,ndm->nm", q, A[cell]) + b[cell]


def _cell(q):
    return 3 * np.searchsorted(EDGES, q[:, 0]) + np.searchsorted(EDGES, q[:, 1])


def _recovery_rmse(fit, seed=0, n=20000):
    """sklearn EM (5 k-means starts) on draws from the fit's q-marginal in the box, Hungarian-
    matched to the fit's centres: sqrt(mean squared distance)."""
    w, mu, cov = fit.weights, fit.means[:, :fit.n_q], fit.covariances[:, :fit.n_q, :fit.n_q]
    X = mixture_samples(w, mu, cov, LO, HI, n, np.random.default_rng(seed))
    gm = GaussianMixture(fit.C, n_init=5, random_state=seed, reg_covar=1e-6).fit(X)
    cost = ((gm.means_[:, None, :] - mu[None]) ** 2).sum(axis=-1)
    rows, cols = linear_sum_assignment(cost)
    return float(np.sqrt(cost[rows, cols].mean()))


@pytest.fixture(scope="module")
def synthetic():
    q = s1.sample_configurations(LO, HI, 256, 0)
    Y = _piecewise_target(q)
    fits = {k: s1.fit_one(q, Y, 9, seed=0, n_init=3, gate_ratio=k) for k in (None, KAPPA)}
    return q, Y, fits


def test_recoverable_fit_puts_one_compact_centre_in_each_cell_and_em_finds_them(synthetic):
    _, _, fits = synthetic
    fit = fits[KAPPA]
    mu = fit.means[:, :2]
    assert sorted(_cell(mu).tolist()) == list(range(9))  # the known structure: one per cell
    np.testing.assert_allclose(fit.weights, 1.0 / 9, rtol=1e-12)
    # Compact: no gate wider than a quarter of its gap to the nearest centre (in q's units; the
    # box is a square, so z-scoring is isotropic and the bound kappa holds in these units too).
    nearest = np.sort(np.linalg.norm(mu[:, None] - mu[None], axis=-1), axis=1)[:, 1]
    widest = np.sqrt(np.linalg.eigvalsh(fit.covariances[:, :2, :2])).max(axis=1)
    assert np.all(widest <= KAPPA * nearest * (1 + 1e-6))
    assert _recovery_rmse(fit) < TOLERANCE


def test_paper_fit_is_not_recoverable_negative_control(synthetic):
    """The same check fails with the switch off: Eq. 7 alone gives the centres the cells but
    weights of 1e-4 beside 0.9, so EM on the marginal cannot find most of them."""
    _, _, fits = synthetic
    assert _recovery_rmse(fits[None]) > 3 * TOLERANCE


def test_the_price_is_reported_and_small_on_the_synthetic_case(synthetic):
    """The constrained fit still resolves the cells: its M error stays within twice the paper's
    (the local models are exact per cell; only the gates' blend across the jumps differs)."""
    _, _, fits = synthetic
    assert fits[KAPPA].rmse < 2 * fits[None].rmse


def test_marginal_recovery_agrees_with_the_sklearn_oracle(synthetic):
    _, _, fits = synthetic
    fit = fits[KAPPA]
    ours = s1.marginal_recovery(fit, LO, HI, seed=0)["align_rmse"]
    assert ours < TOLERANCE and abs(ours - _recovery_rmse(fit)) < 0.02
    geo = s1.gate_geometry(fit)
    assert geo["gate_ratio_max"] <= KAPPA * (1 + 1e-6) and geo["centre_spacing_median"] > 0.3


# Digests of (weights, means, covariances, e, e_em) of two small fits, computed with the code of
# commit b598c69 (before gate_ratio existed), the library versions they were computed with, and
# per OpenBLAS kernel: the kernel changes these bits (and enters Stage 1's key), the SIMD
# dispatch and the thread count did not. Haswell and Sandybridge: a 2-core AMD EPYC, both
# kernels forced with OPENBLAS_CORETYPE.
PAPER_DIGESTS = {"Haswell": {"lm": "420956ed1e579d6d", "lbfgs": "0267fbcfd9bd2f06"},
                 "Sandybridge": {"lm": "ca5aefcb415925c8", "lbfgs": "05968383a608d2d2"}}
RECORDED_LIBS = {"numpy": "2.4", "scipy": "1.17", "scikit-learn": "1.9"}


@pytest.mark.parametrize("method", ["lm", "lbfgs"])
def test_paper_path_is_bit_identical_to_the_code_before_the_switch(method):
    from catalyst_cli.store.code import library_versions
    from catalyst_cli.store.machine import blas_kernels

    libs = library_versions()
    if any(libs[k] != v for k, v in RECORDED_LIBS.items()):
        pytest.skip(f"digests recorded with {RECORDED_LIBS}, running {libs}")
    kernels = set(blas_kernels())
    if len(kernels) != 1 or not kernels <= set(PAPER_DIGESTS):
        pytest.skip(f"digests recorded under the OpenBLAS kernels {sorted(PAPER_DIGESTS)}, "
                    f"running {sorted(kernels)}")
    q = s1.sample_configurations(LO, HI, 64, 0)
    Y = np.stack([np.abs(q[:, 0]) + q[:, 1], np.maximum(q[:, 0] * q[:, 1], 0.0) + 0.5 * q[:, 0]],
                 axis=1)
    fit = s1.fit_one(q, Y, 3, seed=0, n_init=1, max_iter=20, method=method)
    h = hashlib.sha256()
    for a in (fit.weights, fit.means, fit.covariances, np.array([fit.e, fit.e_em])):
        h.update(np.ascontiguousarray(a).tobytes())
    assert h.hexdigest()[:16] == PAPER_DIGESTS[kernels.pop()][method]


def test_projection_with_the_switch_on_caps_widths_by_the_nearest_centre_hand_case():
    """Three centres on a line at 0, 1 and 3 (z units): caps kappa * (1, 1, 2); isotropic gates
    of standard deviation 1 are clipped to 0.3, 0.3 and 0.6; the weights become equal."""
    C, dq = 3, 2
    mu = np.array([[0.0, 0.0], [1.0, 0.0], [3.0, 0.0]])
    theta = pack(np.log([0.7, 0.2, 0.1]), mu, np.tile(np.eye(dq), (C, 1, 1)))
    u = np.zeros((4, dq))
    pb = Problem(u=u, V=np.zeros((4, 1)), C=C, ridge=0.0, feat=u, lo=None, hi=None,
                 std_min=0.01, std_max=100.0, gate_ratio=KAPPA)
    out = pb.project(theta)
    P = unpack(out, C, dq).prec_chol
    std = 1.0 / np.linalg.svd(P, compute_uv=False)
    np.testing.assert_allclose(std, [[0.3, 0.3], [0.3, 0.3], [0.6, 0.6]], rtol=1e-12)
    np.testing.assert_allclose(unpack(out, C, dq).mu, mu)
    assert np.all(out[:C] == out[0]) and pb.feasible(out) and not pb.feasible(theta)
    off = Problem(**{**pb.__dict__, "gate_ratio": None})
    np.testing.assert_array_equal(off.project(theta), theta)  # inside [std_min, std_max]


def test_centres_closer_than_the_minimum_separation_are_pushed_apart_hand_case():
    """Two centres 0.1 apart, d_min 0.3: each moves 0.1 outwards along their line (midpoint
    kept); a third far away stays; inside a box that cuts one off, it is clipped back."""
    from catalyst_cli.core.centres._objective import separate_centres

    mu = np.array([[0.0, 0.0], [0.1, 0.0], [2.0, 2.0]])
    np.testing.assert_allclose(separate_centres(mu, 0.3), [[-0.1, 0.0], [0.2, 0.0], [2.0, 2.0]],
                               atol=1e-12)
    out = separate_centres(mu, 0.3, lo=np.array([0.0, -1.0]), hi=np.array([3.0, 3.0]))
    assert np.all(out[:, 0] >= 0.0) and np.linalg.norm(out[0] - out[1]) >= 0.3 * (1 - 1e-9)


def test_fit_one_refuses_a_bad_gate_ratio():
    q = s1.sample_configurations(LO, HI, 32, 0)
    for bad in (0.0, -0.5, np.inf, np.nan):
        with pytest.raises(ValueError, match="gate_ratio"):
            s1.fit_one(q, _piecewise_target(q), 2, seed=0, gate_ratio=bad)


@pytest.mark.parametrize("value", ["0", "-0.2", "inf", "abc"])
def test_bad_gate_ratio_exits_2_and_writes_nothing(value, tmp_path):
    from reliability_tools import TINY, error_lines, in_process

    code, _, err = in_process(["stage1", TINY, f"stage1.gate_ratio={value}"], tmp_path / "out")
    assert code == 2, err
    assert len(error_lines(err)) == 1 and "stage1.gate_ratio" in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_tiny_pipeline_stage1_and_stage2_with_the_switch_on(tmp_path):
    """Stage 1 with gate_ratio records what judges it; the CATALYST OPCET runs on its centres;
    with the switch off the key's config has no gate_ratio (the paper's keys as before)."""
    from reliability_tools import TINY, in_process

    root = tmp_path / "out"
    args = [TINY, "trajectory=catalyst", f"stage1.gate_ratio={KAPPA}"]
    code, out, err = in_process(["stage2", *args], root)
    assert code == 0, err
    s2 = json.loads((Path(out.strip().splitlines()[-1].split()[-1]) / "meta.json").read_text())
    s1_dir = root / "stage1" / s2["inputs"]["stage1"]  # the Stage 1 the OPCET read
    meta = json.loads((s1_dir / "meta.json").read_text())
    summary = meta["summary"]
    assert meta["config"]["stage1"]["gate_ratio"] == KAPPA
    assert 0 <= summary["marginal_recovery_rmse"] < 3.0 and summary["gate_ratio"] == KAPPA
    psi = np.load(s1_dir / "psi.npz")
    np.testing.assert_allclose(psi["weights"], 1.0 / summary["c_star"], rtol=1e-12)
    assert s2["summary"]["align_rmse"] is not None
    code, out, _ = in_process(["config", "stage1", TINY], root)
    assert code == 0 and "gate_ratio" not in out

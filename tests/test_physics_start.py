"""train.init=stage1: the physics-informed EM start, against hand cases and
scikit-learn's own first iterate from the same start."""

import re

import numpy as np
import pytest
from sklearn.mixture import GaussianMixture

from catalyst_cli.core.mixture import fit_gaussian_mixture, stage1_start


def _two_clusters(rng, n=400):
    """Rows [q1, q2, v]: q2 in two well-separated clusters at -1 and +1, q1 and v noise."""
    side = np.repeat([0, 1], n // 2)
    q2 = np.where(side == 0, -1.0, 1.0) + 0.1 * rng.standard_normal(n)
    q1 = rng.uniform(-1, 1, n)
    v = 3.0 * side + 0.2 * rng.standard_normal(n)
    return np.column_stack([q1, q2, v]), side


def test_labels_follow_the_gates_and_means_sit_at_the_centres():
    Z, side = _two_clusters(np.random.default_rng(0))
    centres = np.array([[-0.9], [1.1]])  # Stage 1's centres on the one dependent joint (q2)
    labels, means = stage1_start(Z, [1], np.array([0.5, 0.5]), centres,
                                 np.full((2, 1, 1), 0.3 ** 2), min_count=5)
    np.testing.assert_array_equal(labels, side)  # nearest centre on q2, by hand
    np.testing.assert_array_equal(means[:, 1], centres[:, 0])  # the q-block is the centre itself
    for k in (0, 1):  # the other blocks: the data near the centre
        np.testing.assert_allclose(means[k, [0, 2]], Z[side == k][:, [0, 2]].mean(axis=0))


def test_a_centre_its_gate_leaves_empty_takes_its_nearest_rows():
    Z, _ = _two_clusters(np.random.default_rng(1))
    centres = np.array([[-1.0], [1.0], [3.0]])  # the third centre is never visited
    weights = np.array([0.45, 0.45, 0.1])
    labels, means = stage1_start(Z, [1], weights, centres, np.full((3, 1, 1), 0.1 ** 2),
                                 min_count=7)
    third = np.flatnonzero(labels == 2)
    assert third.size == 7
    # they are the 7 rows with the largest q2, by hand
    np.testing.assert_array_equal(np.sort(third), np.sort(np.argsort(-Z[:, 1])[:7]))
    assert means[2, 1] == 3.0


def _m_step_by_hand(Z, labels, C, reg):
    weights, means, covs = [], [], []
    for k in range(C):
        rows = Z[labels == k]
        nk = rows.shape[0] + 10 * np.finfo(float).eps
        mu = rows.sum(axis=0) / nk
        d = rows - mu
        covs.append(d.T @ d / nk + reg * np.eye(Z.shape[1]))
        weights.append(nk / Z.shape[0])
        means.append(mu)
    return np.array(weights), np.array(means), np.array(covs)


@pytest.mark.filterwarnings("ignore::sklearn.exceptions.ConvergenceWarning")
@pytest.mark.parametrize("engine", ["sklearn", "fast", "onepass"])
def test_em_starts_at_the_stated_start_and_takes_sklearns_first_step(engine):
    rng = np.random.default_rng(2)
    Z, _ = _two_clusters(rng, 600)
    labels = (Z[:, 1] > 0).astype(int) + 2 * (Z[:, 0] > 0.5)  # 4 groups, not k-means'
    means_init = _m_step_by_hand(Z, labels, 4, 1e-6)[1] + 0.05  # stated means, moved off
    start = fit_gaussian_mixture(Z, 4, max_iter=0, labels_init=labels, means_init=means_init,
                                 engine=engine) if engine != "sklearn" else None
    if start is not None:  # max_iter 0: the start itself
        np.testing.assert_array_equal(start.means, means_init)
        w, _, cov = _m_step_by_hand(Z, labels, 4, 1e-6)
        np.testing.assert_allclose(start.weights, w, rtol=1e-12)
        np.testing.assert_allclose(start.covariances, cov, rtol=1e-9, atol=1e-12)
    ours = fit_gaussian_mixture(Z, 4, max_iter=1, labels_init=labels, means_init=means_init,
                                engine=engine)
    # the oracle: scikit-learn given the same start as weights/means/precisions_init
    w, _, cov = _m_step_by_hand(Z, labels, 4, 1e-6)
    gm = GaussianMixture(4, max_iter=1, weights_init=w, means_init=means_init,
                         precisions_init=np.linalg.inv(cov), init_params="random_from_data",
                         random_state=0).fit(Z)
    np.testing.assert_allclose(ours.means, gm.means_, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(ours.weights, gm.weights_, rtol=1e-8)
    np.testing.assert_allclose(ours.covariances, gm.covariances_, rtol=1e-7, atol=1e-10)


def test_labels_init_is_checked():
    Z, side = _two_clusters(np.random.default_rng(3))
    with pytest.raises(ValueError, match="without a sample"):
        fit_gaussian_mixture(Z, 3, labels_init=side)
    with pytest.raises(ValueError, match="n_init must be 1"):
        fit_gaussian_mixture(Z, 2, labels_init=side, n_init=2)
    with pytest.raises(ValueError, match="integer labels"):
        fit_gaussian_mixture(Z, 2, labels_init=side[:-1])


def test_train_init_stage1_on_the_tiny_chain(tmp_path):
    """The train stage starts EM from the Stage 1 artifact's centres; the key of the paper's
    start is unchanged by the option's existence (init=kmeans drops out of the key)."""
    import json
    from pathlib import Path

    from reliability_tools import CHEAP, in_process

    root = tmp_path / "out"
    code, out, err = in_process(["train", *CHEAP, "train.init=stage1", "train.max_iter=1"], root)
    assert code == 0, err
    folder = Path(out.strip().splitlines()[-1].split()[-1])
    meta = json.loads((folder / "meta.json").read_text())
    assert meta["config"]["train"]["init"] == "stage1" and "stage1" in meta["inputs"]
    code, out, _ = in_process(["config", "train", *CHEAP], root)
    assert not re.search(r"^\s+init:", out, re.M)  # the paper's start: the key as before
    # coarse_stride is in the key unless it is 1, the k-means start on every row
    assert re.search(r"^\s+coarse_stride: 8$", out, re.M)
    code, out, _ = in_process(["config", "train", *CHEAP, "train.coarse_stride=1"], root)
    assert code == 0 and "coarse" not in out


@pytest.mark.parametrize("extra,fragment", [
    (["train.init=random"], "train.init"),
    (["train.init=stage1", "train.n_fits=3"], "train.n_fits"),
    (["train.init=stage1", "train.n_init=2"], "train.n_init"),
    (["train.init=stage1", "train.select=validation"], "train.select"),
    (["train.coarse_stride=0"], "train.coarse_stride"),
    (["train.coarse_rows_per_parameter=0"], "train.coarse_rows_per_parameter"),
])
def test_bad_init_exits_2_and_writes_nothing(extra, fragment, tmp_path):
    from reliability_tools import TINY, error_lines, in_process

    code, _, err = in_process(["train", TINY, "trajectory=cubic", *extra], tmp_path / "out")
    assert code == 2, err
    assert len(error_lines(err)) == 1 and fragment in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_coarse_start_only_where_the_subsample_determines_the_mixture():
    """Hand cases of the rule: 12 columns and C = 39 have 39 * (12 + 78) + 38 = 3,548
    free parameters, so at 5 rows per parameter every 8th row must give at least 17,740 rows
    (n rows keep ceil(n / 8) of them)."""
    from types import SimpleNamespace

    from catalyst_cli.models.pplm import coarse_stride

    p = SimpleNamespace(init="kmeans", coarse_stride=8, coarse_rows_per_parameter=5)
    assert coarse_stride(p, 180_001, 12, 39) == 8           # the paper's size: 22,501 rows
    assert coarse_stride(p, 8 * 17_739 + 1, 12, 39) == 8    # 17,740 rows
    assert coarse_stride(p, 8 * 17_739, 12, 39) == 1        # 17,739: the k-means start
    assert coarse_stride(p, 4_001, 12, 4) == 1              # the tiny experiment
    assert coarse_stride(SimpleNamespace(**{**vars(p), "init": "stage1"}), 180_001, 12, 39) == 1


def test_train_stage_records_the_coarse_start(tmp_path):
    """At tiny sizes the rule keeps the k-means start; a lower rows-per-parameter bound turns the
    coarse start on, and the summary says which start ran."""
    import json
    from pathlib import Path

    from reliability_tools import CHEAP, in_process

    def summary(*extra):
        code, out, err = in_process(["train", *CHEAP, *extra], tmp_path / "out")
        assert code == 0, err
        folder = Path(out.strip().splitlines()[-1].split()[-1])
        return json.loads((folder / "meta.json").read_text())["summary"]

    tiny = summary()
    assert tiny["coarse_stride"] == 1 and tiny["n_iter_start"] == 0
    coarse = summary("train.coarse_stride=2", "train.coarse_rows_per_parameter=0.5")
    assert coarse["coarse_stride"] == 2 and coarse["n_iter_start"] > 0

"""Paired statistics (core.stats) against hand-computed cases and scipy.stats; the EM-fit and
validation switches' bad input; the validation references' own seed space."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats as st

from reliability_tools import CHEAP, TINY, error_lines, in_process

from catalyst_cli import PPLM
from catalyst_cli.core.metrics import nrmse
from catalyst_cli.core.stats import (NOT_SEPARATED, bootstrap_paired, t_interval,
                                     variance_components, verdict)
from catalyst_cli.core.trajectories import references

T_975_2 = 4.302652729749464  # Student t 97.5 % quantile, 2 degrees of freedom (printed tables: 4.303)
T_975_4 = 2.7764451051977987  # 4 degrees of freedom (tables: 2.776)


def test_t_interval_hand_case():
    # differences 1, 2, 3: mean 2, sample sd 1, half-width t(0.975, 2) * 1 / sqrt(3)
    mean, lo, hi = t_interval([1.0, 2.0, 3.0])
    half = T_975_2 / np.sqrt(3)
    assert mean == 2.0
    assert lo == pytest.approx(2.0 - half, rel=1e-12) and hi == pytest.approx(2.0 + half, rel=1e-12)
    assert half == pytest.approx(2.4841, abs=1e-4)


def test_paired_interval_equals_scipys_paired_t_test():
    rng = np.random.default_rng(3)
    a = rng.normal(1.0, 0.3, 5)
    b = a + rng.normal(-0.2, 0.05, 5)  # b shares a's seed effects
    mean, lo, hi = t_interval(a - b)
    ci = st.ttest_rel(a, b).confidence_interval(0.95)
    assert lo == pytest.approx(ci.low, rel=1e-10) and hi == pytest.approx(ci.high, rel=1e-10)
    sd = np.std(a - b, ddof=1)
    assert hi - mean == pytest.approx(T_975_4 * sd / np.sqrt(5), rel=1e-10)
    # unpaired, the same numbers do not separate: the seed effects are as large as the gap
    welch = st.ttest_ind(a, b).confidence_interval(0.95)
    assert lo > 0 and welch.low < 0 < welch.high


def test_t_interval_one_seed_and_nan():
    assert np.isnan(t_interval([0.4])[1:]).all() and t_interval([0.4])[0] == 0.4
    assert np.isnan(t_interval([0.1, np.nan, 0.3])[1])
    with pytest.raises(ValueError):
        t_interval([])


def test_bootstrap_hand_cases():
    rng = np.random.default_rng(0)
    # two seeds, one reference, differences 0 and 1: replicate means are 0, 0.5, 1 with
    # probabilities 1/4, 1/2, 1/4, so the 2.5 % and 97.5 % quantiles are 0 and 1.
    assert bootstrap_paired(np.array([[0.0], [1.0]]), rng, n_boot=4000) == (0.0, 1.0)
    # equal differences everywhere: the interval collapses onto them
    lo, hi = bootstrap_paired(np.full((3, 4), 0.25), rng, n_boot=500)
    assert lo == pytest.approx(0.25) and hi == pytest.approx(0.25)
    # identical seeds, references 0 and 1: each seed mean is 0, 0.5, 1 (1/4, 1/2, 1/4); the mean
    # of two such is 0 with probability 1/16 > 2.5 %, and 1 likewise, so [0, 1] again.
    assert bootstrap_paired(np.array([[0.0, 1.0], [0.0, 1.0]]), rng, n_boot=4000) == (0.0, 1.0)


def test_bootstrap_matches_scipy_on_one_level():
    # one reference per seed: the two-stage bootstrap is the ordinary percentile bootstrap
    d = np.random.default_rng(8).normal(0.3, 1.0, 12)
    lo, hi = bootstrap_paired(d[:, None], np.random.default_rng(1), n_boot=20000)
    ref = st.bootstrap((d,), np.mean, n_resamples=20000, method="percentile",
                       random_state=np.random.default_rng(2)).confidence_interval
    width = ref.high - ref.low
    assert lo == pytest.approx(ref.low, abs=0.05 * width)
    assert hi == pytest.approx(ref.high, abs=0.05 * width)


def test_bootstrap_is_seeded_and_refuses_a_global_state():
    d = np.random.default_rng(4).normal(size=(4, 3))
    one = bootstrap_paired(d, np.random.default_rng(7))
    assert one == bootstrap_paired(d, np.random.default_rng(7))
    assert one != bootstrap_paired(d, np.random.default_rng(8))
    with pytest.raises(ValueError, match="Generator"):
        bootstrap_paired(d, 7)
    assert np.isnan(bootstrap_paired(d[:1], np.random.default_rng(0))).all()


def test_verdict_words():
    assert verdict(-0.3, -0.1) == "CATALYST lower"
    assert verdict(0.1, 0.3) == "CATALYST higher"
    assert verdict(-0.1, 0.3) == NOT_SEPARATED == "not separated at 95%"
    assert verdict(np.nan, np.nan) == NOT_SEPARATED
    assert verdict(0.0, 0.2) == NOT_SEPARATED  # touching 0 is not separated


def test_variance_components_hand_case():
    # seeds (1, 3) and (5, 7): within-seed variances 2 and 2; seed means 2 and 6, variance 8;
    # between = 8 - within / n_fits = 8 - 1 = 7
    vc = variance_components(np.array([[1.0, 3.0], [5.0, 7.0]]))
    assert vc["within_seed"] == pytest.approx(2.0) and vc["between_seeds"] == pytest.approx(7.0)
    one = variance_components(np.array([[1.0], [3.0], [5.0]]))
    assert np.isnan(one["within_seed"]) and one["between_seeds"] == pytest.approx(4.0)
    # fit noise larger than the seed means' spread: between clips at 0
    assert variance_components(np.array([[0.0, 4.0], [4.0, 0.0]]))["between_seeds"] == 0.0


def _case(**extra):
    base = {"name": "case1", "t_fin": 2.0, "dt": 0.01, "family": "cubic", "n_references": 2,
            "amplitude": 0.5, "n_waypoints": 4, "tag": 201, "validation_tag": 251}
    return {**base, **extra}


LIMITS = {"q_min": np.full(3, -2.0), "q_max": np.full(3, 2.0), "qd_max": np.full(3, 3.0),
          "qdd_max": np.full(3, 20.0)}


def test_validation_references_come_from_their_own_seed_space():
    test = references(_case(), LIMITS, 0)
    val = references(_case(split="validation"), LIMITS, 0)
    assert [r[0] for r in test] == ["case1_ref1", "case1_ref2"]
    assert [r[0] for r in val] == ["case1_val1", "case1_val2"]
    for a, b in zip(test, val):
        assert not np.allclose(a[2], b[2])
    # the validation split draws exactly what the test split draws under the validation tag
    same = references(_case(tag=251, validation_tag=None), LIMITS, 0)
    np.testing.assert_array_equal(same[0][2], val[0][2])
    with pytest.raises(ValueError, match="validation_tag"):
        references(_case(split="validation", validation_tag=201), LIMITS, 0)
    with pytest.raises(ValueError, match="split"):
        references(_case(split="train"), LIMITS, 0)


@pytest.mark.parametrize("argv,fragment", [
    (["train", TINY, "trajectory=cubic", "train.n_fits=0"], "train.n_fits"),
    (["train", TINY, "trajectory=cubic", "train.select=median"], "train.select"),
    (["train", TINY, "trajectory=cubic", "train.select=validation", "train.holdout_s=4.0"],
     "train.holdout_s"),
    (["table", TINY, "train.select=validation", "train.holdout_s=9.0"], "train.holdout_s"),
    (["evaluate", TINY, "trajectory=cubic", "evaluate.split=train"], "evaluate.split"),
], ids=["n_fits-0", "unknown-select", "block-longer-than-data", "block-via-table",
        "unknown-split"])
def test_bad_input_exits_2_and_writes_nothing(argv, fragment, tmp_path):
    code, out, err = in_process(argv, tmp_path / "out")
    assert code == 2, err
    assert error_lines(err) == err.strip().splitlines() and len(error_lines(err)) == 1, err
    assert fragment in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_select_on_the_held_out_block(tmp_path):
    root = tmp_path / "out"
    code, out, err = in_process(["train", *CHEAP, "train.select=validation", "train.n_init=3",
                                 "train.holdout_s=0.5"], root)
    assert code == 0, err
    folder = Path(out.strip().splitlines()[-1].split()[-1])
    meta = json.loads((folder / "meta.json").read_text())
    s = meta["summary"]
    assert s["select"] == "validation" and len(s["holdout_nrmse"]) == 3
    assert s["chosen_restart"] == int(np.argmin(s["holdout_nrmse"]))
    # recomputed from the stored files: the saved model's error on the centred 0.5 s block
    data = pd.read_parquet(root / "collect" / meta["inputs"]["collect"] / "dataset.parquet")
    dof = sum(c.startswith("tau") and not c.startswith("tau_") for c in data.columns)
    n_block = 500
    begin = (len(data) - n_block) // 2
    block = data.iloc[begin:begin + n_block]
    X = block[[f"{k}{j}" for k in ("q", "qd", "qdd") for j in range(1, dof + 1)]].to_numpy()
    tau = block[[f"tau{j}" for j in range(1, dof + 1)]].to_numpy()
    err_block = float(np.mean(nrmse(tau, PPLM.load(folder / "model.npz").predict(X))))
    assert err_block == pytest.approx(min(s["holdout_nrmse"]), rel=1e-9)

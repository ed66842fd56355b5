"""Stage 1's coarse-grid search: on a case where the full sweep over every C is cheap,
the full sweep is the oracle for C*, and every fit the search makes is the sweep's fit at that C."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from reliability_tools import in_process

from catalyst_cli.core import centres as s1

C_MIN, C_MAX = 1, 12


@pytest.fixture(scope="module")
def noisy_sine():
    """M(q) = sin 2q + 1.5 plus noise: once the mixture reaches the noise floor, a component more
    no longer pays its AIC penalty, so AIC has an interior minimum (C = 4 here) and bumps
    after it (a second local minimum at C = 9, 11)."""
    q = s1.sample_configurations([-np.pi], [np.pi], 256, 0)
    Y = np.sin(2 * q) + 1.5 + 0.02 * np.random.default_rng(0).normal(size=q.shape)
    full = s1.sweep(q, Y, C_MIN, C_MAX, seed=0, n_jobs=1, max_iter=100)
    return q, Y, {f.C: f for f in full}


def assert_same_fit(a, b):
    for field in ("weights", "means", "covariances"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
    assert (a.e, a.aic_regression, a.aic_joint, a.n_iter) == (b.e, b.aic_regression,
                                                              b.aic_joint, b.n_iter)


@pytest.mark.parametrize("grid, refine", [([1, 4, 8, 12], 4), ([1, 3, 6, 9, 12], 3),
                                          ([1, 5, 9, 12], 3)])
def test_refined_search_finds_the_full_sweeps_c_star_with_fewer_fits(noisy_sine, grid, refine):
    q, Y, full = noisy_sine
    c_star, _ = s1.select_c_star(list(full.values()))
    assert 1 < c_star < C_MAX  # the case has an interior minimum, or the test proves nothing
    fits = s1.search(q, Y, C_MIN, C_MAX, seed=0, c_grid=grid, refine=refine, n_jobs=1,
                     max_iter=100)
    assert s1.select_c_star(fits) == (c_star, False)
    assert len(fits) < len(full)
    assert set(grid) <= {f.C for f in fits}
    for f in fits:  # each C keeps its full-sweep seed
        assert_same_fit(f, full[f.C])


def test_without_refinement_the_grid_alone_can_miss_c_star(noisy_sine):
    # What the search gives up: AIC is known on the grid only.
    q, Y, full = noisy_sine
    grid = [1, 6, 12]
    fits = s1.search(q, Y, C_MIN, C_MAX, seed=0, c_grid=grid, refine=0, n_jobs=1, max_iter=100)
    assert [f.C for f in fits] == grid
    best_on_grid = min(grid, key=lambda C: full[C].aic_regression)
    assert s1.select_c_star(fits)[0] == best_on_grid != s1.select_c_star(list(full.values()))[0]


def test_a_subset_sweep_and_n_jobs_give_the_full_sweeps_fits(noisy_sine):
    q, Y, full = noisy_sine
    for f in s1.sweep(q, Y, C_MIN, C_MAX, seed=0, n_jobs=2, cs=[9, 3], max_iter=100):
        assert_same_fit(f, full[f.C])


@pytest.mark.parametrize("kwargs, said", [
    (dict(c_grid=[0, 4], refine=1), r"c_grid \(\[0, 4\]\) must be a non-empty list of ints"),
    (dict(c_grid=[], refine=1), "c_grid"),
    (dict(c_grid=[2.5], refine=1), "c_grid"),
    (dict(c_grid=[2, 4], refine=-1), r"refine \(-1\) must be a non-negative int"),
])
def test_bad_grids_are_refused(kwargs, said):
    q = s1.sample_configurations([-1.0], [1.0], 32, 0)
    with pytest.raises(ValueError, match=said):
        s1.search(q, q ** 2, 1, 6, seed=0, **kwargs)


# --- the stage, on the paper arm's CAD model ----------------------------------------------------

TINY = ("experiment=tiny", "stage1.c_min=2", "stage1.c_max=6")


def stage1_artifact(root):
    (folder,) = [p for p in (root / "stage1").iterdir() if len(p.name) == 16]
    return folder, json.loads((folder / "meta.json").read_text())


def test_stage_search_matches_the_full_sweep_and_leaves_default_keys_alone(tmp_path):
    code, _, err = in_process(["stage1", *TINY], tmp_path / "full")
    assert code == 0, err
    full_dir, full = stage1_artifact(tmp_path / "full")
    # Off by default: the section carries neither key, so the config keys are as before.
    assert not {"c_grid", "refine"} & set(full["config"]["stage1"])
    assert full["summary"]["c_fitted"] == [2, 3, 4, 5, 6]

    code, _, err = in_process(["stage1", *TINY, "stage1.c_grid=[2,6]", "stage1.refine=4"],
                              tmp_path / "grid")
    assert code == 0, err
    grid_dir, grid = stage1_artifact(tmp_path / "grid")
    assert grid["config"]["stage1"]["c_grid"] == [2, 6]
    assert grid["summary"]["c_star"] == full["summary"]["c_star"]
    aic_full = pd.read_parquet(full_dir / "aic.parquet").set_index("C")
    aic_grid = pd.read_parquet(grid_dir / "aic.parquet").set_index("C")
    assert grid["summary"]["c_fitted"] == aic_grid.index.tolist()
    pd.testing.assert_series_equal(aic_grid["aic"], aic_full["aic"].loc[aic_grid.index])
    psi_full, psi_grid = np.load(full_dir / "psi.npz"), np.load(grid_dir / "psi.npz")
    for name in ("weights", "means", "covariances"):
        np.testing.assert_array_equal(psi_grid[name], psi_full[name])


@pytest.mark.parametrize("override, said", [
    ("stage1.c_grid=[1,4]", "error: invalid config stage1.c_grid=[1, 4]: must be a non-empty list of C within "
                            "[stage1.c_min, stage1.c_max] = [2, 6]"),
    ("stage1.refine=2", "error: invalid config stage1.refine=2: needs stage1.c_grid"),
])
def test_stage_refuses_a_grid_outside_the_range(tmp_path, override, said):
    code, _, err = in_process(["stage1", *TINY, override], tmp_path)
    assert code == 2
    assert err.strip().splitlines()[-1].startswith(said), err
    assert not (tmp_path / "stage1").exists() or not any((tmp_path / "stage1").iterdir())


def test_a_pinned_c_the_grid_skips_is_fitted_too(tmp_path):
    code, _, err = in_process(["stage1", *TINY, "stage1.c_grid=[2,4]", "stage1.c_star=5"],
                              tmp_path)
    assert code == 0, err
    _, meta = stage1_artifact(tmp_path)
    assert meta["summary"]["c_star"] == 5 and meta["summary"]["c_fitted"] == [2, 4, 5]

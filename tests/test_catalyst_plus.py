"""CATALYST+: trajectory=catalyst_plus, the ablation arms, and the ablation table.

The config tests compose the real Hydra tree and plan the real graph; the pipeline test runs the
extended report at tiny sizes on two seeds with the arms; the interval test checks the ablation's
figures against scipy's t interval on differences computed here by hand.
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from reliability_tools import TINY, in_process

from catalyst_cli.config import compose
from catalyst_cli.progress import Reporter
from catalyst_cli.report.ablation import ablation_markdown, ablation_pairs
from catalyst_cli.report.models_table import models_pairs, models_summary, split_rows
from catalyst_cli.pipeline.base import Job
from catalyst_cli.reproduce import plan
from catalyst_cli.store import Store
from catalyst_cli.sweep import planning_runner

ARMS = ["catalyst", "catalyst_s1", "catalyst_s2", "catalyst_s3", "catalyst_plus", "cubic"]
PLUS_TRAIN = {"init": "stage1", "n_init": 1, "n_fits": 1, "select": "loglik"}


# --- config: the switches reach their own dataset's jobs only ---------------------------------

def test_catalyst_plus_selects_its_own_train_and_stage1_and_a_user_override_wins():
    plus = compose(("trajectory=catalyst_plus",))
    paper = compose(("trajectory=catalyst",))
    assert {k: plus.train[k] for k in PLUS_TRAIN} == PLUS_TRAIN
    assert paper.train.init == "kmeans" and paper.train.n_fits == 3
    # the trajectory is CATALYST's but for its name and switch 2 (no high harmonics)
    diff = {k for k in paper.trajectory if plus.trajectory[k] != paper.trajectory[k]}
    assert diff == {"name", "harmonics_extra"}
    assert list(plus.trajectory.harmonics_extra) == []
    assert compose(("trajectory=catalyst_plus", "train.init_min_count=60")).train.init_min_count == 60
    # tiny sizes apply to it as to catalyst (the sizes group follows the trajectory's name)
    tiny = compose((TINY, "trajectory=catalyst_plus"))
    assert tiny.trajectory.n_sinu == compose((TINY, "trajectory=catalyst")).trajectory.n_sinu


@pytest.mark.parametrize("arm, section, changed", [
    ("catalyst_s1", "stage1", {"gate_ratio"}),
    ("catalyst_s2", "trajectory", {"harmonics_extra"}),
    ("catalyst_s3", "train", {"init", "n_fits"}),  # n_init 1 and select loglik are the defaults
])
def test_each_arm_changes_only_its_switch(arm, section, changed):
    a, c = compose((f"trajectory={arm}",)), compose(("trajectory=catalyst",))
    for name in ("stage1", "trajectory", "train", "collect", "evaluate"):
        moved = {k for k in c[name] if a[name][k] != c[name][k]}
        assert moved == ((changed or set()) if name == section else set()), name


def _keys(stage, overrides):
    runner = planning_runner(Store(), Reporter(quiet=True))
    waves = plan(runner, Job(stage, tuple(overrides)))
    return runner, waves


@pytest.mark.parametrize("stage, base", [
    ("models", ("report=extended", "models.plants=[default]", "models.models=[pplm]",
                "models.fixed=[]", "models.beyond_paper=[]")),
    ("table", ("table.figures=false",)),  # the paper's table: one fit per cell at tiny sizes
])
def test_adding_catalyst_plus_leaves_every_other_datasets_keys_unchanged(stage, base, tmp_path,
                                                                         monkeypatch):
    monkeypatch.setenv("CATALYST_OUTPUTS", str(tmp_path))
    base = (TINY, "seeds=[0]", *base)
    _, without = _keys(stage, (*base, f"{stage}.datasets=[catalyst,cubic]"))
    runner, with_plus = _keys(stage, (*base, f"{stage}.datasets=[catalyst,catalyst_plus,cubic]"))
    for s in ("stage1", "stage2", "collect", "train", "evaluate", "diagnose"):
        assert set(without[s]) <= set(with_plus[s]), s
    new_train = [j for k, j in with_plus["train"].items() if k not in without["train"]]
    assert new_train, "catalyst_plus must have train jobs of its own"
    for job in new_train:  # its train settings reach its own jobs ...
        assert runner.cfg(job).trajectory.name == "catalyst_plus"
        assert {k: runner.cfg(job).train[k] for k in PLUS_TRAIN} == PLUS_TRAIN
    for job in without["train"].values():  # ... and no other dataset's
        assert runner.cfg(job).train.init == "kmeans"
    # one fit for catalyst_plus (its own train group), one for the tiny experiment's others too
    evals = [j for k, j in with_plus["evaluate"].items() if k not in without["evaluate"]]
    assert len(evals) == 2  # two cases x one seed x one fit


# --- the ablation's intervals against an independent computation ------------------------------

def _synthetic_metrics(seed=0, n_seeds=4, n_refs=3):
    """Metric rows of every arm, case, seed, reference and joint 0..3; 3 fits except catalyst_plus
    and catalyst_s3 (1 fit), as in the real runs."""
    rng = np.random.default_rng(seed)
    rows = []
    for d_i, d in enumerate(ARMS):
        for case in ("case1", "case2"):
            for s in range(n_seeds):
                for f in range(1 if d in ("catalyst_plus", "catalyst_s3") else 3):
                    for r in range(n_refs):
                        for j in range(4):
                            rows.append({"dataset": d, "case": case, "seed": s, "fit": f,
                                         "reference": r, "joint": j, "model": "pplm",
                                         "plant": "default",
                                         "torque_nrmse": 0.5 - 0.05 * d_i + rng.normal(0, .1),
                                         "tracking_nrmse": rng.uniform(0.01, 0.1),
                                         "c_fb_pct": 40 - 3 * d_i + rng.normal(0, 5),
                                         "torque_rmse_nm": rng.uniform(0.1, 1),
                                         "fb_rms_nm": rng.uniform(0.1, 1)})
    return pd.DataFrame(rows)


def _by_hand(m, dataset, case, metric, targeted):
    """Per-seed value of one cell: fits averaged, then references (targeted: joints first)."""
    g = m[(m.dataset == dataset) & (m.case == case)]
    cols = ["torque_nrmse", "c_fb_pct", "torque_rmse_nm"]
    g = g.groupby(["seed", "reference", "joint"])[cols].mean().reset_index()
    if metric == "torque_error_targeted":
        g = g[g.joint.isin(targeted)].groupby(["seed", "reference"])["torque_nrmse"].mean()
        return g.groupby(level="seed").mean()
    col = {"torque_error": "torque_nrmse", "fb_torque_pct": "c_fb_pct"}.get(metric, metric)
    return g[g.joint == 0].groupby("seed")[col].mean()


def test_ablation_intervals_match_scipy_t_interval_on_paired_differences():
    m = _synthetic_metrics()
    rng = np.random.default_rng(0)
    pairs = split_rows(pd.concat([models_pairs(m, [2, 3], rng, baseline="catalyst", n_boot=200),
                                  ablation_pairs(m, [2, 3], rng, n_boot=200)],
                                 ignore_index=True))
    checked = 0
    for arm in ARMS[:5]:
        for other in ("catalyst", "cubic"):
            for case in ("case1", "case2"):
                for metric in ("torque_error", "torque_error_targeted", "fb_torque_pct",
                               "torque_rmse_nm"):
                    if arm == other or (arm == "catalyst" and metric != "torque_rmse_nm"):
                        continue  # CATALYST's own nRMSE rows are the models table's
                    row = pairs[(pairs.baseline == arm) & (pairs.dataset == other)
                                & (pairs.case == case) & (pairs.metric == metric)
                                & (pairs.model == "pplm")]
                    assert len(row) == 1, (arm, other, case, metric)
                    diff = (_by_hand(m, arm, case, metric, [2, 3])
                            - _by_hand(m, other, case, metric, [2, 3])).to_numpy()
                    lo, hi = stats.t.interval(0.95, len(diff) - 1, loc=diff.mean(),
                                              scale=stats.sem(diff))
                    r = row.iloc[0]
                    assert r.n_seeds == len(diff) == 4
                    np.testing.assert_allclose([r.mean_diff, r.ci_low, r.ci_high],
                                               [diff.mean(), lo, hi], rtol=1e-10, atol=1e-12)
                    checked += 1
    assert checked == 4 * 2 * 2 * 4 + 2  # and CATALYST - Cubic in N·m, per case
    # the Markdown shows each arm once per case, CATALYST - Cubic among them, with n stated
    md = ablation_markdown(pairs, models_summary(m, [2, 3]))
    assert "n = 4 seeds" in md
    assert sum(line.startswith("| CATALYST+") for line in md.splitlines()) == 2
    # Cubic's row: Cubic minus CATALYST, the negated CATALYST - Cubic row of pairs.csv
    cubic = [line for line in md.splitlines() if line.startswith("| Cubic | Case 1")]
    assert len(cubic) == 1
    r = pairs[(pairs.baseline == "catalyst") & (pairs.dataset == "cubic") & (pairs.case == "case1")
              & (pairs.metric == "torque_error") & (pairs.model == "pplm")].iloc[0]
    assert f"{r.mean_diff:+.3f} [{r.ci_low:+.3f}, {r.ci_high:+.3f}]" in md
    assert f"{-r.mean_diff:+.3f} [{-r.ci_high:+.3f}, {-r.ci_low:+.3f}]" in cubic[0]


def test_catalyst_plus_is_paired_against_every_other_row_of_its_plant():
    m = _synthetic_metrics(n_seeds=3)
    ls = m[m.dataset.isin(["catalyst_plus", "cubic"])].assign(model="ls", fit=0)
    ls = ls.drop_duplicates(["dataset", "case", "seed", "reference", "joint"])
    cad = m[(m.dataset == "cubic")].drop_duplicates(["case", "seed", "reference", "joint"])
    cad = cad.assign(model="cad", dataset="-", fit=0)
    pairs = models_pairs(pd.concat([m, ls, cad], ignore_index=True), [2, 3],
                         np.random.default_rng(0), baseline="catalyst", n_boot=200)
    plus = pairs[(pairs.baseline == "catalyst_plus") & (pairs.metric == "torque_error")
                 & (pairs.case == "case1")]
    got = set(zip(plus.model, plus.dataset))
    others = [d for d in ARMS if d != "catalyst_plus"]
    # each catalyst_plus row (PPLM, LS) minus every other row; its rows against LS and CAD only
    # are the models table's prior rows (baseline = dataset = catalyst_plus), written once
    want = ({("pplm", d) for d in others} | {("pplm-ls", "cubic")}
            | {("ls", "cubic")} | {("ls-pplm", d) for d in others}
            | {("pplm-ls", "catalyst_plus"), ("pplm-cad", "catalyst_plus"),
               ("ls-cad", "catalyst_plus")})
    assert got == want


# --- the tiny pipeline: every arm built, the table and pairs.csv written -----------------------

TINY_ABLATION = (TINY, "report=extended", "seeds=[0,1]", f"models.datasets=[{','.join(ARMS)}]",
                 "models.beyond_paper=[catalyst_plus,catalyst_s1,catalyst_s2,catalyst_s3]",
                 "models.plants=[default]", "models.models=[pplm]", "models.fixed=[]",
                 "models.cases=[case1]", "stage1.c_max=3",
                 "table.datasets=[catalyst,cubic]")  # the support diagnostics: these two only


@pytest.fixture(scope="module")
def ablation_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("ablation")
    code, out, err = in_process(["reproduce", *TINY_ABLATION, "--quiet"], root)
    assert code == 0, err
    return root, (root / "report" / "latest").resolve()


def _metas(root, stage):
    return [json.loads(p.read_text()) for p in (root / stage).glob("*/meta.json")]


def test_tiny_ablation_builds_every_switch_on_its_own_jobs(ablation_run):
    root, report = ablation_run
    trains = _metas(root, "train")
    inits = sorted(m["config"]["train"].get("init", "kmeans") for m in trains)
    # per seed: catalyst (s2 shares its key at tiny sizes), s1 (its own Stage 1) and cubic with
    # k-means, s3 and catalyst_plus with the Stage 1 start
    assert inits.count("stage1") == 4 and inits.count("kmeans") == 6
    names = sorted(m["config"]["trajectory"]["name"] for m in _metas(root, "stage2"))
    # s2 (tiny: no high harmonics either way) and s3 share catalyst's trajectory (same key); s1
    # keeps catalyst's name on the recoverable Stage 1's targets
    assert names == ["catalyst"] * 4 + ["catalyst_plus"] * 2 + ["cubic"] * 2
    gates = sorted(str(m["config"]["stage1"].get("gate_ratio")) for m in _metas(root, "stage1"))
    assert gates == ["0.1", "None"]
    md = (report / "models.md").read_text()
    assert "Ablation of CATALYST+" in md and "n = 2 seeds" in md
    assert "CATALYST+ (switches 1-3) (beyond the paper)" in md
    pairs = pd.read_csv(report / "pairs.csv")
    for arm in ARMS[1:5]:
        for other in ("catalyst", "cubic"):
            assert ((pairs.baseline == arm) & (pairs.dataset == other)).any(), (arm, other)
    plus = pairs[pairs.baseline == "catalyst_plus"]
    assert set(plus.dataset) == set(ARMS) - {"catalyst_plus"}


# --- switch 2 on the tiny pipeline: off is CATALYST's trajectory, on removes the high band -----

HIGH = (12, 16)  # a tiny stand-in for the paper's high harmonics (4 s horizon: 3 and 4 Hz)
S2_BASE = (TINY, "stage1.c_max=3")


def _stage2_key(*overrides):
    runner = planning_runner(Store(), Reporter(quiet=True))
    return runner.key(Job("stage2", (*S2_BASE, *overrides)))


def test_switch2_off_is_catalysts_trajectory_and_on_is_the_no_high_harmonics_arm(tmp_path,
                                                                                 monkeypatch):
    monkeypatch.setenv("CATALYST_OUTPUTS", str(tmp_path))
    with_high = f"trajectory.harmonics_extra=[{','.join(map(str, HIGH))}]"
    # off (the arm with the paper's band given back) is CATALYST's stage2 artifact, same key
    assert _stage2_key("trajectory=catalyst_s2", with_high) == _stage2_key("trajectory=catalyst",
                                                                            with_high)
    # on is exactly docs/joint1.md's "no high harmonics" arm
    assert _stage2_key("trajectory=catalyst_s2") == _stage2_key("trajectory=catalyst",
                                                                "trajectory.harmonics_extra=[]")


def _spectrum(root, *overrides):
    code, out, err = in_process(["stage2", *S2_BASE, *overrides, "--quiet"], root)
    assert code == 0, err
    path = out.strip().splitlines()[-1].split()[-1]
    frame = pd.read_parquet(f"{path}/trajectory.parquet")
    q = frame[[c for c in frame.columns if c.startswith("q") and c[1:].isdigit()]].to_numpy()
    # one period of a T-periodic multisine: FFT bin k is harmonic k (the last sample = the first)
    amp = np.abs(np.fft.rfft(q[:-1] - q[:-1].mean(axis=0), axis=0)) / (len(q) - 1)
    qdd = frame[[c for c in frame.columns if c.startswith("qdd")]].to_numpy()
    return amp, np.sqrt(np.mean(qdd ** 2, axis=0))


def test_switch2_on_the_tiny_pipeline_leaves_no_energy_at_the_high_harmonics(tmp_path):
    root = tmp_path / "out"
    n_low = compose(S2_BASE).trajectory.n_sinu
    off, rms_off = _spectrum(root, "trajectory=catalyst",
                             f"trajectory.harmonics_extra=[{','.join(map(str, HIGH))}]")
    on, rms_on = _spectrum(root, "trajectory=catalyst_s2")
    scale = off[1:n_low + 1].max()
    # the paper's band puts energy at the high harmonics, on some joint at least ...
    assert off[list(HIGH)].max() > 1e-3 * scale
    # ... switch 2 none on any joint (closed form: a multisine of harmonics 1..n_sinu has zero
    # Fourier coefficients elsewhere), and both carry nothing between the bands
    assert on[list(HIGH)].max() < 1e-9 * scale
    assert off[n_low + 1:HIGH[0]].max() < 1e-9 * scale
    print("RMS qdd per joint, with the high harmonics / without:", rms_off, rms_on)


def test_the_paper_table_refuses_a_dataset_with_another_fit_count(tmp_path):
    """catalyst_plus trains one fit; the paper table averages train.n_fits=3 in every cell."""
    code, out, err = in_process(["status", "table.datasets=[catalyst,catalyst_plus]"], tmp_path)
    assert code == 2 and not list(tmp_path.iterdir())
    assert err.strip().splitlines() == [
        "error: table.datasets: catalyst_plus trains 1 EM fit(s) per cell (its own train group) "
        "but this table averages train.n_fits=3; compare it in the extended report "
        "(experiment=extended), which reads each dataset's own count, or set train.n_fits for "
        "every dataset"]

"""A model that saturates the motors or destabilises the loop is a result: it is published,
counted and ranked, never a crash (the table functions, the rank test, and one pipeline run)."""

import json
import os
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from catalyst_cli.core.stats import rank_verdict
from catalyst_cli.report import (main_table, marks, paired_comparisons, summarise, to_markdown,
                                 verdicts)

DATASETS = ("catalyst", "chirp")
NO_CLAIM = "not separated"  # what a claim reads when the t interval and the rank test disagree


def _metrics(values: dict, status: dict | None = None, n_refs: int = 2) -> pd.DataFrame:
    """A long metrics frame: values[(dataset, seed)] = torque error of every reference and
    joint; status[(dataset, seed)] = that cell's status (default ok)."""
    rows = []
    for (d, seed), v in values.items():
        st = (status or {}).get((d, seed), "ok")
        for r in range(1, n_refs + 1):
            for j in (0, 1, 2):
                val = np.nan if st in ("diverged", "not_collected") else v
                rows.append({"dataset": d, "case": "case1", "seed": seed,
                             "reference": f"case1_ref{r}", "joint": j, "torque_nrmse": val,
                             "tracking_nrmse": val / 10, "c_fb_pct": 40.0 if st == "ok" else
                             (np.nan if st != "saturated" else 41.0), "status": st,
                             "saturation": 0.5 if st == "saturated" else 0.0})
    return pd.DataFrame(rows)


def test_rank_verdict_matches_scipy_and_ranks_a_failure_worst():
    d = np.array([-0.3, -0.1, -0.25, -0.4, 0.05, -0.2, -0.15, -0.35])
    p, v = rank_verdict(d)
    assert p == pytest.approx(stats.wilcoxon(d).pvalue) and v == "CATALYST lower"
    # +inf (only CATALYST failed) takes the largest rank against it; -inf the other way
    p_inf, _ = rank_verdict(np.r_[d[:-1], np.inf])
    assert p_inf == pytest.approx(stats.wilcoxon(np.r_[d[:-1], 10.0]).pvalue)
    assert rank_verdict(np.r_[d, -np.inf])[1] == "CATALYST lower"
    assert rank_verdict([np.nan, 0.0]) == (pytest.approx(np.nan, nan_ok=True),
                                           "not separated at 95%")


def test_a_model_that_diverges_on_its_three_worst_seeds_is_not_lower():
    # CATALYST is lower on the 7 seeds it survives, by margins a t interval separates; on the
    # other 3 it diverged. The t interval (7 clean seeds) says lower; the rank test does not.
    rng = np.random.default_rng(3)
    values, status = {}, {}
    for seed in range(10):
        base = 1.0 + 0.05 * rng.standard_normal()
        values[("chirp", seed)] = base
        values[("catalyst", seed)] = base - 0.1 - 0.01 * seed
        if seed >= 7:
            status[("catalyst", seed)] = "diverged"
    m = _metrics(values, status)
    pairs = paired_comparisons(m, [1, 2], np.random.default_rng(0), n_boot=200,
                               metrics_paired=("torque_error",))
    row = pairs.iloc[0]
    assert row.n_seeds == 7 and row.n_diverged_baseline == 3 and row.n_diverged_dataset == 0
    assert row.verdict == "CATALYST lower"
    assert row.verdict_rank != "CATALYST lower"
    # Without the divergences the same data is lower by both tests: the check can fail.
    clean = paired_comparisons(_metrics(values), [1, 2], np.random.default_rng(0), n_boot=200,
                               metrics_paired=("torque_error",)).iloc[0]
    assert clean.verdict == clean.verdict_rank == "CATALYST lower" and clean.n_seeds == 10
    # The paper's claim and the table's marks follow: no "yes", no bold, for the failing model.
    for frame, claim, bold in ((m, NO_CLAIM, False), (_metrics(values), "yes", True)):
        summary = summarise(frame, [1, 2])
        pairs = paired_comparisons(frame, [1, 2], np.random.default_rng(0), n_boot=200)
        lowest = next(v for v in verdicts(summary, [1, 2], pairs, frame)
                      if v["claim"] == "CATALYST has the lowest torque error in Case 1")
        assert lowest["ours"] == claim, lowest["detail"]
        table = main_table(summary, "case1")
        cat = table.index[table.dataset == "catalyst"][0]
        assert (marks(table).at[cat, "torque_error"] == "best") is bold


def test_the_table_counts_runs_and_averages_the_usable_ones():
    values = {(d, s): v for d, v in (("catalyst", 0.2), ("chirp", 0.4)) for s in range(3)}
    values[("catalyst", 1)] = 5.0   # would dominate the mean were it averaged
    status = {("catalyst", 1): "diverged", ("chirp", 2): "saturated"}
    summary = summarise(_metrics(values, status), [1, 2])
    cat = summary.set_index("dataset").loc["catalyst"]
    assert cat.torque_error == pytest.approx(0.2) and cat.n_runs == 6 and cat.n_diverged == 2
    chirp = summary.set_index("dataset").loc["chirp"]
    assert chirp.saturated_pct == pytest.approx(100 * 2 / 6) and chirp.n_diverged == 0
    md = to_markdown(main_table(summary, "case1"), "case1", n_seeds=3)
    assert "(2 of 6 diverged)" in md and "Runs with a clipped torque [%]" in md
    every = {("catalyst", s): "diverged" for s in range(3)}
    md = to_markdown(main_table(summarise(_metrics(values, every), [1, 2]), "case1"), "case1",
                     n_seeds=3)
    assert "diverged (6 of 6)" in md
    none = {("chirp", s): "not_collected" for s in range(3)}
    md = to_markdown(main_table(summarise(_metrics(values, none), [1, 2]), "case1"), "case1",
                     n_seeds=3)
    assert "not collected (6 of 6)" in md


def _effort_robot(tmp_path, effort: float) -> str:
    from catalyst_cli.config import compose, resolve_path

    urdf = resolve_path(compose([]).robot.urdf)
    own = tmp_path / f"effort{effort:g}.urdf"
    own.write_text(urdf.read_text().replace('effort="80"', f'effort="{effort:g}"'))
    return str(own)


def _catalyst(tmp_path, *args):
    env = {**os.environ, "CATALYST_OUTPUTS": str(tmp_path / "outputs")}
    return subprocess.run([sys.executable, "-m", "catalyst_cli", *args], cwd=tmp_path,
                          env=env, capture_output=True, text=True, timeout=600)


def test_a_saturating_and_a_diverging_run_reach_the_store_and_exit_zero(tmp_path):
    """The CAD model as feedforward on an arm whose URDF allows 8 N m per joint: the plant
    clips, and the published evaluate says so; at 0.5 N m gravity wins, the training run
    diverges, and the model's cells are 'not collected', all with exit status 0."""

    common = ["experiment=tiny", "trajectory=cubic", "evaluate=case1"]
    res = _catalyst(tmp_path, "evaluate", *common, "train.model=cad",
                    f"robot.urdf={_effort_robot(tmp_path, 8.0)}")
    assert res.returncode == 0, res.stderr
    meta = json.loads((tmp_path / res.stdout.split()[-1] / "meta.json").read_text())
    s = meta["summary"]
    assert s["status"] in ("saturated", "diverged") and max(s["saturation"]) > 0
    assert meta["versions"]["machine"]["blas"] and meta["versions"]["machine"]["cpu"]
    res = _catalyst(tmp_path, "evaluate", *common, "train.model=pplm",
                    f"robot.urdf={_effort_robot(tmp_path, 0.5)}")
    assert res.returncode == 0, res.stderr
    s = json.loads((tmp_path / res.stdout.split()[-1] / "meta.json").read_text())["summary"]
    assert s["status"] == "not_collected" and "diverged" in res.stderr
    metrics = pd.read_parquet(tmp_path / res.stdout.split()[-1] / "metrics.parquet")
    assert set(metrics.status) == {"not_collected"} and metrics.torque_nrmse.isna().all()


def _report(tmp_path, *args):
    res = _catalyst(tmp_path, "reproduce", "experiment=tiny", *args)
    assert res.returncode == 0, res.stderr
    latest = tmp_path / "outputs" / "report" / "latest"
    return res, latest, (latest / "REPORT.md").read_text()


@pytest.mark.slow
def test_a_saturating_reproduction_reaches_the_table(tmp_path):
    """40 N m per joint, half the paper arm's: the training trajectories ask joint 2 for more, so
    collection clips (and some of it diverges), and so do the evaluations of the models trained
    on it; the tables count both and the report says so."""
    _, latest, text = _report(tmp_path, f"robot.urdf={_effort_robot(tmp_path, 40.0)}")
    tables = pd.concat([pd.read_csv(latest / f"table{n}.csv") for n in (1, 2)])
    assert (tables["saturated_pct"] > 0).any()
    assert set(tables["n_runs"]) == {3}
    assert ((tables["n_diverged"] + tables["n_not_collected"]) <= tables["n_runs"]).all()
    assert "Runs with a clipped torque [%]" in text


@pytest.mark.slow
def test_a_reproduction_whose_every_training_run_diverges_writes_its_report(tmp_path):
    """0.5 N m per joint cannot hold the arm against gravity: every collect diverges, nothing is
    trained, and the report reads 'not collected' in every cell, with exit status 0."""
    res, latest, text = _report(tmp_path, f"robot.urdf={_effort_robot(tmp_path, 0.5)}")
    table = pd.read_csv(latest / "table1.csv")
    assert (table["n_not_collected"] == table["n_runs"]).all() and table.torque_error.isna().all()
    assert text.count("not collected (3 of 3)") >= 5 and "not collected (no model)" in text
    assert "diverged" in res.stderr


@pytest.mark.slow
@pytest.mark.parametrize("kernel", ["Sandybridge", "Haswell"])
def test_the_tiny_reproduction_writes_its_report_under_two_openblas_kernels(tmp_path, kernel):
    """The kernel changes the bits of Stage 1, Stage 2, train and evaluate (docs/machines.md), so
    each kernel gets keys of its own, the report names it, and either way the run ends in a
    report."""
    env = {**os.environ, "OPENBLAS_CORETYPE": kernel,
           "CATALYST_OUTPUTS": str(tmp_path / "outputs")}
    res = subprocess.run([sys.executable, "-m", "catalyst_cli", "reproduce", "experiment=tiny"],
                         cwd=tmp_path, env=env, capture_output=True, text=True, timeout=900)
    assert res.returncode == 0, res.stderr
    text = (tmp_path / "outputs" / "report" / "latest" / "REPORT.md").read_text()
    assert kernel in text.split("## ")[0]  # the provenance names the kernel
    stage2 = [json.loads(p.read_text())
              for p in (tmp_path / "outputs" / "stage2").glob("*/meta.json")]
    assert stage2 and all(kernel in " ".join(m["libs"]["machine"]["blas"]) for m in stage2)

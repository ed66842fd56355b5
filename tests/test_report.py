"""Reporting: Tables I and II, the marking rule, the claim checks and the figures."""

from __future__ import annotations

import json
import statistics
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from catalyst_cli.errors import BadInput
from catalyst_cli.report import (
    DATASETS,
    LABELS,
    PAPER,
    c_used_note,
    fig3a,
    fig3b,
    fig3c,
    fig5,
    fig6,
    latex_escape,
    main_table,
    marks,
    paired_comparisons,
    paper_summary,
    per_joint_markdown,
    per_joint_table,
    render_verdicts,
    summarise,
    to_latex,
    to_markdown,
    verdicts,
)

CASES = ("case1", "case2")
REFS = ("ref_a", "ref_b", "ref_c")
JOINTS = (0, 1, 2, 3)
TARGETED = [2, 3]
METRIC_COLS = ["torque_error", "tracking_error", "fb_torque_pct"]


def random_metrics(n_seeds: int, seed: int = 0) -> pd.DataFrame:
    """5 datasets x 2 cases x n_seeds x 3 references x (joint 0 + 3 joints), random values."""
    rng = np.random.default_rng(seed)
    rows = [{"dataset": d, "case": c, "seed": s, "reference": r, "joint": j,
                 "torque_nrmse": rng.uniform(0.01, 1.0), "tracking_nrmse": rng.uniform(0.001, 0.2),
                 "c_fb_pct": rng.uniform(20.0, 70.0)}
            for c in CASES for d in DATASETS for s in range(n_seeds) for r in REFS for j in JOINTS]
    return pd.DataFrame(rows)


def designed_metrics(values: dict, n_seeds: int = 3, noise: float = 0.0,
                     targeted: dict | None = None, seed: int = 1) -> pd.DataFrame:
    """Metrics whose joint-0 means are `values[case][dataset]` = (torque, tracking, fb).

    Each seed adds noise * (seed - mean seed) so the seed std is noise * std(0..n-1) exactly;
    references add a zero-mean offset (-1, 0, +1) * 1e-3 that cancels in the mean. Per-joint
    torque values are `targeted[case][dataset]` (default: the joint-0 torque value) for the
    targeted joints and 5x the joint-0 value for joint 1.
    """
    rows = []
    offs = dict(zip(REFS, (-1e-3, 0.0, 1e-3)))
    for c, table in values.items():
        for d, (tq, tr, fb) in table.items():
            tq_t = targeted[c][d] if targeted else tq
            for s in range(n_seeds):
                ds = noise * (s - (n_seeds - 1) / 2)
                for r, o in offs.items():
                    rows.append({"dataset": d, "case": c, "seed": s, "reference": r, "joint": 0,
                                     "torque_nrmse": tq + ds + o, "tracking_nrmse": tr + ds + o,
                                     "c_fb_pct": fb + ds + o})
                    for j in (1, 2, 3):
                        v = 5 * tq if j == 1 else tq_t
                        rows.append({"dataset": d, "case": c, "seed": s, "reference": r, "joint": j,
                                         "torque_nrmse": v + ds + o, "tracking_nrmse": tr,
                                         "c_fb_pct": fb})
    return pd.DataFrame(rows)


def paper_like(**changes) -> dict:
    """The paper's values, with some (case, dataset) replaced."""
    vals = {c: dict(t) for c, t in PAPER.items()}
    for key, v in changes.items():
        c, d = key.split("__")
        vals[c][d] = v
    return vals


# --- tables ---------------------------------------------------------------------------------


def test_main_table_columns_multi_and_single_seed():
    m = random_metrics(3)
    multi = main_table(summarise(m, TARGETED), "case1")
    # The interface's columns first; then n, the run outcomes, the 95 % intervals (several
    # seeds only).
    outcomes = ["n_runs", "n_diverged", "n_not_collected", "saturated_pct", "n_not_converged"]
    assert list(multi.columns) == [
        "dataset", "torque_error", "tracking_error", "fb_torque_pct",
        "torque_error_std", "tracking_error_std", "fb_torque_pct_std",
        "torque_error_targeted", "torque_error_targeted_std",
        "paper_torque_error", "paper_tracking_error", "paper_fb_torque_pct", "n_seeds", *outcomes,
        *[f"{c}_ci_{e}" for c in (*METRIC_COLS, "torque_error_targeted") for e in ("low", "high")]]
    single = main_table(summarise(m[m["seed"] == 1], TARGETED), "case2")
    assert list(single.columns) == [
        "dataset", "torque_error", "tracking_error", "fb_torque_pct", "torque_error_targeted",
        "paper_torque_error", "paper_tracking_error", "paper_fb_torque_pct", "n_seeds", *outcomes]
    for t, case in ((multi, "case1"), (single, "case2")):
        assert list(t["dataset"]) == list(DATASETS)
        for i, c in enumerate(METRIC_COLS):
            np.testing.assert_array_equal(t[f"paper_{c}"], [PAPER[case][d][i] for d in DATASETS])


def test_rows_follow_the_paper_order_whatever_the_input_order():
    m = random_metrics(2).sample(frac=1.0, random_state=3)
    t = main_table(summarise(m, TARGETED), "case2")
    assert list(t["dataset"]) == list(DATASETS)


def test_summary_equals_hand_computation():
    m = random_metrics(3, seed=7)
    s = summarise(m, TARGETED)
    for case, d in (("case1", "chirp"), ("case2", "catalyst")):
        per_seed = {k: [] for k in ["torque_nrmse", "tracking_nrmse", "c_fb_pct", "tgt"]}
        for seed in range(3):
            sel = m[(m.case == case) & (m.dataset == d) & (m.seed == seed)]
            j0 = sel[sel.joint == 0]
            for k in ["torque_nrmse", "tracking_nrmse", "c_fb_pct"]:
                per_seed[k].append(sum(j0[k]) / 3)
            per_ref = []
            for r in REFS:
                tj = sel[(sel.reference == r) & sel.joint.isin(TARGETED)]["torque_nrmse"]
                per_ref.append(sum(tj) / len(TARGETED))
            per_seed["tgt"].append(sum(per_ref) / 3)
        row = s[(s.case == case) & (s.dataset == d)].iloc[0]
        for col, k in (("torque_error", "torque_nrmse"), ("tracking_error", "tracking_nrmse"),
                       ("fb_torque_pct", "c_fb_pct"), ("torque_error_targeted", "tgt")):
            assert row[col] == pytest.approx(statistics.mean(per_seed[k]), rel=1e-12)
            assert row[f"{col}_std"] == pytest.approx(statistics.stdev(per_seed[k]), rel=1e-12)
        assert row["n_seeds"] == 3


def test_single_seed_std_is_zero_and_nan_propagates():
    m = random_metrics(1)
    s = summarise(m, TARGETED)
    assert (s["torque_error_std"] == 0.0).all() and (s["n_seeds"] == 1).all()
    m.loc[(m.dataset == "spread") & (m.case == "case1") & (m.joint == 0)
          & (m.reference == "ref_b"), "torque_nrmse"] = np.nan
    t = main_table(summarise(m, TARGETED), "case1").set_index("dataset")
    assert np.isnan(t.at["spread", "torque_error"])
    assert np.isfinite(t.drop(index="spread")["torque_error"]).all()


def test_bad_metrics_are_rejected_with_the_culprit_named():
    m = random_metrics(2)
    with pytest.raises(BadInput, match="c_fb_pct"):
        summarise(m.drop(columns="c_fb_pct"), TARGETED)
    odd = m[~((m.dataset == "cubic") & (m.seed == 1) & (m.reference == "ref_c"))]
    with pytest.raises(BadInput, match="cubic"):
        summarise(odd, TARGETED)
    with pytest.raises(BadInput, match=r"\[7\]"):
        summarise(m, [2, 7])
    with pytest.raises(BadInput, match="duplicate"):
        summarise(pd.concat([m, m.iloc[:1]]), TARGETED)
    with pytest.raises(BadInput, match="case3"):
        main_table(summarise(m, TARGETED), "case3")


def test_marking_rule():
    table = pd.DataFrame({
        "dataset": ["catalyst", "spread", "ill_centered", "chirp"],
        "torque_error": [0.0, 1.0, 1.0, 0.5],
        "torque_error_std": [0.0, 1.0, 1.1, 0.0],
        "tracking_error": [0.2, 0.1, 0.1, 0.3],
        "tracking_error_std": [0.0, 0.0, 0.0, 0.0],
        "paper_torque_error": [3.0, 1.0, 2.0, 4.0],
    })
    mk = marks(table)
    # diff 1.0 vs spread sqrt(1 + 0) = 1.0: not smaller, so separable; 1.0 < sqrt(1.21): close
    assert list(mk["torque_error"]) == ["best", "", "close", ""]
    assert list(mk["tracking_error"]) == ["", "best", "best", ""]  # a tie: both best
    assert list(mk["paper_torque_error"]) == ["", "best", "", ""]  # the paper has no spread


def test_markdown_and_latex_hold_every_value_and_the_papers():
    m = random_metrics(3, seed=11)
    t = main_table(summarise(m, TARGETED), "case1")
    md = to_markdown(t, "case1", 4, n_seeds=3, targeted_joints=TARGETED)
    tex = to_latex(t, "case1", 4, n_seeds=3, targeted_joints=TARGETED)
    assert md.splitlines()[0] == "Table I — Case 1: cubic reference"
    assert "Table I --- Case 1: cubic reference" in tex
    assert "combined seed spread" in md.splitlines()[-1]
    for i, d in enumerate(DATASETS):
        assert LABELS[d] in md and latex_escape(LABELS[d]) in tex
        for col in ["torque_error", "tracking_error", "torque_error_targeted"]:
            mean, std = t[col].iloc[i], t[f"{col}_std"].iloc[i]
            assert f"{mean:.4f} ± {std:.4f}" in md
            assert f"{mean:.4f} $\\pm$ {std:.4f}" in tex
        mean, std = t["fb_torque_pct"].iloc[i], t["fb_torque_pct_std"].iloc[i]
        assert f"{mean:.2f} ± {std:.2f}" in md
        tq, tr, fb = PAPER["case1"][d]
        for text in (f"{tq:.4f}", f"{tr:.4f}", f"{fb:.2f}"):
            assert text in md and text in tex
    # the marks of the table appear: bold for each column's best, ≈ for every close cell
    mk = marks(t)
    n_close = int((mk == "close").to_numpy().sum())
    assert md.count(" ≈ |") == n_close and tex.count(r"$\,\approx$") == n_close
    assert md.count("**") == 2 * int((mk == "best").to_numpy().sum())
    assert r"\%" in tex and "%]" not in tex.replace(r"\%]", "")
    assert tex.strip().startswith(r"\begin{tabular}") and tex.strip().endswith(r"\end{tabular}")


def test_single_seed_markdown_has_no_spread():
    m = random_metrics(1)
    t = main_table(summarise(m, TARGETED), "case2")
    md = to_markdown(t, "case2", 3)
    assert md.startswith("Table II — Case 2: sine reference")
    assert "±" not in md.split("\n\n")[1] and "≈" not in md.split("\n\n")[1]
    assert f"{t['torque_error'].iloc[0]:.3f}" in md


def test_latex_escape():
    assert latex_escape("a_b&c%d$e#f{g}~^\\") == (
        r"a\_b\&c\%d\$e\#f\{g\}\textasciitilde{}\textasciicircum{}\textbackslash{}")


def test_per_joint_table_and_markdown():
    m = random_metrics(2, seed=5)
    pj = per_joint_table(m)
    assert list(pj.columns) == ["case", "dataset", "joint", "torque_nrmse", "c_fb_pct",
                                "torque_nrmse_std", "c_fb_pct_std"]
    assert sorted(pj["joint"].unique()) == [1, 2, 3]
    assert len(pj) == 2 * 5 * 3
    sel = m[(m.case == "case2") & (m.dataset == "ill_centered") & (m.joint == 1)]
    per_seed = [sel[sel.seed == s]["torque_nrmse"].mean() for s in range(2)]
    row = pj[(pj.case == "case2") & (pj.dataset == "ill_centered") & (pj.joint == 1)].iloc[0]
    assert row["torque_nrmse"] == pytest.approx(np.mean(per_seed), rel=1e-12)
    assert row["torque_nrmse_std"] == pytest.approx(np.std(per_seed, ddof=1), rel=1e-12)
    md = per_joint_markdown(pj, TARGETED)
    assert "τ nRMSE j1 (no Stage 1 target)" in md and "τ nRMSE j2 |" in md
    assert f"{row['torque_nrmse']:.4f} ± {row['torque_nrmse_std']:.4f}" in md
    assert "Case 1: cubic reference" in md and "Case 2: sine reference" in md
    one = per_joint_table(m[m.seed == 0])
    assert list(one.columns) == ["case", "dataset", "joint", "torque_nrmse", "c_fb_pct"]


# --- verdicts -------------------------------------------------------------------------------


def _by_claim(items):
    return {it["claim"]: it for it in items}


def test_paper_verdicts_from_the_papers_own_tables():
    v = _by_claim(verdicts(paper_summary(), TARGETED))
    assert v["CATALYST has the lowest torque error in Case 1"]["paper"] is True
    assert v["CATALYST has the lowest torque error in Case 2"]["paper"] is True
    # the paper's text claims the lowest FB share; its tables say otherwise in both cases
    assert v["CATALYST has the lowest FB torque share in Case 1"]["paper"] is False
    assert v["CATALYST has the lowest FB torque share in Case 2"]["paper"] is False
    assert v["Cubic tracks better than CATALYST in Case 1"]["paper"] is True
    assert v["Cubic tracks better than CATALYST in Case 2"]["paper"] is True
    for c in ("Case 1", "Case 2"):
        key = ("CATALYST has a lower torque error than Spread / RoM covering and ill-centered "
               f"in {c}")
        assert v[key]["paper"] is True
        assert v[f"CATALYST has the lowest torque error over the targeted joints (2, 3) in {c}"][
            "paper"] is None
    # without paired comparisons (the paper gives no seeds) our side cannot be judged
    assert all(it["ours"] is None for it in v.values())


def test_verdicts_when_catalyst_wins_everything():
    vals = paper_like(case1__catalyst=(0.1, 0.002, 30.0), case2__catalyst=(0.04, 0.10, 30.0))
    tgt = {c: {d: 0.5 for d in DATASETS} for c in CASES}
    tgt["case1"]["catalyst"] = tgt["case2"]["catalyst"] = 0.1
    m = designed_metrics(vals, noise=0.001, targeted=tgt)
    s = summarise(m, TARGETED)
    pairs = paired_comparisons(m, TARGETED, np.random.default_rng(0), n_boot=200)
    v = _by_claim(verdicts(s, TARGETED, pairs, m))
    for c in ("Case 1", "Case 2"):
        assert v[f"CATALYST has the lowest torque error in {c}"]["ours"] == "yes"
        assert v[f"CATALYST has the lowest FB torque share in {c}"]["ours"] == "yes"
        assert v[f"Cubic tracks better than CATALYST in {c}"]["ours"] == "no"
        assert v[f"CATALYST has the lowest torque error over the targeted joints (2, 3) in {c}"][
            "ours"] == "yes"
        margin = v[f"The lowest torque error in {c} is separated from the runner-up (paired, "
                   "95 %)"]
        assert margin["ours"] == "yes" and "(Proposed) CATALYST" in margin["detail"]
    text = render_verdicts(verdicts(s, TARGETED, pairs, m))
    assert "- CATALYST has the lowest torque error in Case 1: yes paired (paper's table: yes)" in text
    assert "- CATALYST has the lowest FB torque share in Case 1: yes paired (paper's table: no)" in text
    assert "- Cubic tracks better than CATALYST in Case 2: no paired (paper's table: yes)" in text
    assert "over the targeted joints (2, 3) in Case 1: yes paired (paper's table: n/a)" in text
    assert len(text.strip().splitlines()) == 12


def test_verdicts_when_catalyst_loses_and_the_spread_hides_the_winner():
    vals = paper_like(case1__catalyst=(0.20, 0.0049, 46.87), case1__cubic=(0.19, 0.0031, 49.06),
                      case2__spread=(0.03, 0.15, 41.41))
    m = designed_metrics(vals, noise=0.05)
    s = summarise(m, TARGETED)
    pairs = paired_comparisons(m, TARGETED, np.random.default_rng(0), n_boot=200)
    v = _by_claim(verdicts(s, TARGETED, pairs, m))
    assert v["CATALYST has the lowest torque error in Case 1"]["ours"] == "no"
    assert v["CATALYST has the lowest torque error in Case 2"]["ours"] == "no"
    lower = "CATALYST has a lower torque error than Spread / RoM covering and ill-centered in "
    assert v[lower + "Case 1"]["ours"] == "yes" and v[lower + "Case 2"]["ours"] == "no"
    # cubic 0.19 vs catalyst 0.20, each seed std 0.05 -- but the seed effect is shared by every
    # dataset, so the paired difference is 0.01 on every seed: separated although the unpaired
    # spread (0.0707) is seven times the margin.
    margin = v["The lowest torque error in Case 1 is separated from the runner-up (paired, 95 %)"]
    assert margin["ours"] == "yes" and "Cubic" in margin["detail"]
    assert "spread 0.07071" in margin["detail"]
    assert v["Cubic tracks better than CATALYST in Case 1"]["ours"] == "yes"


def test_verdicts_not_separated_when_the_seed_effects_differ():
    vals = paper_like(case1__catalyst=(0.20, 0.0049, 46.87), case1__cubic=(0.19, 0.0031, 49.06))
    m = designed_metrics(vals, noise=0.0)
    rng = np.random.default_rng(5)
    # independent seed effects per dataset, +-0.05: the 0.01 gap is inside the paired interval
    effect = {(d, s): rng.normal(0, 0.05) for d in DATASETS for s in range(3)}
    m["torque_nrmse"] += [effect[(d, s)] for d, s in zip(m["dataset"], m["seed"])]
    pairs = paired_comparisons(m, TARGETED, np.random.default_rng(0), n_boot=200)
    v = _by_claim(verdicts(summarise(m, TARGETED), TARGETED, pairs, m))
    row = pairs[(pairs.case == "case1") & (pairs.dataset == "cubic")
                & (pairs.metric == "torque_error")].iloc[0]
    assert row.verdict == "not separated at 95%" and row.ci_low < 0 < row.ci_high
    assert v["CATALYST has the lowest torque error in Case 1"]["ours"] in ("no", "not separated")
    assert v["Cubic tracks better than CATALYST in Case 1"]["ours"] == "yes"


def test_c_used_note():
    note = c_used_note({"cubic": [27, 30, 27], "catalyst": [27, 27, 27]}, 40, True, (5, 40))
    assert note.index("(Proposed) CATALYST C = 27 (all 3 seeds)") < note.index("Cubic C = 27/30/27")
    assert "C* = 40" in note and "boundary (C_max)" in note and "\n" not in note
    inside = c_used_note({"catalyst": [27]}, 27, False, (5, 40))
    assert "inside its range [5, 40]" in inside and "boundary" not in inside
    with pytest.raises(BadInput, match="c_star"):
        c_used_note({"catalyst": [27]}, 50, False, (5, 40))
    ls = c_used_note({"catalyst": [None, None]}, 27, False, (5, 40))   # train.model=ls
    assert "CATALYST: no mixture components" in ls and "C* = 27" in ls
    for bad in ([], [None, 27]):
        with pytest.raises(BadInput, match="n_components"):
            c_used_note({"catalyst": bad}, 27, False, (5, 40))


# --- figures --------------------------------------------------------------------------------


def _written(path, caption):
    png, pdf = path.with_name(path.name + ".png"), path.with_name(path.name + ".pdf")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 1000
    assert pdf.read_bytes()[:5] == b"%PDF-" and pdf.stat().st_size > 1000
    assert isinstance(caption, str) and caption and "\n" not in caption


def test_fig3a_all_dependent_joint_counts(tmp_path):
    rng = np.random.default_rng(0)

    def inertia(q):
        return np.c_[2 + np.cos(q).sum(1), 0.5 + 0.2 * np.sin(q[:, -1])]

    for dq in (1, 2, 3):
        q = rng.uniform(-1.5, 1.5, (60, dq))
        M = inertia(q)
        centres = q[:4]
        for kind, pred in (("grid", inertia), ("array", M + 1e-3)):
            path = tmp_path / f"f3a_{dq}_{kind}"
            cap = fig3a(q, M, ["M22", "M23"], pred, centres, 1e-3, path,
                        q_names=[f"q{j + 2}" for j in range(dq)])
            _written(path, cap)
            assert "2 inertia entries" in cap and "4 centres" in cap
    with pytest.raises(BadInput, match="entry_names"):
        fig3a(q, M, ["M22"], M, centres, 1e-3, tmp_path / "bad")
    with pytest.raises(BadInput, match="returned shape"):
        fig3a(q, M, ["M22", "M23"], lambda x: x, centres, 1e-3, tmp_path / "bad")


def test_fig3b_and_fig3c(tmp_path):
    t = np.linspace(0, 2, 201)
    q = np.c_[np.sin(t), 1.4 * np.sin(3 * t), np.cos(2 * t)]
    cap = fig3b(t, q, -1.5, 1.5, tmp_path / "f3b")
    _written(tmp_path / "f3b", cap)
    assert "inside the RoM" in cap
    assert "leaves the RoM by up to 0.4" in fig3b(t, q, -1.0, 1.0, tmp_path / "f3b_out")
    rng = np.random.default_rng(1)
    targets = rng.uniform(-1, 1, (5, 2))
    cap = fig3c(q[:, 1:], targets, targets[::-1] + 0.01, 0.0123, tmp_path / "f3c",
                targets + 0.02, 0.0456, q_names=["q2", "q3"])
    _written(tmp_path / "f3c", cap)
    assert "0.0123" in cap and "0.0456" in cap and "0.0674" in cap
    cap = fig3c(q[:, :1], targets[:, :1], targets[:, :1], 0.0, tmp_path / "f3c_1d.png")
    _written(tmp_path / "f3c_1d", cap)
    with pytest.raises(BadInput, match="targets"):
        fig3c(q[:, 1:], targets[:, :1], targets, 0.1, tmp_path / "bad")


def test_fig5_and_fig6(tmp_path):
    C = np.arange(5, 12)
    aic_j = (C - 8.0) ** 2
    aic_r = 1e4 * (C - 9.0) ** 2
    cap = fig5(C, aic_j, aic_r, "regression", 9, tmp_path / "f5")
    _written(tmp_path / "f5", cap)
    assert "C* = 9" in cap and "regression" in cap
    assert "minimum is at C = 9" in fig5(C, aic_j, aic_r, "regression", 8, tmp_path / "f5b")
    with pytest.raises(BadInput, match="c_star"):
        fig5(C, aic_j, aic_r, "joint", 40, tmp_path / "bad")
    rng = np.random.default_rng(2)
    q = rng.uniform(-1, 1, (300, 2))
    targets = rng.uniform(-1, 1, (4, 2))
    panels = [{"w_s": w, "q_dep": q, "targets": targets, "fitted": targets + 0.01, "rmse": r}
              for w, r in ((0.0, 0.0812), (0.2, 0.0655), (2.0, 0.15))]
    cap = fig6(panels, None, tmp_path / "f6", q_names=["q2", "q3"])
    _written(tmp_path / "f6", cap)
    assert "w_s = 0: 0.0812 rad (paper 0.081)" in cap and "(paper 0.144)" in cap
    cap = fig6(panels[:1], {0.5: 0.1}, tmp_path / "f6b")
    assert "paper n/a" in cap


# --- the table artifact: pairs.csv, several EM fits ---------------------------------------


def test_tiny_reproduction_writes_pairs(tiny_reference):
    report = tiny_reference.root / "report" / "latest"
    pairs = pd.read_csv(report / "pairs.csv")
    assert list(pairs.columns[:11]) == ["case", "baseline", "dataset", "model", "plant", "metric",
                                        "mean_diff", "ci_low", "ci_high", "n_seeds", "verdict"]
    assert set(pairs["verdict"]) <= {"CATALYST lower", "CATALYST higher", "not separated at 95%",
                                     "n/a (one seed)"}
    assert set(pairs["baseline"]) == {"catalyst"} and set(pairs["model"]) == {"pplm"}
    assert set(pairs["plant"]) == {"default"}
    assert set(pairs["metric"]) == {"torque_error", "torque_error_targeted", "tracking_error",
                                    "fb_torque_pct", "torque_error_fixed", "torque_rmse_nm"}
    others = [d for d in DATASETS if d != "catalyst"]
    assert len(pairs) == 2 * len(others) * 6
    # mean_diff is baseline minus dataset: with the tiny run's one seed, the table's difference
    for n, case in ((1, "case1"), (2, "case2")):
        table = pd.read_csv(report / f"table{n}.csv").set_index("dataset")
        for d in others:
            for metric in ("torque_error", "tracking_error", "fb_torque_pct",
                           "torque_error_targeted", "torque_error_fixed", "torque_rmse_nm"):
                row = pairs[(pairs.case == case) & (pairs.dataset == d) & (pairs.metric == metric)]
                # A seed with a diverged run on either side pairs nothing (which runs diverge
                # depends on the machine's rounding): the table still averages the usable runs.
                failed = int(row.n_diverged_baseline.iloc[0] + row.n_diverged_dataset.iloc[0])
                assert failed == int(table.at["catalyst", "n_diverged"] > 0) + int(
                    table.at[d, "n_diverged"] > 0)
                if failed:
                    assert np.isnan(row.mean_diff.iloc[0]) and row.n_seeds.iloc[0] == 0
                    continue
                assert row.mean_diff.iloc[0] == pytest.approx(
                    table.at["catalyst", metric] - table.at[d, metric], rel=1e-9, abs=1e-12)
    # one seed: no interval, so no verdict either
    assert pairs["ci_low"].isna().all() and (pairs["verdict"] == "n/a (one seed)").all()
    text = (report / "REPORT.md").read_text()
    assert text.index("Table I") < text.index("Paired comparisons beside Table I") < text.index(
        "Table II")
    assert "RMS FB torque [N·m]" in text and "Variance components" in text
    meta = json.loads((report / "meta.json").read_text())
    assert "evaluate:catalyst:case1:0" in meta["inputs"]


def test_several_em_fits_are_evaluated_and_averaged(tmp_path):
    from reliability_tools import CHEAP, in_process

    root = tmp_path / "out"
    code, out, err = in_process(["table", *CHEAP, "train.n_fits=2"], root)
    assert code == 0, err
    folder = Path(out.strip().splitlines()[-1].split()[-1])
    meta = json.loads((folder / "meta.json").read_text())
    fits = {k: v for k, v in meta["inputs"].items() if k.startswith("evaluate:")}
    assert set(fits) == {"evaluate:cubic:case1:0:0", "evaluate:cubic:case1:0:1"}
    assert len(set(fits.values())) == 2  # two different fits, so two different evaluations
    # the cell is the mean of the two fits' stored metrics (read straight from their artifacts)
    per_fit = [pd.read_parquet(root / "evaluate" / key / "metrics.parquet") for key in
               fits.values()]
    expected = np.mean([m[m.joint == 0].torque_nrmse.mean() for m in per_fit])
    table = pd.read_csv(folder / "table1.csv")
    assert table.torque_error.iloc[0] == pytest.approx(expected, rel=1e-12)
    variance = pd.read_csv(folder / "variance.csv")
    assert (variance.n_fits == 2).all() and np.isfinite(variance.within_seed_var).all()
    assert pd.read_csv(folder / "pairs.csv").empty  # no CATALYST row: nothing to pair


def test_the_reports_overrides_line_leaves_out_how_the_run_executes():
    """REPORT.md is one payload per table key; the launcher and n_jobs enter no key, so a run on
    a cluster must write the report a local run writes."""
    from catalyst_cli.stages.table import _computing

    given = ("experiment=tiny", "launcher=slurm", "launcher.cores=2", "n_jobs=1", "seeds=[0,1]")
    assert _computing(given) == ["experiment=tiny", "seeds=[0,1]"]

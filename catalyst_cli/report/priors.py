"""Has the learner beaten its prior? The models table's rows against CAD only and LS, and the
datasets picked on the validation references.

Pure functions like the rest of report/. The pairs are pairs.csv's rows with ``baseline =
dataset`` (`report.models_table.prior_pairs`, after `split_rows`); the validation frame is the
metric rows of the evaluate artifacts the stage ran with ``evaluate.split=validation``. Picks
are made on validation references only, and read on the test references' pairs.
"""

from __future__ import annotations

import pandas as pd

from catalyst_cli.core.stats import holm, paired_t
from catalyst_cli.report.ablation import interval_cell
from catalyst_cli.report.models_table import (DATASET_LABELS, MODEL_LABELS, PRIORS, SHORT,
                                              _case, _cells, row_name, row_parts)
from catalyst_cli.report.tables import per_seed

# The metrics of the comparisons against the priors: the pooled torque RMSE in N·m, and the
# nRMSE over a range every row shares (neither depends on the model's own closed-loop run).
PRIOR_METRICS = ("torque_rmse_nm", "torque_error_fixed")
_HEAD = {"torque_rmse_nm": "torque RMSE [N·m]", "torque_error_fixed": "torque nRMSE, fixed range"}
PICK_METRIC = "torque_rmse_nm"  # what the validation references pick a dataset by
FAMILY_PREFIX = "catalyst"  # the CATALYST family: catalyst, catalyst_plus, catalyst_s1..s3


def is_prior_pair(pairs: pd.DataFrame) -> pd.Series:
    """The rows of a learned row against a prior on its own dataset (``baseline = dataset``)."""
    return pairs["baseline"] == pairs["dataset"]


def _pair(pairs, dataset, row, prior, case, metric):
    kind, target = row_parts(row)
    r = pairs[(pairs["dataset"] == dataset) & (pairs["model"] == f"{kind}-{prior}")
              & (pairs["target"] == target) & (pairs["case"] == case)
              & (pairs["metric"] == metric)]
    return next(r.itertuples(), None)


def _rows_of(pairs: pd.DataFrame) -> list[tuple[str, str]]:
    """(dataset, row) in pairs.csv's order."""
    out = []
    for r in pairs.itertuples():
        key = (r.dataset, row_name(str(r.model).partition("-")[0], str(r.target)))
        if key not in out:
            out.append(key)
    return out


def priors_markdown(pairs: pd.DataFrame, plants, cases, decimals: int) -> str:
    """Per plant and metric of PRIOR_METRICS: rows dataset x learned row, cells the row minus
    CAD only and minus LS on the same seeds and references (mean [95 % t interval], bold where
    it excludes 0; negative: the learner's error is lower)."""
    p = pairs[is_prior_pair(pairs)]
    parts = []
    for plant in plants:
        for metric in PRIOR_METRICS:
            q = p[(p["plant"] == plant) & (p["metric"] == metric)]
            if q.empty:
                continue
            n = int(q["n_seeds"].max())
            priors = [x for x in PRIORS if q["model"].str.endswith(f"-{x}").any()]
            head = ["Training data", "Model"] + [f"{_case(c)} − {SHORT[x]}" for c in cases
                                                 for x in priors]
            lines = [f"Against the priors, plant={plant}, {_HEAD[metric]}: each learned model "
                     "minus CAD only and minus LS fitted to the same data, paired on the same "
                     f"seeds and references (mean difference [95 % t interval], n = {n} seeds; "
                     "bold: the interval excludes 0; negative: the learner's error is lower):",
                     "", "| " + " | ".join(head) + " |", "|---|---|" + "---:|" * (len(head) - 2)]
            d = 3 if metric == "torque_rmse_nm" else decimals
            for dataset, row in _rows_of(q):
                cells = [interval_cell(_pair(q, dataset, row, x, c, metric), d)
                         if row != x else "" for c in cases for x in priors]
                lines.append(f"| {DATASET_LABELS.get(dataset, dataset)} | "
                             f"{MODEL_LABELS.get(row, row)} | " + " | ".join(cells) + " |")
            parts.append("\n".join(lines) + "\n")
    return "\n".join(parts)


def validation_scores(metrics: pd.DataFrame, targeted_joints) -> pd.DataFrame:
    """Per plant, row and dataset: PICK_METRIC on the validation references, the mean over seeds
    of each case's per-seed mean, then over cases (``score``); per case too. Columns plant,
    model (the row name), dataset, n_seeds, score, and ``<case>`` for every case."""
    cells = _cells(metrics)
    rows = []
    for (plant, model), g in cells.groupby(["plant", "model"], sort=False):
        ps = per_seed(g.drop(columns=["plant", "model", "dataset"]).rename(
            columns={"source": "dataset"}), targeted_joints)
        by_case = ps.groupby(["dataset", "case"], sort=False)[PICK_METRIC].mean().unstack()
        n = ps.groupby("dataset", sort=False)["seed"].nunique()
        for dataset in by_case.index:
            rows.append({"plant": plant, "model": model, "dataset": dataset,
                         "n_seeds": int(n[dataset]),
                         "score": float(by_case.loc[dataset].mean(skipna=False)),
                         **{c: float(v) for c, v in by_case.loc[dataset].items()}})
    return pd.DataFrame(rows)


def picks(scores: pd.DataFrame) -> pd.DataFrame:
    """Per plant and row, the dataset of the lowest validation score, among all datasets
    (``among = all``) and among the CATALYST family (``among = catalyst``). A dataset whose
    score is NaN (a diverged validation run) is never picked."""
    rows = []
    for (plant, model), g in scores.groupby(["plant", "model"], sort=False):
        for among, h in (("all", g), ("catalyst", g[g["dataset"].str.startswith(FAMILY_PREFIX)])):
            h = h.dropna(subset=["score"])
            if len(h):
                best = h.loc[h["score"].idxmin()]
                rows.append({"plant": plant, "model": model, "among": among,
                             "dataset": best["dataset"], "score": float(best["score"]),
                             "n_seeds": int(best["n_seeds"])})
    return pd.DataFrame(rows, columns=["plant", "model", "among", "dataset", "score", "n_seeds"])


def family_against_others(test: pd.DataFrame, targeted_joints, row: str, plant: str,
                          pick: str, cases) -> pd.DataFrame:
    """The picked CATALYST-family dataset minus every non-family dataset of one row and plant
    on the test references, PICK_METRIC, per case: mean, 95 % t interval, the paired t test's
    p and Holm's adjusted p over all those comparisons. Columns case, dataset, n_seeds,
    mean_diff, ci_low, ci_high, p, p_holm, separated_below (p_holm < 0.05 and mean < 0)."""
    cells = _cells(test)
    g = cells[(cells["plant"] == plant) & (cells["model"] == row)]
    ps = per_seed(g.drop(columns=["plant", "model", "dataset"]).rename(
        columns={"source": "dataset"}), targeted_joints)
    rows = []
    for case in cases:
        c = ps[ps["case"] == case].set_index(["dataset", "seed"])[PICK_METRIC]
        base = c.loc[pick]
        for other in dict.fromkeys(ps["dataset"]):
            if other.startswith(FAMILY_PREFIX):
                continue
            diff = (base - c.loc[other]).dropna().to_numpy(dtype=float)
            mean, lo, hi, p = paired_t(diff)
            rows.append({"case": case, "dataset": other, "n_seeds": len(diff),
                         "mean_diff": mean, "ci_low": lo, "ci_high": hi, "p": p})
    out = pd.DataFrame(rows)
    if out.empty:
        return out
    out["p_holm"] = holm(out["p"].fillna(1.0))
    out["separated_below"] = (out["p_holm"] < 0.05) & (out["mean_diff"] < 0)
    return out


def picks_markdown(scores: pd.DataFrame, chosen: pd.DataFrame, pairs: pd.DataFrame,
                   family: dict, cases, decimals: int) -> str:
    """The datasets picked on the validation references, and how each reads on the test
    references against CAD only and LS (pairs.csv's prior rows), both cases and both metrics of
    PRIOR_METRICS; then, per row and plant of ``family``, the picked CATALYST-family dataset
    against every other design with Holm's correction."""
    if chosen.empty:
        return ""
    p = pairs[is_prior_pair(pairs)]
    lines = ["Datasets picked on the validation references (the lowest torque RMSE in N·m, mean "
             "over seeds and both cases; no test reference is read to pick), read on the test "
             "references (mean difference [95 % t interval]; bold: separated):", "",
             "| Plant | Model | Picked among | Dataset | validation RMSE [N·m] | n | Case | "
             + " | ".join(f"− {SHORT[x]}, {_HEAD[m]}" for x in PRIORS for m in PRIOR_METRICS)
             + " |", "|---|---|---|---|---:|---:|---|" + "---:|" * (2 * len(PRIOR_METRICS))]
    for r in chosen.itertuples():
        for case in cases:
            cells = [interval_cell(_pair(p[p["plant"] == r.plant], r.dataset, r.model, x, case,
                                         m), 3 if m == "torque_rmse_nm" else decimals)
                     if r.model != x else "" for x in PRIORS for m in PRIOR_METRICS]
            lines.append(f"| {r.plant} | {MODEL_LABELS.get(r.model, r.model)} | {r.among} | "
                         f"{DATASET_LABELS.get(r.dataset, r.dataset)} | {r.score:.3f} | "
                         f"{r.n_seeds} | {_case(case)} | " + " | ".join(cells) + " |")
    for (row, plant, pick), f in family.items():
        if f.empty:
            continue
        n_sep = int(f["separated_below"].sum())
        lines += ["", f"{MODEL_LABELS.get(row, row)}, plant={plant}: the CATALYST-family dataset "
                  f"picked on validation ({DATASET_LABELS.get(pick, pick)}) minus every other "
                  f"design on the test references, torque RMSE [N·m], {len(f)} comparisons, "
                  f"Holm's correction over them: separated below in {n_sep} of {len(f)}.", "",
                  "| Case | Against | n | Mean difference | 95 % t CI | p | Holm p |",
                  "|---|---|---:|---:|---:|---:|---:|"]
        for x in f.itertuples():
            lines.append(f"| {_case(x.case)} | {DATASET_LABELS.get(x.dataset, x.dataset)} | "
                         f"{x.n_seeds} | {x.mean_diff:+.3f} | [{x.ci_low:+.3f}, "
                         f"{x.ci_high:+.3f}] | {x.p:.3g} | {x.p_holm:.3g} |")
    return "\n".join(lines) + "\n"

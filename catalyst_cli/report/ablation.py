"""The ablation table of CATALYST+: each switch alone and all of them together, paired
against the paper's CATALYST and against Cubic, per plant and learned model.

The arms are datasets of ``models.datasets`` (conf/trajectory/catalyst_s<n>.yaml and
catalyst_plus.yaml, each selecting its switches' config groups); the table shows those present.
Every figure is a row of pairs.csv: ``baseline`` = the arm, ``dataset`` = what it is compared
with, so a negative difference means the arm's error is lower.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from catalyst_cli.report.models_table import (DATASET_LABELS, FIXED, MODEL_LABELS, PLUS, _case,
                                              _cells, row_name)
from catalyst_cli.report.tables import PAIR_COLUMNS, PAIR_METRICS, paired_comparisons

# The single switches on top of the paper's CATALYST, then all together.
SWITCH_ARMS = ("catalyst_s1", "catalyst_s2", "catalyst_s3")
ARMS = ("catalyst", *SWITCH_ARMS, PLUS, "cubic")  # the table's rows
AGAINST = ("catalyst", "cubic")  # every arm is paired against these two
# Eq. 15 divides by the range of the measured torque in the model's own closed-loop run, so a
# feedforward that makes the feedback fight harder can lower it; the RMSE in N·m cannot.
ABLATION_METRICS = ("torque_error", "torque_error_targeted", "torque_rmse_nm", "fb_torque_pct")
ABSOLUTE_PAIRED = ("torque_rmse_nm",)  # paired here: the models table's pairs have no N·m rows
_ROW = {**DATASET_LABELS, "catalyst": "CATALYST (paper)"}
_HEAD = {"torque_error": "torque nRMSE, all joints", "torque_error_targeted":
         "torque nRMSE, targeted joints", "torque_rmse_nm": "torque RMSE [N·m], all joints",
         "fb_torque_pct": "C_FB [%]"}


def ablation_pairs(metrics: pd.DataFrame, targeted_joints, rng: np.random.Generator, *,
                   n_boot: int) -> pd.DataFrame:
    """The pairs.csv rows the ablation needs beyond the models table's own.

    CATALYST's and catalyst_plus's nRMSE and C_FB rows come from `report.models_table.models_pairs`
    (baselines catalyst and catalyst_plus); these are each single-switch arm minus CATALYST and
    minus Cubic in every metric, and every arm's torque RMSE in N·m (ABSOLUTE_PAIRED) minus
    CATALYST and minus Cubic.

    Parameters
    ----------
    metrics : DataFrame
        The models stage's metric rows (``dataset, case, seed, fit, model, plant`` and evaluate's
        metric columns).
    targeted_joints : sequence of int
        1-based joints of the targeted-joint torque error.
    rng : numpy Generator
        Draws of the bootstrap check.
    n_boot : int
        Bootstrap replicates.

    Returns
    -------
    pairs : DataFrame
        Columns PAIR_COLUMNS; ``baseline`` = the arm (SWITCH_ARMS; catalyst and catalyst_plus
        for torque_rmse_nm only), ``dataset`` = catalyst or cubic, per plant and learned model.
        No rows without an arm.
    """
    cells = _cells(metrics)
    rows = []
    for (plant, model), g in cells[~cells["model"].isin(FIXED)].groupby(["plant", "model"],
                                                                         sort=False):
        sub = g.drop(columns=["plant", "model", "dataset"]).rename(columns={"source": "dataset"})
        sub = sub[sub["dataset"].isin([*SWITCH_ARMS, PLUS, *AGAINST])]
        present = set(sub["dataset"])
        for arm in (a for a in ("catalyst", *SWITCH_ARMS, PLUS) if a in present):
            paired = (tuple(dict.fromkeys((*PAIR_METRICS, *ABSOLUTE_PAIRED)))
                      if arm in SWITCH_ARMS else ABSOLUTE_PAIRED)
            p = paired_comparisons(sub[sub["dataset"].isin([arm, *AGAINST])], targeted_joints,
                                   rng, baseline=arm, model=model, plant=plant, n_boot=n_boot,
                                   metrics_paired=paired)
            rows.append(p[p["dataset"].isin(AGAINST)])
    rows = [r for r in rows if len(r)]
    if not rows:
        return pd.DataFrame(columns=list(PAIR_COLUMNS))
    return pd.concat(rows, ignore_index=True)[list(PAIR_COLUMNS)]


def interval_cell(row, d: int) -> str:
    if row is None:
        return "-"
    if not np.isfinite(row.mean_diff):
        return "nan"
    if not np.isfinite(row.ci_low):  # one seed: no interval
        return f"{row.mean_diff:+.{d}f}"
    text = f"{row.mean_diff:+.{d}f} [{row.ci_low:+.{d}f}, {row.ci_high:+.{d}f}]"
    return f"**{text}**" if row.ci_low > 0 or row.ci_high < 0 else text


def _arm_minus(pairs: pd.DataFrame, arm: str, other: str, case: str, metric: str):
    """The pairs row arm - other, or the negated row other - arm (CATALYST's rows), or None."""
    def pick(base, against):
        r = pairs[(pairs["baseline"] == base) & (pairs["dataset"] == against)
                  & (pairs["case"] == case) & (pairs["metric"] == metric)]
        return next(r.itertuples(), None)

    row = pick(arm, other)
    if row is not None:
        return row
    row = pick(other, arm)
    if row is None:
        return None
    return row._replace(mean_diff=-row.mean_diff, ci_low=-row.ci_high, ci_high=-row.ci_low)


def ablation_markdown(pairs: pd.DataFrame, summary: pd.DataFrame, decimals: int = 3) -> str:
    """The ablation table of every plant x learned model with CATALYST and at least one arm.

    Parameters
    ----------
    pairs : DataFrame
        The stage's pairs.csv (`report.models_table.models_pairs` and `ablation_pairs` together,
        with the ``target`` column of `report.models_table.split_rows`).
    summary : DataFrame
        models.csv (`report.models_table.models_summary`), for each arm's own mean torque nRMSE.
    decimals : int
        Digits of the nRMSE cells (C_FB: 2).

    Returns
    -------
    markdown : str
        Per plant and model, rows arm x case; cells arm minus CATALYST and arm minus Cubic, the
        mean difference and 95 % Student t interval over the paired seeds, bold where the
        interval excludes 0. Empty without an arm.
    """
    parts = []
    for (plant, model, target), s in summary.groupby(["plant", "model", "target"], sort=False):
        if model in FIXED:
            continue
        present = [a for a in ARMS if a in set(s["dataset"])]
        if "catalyst" not in present or not set(present) & {*SWITCH_ARMS, PLUS}:
            continue
        p = pairs[(pairs["plant"] == plant) & (pairs["model"] == model)
                  & (pairs["target"] == target)]
        n = int(s["n_seeds"].max())
        against = [a for a in AGAINST if a in set(s["dataset"])]
        head = ["Arm", "Case", "torque nRMSE"] + [
            f"{_HEAD[m]} − {DATASET_LABELS.get(a, a).replace('(Proposed) ', '')}"
            for m in ABLATION_METRICS for a in against]
        name = row_name(model, target)
        lines = [f"Ablation of CATALYST+, plant={plant}, {MODEL_LABELS.get(name, name)}"
                 f": each arm minus the paper's CATALYST and minus Cubic, paired on the same "
                 f"seeds and references (mean difference [95 % t interval], n = {n} seeds; "
                 "bold: the interval excludes 0; negative: the arm's error is lower):", "",
                 "| " + " | ".join(head) + " |", "|---|---|" + "---:|" * (len(head) - 2)]
        for arm in present:
            for case in dict.fromkeys(s["case"]):
                mean = s[(s["dataset"] == arm) & (s["case"] == case)]["torque_error"]
                cells = [f"{float(mean.iloc[0]):.{decimals}f}" if len(mean) else "-"]
                for metric in ABLATION_METRICS:
                    d = 2 if metric == "fb_torque_pct" else decimals
                    cells += ["" if a == arm else interval_cell(_arm_minus(p, arm, a, case, metric), d)
                              for a in against]
                lines.append(f"| {_ROW.get(arm, arm)} | {_case(case)} | "
                             + " | ".join(cells) + " |")
        parts.append("\n".join(lines) + "\n")
    return "\n".join(parts)

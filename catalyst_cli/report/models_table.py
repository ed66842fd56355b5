"""The models table of experiment=extended: learned and fixed feedforwards side by side.

Pure functions like the rest of report/: a metrics frame in (evaluate's metric rows with
``dataset, case, seed, fit, model, plant``; the fixed models carry ``dataset = "-"``), frames and
Markdown out. The stage (stages/models_table.py) loads the artifacts.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from catalyst_cli.report.render import _failed_note
from catalyst_cli.report.tables import (CASES, LABELS, PAIR_COLUMNS, PAIR_METRICS, average_fits,
                                        is_undefined, paired_comparisons, summarise)

MODEL_LABELS = {"pplm": "PPLM", "pplm@residual": "PPLM on the CAD residual",
                "ls": "LS-parametric", "ls_pplm": "LS + PPLM on its residual",
                "ls_consistent": "LS, physically consistent",
                "cad": "CAD only (floor)",
                "oracle": "Oracle (the plant's inverse dynamics)"}
# Short names in verdicts ("residual PPLM lower").
SHORT = {"pplm": "PPLM", "pplm@residual": "residual PPLM", "ls": "LS", "ls_pplm": "LS + PPLM",
         "ls_consistent": "consistent LS", "cad": "CAD only", "oracle": "oracle"}
FIXED = ("cad", "oracle")
# A row of the table is a model kind with what its GMR learns: ``kind`` or ``kind@target``
# (models.models). The target each kind has without one (cad and oracle learn nothing).
DEFAULT_TARGET = {"pplm": "paper", "ls": "paper", "ls_consistent": "paper",
                  "ls_pplm": "residual", "cad": "-", "oracle": "-"}
LEARNED_ROWS = ("pplm", "pplm@residual", "ls", "ls_pplm", "ls_consistent")


def row_parts(row: str) -> tuple[str, str]:
    """(kind, target) of a row name: ``pplm@residual`` -> (pplm, residual), ``ls`` -> (ls,
    paper)."""
    kind, _, target = row.partition("@")
    return kind, target or DEFAULT_TARGET.get(kind, "paper")


def row_name(kind: str, target: str) -> str:
    """The row name of (kind, target): the inverse of `row_parts`."""
    return kind if target == DEFAULT_TARGET.get(kind, "paper") else f"{kind}@{target}"


def row_overrides(row: str) -> tuple[str, ...]:
    """The train overrides of a row: ``train.model=KIND`` and, with a target, ``train.target``."""
    kind, _, target = row.partition("@")
    return (f"train.model={kind}",) + ((f"train.target={target}",) if target else ())


def split_rows(frame: pd.DataFrame) -> pd.DataFrame:
    """``model`` holding row names (``pplm@residual``, or ``A-B`` for a pair across rows) split
    into ``model`` (kinds) and ``target`` next to it: ``pplm@residual-cad`` -> (pplm-cad,
    residual); a pair of two targeted rows names both targets (``paper-residual``)."""
    def split(name: str) -> tuple[str, str]:
        a, sep, b = name.partition("-")
        ka, ta = row_parts(a)
        if not sep:
            return ka, ta
        kb, tb = row_parts(b)
        return f"{ka}-{kb}", (f"{ta}-{tb}" if "@" in b else ta)

    parts = [split(str(m)) for m in frame["model"]]
    out = frame.assign(model=[k for k, _ in parts])
    cols = list(out.columns)
    out.insert(cols.index("model") + 1, "target", [t for _, t in parts])
    return out
NO_DATASET = "-"  # the dataset column of a fixed model: it needs no training data
# Datasets beyond the paper's five (report.LABELS names those).
DATASET_LABELS = {**LABELS, "fourier_optimal": "Fourier, log det optimal",
                  "catalyst_plus": "CATALYST+ (switches 1-3)",
                  "catalyst_s1": "CATALYST + S1 (recoverable Stage 1)",
                  "catalyst_s2": "CATALYST + S2 (no high harmonics)",
                  "catalyst_s3": "CATALYST + S3 (Stage 1 EM start)"}
PLUS = "catalyst_plus"  # pairs.csv holds it minus every other row of its plant
COLUMNS = ("torque_error", "torque_rmse_nm", "fb_torque_pct", "tracking_error",
           "torque_error_fixed")
# The torque RMSE in N·m of these pairs is the ablation's (report/ablation.py), kept there.
MODELS_PAIRED = tuple(m for m in PAIR_METRICS if m != "torque_rmse_nm")
# The run outcomes of each row (report.tables.OUTCOMES and saturated_pct): means are over the runs
# that did not diverge, and these say how many did.
OUTCOME_COLUMNS = ("n_runs", "n_diverged", "n_not_collected", "saturated_pct")
_HEAD = {"torque_error": "torque nRMSE", "torque_rmse_nm": "torque RMSE [N·m]",
         "fb_torque_pct": "C_FB [%]", "tracking_error": "tracking nRMSE",
         "torque_error_fixed": "torque nRMSE, fixed range"}


def _cells(metrics: pd.DataFrame) -> pd.DataFrame:
    """One row per (plant, model, dataset, case, seed, reference, joint): EM fits averaged
    within each model (the LS and fixed models have one fit, the PPLM ``train.n_fits``), and the
    dataset column replaced by the row label ``model:dataset``."""
    frames = []
    # per dataset too: a dataset's own train group may set its number of fits (catalyst_plus: 1)
    for (plant, model, _), g in metrics.groupby(["plant", "model", "dataset"], sort=False):
        cell = average_fits(g.drop(columns=["plant", "model"]))
        frames.append(cell.assign(plant=plant, model=model, source=cell["dataset"],
                                  dataset=model + ":" + cell["dataset"]))
    return pd.concat(frames, ignore_index=True)


def models_summary(metrics: pd.DataFrame, targeted_joints) -> pd.DataFrame:
    """models.csv: per plant, case and row (model x dataset, then the fixed models once), the
    mean and sample std over seeds of the per-seed means over references (report.summarise).

    Columns: plant, case, model, target (`split_rows`), dataset, n_seeds, then each of COLUMNS
    and its ``_std`` (torque_error_fixed only when the metrics carry it).
    """
    cells = _cells(metrics)
    frames = []
    columns = _columns(metrics)
    for plant, g in cells.groupby("plant", sort=False):
        s = summarise(g.drop(columns=["plant", "model", "source"]), targeted_joints)
        label = s["dataset"].str.partition(":")
        keep = ["case", "n_seeds", *columns, *(f"{c}_std" for c in columns),
                *OUTCOME_COLUMNS]
        frames.append(s[keep].assign(plant=plant, model=label[0], dataset=label[2]))
    out = pd.concat(frames, ignore_index=True)
    # Row order: plants, cases, datasets and models as the metrics first list them, each dataset
    # with its learned models; then the fixed models in FIXED's order.
    first = {c: list(dict.fromkeys(metrics[c])) for c in ("plant", "case", "dataset", "model")}

    def rank(i):
        r = out.iloc[i]
        row = ((1, FIXED.index(r.model), 0) if r.model in FIXED else
               (0, first["dataset"].index(r.dataset), first["model"].index(r.model)))
        return (first["plant"].index(r.plant), first["case"].index(r.case), *row)

    out = out.iloc[sorted(range(len(out)), key=rank)]
    out = out[["plant", "case", "model", "dataset", "n_seeds", *columns,
               *(f"{c}_std" for c in columns), *OUTCOME_COLUMNS]].reset_index(drop=True)
    return split_rows(out)


def _columns(metrics: pd.DataFrame) -> list[str]:
    """COLUMNS, without the fixed-range torque error when the metrics predate it."""
    return [c for c in COLUMNS if c != "torque_error_fixed" or "torque_nrmse_fixed" in metrics]


def models_pairs(metrics: pd.DataFrame, targeted_joints, rng: np.random.Generator, *,
                 baseline: str, n_boot: int) -> pd.DataFrame:
    """pairs.csv rows of the models table, with ``model`` and ``plant`` filled in:

    - within each plant x learned model: ``baseline`` minus each other dataset (as the paper's
      report pairs them);
    - within each plant x dataset: each learned row minus LS on the same data and references
      (``model = <row>-ls``) and minus CAD only (``model = <row>-cad``), written with
      ``baseline = dataset = <dataset>`` (`prior_pairs`);
    - per plant, when catalyst_plus is among the datasets: it minus every other row (`_plus_pairs`).

    ``model`` holds row names (``pplm@residual``); `split_rows` makes the ``target`` column.
    """
    cells = _cells(metrics)
    learned = cells[~cells["model"].isin(FIXED)]
    rows = []
    for (plant, model), g in learned.groupby(["plant", "model"], sort=False):
        sub = g.drop(columns=["plant", "model", "dataset"]).rename(columns={"source": "dataset"})
        rows.append(paired_comparisons(sub, targeted_joints, rng, baseline=baseline, model=model,
                                       plant=plant, n_boot=n_boot, metrics_paired=MODELS_PAIRED))
    rows.append(prior_pairs(cells, targeted_joints, rng, n_boot))
    rows += [_plus_pairs(g, targeted_joints, rng, plant, n_boot)
             for plant, g in cells.groupby("plant", sort=False)]
    rows = [r for r in rows if len(r)]
    if not rows:
        return pd.DataFrame(columns=list(PAIR_COLUMNS))
    return pd.concat(rows, ignore_index=True)[list(PAIR_COLUMNS)]


# What every learned row is paired against on its own dataset: the LS model fitted to the same
# data, and the CAD model alone (which needs none): has the learner beaten its prior?
PRIORS = ("ls", "cad")


def prior_pairs(cells: pd.DataFrame, targeted_joints, rng: np.random.Generator,
                n_boot: int) -> pd.DataFrame:
    """Per plant, dataset and learned row: the row minus each of PRIORS present (LS on the same
    dataset, CAD only on the same seeds' references), every metric of PAIR_METRICS (the torque
    RMSE in N·m too); ``baseline = dataset``, ``model = <row>-<prior>``, the verdict naming the
    row ("residual PPLM lower")."""
    rows = []
    for plant, c in cells.groupby("plant", sort=False):
        fixed = c[c["model"] == "cad"]
        for (model, dataset), g in c[~c["model"].isin(FIXED)].groupby(["model", "source"],
                                                                       sort=False):
            for prior in PRIORS:
                other = (fixed if prior == "cad" else
                         c[(c["model"] == prior) & (c["source"] == dataset)])
                if model == prior or other.empty:
                    continue
                sub = pd.concat([g, other]).drop(columns=["plant", "dataset", "source"]).rename(
                    columns={"model": "dataset"})
                p = paired_comparisons(sub, targeted_joints, rng, baseline=model,
                                       model=f"{model}-{prior}", plant=plant, n_boot=n_boot)
                for col in ("verdict", "verdict_rank"):
                    p[col] = p[col].str.replace(model, SHORT.get(model, model), regex=False)
                rows.append(p.assign(baseline=dataset, dataset=dataset))
    rows = [r for r in rows if len(r)]
    return (pd.concat(rows, ignore_index=True) if rows
            else pd.DataFrame(columns=list(PAIR_COLUMNS)))


def _plus_pairs(cells: pd.DataFrame, targeted_joints, rng: np.random.Generator, plant: str,
                n_boot: int) -> pd.DataFrame:
    """One plant's ``catalyst_plus`` rows minus every other row of its table (each dataset x
    model and the fixed models), written with ``baseline = catalyst_plus``; ``model`` is the
    model when both rows share it, else ``<plus's model>-<other's>`` (e.g. ``pplm-ls``,
    ``pplm-cad``). No rows without catalyst_plus."""
    plus = [m for m in dict.fromkeys(cells["model"]) if m not in FIXED
            and ((cells["model"] == m) & (cells["source"] == PLUS)).any()]
    rows = []
    sub = cells.drop(columns=["plant", "model", "source"])  # dataset = "model:dataset"
    for model in plus:
        p = paired_comparisons(sub, targeted_joints, rng, baseline=f"{model}:{PLUS}",
                               n_boot=n_boot, metrics_paired=MODELS_PAIRED)
        if p.empty:
            continue
        other = p["dataset"].str.partition(":")
        same = other[0] == model
        p = p.assign(baseline=PLUS, dataset=other[2], plant=plant,
                     model=np.where(same, model, model + "-" + other[0]))
        p["verdict"] = p["verdict"].str.replace(f"{model}:{PLUS}", "CATALYST+", regex=False)
        # its rows against LS and CAD only on its own data are `prior_pairs`'
        rows.append(p[(p["dataset"] != PLUS) & (other[0] != "cad")])
    return pd.concat(rows, ignore_index=True) if rows else pd.DataFrame(columns=list(PAIR_COLUMNS))


def _case(case: str) -> str:
    return CASES[case][1].split(":")[0] if case in CASES else case


def _label(dataset: str, beyond: set) -> str:
    name = DATASET_LABELS.get(dataset, dataset)
    return f"{name} (beyond the paper)" if dataset in beyond else name


def _cell(row, col: str, d: int) -> str:
    mean, std = row[col], row[f"{col}_std"]
    failed = _failed_note(pd.DataFrame([row]), 0)
    if failed and failed[0]:
        return failed[1]
    text = "nan" if not np.isfinite(mean) else (
        f"{mean:.{d}f}" + (f" ± {std:.{d}f}" if row["n_seeds"] > 1 else ""))
    return text + (f" ({failed[1]})" if failed else "")


def models_markdown(summary: pd.DataFrame, plant: str, cases, beyond_paper, decimals: int) -> str:
    """One plant's models table: rows dataset x learned model, then the fixed models; per case
    torque nRMSE, the fixed-range torque nRMSE (when present), torque RMSE in N·m and C_FB (mean
    ± std over seeds)."""
    s = summary[summary["plant"] == plant]
    beyond = set(beyond_paper)
    cols = tuple(c for c in ("torque_error", "torque_error_fixed", "torque_rmse_nm",
                             "fb_torque_pct") if c in s.columns)
    head = ["Training data", "Model"] + [f"{_case(c)} {_HEAD[k]}" for c in cases for k in cols]
    n = int(s["n_seeds"].max())
    lines = [f"Models table, plant={plant} (mean ± std over {n} seed{'s' if n > 1 else ''}):",
             "", "| " + " | ".join(head) + " |", "|---|---|" + "---:|" * (len(head) - 2)]
    keys = ["model", "target", "dataset"]
    for model, target, dataset in s.drop_duplicates(keys)[keys].to_numpy():
        cells = []
        for c in cases:
            row = s[(s["model"] == model) & (s["target"] == target) & (s["dataset"] == dataset)
                    & (s["case"] == c)].iloc[0]
            cells += [_cell(row, k, 2 if k == "fb_torque_pct" else decimals) for k in cols]
        data = "none" if dataset == NO_DATASET else _label(dataset, beyond)
        name = row_name(model, target)
        lines.append(f"| {data} | {MODEL_LABELS.get(name, name)} | " + " | ".join(cells) + " |")
    lines += ["", "CAD only fills the learned model's slot with M̂_CAD(q) q̈: a learned model above "
              "it has learnt less than the URDF knows. The oracle fills it with the plant's own "
              "inverse dynamics at the reference: what is left is the feedback's share and the "
              "noise. Neither needs training data, so each shows once per plant."
              + (" Torque nRMSE, fixed range: the RMS error over the range of the plant's "
                 "noise-free compensated torque along the reference, the same for every row "
                 "(torque nRMSE divides by the range measured in the row's own run)."
                 if "torque_error_fixed" in cols else "")]
    return "\n".join(lines) + "\n"


def pairs_summary_markdown(pairs: pd.DataFrame, decimals: int) -> str:
    """The torque-error rows of pairs.csv: one line per comparison, case and plant."""
    # the rows against each dataset's priors are `priors_markdown`'s
    rows = pairs[(pairs["metric"] == "torque_error") & ~(pairs["baseline"] == pairs["dataset"])]
    lines = ["Paired torque-error differences (95 % Student t interval over seeds; full rows with "
             "every metric and the bootstrap check in pairs.csv):", "",
             "| Plant | Model | Case | Comparison | Mean difference | 95 % t CI | Verdict | n | "
             "Failed seeds | Signed-rank verdict (all seeds) |",
             "|---|---|---|---|---:|---:|---|---:|---:|---|"]
    for r in rows.itertuples():
        name = DATASET_LABELS.get
        mine, _, theirs = str(r.model).partition("-")
        mine = row_name(mine, str(r.target).partition("-")[0])
        if theirs:  # catalyst_plus against a row of another model (_plus_pairs)
            other = "" if theirs in FIXED else f"{name(r.dataset, r.dataset)}, "
            what = (f"{name(r.baseline, r.baseline)}, {MODEL_LABELS.get(mine, mine)} − "
                    f"{other}{MODEL_LABELS.get(theirs, theirs)}")
        else:
            what = f"{name(r.baseline, r.baseline)} − {name(r.dataset, r.dataset)}"
        model = "both" if theirs else MODEL_LABELS.get(mine, mine)
        ci = (r.verdict if is_undefined(r.verdict)  # fewer than two seeds: no interval
              else f"[{r.ci_low:+.{decimals}f}, {r.ci_high:+.{decimals}f}]")
        lines.append(f"| {r.plant} | {model} | {_case(r.case)} | {what} | {r.mean_diff:+.{decimals}f} | "
                     f"{ci} | {r.verdict} | "
                     f"{r.n_seeds} | {r.n_diverged_baseline} / {r.n_diverged_dataset} | "
                     f"{r.verdict_rank} |")
    lines += ["", "n: the seeds where neither side had a diverged or untrained run (the t "
              "interval's); failed seeds: the baseline's / the other's; the signed-rank verdict "
              "uses every seed and ranks a failed one worst."]
    return "\n".join(lines) + "\n"


def identification_markdown(ident: pd.DataFrame, decimals: int = 1) -> str:
    """Identification quality of the LS model (identification.csv): per plant and dataset the
    scaled base regressor's condition number (mean over seeds) and the relative standard
    deviation of each base parameter (%, mean over seeds)."""
    if ident.empty:
        return ""
    lines = []
    for plant, g in ident.groupby("plant", sort=False):
        datasets = list(dict.fromkeys(g["dataset"]))
        table = g.groupby(["parameter", "dataset"], sort=False)["rel_std_pct"].mean().unstack()
        cond = g.groupby("dataset", sort=False)["condition"].mean()
        lines += [f"LS identification quality, plant={plant}: condition number of the base "
                  "regressor with unit-norm columns, then 100 σ(β_i)/|β_i| per base parameter "
                  "(mean over seeds):", "",
                  "| | " + " | ".join(DATASET_LABELS.get(d, d) for d in datasets) + " |",
                  "|---|" + "---:|" * len(datasets),
                  "| condition number | " + " | ".join(f"{cond[d]:.2f}" for d in datasets) + " |"]
        for name in dict.fromkeys(g["parameter"]):
            lines.append(f"| {name} | " + " | ".join(f"{table.at[name, d]:.{decimals}f}"
                                                     for d in datasets) + " |")
        lines.append("")
    return "\n".join(lines)

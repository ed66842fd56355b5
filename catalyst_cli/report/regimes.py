"""The regime map of experiment=regimes: each axis's curves, the crossover against CAD only, a
verdict table per regime point and the summary that cites only what survives Holm's correction.

Pure functions like the rest of report/. The metrics frame is evaluate's metric rows with
``point, model, dataset, case, seed, fit`` (a point is ``paper`` or ``<axis>=<level>``; the fixed
models carry ``dataset = "-"``); an axis is a mapping (`stages.regimes.axis_specs`'): its name, key, CSV column,
levels, paper level, the point of each level, whether it is a side axis, its spacing,
datasets and (optional) the row order. The stage (stages/regimes.py) loads the artifacts
and writes the files.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from catalyst_cli.core.stats import holm, paired_t, t_interval
from catalyst_cli.report.models_table import (DATASET_LABELS, FIXED, MODEL_LABELS, NO_DATASET,
                                              _case, row_name, row_parts)
from catalyst_cli.report.tables import average_fits, per_seed, summarise

PAPER = "paper"  # the paper point's name: the base configuration, shared by every axis
METRIC = "torque_rmse_nm"  # what the crossover and the verdicts compare (N·m, pooled joints)
METRICS = ("torque_rmse_nm", "torque_error_fixed", "torque_error", "tracking_error",
           "fb_torque_pct")
ALPHA = 0.05
NEVER = "never in the range"
NOT_ESTABLISHED = "not established: no usable run at"
AXIS_HEAD = ("axis", "level", "dataset", "model", "target", "case", "n_seeds", "n_diverged",
             "n_runs", "n_not_collected", "n_saturated")
CROSSOVER_COLUMNS = ("axis", "model", "target", "dataset", "case", "crossover_level",
                     "mean_diff", "ci_low", "ci_high", "n_seeds", "separated_levels")
VERDICT_COLUMNS = ("point", "case", "model", "target", "best", "dataset", "against", "n_seeds",
                   "mean_diff", "ci_low", "ci_high", "p", "p_holm", "separated", "verdict")


def level_text(level) -> str:
    """A level as the report and the point names write it (``0.05``, ``10``, ``encoder``)."""
    return f"{level:g}" if isinstance(level, float) else str(level)


def point_name(axis: str, level) -> str:
    return f"{axis}={level_text(level)}"


def axis_column(key: str) -> str:
    """The CSV column named after an axis's key: its last part (plant.mismatch_scale ->
    mismatch_scale, sensing -> sensing)."""
    return key.rpartition(".")[2]


# -- per seed ------------------------------------------------------------------------------------

def _cells(metrics: pd.DataFrame) -> pd.DataFrame:
    """The EM fits of each (point, model, dataset) averaged (`average_fits`), the dataset column
    replaced by the label ``model:dataset``."""
    frames = []
    for (point, model, dataset), g in metrics.groupby(["point", "model", "dataset"], sort=False):
        cell = average_fits(g.drop(columns=["point", "model"]))
        frames.append(cell.assign(point=point, dataset=f"{model}:{dataset}"))
    return pd.concat(frames, ignore_index=True)


def _split_label(frame: pd.DataFrame) -> pd.DataFrame:
    label = frame["dataset"].str.partition(":")
    parts = [row_parts(m) for m in label[0]]
    return frame.assign(model=[k for k, _ in parts], target=[t for _, t in parts],
                        dataset=label[2])


def point_per_seed(metrics: pd.DataFrame, targeted: dict) -> pd.DataFrame:
    """One row per (point, model, target, dataset, case, seed): `report.tables.per_seed`'s means
    over the references, and ``failed`` (a diverged or never-trained run in that seed).
    ``targeted``: point -> Stage 1's targeted joints there."""
    cells = _cells(metrics)
    frames = []
    for point, g in cells.groupby("point", sort=False):
        ps = per_seed(g.drop(columns="point"), targeted[point])
        frames.append(_split_label(ps).assign(point=point))
    out = pd.concat(frames, ignore_index=True)
    return out.assign(failed=(out["n_diverged"] + out["n_not_collected"]) > 0)


def point_summary(metrics: pd.DataFrame, targeted: dict) -> pd.DataFrame:
    """Per (point, model, target, dataset, case): n_seeds, the run outcomes, and each metric's
    mean, ``_std`` and 95 % t interval over seeds (`report.tables.summarise`)."""
    cells = _cells(metrics)
    frames = []
    for point, g in cells.groupby("point", sort=False):
        s = summarise(g.drop(columns="point"), targeted[point])
        frames.append(_split_label(s).assign(point=point))
    return pd.concat(frames, ignore_index=True)


def mixture_parameters(n_components: int, dim: int) -> int:
    """The free parameters of a full-covariance Gaussian mixture: C - 1 weights, C means and C
    symmetric covariances in ``dim`` dimensions."""
    return (n_components - 1) + n_components * dim + n_components * dim * (dim + 1) // 2


def rows_per_parameter(n_rows: int, n_components: int, dim: int) -> float:
    """Training rows per free mixture parameter: how much data each parameter has."""
    return n_rows / mixture_parameters(n_components, dim)


# -- the axes ------------------------------------------------------------------------------------

def axis_table(summary: pd.DataFrame, axis: dict) -> pd.DataFrame:
    """``<axis>.csv``: AXIS_HEAD, the metrics of METRICS present and each ``_std``, the column
    named after the axis's key holding the level, then each metric's ``_ci_low``/``_ci_high``.
    One row per level x dataset x learner x case, the fixed models with dataset ``-``; a level
    at the paper point reads the paper point's rows (the same artifacts on every axis)."""
    metrics = [m for m in METRICS if m in summary.columns]
    frames = []
    for level in axis["levels"]:
        rows = summary[(summary["point"] == axis["points"][level_text(level)])
                       & summary["dataset"].isin([*axis["datasets"], NO_DATASET])]
        frames.append(rows.assign(axis=axis["name"], level=level_text(level),
                                  **{axis["column"]: level}))
    out = pd.concat(frames, ignore_index=True)
    # per level and case: the datasets in the axis's order, each with its learners, then the
    # fixed models
    data = [*axis["datasets"], NO_DATASET]
    names = [row_name(m, t) for m, t in zip(out["model"], out["target"])]
    rows = [*axis.get("rows", ()), *(n for n in dict.fromkeys(names)
                                     if n not in axis.get("rows", ()))]
    levels = [level_text(v) for v in axis["levels"]]
    cases = list(dict.fromkeys(out["case"]))
    rank = sorted(range(len(out)), key=lambda i: (
        levels.index(out.at[i, "level"]), cases.index(out.at[i, "case"]),
        data.index(out.at[i, "dataset"]), rows.index(names[i])))
    out = out.iloc[rank].reset_index(drop=True)
    ci = [f"{m}_{b}" for m in metrics for b in ("ci_low", "ci_high") if f"{m}_{b}" in out]
    columns = [*AXIS_HEAD, *metrics, *(f"{m}_std" for m in metrics)]
    if axis["column"] not in columns:
        columns.append(axis["column"])
    extra = ["rows_per_parameter"] if "rows_per_parameter" in out else []
    return out[columns + ci + extra].reset_index(drop=True)


# -- the crossover -------------------------------------------------------------------------------

def _paired(mine: pd.DataFrame, base: pd.DataFrame, metric: str = METRIC):
    """(diffs, seeds) of mine minus base, per seed, over the seeds where neither failed."""
    a, b = mine.set_index("seed"), base.set_index("seed")
    seeds = [s for s in a.index if s in b.index and not a.at[s, "failed"]
             and not b.at[s, "failed"]]
    return (a.loc[seeds, metric] - b.loc[seeds, metric]).to_numpy(dtype=float), seeds


def _interval(diff: np.ndarray) -> tuple[float, float, float]:
    if len(diff) == 0:
        return (np.nan,) * 3
    return t_interval(diff)


def crossover(per_seed_rows: pd.DataFrame, axis: str, levels) -> pd.DataFrame:
    """``crossover.csv``'s rows of one axis: per learned row, dataset and case, the smallest
    level from which the row's torque RMSE is separated below CAD only's at that level and at
    every higher one (the paired 95 % Student t interval over seeds lies below 0), else NEVER,
    or NOT_ESTABLISHED and the levels without a usable run where those break it.

    ``per_seed_rows``: columns level, model, target, dataset, case, seed, torque_rmse_nm, failed
    (CAD only: model ``cad``). ``levels``: the axis's levels in order. mean_diff, ci_low,
    ci_high and n_seeds are the row minus CAD only at the crossover level (at the highest level
    with a usable run when there is none); separated_levels lists every level where the
    interval is below 0."""
    order = [level_text(v) for v in levels]
    ps = per_seed_rows.assign(level=[level_text(v) for v in per_seed_rows["level"]])
    cad = ps[ps["model"] == "cad"]
    learned = ps[~ps["model"].isin(FIXED)]
    rows = []
    for (model, target, dataset, case), g in learned.groupby(
            ["model", "target", "dataset", "case"], sort=False):
        at = []
        for level in order:
            diff, seeds = _paired(g[g["level"] == level],
                                  cad[(cad["level"] == level) & (cad["case"] == case)])
            mean, lo, hi = _interval(diff)
            at.append({"mean_diff": mean, "ci_low": lo, "ci_high": hi, "n_seeds": len(seeds),
                       "below": len(seeds) >= 2 and bool(hi < 0)})
        start = next((i for i in range(len(at)) if all(c["below"] for c in at[i:])), None)
        usable = [i for i, c in enumerate(at) if c["n_seeds"]]
        lost = [lv for lv, c in zip(order, at) if not c["n_seeds"]]
        # a level with no usable run (the design diverged in collection there) cannot be
        # separated, so no crossover holds through it: said, rather than read as "never"
        level = (order[start] if start is not None
                 else f"{NOT_ESTABLISHED} {', '.join(lost)}" if lost else NEVER)
        cell = at[start if start is not None else (usable[-1] if usable else -1)]
        rows.append({"axis": axis, "model": model, "target": target, "dataset": dataset,
                     "case": case, "crossover_level": level,
                     **{k: cell[k] for k in ("mean_diff", "ci_low", "ci_high", "n_seeds")},
                     "separated_levels": ";".join(lv for lv, c in zip(order, at) if c["below"])})
    return pd.DataFrame(rows, columns=list(CROSSOVER_COLUMNS))


def axis_per_seed(ps: pd.DataFrame, axis: dict) -> pd.DataFrame:
    """The per-seed rows of an axis's points with its ``level`` (the paper point's rows for the
    paper level), restricted to the axis's datasets and the fixed models."""
    frames = [ps[(ps["point"] == axis["points"][level_text(v)])
                 & ps["dataset"].isin([*axis["datasets"], NO_DATASET])].assign(level=level_text(v))
              for v in axis["levels"]]
    return pd.concat(frames, ignore_index=True)


# -- the verdicts --------------------------------------------------------------------------------

def verdict_table(ps: pd.DataFrame, point: str, family) -> pd.DataFrame:
    """One regime point's verdict table: per case and learned row, the dataset of the lowest
    mean torque RMSE over seeds (``best``), and each physics-guided dataset of ``family`` there
    against it (or, when it is the best itself, against the best of the other designs): the
    paired mean difference (it minus the other) and 95 % t interval over seeds, the paired t
    test's p and Holm's adjusted p over every comparison of this table; ``separated``: Holm's
    p < 0.05. ``ps``: `point_per_seed`'s rows of the point."""
    rows = []
    learned = ps[~ps["model"].isin(FIXED)]
    for (case, model, target), g in learned.groupby(["case", "model", "target"], sort=False):
        ok = g[~g["failed"]]
        means = ok.groupby("dataset", sort=False)[METRIC].mean().dropna()
        if means.empty:
            continue
        best = str(means.idxmin())
        others = means[[d not in family for d in means.index]]
        for f in (d for d in family if d in means.index):
            against = best if f != best else (str(others.idxmin()) if len(others) else None)
            if against is None:
                continue
            diff, seeds = _paired(g[g["dataset"] == f], g[g["dataset"] == against])
            mean, lo, hi = _interval(diff)  # a one-seed mean too, as the crossover's
            p = paired_t(diff)[3]
            rows.append({"point": point, "case": case, "model": model, "target": target,
                         "best": best, "dataset": f, "against": against,
                         "n_seeds": len(seeds), "mean_diff": mean, "ci_low": lo, "ci_high": hi,
                         "p": p})
    out = pd.DataFrame(rows, columns=list(VERDICT_COLUMNS))
    if out.empty:
        return out
    # an untestable comparison (fewer than two seeds) counts in m, at p = 1, and has no p of its own
    out["p_holm"] = np.where(out["p"].isna(), np.nan, holm(out["p"].fillna(1.0).to_numpy()))
    out["separated"] = out["p_holm"] < ALPHA
    out["verdict"] = np.where(~out["separated"], "not separated",
                              np.where(out["mean_diff"] < 0, "lower", "higher"))
    return out


def unusable(ps: pd.DataFrame, family) -> dict[str, str]:
    """The physics-guided datasets of ``family`` with no usable learned run at a regime point,
    each with why: every seed's runs failed, and how ("the training run diverged in collection
    on 3 of 3 seeds, so no model was trained"). ``ps``: the point's `point_per_seed` rows."""
    out = {}
    learned = ps[~ps["model"].isin(FIXED)]
    for d in family:
        g = learned[learned["dataset"] == d]
        if g.empty or not g["failed"].all():
            continue
        n = g["seed"].nunique()
        by_seed = g.groupby("seed")[["n_not_collected", "n_diverged"]].sum()
        why = [what.format(f"{int((by_seed[c] > 0).sum())} of {n}")
               for c, what in (("n_not_collected", "the training run diverged in collection on "
                                                   "{} seeds, so no model was trained"),
                               ("n_diverged", "the evaluation diverged on {} seeds"))
               if (by_seed[c] > 0).any()]
        out[d] = "; ".join(why)
    return out


# -- Markdown ------------------------------------------------------------------------------------

def _row_label(model: str, target: str) -> str:
    name = row_name(model, target)
    return MODEL_LABELS.get(name, name)


def _data(d: str) -> str:
    return "none" if d == NO_DATASET else DATASET_LABELS.get(d, d)


def _ci(lo, hi, d: int = 3) -> str:
    return "n/a" if not (np.isfinite(lo) and np.isfinite(hi)) else f"[{lo:+.{d}f}, {hi:+.{d}f}]"


def axis_markdown(table: pd.DataFrame, axis: dict, cases) -> str:
    """An axis's torque RMSE [N·m] (mean ± std over seeds) per row and level, one table per
    case; the full rows are in ``<axis>.csv``."""
    levels = [level_text(v) for v in axis["levels"]]
    parts = []
    for case in cases:
        t = table[table["case"] == case]
        if t.empty:
            continue
        n = int(t["n_seeds"].max())
        paper = level_text(axis["paper"]) if axis["paper"] is not None else None
        notes = {**axis.get("notes", {}), **({paper: "paper"} if paper is not None else {})}
        head = ["Training data", "Model"] + [f"{lv} ({notes[lv]})" if lv in notes else lv
                                             for lv in levels]
        lines = [f"Axis `{axis['name']}` (`{axis['key']}`), {_case(case)}: torque RMSE [N·m], "
                 f"mean ± std over n = {n} seed{'s' if n != 1 else ''} ({axis['name']}.csv has "
                 "every metric):", "", "| " + " | ".join(head) + " |",
                 "|---|---|" + "---:|" * len(levels)]
        keys = ["dataset", "model", "target"]
        for dataset, model, target in t.drop_duplicates(keys)[keys].to_numpy():
            cells = []
            for lv in levels:
                r = t[(t["dataset"] == dataset) & (t["model"] == model) & (t["target"] == target)
                      & (t["level"] == lv)]
                if r.empty:
                    cells.append("")
                    continue
                cells.append(_cell(r.iloc[0]))
            lines.append(f"| {_data(dataset)} | {_row_label(model, target)} | "
                         + " | ".join(cells) + " |")
        parts.append("\n".join(lines) + "\n")
    parts.append(_rows_line(table, levels))
    return "\n".join(p for p in parts if p)


def _cell(r) -> str:
    """A level's mean ± std, with the runs that did not give a number (a training run that
    diverged in collection leaves its model untrained: "not collected") and those clipped by
    the actuator limits, out of the runs; "no usable run" where none is left to average."""
    outcomes = [f"{int(r[c])} {what}" for c, what in (
        ("n_diverged", "diverged"), ("n_not_collected", "not collected"),
        ("n_saturated", "saturated")) if r.get(c, 0)]
    if pd.isna(r[METRIC]):
        text = "no usable run"
    else:
        text = f"{r[METRIC]:.3f}" + (f" ± {r[METRIC + '_std']:.3f}"
                                     if r["n_seeds"] > 1 and pd.notna(r[METRIC + "_std"])
                                     else "")
    return text + (f" ({', '.join(outcomes)} of {int(r['n_runs'])} runs)" if outcomes else "")


def _rows_line(table: pd.DataFrame, levels) -> str:
    """The mixture rows' training rows per free parameter at each level, where they move."""
    if "rows_per_parameter" not in table:
        return ""
    t = table.dropna(subset=["rows_per_parameter"])
    t = t[t["case"] == t["case"].iloc[0]] if len(t) else t
    keys = ["dataset", "model", "target"]
    if t.empty or t.groupby(keys)["rows_per_parameter"].nunique().max() < 2:
        return ""
    cells = []
    for (dataset, model, target), g in t.groupby(keys, sort=False):
        by = dict(zip(g["level"], g["rows_per_parameter"]))
        cells.append(f"{_data(dataset)}, {_row_label(model, target)}: " + ", ".join(
            f"{lv}: {by[lv]:.0f}" for lv in levels if lv in by))
    return ("Training rows per free mixture parameter ((C − 1) + C·D + C·D(D + 1)/2 with "
            "D = 4 × joints; mean over seeds), per level: " + "; ".join(cells) + ".\n")


def crossover_markdown(cross: pd.DataFrame) -> str:
    if cross.empty:
        return ""
    lines = ["Crossover against CAD only: the smallest level from which the learner's torque "
             "RMSE is separated below CAD only's (paired 95 % t interval over seeds) at that "
             "level and every higher one; the difference is at that level (at the highest one "
             "when there is none). Each row is one interval per level, uncorrected for the "
             "number of rows (crossover.csv):", "",
             "| Axis | Model | Training data | Case | Crossover level | Mean difference [N·m] | "
             "95 % t CI | n | Levels separated |", "|---|---|---|---|---|---:|---:|---:|---|"]
    for r in cross.itertuples():
        lines.append(f"| {r.axis} | {_row_label(r.model, r.target)} | {_data(r.dataset)} | "
                     f"{_case(r.case)} | {r.crossover_level} | {_signed(r.mean_diff)} | "
                     f"{_ci(r.ci_low, r.ci_high)} | {r.n_seeds} | {r.separated_levels or '-'} |")
    return "\n".join(lines) + "\n"


def _chance(m: int) -> str:
    return (f"{m} comparison{'s' if m != 1 else ''}; chance alone would give "
            f"{ALPHA * m:.2f} false separations at 5 % among them uncorrected, so separated "
            "means Holm's adjusted p < 0.05 over this table")


def verdict_markdown(table: pd.DataFrame, point: str, what: str,
                     lost: dict[str, str] | None = None) -> str:
    """One regime point's verdict table; ``lost``: `unusable`'s physics-guided datasets of the
    point, said before it (they are in no comparison)."""
    said = "".join(f" {_data(d)} has no usable run: {why}." for d, why in (lost or {}).items())
    if table.empty:
        return (f"Verdicts at {what}: no comparison (no physics-guided dataset with a usable "
                f"run and another design to compare it with).{said}\n")
    lines = [f"Verdicts at {what}: for each learner the training data of the lowest mean "
             "torque RMSE, and each physics-guided dataset against it (against the best other "
             f"design where it is the best itself); {_chance(len(table))}:{said}", "",
             "| Case | Model | Best | Physics-guided | Against | n | Mean difference [N·m] | "
             "95 % t CI | p | Holm p | Verdict |",
             "|---|---|---|---|---|---:|---:|---:|---:|---:|---|"]
    for r in table.itertuples():
        lines.append(f"| {_case(r.case)} | {_row_label(r.model, r.target)} | {_data(r.best)} | "
                     f"{_data(r.dataset)} | {_data(r.against)} | {r.n_seeds} | "
                     f"{r.mean_diff:+.3f} | {_ci(r.ci_low, r.ci_high)} | {_p(r.p)} | "
                     f"{_p(r.p_holm)} | {r.verdict} |")
    return "\n".join(lines) + "\n"


def _signed(x, d: int = 3) -> str:
    return "n/a" if not np.isfinite(x) else f"{x:+.{d}f}"


def _p(p) -> str:
    return "n/a" if not np.isfinite(p) else f"{p:.3g}"


def summary_markdown(verdicts: pd.DataFrame, points: dict,
                     lost: dict[str, dict[str, str]] | None = None) -> str:
    """The one-page summary: when, if ever, physics-guided data helps, and for which learner,
    citing only the verdicts that hold under Holm's correction within their table, with n on
    every row. ``points``: point -> what it is (``plant.mismatch_scale=3``); ``lost``: point ->
    `unusable` there, said after the verdicts (a design that cannot be run is a result)."""
    n_tables = verdicts["point"].nunique() if len(verdicts) else 0
    held = verdicts[verdicts["separated"].astype(bool)] if len(verdicts) else verdicts
    lower = held[held["mean_diff"] < 0]
    higher = held[held["mean_diff"] >= 0]
    lines = ["## When does physics-guided data help?", "",
             f"{len(points)} regime points, {n_tables} verdict tables, {len(verdicts)} "
             f"comparisons of physics-guided data against the best design (torque RMSE in N·m, "
             f"paired over seeds). Chance alone would give about {ALPHA * len(verdicts):.1f} "
             "false separations at 5 % among them; this summary cites only the verdicts that "
             "hold under Holm's correction within their table.", ""]
    if lower.empty:
        lines.append("Physics-guided data is separated below the best other design nowhere in "
                     "this grid, for no learner.")
    else:
        where = sorted({points.get(p, p) for p in lower["point"]})
        learners = sorted({_row_label(m, t) for m, t in zip(lower["model"], lower["target"])})
        lines.append(f"Physics-guided data is separated below the best other design in "
                     f"{len(lower)} comparison{'s' if len(lower) != 1 else ''}: at "
                     f"{', '.join(where)}; for {', '.join(learners)}.")
    lines.append(f"It is separated above (worse than) the best design in {len(higher)} "
                 f"comparison{'s' if len(higher) != 1 else ''}; every other comparison is not "
                 "separated under Holm's correction.")
    for p, datasets in (lost or {}).items():
        for d, why in datasets.items():
            lines.append(f"At {points.get(p, p)}, {_data(d)} has no usable run: {why}; it is "
                         "in no comparison there.")
    if len(held):
        lines += ["", "| Regime point | Case | Model | Physics-guided | Against | n | "
                  "Mean difference [N·m] | 95 % t CI | Holm p | Verdict |",
                  "|---|---|---|---|---|---:|---:|---:|---:|---|"]
        for r in held.itertuples():
            lines.append(f"| {points.get(r.point, r.point)} | {_case(r.case)} | "
                         f"{_row_label(r.model, r.target)} | {_data(r.dataset)} | "
                         f"{_data(r.against)} | {r.n_seeds} | {r.mean_diff:+.3f} | "
                         f"{_ci(r.ci_low, r.ci_high)} | {_p(r.p_holm)} | {r.verdict} |")
    return "\n".join(lines) + "\n"

"""Tables I and II (paper Sec. IV-C): summaries of the evaluate metrics, as frames.

Pure functions: a long metrics frame goes in, summary frames come out; nothing here reads or writes
files. Rendering lives in `report.render`, the checks of the paper's claims in `report.verdicts`.

The metrics frame has one row per (case, dataset, seed, reference, joint) with the columns
`dataset, case, seed, reference, joint, torque_nrmse, tracking_nrmse, c_fb_pct`; `joint` 0 is all
joints combined, joints 1..dof are the single joints (the evaluate stage's `metrics.parquet`, one
per dataset, case and seed, stacked). nRMSE is Eq. 15, C_FB is Eq. 16 in percent. Optional
columns: `torque_rmse_nm` and `fb_rms_nm` (absolute torque error and feedback torque, N m),
`torque_nrmse_fixed` (the torque error over the reference's fixed range, the same denominator for
every model; summarised as `torque_error_fixed`), and `fit` (several EM fits per dataset and seed:
a cell averages them, reference by reference).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from catalyst_cli.core.stats import (bootstrap_paired, rank_verdict, t_interval,
                                     variance_components, verdict)
from catalyst_cli.errors import BadInput

__all__ = [
    "ABSOLUTE",
    "FIXED_RANGE",
    "CASES",
    "DATASETS",
    "LABELS",
    "METRICS",
    "ONE_SEED",
    "PAPER",
    "has_std",
    "is_undefined",
    "main_table",
    "marks",
    "PAIR_COLUMNS",
    "PAIR_METRICS",
    "paired_comparisons",
    "paper_summary",
    "per_joint_table",
    "per_seed",
    "summarise",
    "undefined",
    "variance_table",
]

DATASETS = ("catalyst", "spread", "ill_centered", "chirp", "cubic")
"""The training datasets in the paper's row order."""

LABELS = {
    "catalyst": "(Proposed) CATALYST",
    "spread": "Spread / RoM covering",
    "ill_centered": "ill-centered",
    "chirp": "Tukey-windowed chirp",
    "cubic": "Cubic",
}

CASES = {
    "case1": ("Table I", "Case 1: cubic reference"),
    "case2": ("Table II", "Case 2: sine reference"),
}

METRICS = ("torque_error", "tracking_error", "fb_torque_pct")
"""Table columns, each the mean over references of the joint-0 value of its source column."""

ABSOLUTE = ("torque_rmse_nm", "fb_rms_nm")
"""Absolute figures beside C_FB (N m), when the metrics carry them: C_FB alone misleads, since a
badly wrong feedforward forces an equally large feedback and reads about 50 %."""

FIXED_RANGE = {"torque_error_fixed": "torque_nrmse_fixed"}
"""The torque error over the reference's fixed range (joint 0: mean over joints, as Eq. 15),
when the metrics carry it: its denominator is the same for every model, so a feedforward that
makes the loop's torque swing wider does not read smaller."""

PAIR_METRICS = ("torque_error", "torque_error_targeted", "tracking_error", "fb_torque_pct",
                "torque_error_fixed", "torque_rmse_nm")
"""The metrics of the paired comparisons (the table's column names); the last two only when the
metrics carry them (`paired_comparisons` leaves out an optional one that is absent)."""

OPTIONAL_PAIRED = ("torque_error_fixed", "torque_rmse_nm", "fb_rms_nm")
"""Paired metrics that older metrics frames lack."""

PAIR_COLUMNS = ("case", "baseline", "dataset", "model", "plant", "metric", "mean_diff", "ci_low",
                "ci_high", "n_seeds", "verdict", "half_width", "boot_low", "boot_high",
                "n_references", "n_diverged_baseline", "n_diverged_dataset", "rank_p",
                "verdict_rank")
"""pairs.csv: the interface's eleven columns, then the half-width, the bootstrap check, and the
rank test over every seed (a seed where a side diverged or was never trained ranked worst)."""

OUTCOMES = ("n_runs", "n_diverged", "n_not_collected", "n_saturated", "n_not_converged")
"""Run counts of a cell (a run: one seed x fit x reference): all, diverged, never trained (their
collect diverged), saturated (a step clipped at an effort limit, diverged or not) and run with
a model whose EM stopped at max_iter unconverged (such a model is still evaluated). The metrics
of a cell are over its usable runs, those neither diverged nor untrained."""

_SOURCE = {"torque_error": "torque_nrmse", "tracking_error": "tracking_nrmse",
           "fb_torque_pct": "c_fb_pct"}
_REQUIRED = ("dataset", "case", "seed", "reference", "joint", *_SOURCE.values())
_KEY = ["case", "dataset", "seed", "reference", "joint"]

# (torque_error, tracking_error, fb_torque_pct) as printed in the paper's Tables I and II.
PAPER = {
    "case1": {
        "catalyst": (0.1039, 0.0049, 46.87),
        "spread": (3.1027, 0.0768, 48.59),
        "ill_centered": (1.2748, 0.0076, 43.32),
        "chirp": (0.2888, 0.0061, 45.67),
        "cubic": (0.1807, 0.0031, 49.06),
    },
    "case2": {
        "catalyst": (0.0431, 0.1487, 37.05),
        "spread": (0.0855, 0.1500, 41.41),
        "ill_centered": (0.0747, 0.1461, 36.46),
        "chirp": (0.1234, 0.1483, 57.23),
        "cubic": (0.0858, 0.1441, 56.03),
    },
}


def _dataset_order(names) -> list[str]:
    """The paper's row order; datasets the paper does not have follow, sorted."""
    names = list(dict.fromkeys(names))
    return [d for d in DATASETS if d in names] + sorted(n for n in names if n not in DATASETS)


def _check_metrics(metrics) -> pd.DataFrame:
    if not isinstance(metrics, pd.DataFrame):
        raise BadInput(f"metrics must be a pandas DataFrame, got {type(metrics).__name__}")
    missing = [c for c in _REQUIRED if c not in metrics.columns]
    if missing:
        raise BadInput(f"metrics lacks the columns {missing} (has {list(metrics.columns)})")
    if metrics.empty:
        raise BadInput("metrics is empty")
    optional = [c for c in (*ABSOLUTE, *FIXED_RANGE.values(), "fit") if c in metrics.columns]
    m = metrics.loc[:, [*_REQUIRED, *optional]].copy()
    for c, v in outcome_counts(metrics).items():
        m[c] = v
    joints = pd.to_numeric(m["joint"], errors="coerce")
    if joints.isna().any() or (joints % 1 != 0).any() or (joints < 0).any():
        bad = sorted(set(m["joint"][joints.isna() | (joints % 1 != 0) | (joints < 0)]))
        raise BadInput(f"joint values {bad} are not non-negative integers (0 = all joints)")
    m["joint"] = joints.astype(int)
    key = _KEY + (["fit"] if "fit" in m.columns else [])
    dup = m.duplicated(key)
    if dup.any():
        first = m.loc[dup, key].iloc[0].to_dict()
        raise BadInput(f"metrics holds {int(dup.sum())} duplicate rows, first {first}")
    if "fit" in m.columns:
        m = average_fits(m)
    # A fair comparison needs every dataset and seed of a case tested on the same references.
    for case, rows in m.groupby("case", sort=False):
        refs = rows.groupby(["dataset", "seed"])["reference"].agg(lambda s: tuple(sorted(set(s))))
        if refs.nunique() > 1:
            ref_sets = refs.value_counts()
            common = ref_sets.index[0]
            odd = refs[refs != common]
            raise BadInput(f"{case}: {odd.index[0]} (dataset, seed) was tested on references "
                           f"{list(odd.iloc[0])}, the others on {list(common)}")
        have0 = rows[rows["joint"] == 0].groupby(["dataset", "seed"])["reference"].nunique()
        n_refs = len(refs.iloc[0])
        short = have0.reindex(refs.index, fill_value=0)
        short = short[short < n_refs]
        if len(short):
            raise BadInput(f"{case}: (dataset, seed) {short.index[0]} lacks joint-0 rows for "
                           f"{n_refs - int(short.iloc[0])} of its {n_refs} references")
    return m


def average_fits(m: pd.DataFrame) -> pd.DataFrame:
    """The cell of several EM fits: per (case, dataset, seed, reference, joint), the mean over
    the usable fits (NaN propagates among them) and the run counts summed (OUTCOMES). Every cell
    must have the same number of fits."""
    n = m.groupby(["case", "dataset", "seed"])["fit"].nunique()
    if n.nunique() > 1:
        raise BadInput(f"(case, dataset, seed) cells have different numbers of fits: "
                       f"{sorted(set(n))}")
    m = m.assign(**outcome_counts(m)).drop(columns=[c for c in ("status", "saturation",
                                                               "not_converged")
                                                     if c in m.columns])
    values = [c for c in m.columns if c not in (*_KEY, "fit", *OUTCOMES)
              and not c.startswith("partial_")]
    return usable_mean(m, _KEY, values).reset_index()


def outcome_counts(metrics: pd.DataFrame) -> dict[str, pd.Series]:
    """OUTCOMES per row: carried over when the frame already counts them (averaged fits), else
    from metrics.parquet's ``status`` and ``saturation`` (absent: one ok run)."""
    if "n_runs" in metrics.columns:
        return {c: metrics[c].astype(int) for c in OUTCOMES}
    status = metrics["status"] if "status" in metrics.columns else pd.Series("ok", metrics.index)
    sat = metrics["saturation"] if "saturation" in metrics.columns else 0.0
    unconverged = (metrics["not_converged"] if "not_converged" in metrics.columns
                   else pd.Series(False, metrics.index))
    return {"n_runs": pd.Series(1, metrics.index),
            "n_diverged": (status == "diverged").astype(int),
            "n_not_collected": (status == "not_collected").astype(int),
            "n_saturated": (pd.Series(sat, metrics.index).fillna(0) > 0).astype(int),
            "n_not_converged": unconverged.fillna(False).astype(int)}


def usable_mean(frame: pd.DataFrame, groups: list[str], values: Sequence[str]) -> pd.DataFrame:
    """Per group: the mean of ``values`` over its usable rows (more runs than diverged or
    untrained ones; NaN propagates among them, NaN with none) and the OUTCOMES counts summed
    over all its rows. Indexed by ``groups`` in the frame's order."""
    counts = frame.groupby(groups, sort=False)[list(OUTCOMES)].sum()
    ok = frame[frame["n_runs"] > frame["n_diverged"] + frame["n_not_collected"]]
    means = ok.groupby(groups, sort=False)[list(values)].agg(_mean)
    return counts.join(means)


def _check_targeted(targeted_joints, joints_present) -> list[int]:
    try:
        tj = [int(j) for j in targeted_joints]
    except (TypeError, ValueError) as exc:
        raise BadInput(f"targeted_joints ({targeted_joints!r}) must be a list of ints") from exc
    if not tj:
        raise BadInput("targeted_joints is empty: Stage 1 targets at least one joint")
    if len(set(tj)) != len(tj) or any(j < 1 for j in tj):
        raise BadInput(f"targeted_joints ({tj}) must be distinct 1-based joint indices")
    absent = sorted(set(tj) - set(joints_present))
    if absent:
        raise BadInput(f"targeted joints {absent} have no per-joint rows in metrics "
                       f"(joints present: {sorted(joints_present)})")
    return tj


def _mean(values) -> float:
    # NaN propagates on purpose among usable runs; diverged and untrained runs are left out
    # before (usable_mean) and counted instead (OUTCOMES), so they show without poisoning a cell.
    return float(np.mean(np.asarray(values, dtype=float)))


def _std(values) -> float:
    v = np.asarray(values, dtype=float)
    # Sample std (ddof=1) over seeds; with one seed there is no spread to estimate, and it is
    # reported as 0 so that the marking rule (which adds spreads) degenerates to "lowest mean".
    return float(np.std(v, ddof=1)) if v.size > 1 else 0.0


def per_seed(metrics: pd.DataFrame, targeted_joints: Sequence[int]) -> pd.DataFrame:
    """One row per (case, dataset, seed): the means over the case's references.

    Columns: case, dataset, seed, torque_error, tracking_error, fb_torque_pct (joint-0 values),
    [torque_rmse_nm, fb_rms_nm, torque_error_fixed when present], torque_error_targeted (the per-joint torque nRMSE
    averaged over `targeted_joints`, 1-based, for each reference, then over references).
    Several EM fits of a cell are averaged first (`average_fits`).
    """
    return _per_seed(metrics, targeted_joints, ["case", "dataset", "seed"])


def per_reference(metrics: pd.DataFrame, targeted_joints: Sequence[int]) -> pd.DataFrame:
    """Like `per_seed` but one row per (case, dataset, seed, reference): what the bootstrap over
    seeds x references resamples."""
    return _per_seed(metrics, targeted_joints, ["case", "dataset", "seed", "reference"])


def _per_seed(metrics, targeted_joints, groups: list[str]) -> pd.DataFrame:
    m = _check_metrics(metrics)
    tj = _check_targeted(targeted_joints, set(m["joint"]) - {0})
    j0 = m[m["joint"] == 0].rename(columns={v: k for k, v in {**_SOURCE, **FIXED_RANGE}.items()})
    cols = (list(METRICS) + [c for c in ABSOLUTE if c in m.columns]
            + [k for k, v in FIXED_RANGE.items() if v in m.columns])
    out = usable_mean(j0, groups, cols)
    tgt = m[m["joint"].isin(tj)]
    ref_groups = list(dict.fromkeys([*groups, "reference"]))
    counts = tgt.groupby(ref_groups, sort=False)["joint"].nunique()
    if (counts < len(tj)).any():
        where = counts[counts < len(tj)].index[0]
        raise BadInput(f"(case, dataset, seed, reference) {where} lacks rows for some of the "
                       f"targeted joints {tj}")
    ok = tgt[tgt["n_runs"] > tgt["n_diverged"] + tgt["n_not_collected"]]
    ref_means = ok.groupby(ref_groups, sort=False)["torque_nrmse"].agg(_mean)
    out["torque_error_targeted"] = ref_means.groupby(level=groups, sort=False).agg(_mean)
    out = out.reset_index()
    if out["torque_error_targeted"].isna().any() and not ok["torque_nrmse"].isna().any() \
            and len(ok) and out["torque_error"].notna().all():
        raise BadInput(f"some (case, dataset, seed) have no rows for the targeted joints {tj}")
    return _sorted(out, groups)


def _sorted(frame: pd.DataFrame, by: list[str]) -> pd.DataFrame:
    rank = {d: i for i, d in enumerate(_dataset_order(frame["dataset"]))}
    tmp = frame.assign(_rank=frame["dataset"].map(rank))
    keys = ["_rank" if c == "dataset" else c for c in by]
    return tmp.sort_values(keys, kind="stable").drop(columns="_rank").reset_index(drop=True)


def _across_seeds(frame: pd.DataFrame, groups: list[str], columns: Sequence[str],
                  ci: bool = False) -> pd.DataFrame:
    """Mean, std (and t interval) over the seeds with a usable run; OUTCOMES summed over all
    seeds, with saturated_pct, the percentage of runs with a clipped step."""
    if "n_runs" not in frame.columns:
        frame = frame.assign(**{c: 1 if c == "n_runs" else 0 for c in OUTCOMES})
    everything = frame.groupby(groups, sort=False)
    usable = frame[frame["n_runs"] > frame["n_diverged"] + frame["n_not_collected"]]
    g = usable.groupby(groups, sort=False)
    out = everything[list(OUTCOMES)].sum().join(g[list(columns)].agg(_mean))
    # One usable seed out of several has no spread to report (0 is for a single-seed run).
    lone = (g.size().reindex(out.index).fillna(0) < 2) & (everything["seed"].nunique() > 1)
    for c in columns:
        out[f"{c}_std"] = g[c].agg(_std)
        out.loc[lone, f"{c}_std"] = np.nan
    if ci:  # the 95 % Student t interval of the mean over seeds (NaN with one seed)
        for c in columns:
            bounds = g[c].agg(lambda v: _interval(v.to_numpy(dtype=float)))
            out[f"{c}_ci_low"] = bounds.map(lambda b: b[0])
            out[f"{c}_ci_high"] = bounds.map(lambda b: b[1])
    out["saturated_pct"] = 100.0 * out["n_saturated"] / out["n_runs"]
    out.insert(0, "n_seeds", everything["seed"].nunique())
    return _sorted(out.reset_index(), groups)


def _interval(values: np.ndarray) -> tuple[float, float]:
    """The 95 % t interval of the mean; NaN with fewer than two values."""
    return t_interval(values)[1:] if values.size >= 2 else (np.nan, np.nan)


def summarise(metrics: pd.DataFrame, targeted_joints: Sequence[int]) -> pd.DataFrame:
    """Tables I/II numbers per (case, dataset): mean and std over seeds of the per-seed means.

    Per seed, each value is the mean over the case's test references (`per_seed`); across seeds
    the mean, the sample std (ddof=1; 0 with a single seed) and the 95 % Student t interval of
    the mean (NaN with a single seed). Columns: case, dataset, n_seeds, torque_error,
    tracking_error, fb_torque_pct, [torque_rmse_nm, fb_rms_nm, torque_error_fixed],
    torque_error_targeted, then each with `_std`, then each with `_ci_low` and `_ci_high`.
    """
    ps = per_seed(metrics, targeted_joints)
    cols = [*METRICS, *(c for c in (*ABSOLUTE, *FIXED_RANGE) if c in ps.columns),
            "torque_error_targeted"]
    return _across_seeds(ps, ["case", "dataset"], cols, ci=True)


def paper_summary() -> pd.DataFrame:
    """The paper's Tables I and II in the layout of `summarise` (one 'seed', no spread)."""
    rows = [{"case": case, "dataset": d, "n_seeds": 1,
             **dict(zip(METRICS, vals)), "torque_error_targeted": np.nan}
            for case, table in PAPER.items() for d, vals in table.items()]
    out = pd.DataFrame(rows)
    for c in [*METRICS, "torque_error_targeted"]:
        out[f"{c}_std"] = 0.0
    return out


def _check_summary(summary, case: str) -> pd.DataFrame:
    if case not in CASES:
        raise BadInput(f"case ({case!r}) must be one of {list(CASES)}")
    if not isinstance(summary, pd.DataFrame) or "case" not in summary.columns:
        raise BadInput("summary must be the DataFrame that summarise() returns")
    rows = summary[summary["case"] == case]
    if rows.empty:
        raise BadInput(f"summary holds no rows for {case} (cases: {sorted(set(summary['case']))})")
    return rows


def main_table(summary: pd.DataFrame, case: str) -> pd.DataFrame:
    """Table I (case1) or Table II (case2): one row per dataset in the paper's order.

    Columns: dataset, torque_error, tracking_error, fb_torque_pct, then `<metric>_std` only when
    several seeds ran, then torque_error_targeted (+ `_std` likewise), then paper_torque_error,
    paper_tracking_error, paper_fb_torque_pct (NaN for a dataset the paper does not have), then
    the outcome counts, the intervals, torque_error_fixed and the N·m figures (+ `_std`) when the
    metrics carry them.
    """
    rows = _check_summary(summary, case)
    rows = rows.set_index("dataset").loc[_dataset_order(rows["dataset"])]
    several = bool(rows["n_seeds"].max() > 1)
    cols = list(METRICS) + ([f"{c}_std" for c in METRICS] if several else [])
    cols += ["torque_error_targeted"] + (["torque_error_targeted_std"] if several else [])
    out = rows[cols].reset_index()
    paper = PAPER[case]
    for i, c in enumerate(METRICS):
        out[f"paper_{c}"] = [paper[d][i] if d in paper else np.nan for d in out["dataset"]]
    # Appended after the interface's columns: n, the run outcomes, the 95 % intervals, the
    # absolute figures.
    extra = ["n_seeds", "n_runs", "n_diverged", "n_not_collected", "saturated_pct",
             "n_not_converged"]
    absolute = [c for c in (*FIXED_RANGE, *ABSOLUTE) if c in rows.columns]
    for c in [*METRICS, "torque_error_targeted", *absolute]:
        if f"{c}_ci_low" in rows.columns and several:
            extra += [f"{c}_ci_low", f"{c}_ci_high"]
    for c in absolute:
        extra += [c] + ([f"{c}_std"] if several else [])
    tail = rows[extra].reset_index(drop=True)
    return pd.concat([out, tail], axis=1)


def has_std(table: pd.DataFrame) -> bool:
    """True when the table carries seed spreads (several seeds ran)."""
    return "torque_error_std" in table.columns


def marks(table: pd.DataFrame) -> pd.DataFrame:
    """Which cells are best or not separable from the best, per metric column.

    Returns a frame aligned with `table` (same index) with one column per metric present
    (torque_error, tracking_error, fb_torque_pct, torque_error_targeted and the paper_ columns),
    each holding "best", "close" or "". Lower is better in every column. "best": the lowest mean
    (all rows tied at it). "close": |mean - best mean| < sqrt(std_row^2 + std_best^2), i.e. the
    difference is smaller than the combined seed spread. Without std columns (one seed, or the
    paper's values) the spread is 0 and only the best is marked. NaN cells are never marked, nor
    are our cells of a row with a diverged or untrained run: its mean covers the runs that
    survived, which is no basis for "best".
    """
    columns = [c for c in [*METRICS, "torque_error_targeted", *FIXED_RANGE,
                           *(f"paper_{m}" for m in METRICS)] if c in table.columns]
    out = pd.DataFrame("", index=table.index, columns=columns)
    failed = np.zeros(len(table), bool)
    if "n_diverged" in table.columns:
        failed = (table["n_diverged"] + table["n_not_collected"]).to_numpy() > 0
    for c in columns:
        mean = table[c].to_numpy(dtype=float)
        if not c.startswith("paper_"):
            mean = np.where(failed, np.nan, mean)
        std_col = f"{c}_std"
        std = table[std_col].to_numpy(dtype=float) if std_col in table.columns else np.zeros_like(mean)
        if not np.isfinite(mean).any():
            continue
        best_val = np.nanmin(mean)
        best = mean == best_val
        b = int(np.flatnonzero(best)[0])
        spread = np.sqrt(std ** 2 + std[b] ** 2)
        close = ~best & (np.abs(mean - best_val) < spread)
        out.loc[best, c] = "best"
        out.loc[close, c] = "close"
    return out


def per_joint_table(metrics: pd.DataFrame) -> pd.DataFrame:
    """Per-joint torque nRMSE and C_FB: mean over the references that did not diverge, then mean
    (and std) over seeds.

    Columns: case, dataset, joint (1..dof), torque_nrmse, c_fb_pct, then torque_nrmse_std,
    c_fb_pct_std only when several seeds ran (sample std, 0 for a single seed), like main_table.
    A joint without a Stage 1 target can behave differently from the others and decide the
    joint-0 average; this table lets the reader see it.
    """
    m = _check_metrics(metrics)
    joints = m[m["joint"] >= 1]
    if joints.empty:
        raise BadInput("metrics holds no per-joint rows (joint >= 1)")
    cols = ["torque_nrmse", "c_fb_pct"]
    ps = usable_mean(joints, ["case", "dataset", "seed", "joint"], cols)
    out = _across_seeds(ps.reset_index(), ["case", "dataset", "joint"], cols)
    several = bool(out["n_seeds"].max() > 1)
    keep = ["case", "dataset", "joint", *cols] + ([f"{c}_std" for c in cols] if several else [])
    return out[keep]


def paired_comparisons(metrics: pd.DataFrame, targeted_joints: Sequence[int],
                       rng: np.random.Generator, *, baseline: str = "catalyst",
                       model: str = "pplm", plant: str = "default",
                       n_boot: int = 2000, metrics_paired: Sequence[str] = PAIR_METRICS
                       ) -> pd.DataFrame:
    """pairs.csv: baseline minus each other dataset, per seed on the same seed's references.

    For each case, dataset != baseline and metric of ``metrics_paired`` (PAIR_METRICS, or any
    column of `per_seed`, e.g. torque_rmse_nm): the per-seed differences of
    the per-seed means (`per_seed`), their mean and 95 % Student t interval over seeds, the
    verdict (`core.stats.verdict`), the half-width, and a percentile bootstrap over seeds x
    references (`core.stats.bootstrap_paired`, draws from ``rng``) as a check. Columns:
    PAIR_COLUMNS. With fewer than two paired seeds the intervals are NaN and the verdict reads
    "n/a (one seed)" (`undefined`); with one seed so do the rank test's p (NaN) and verdict.
    Without the baseline among the datasets there is nothing to pair: no rows.
    """
    ps = per_seed(metrics, targeted_joints)
    pr = per_reference(metrics, targeted_joints)
    metrics_paired = [c for c in metrics_paired if c in ps.columns or c not in OPTIONAL_PAIRED]
    if baseline not in set(ps["dataset"]):
        return pd.DataFrame(columns=list(PAIR_COLUMNS))
    label = LABELS.get(baseline, baseline).replace("(Proposed) ", "")
    label = "CATALYST" if baseline == "catalyst" else label
    rows = []
    for case in dict.fromkeys(ps["case"]):
        seeds_c = ps[ps["case"] == case]
        refs_c = pr[pr["case"] == case]
        base = seeds_c[seeds_c["dataset"] == baseline].set_index("seed")
        base_r = refs_c[refs_c["dataset"] == baseline].set_index(["seed", "reference"])
        for d in _dataset_order(seeds_c["dataset"]):
            if d == baseline:
                continue
            other = seeds_c[seeds_c["dataset"] == d].set_index("seed")
            seeds = sorted(set(base.index) & set(other.index))
            if seeds != sorted(base.index) or seeds != sorted(other.index):
                raise BadInput(f"{case}: {baseline} and {d} ran on different seeds "
                               f"({sorted(base.index)} vs {sorted(other.index)})")
            other_r = refs_c[refs_c["dataset"] == d].set_index(["seed", "reference"])
            refs = sorted(set(base_r.index.get_level_values("reference")))
            # A seed where either side had a diverged or untrained run has no paired value: the
            # t interval uses the others, and the rank test ranks that side worst there.
            fail_b = _failed(base.loc[seeds])
            fail_d = _failed(other.loc[seeds])
            clean = [s for s in seeds if not (fail_b[s] or fail_d[s])]
            for metric in metrics_paired:
                diff = (base.loc[clean, metric] - other.loc[clean, metric]).to_numpy(dtype=float)
                mean, lo, hi = t_interval(diff) if len(clean) else (np.nan,) * 3
                grid = np.array([[base_r.at[(s, r), metric] - other_r.at[(s, r), metric]
                                  for r in refs] for s in clean], dtype=float).reshape(-1,
                                                                                       len(refs))
                b_lo, b_hi = bootstrap_paired(grid, rng, n_boot=n_boot) if len(clean) else (
                    np.nan, np.nan)
                every = [np.nan if fail_b[s] and fail_d[s] else np.inf if fail_b[s] else
                         -np.inf if fail_d[s] else float(base.at[s, metric] - other.at[s, metric])
                         for s in seeds]
                # One seed has no spread: the t interval, the bootstrap and the rank test are
                # undefined, and "not separated" would claim a test that was not made.
                rank_p, rank_v = (rank_verdict(every, label) if len(seeds) >= 2 else
                                  (np.nan, undefined(len(seeds), len(seeds))))
                rows.append({"case": case, "baseline": baseline, "dataset": d, "model": model,
                             "plant": plant, "metric": metric, "mean_diff": mean, "ci_low": lo,
                             "ci_high": hi, "n_seeds": len(clean),
                             "verdict": verdict(lo, hi, label) if len(clean) >= 2 else
                             undefined(len(clean), len(seeds)), "half_width": (hi - lo) / 2,
                             "boot_low": b_lo, "boot_high": b_hi, "n_references": len(refs),
                             "n_diverged_baseline": int(fail_b.sum()),
                             "n_diverged_dataset": int(fail_d.sum()), "rank_p": rank_p,
                             "verdict_rank": rank_v})
    return pd.DataFrame(rows, columns=list(PAIR_COLUMNS))


ONE_SEED = "n/a (one seed)"
"""A statistic across seeds (interval, spread, test) that one seed cannot give."""


def undefined(n: int, n_all: int) -> str:
    """The verdict of a comparison over n paired seeds (of n_all) when n < 2: no interval."""
    if n_all < 2:
        return ONE_SEED
    return f"n/a ({n} of {n_all} seeds without a failed run)"


def is_undefined(text) -> bool:
    """Whether a verdict of pairs.csv is `undefined`'s: fewer than two seeds to test on."""
    return str(text).startswith("n/a")


def _failed(per_seed_rows: pd.DataFrame) -> pd.Series:
    """seed -> whether any run of the seed diverged or was never trained."""
    if "n_diverged" not in per_seed_rows.columns:
        return pd.Series(False, per_seed_rows.index)
    return (per_seed_rows["n_diverged"] + per_seed_rows["n_not_collected"]) > 0


def variance_table(metrics: pd.DataFrame, targeted_joints: Sequence[int]) -> pd.DataFrame:
    """Variance components of each table metric per (case, dataset): between seeds and between
    EM fits within a seed (`core.stats.variance_components`; within is NaN with one fit).

    ``metrics`` must carry a ``fit`` column (0 for everything when one fit ran). Columns: case,
    dataset, metric, n_seeds, n_fits, between_seeds_var, within_seed_var, between_seeds_sd,
    within_seed_sd.
    """
    if "fit" not in metrics.columns:
        raise BadInput("metrics lacks the fit column")
    frames = [per_seed(metrics[metrics["fit"] == f].drop(columns="fit"), targeted_joints)
              .assign(fit=f) for f in sorted(set(metrics["fit"]))]
    ps = pd.concat(frames, ignore_index=True)
    rows = []
    for (case, d), g in ps.groupby(["case", "dataset"], sort=False):
        for metric in ("torque_error", "torque_error_targeted", "tracking_error",
                       "fb_torque_pct"):
            grid = g.pivot(index="seed", columns="fit", values=metric).to_numpy(dtype=float)
            grid = grid[np.isfinite(grid).all(axis=1)]  # seeds with a diverged run drop out
            vc = variance_components(grid) if len(grid) else {
                "n_seeds": 0, "n_fits": g["fit"].nunique(), "between_seeds": np.nan,
                "within_seed": np.nan}
            rows.append({"case": case, "dataset": d, "metric": metric, "n_seeds": vc["n_seeds"],
                         "n_fits": vc["n_fits"], "between_seeds_var": vc["between_seeds"],
                         "within_seed_var": vc["within_seed"],
                         "between_seeds_sd": float(np.sqrt(vc["between_seeds"])),
                         "within_seed_sd": float(np.sqrt(vc["within_seed"]))})
    return _sorted(pd.DataFrame(rows), ["case", "dataset"])

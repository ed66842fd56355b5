"""Markdown of the paired comparisons (pairs.csv) and of the variance components."""

from __future__ import annotations

import numpy as np
import pandas as pd

from catalyst_cli.errors import BadInput
from catalyst_cli.report.tables import CASES, LABELS, ONE_SEED, is_undefined

__all__ = ["pairs_markdown", "variance_markdown"]

_METRIC_NAMES = {"torque_error": "Torque error", "torque_error_targeted": "Torque error, targeted",
                 "tracking_error": "Tracking error", "fb_torque_pct": "FB torque [%]",
                 "torque_error_fixed": "Torque error, fixed range",
                 "torque_rmse_nm": "Torque RMSE [N·m]"}


def _num(x: float, d: int) -> str:
    return "nan" if not np.isfinite(x) else f"{x:+.{d}f}"


def _p(p: float) -> str:
    return "nan" if not np.isfinite(p) else f"{p:.3g}"


def pairs_markdown(pairs: pd.DataFrame, case: str, decimals: int = 4) -> str:
    """One case's paired comparisons: baseline minus each dataset, per metric.

    Rows: dataset x metric. Columns: mean difference, 95 % Student t interval over the seeds where
    neither side diverged, its half-width, the bootstrap interval over seeds x references, the
    verdict, then the seeds where each side diverged and the signed-rank verdict over all seeds (a
    diverged seed ranked worst).
    """
    if not isinstance(pairs, pd.DataFrame) or "verdict" not in pairs.columns:
        raise BadInput("pairs must be the DataFrame that paired_comparisons() returns")
    rows = pairs[pairs["case"] == case]
    if rows.empty:
        raise BadInput(f"pairs holds no rows for {case}")
    base = rows["baseline"].iloc[0]
    n = int(rows["n_seeds"].max())
    name = CASES[case][0] if case in CASES else case
    failed = ("n_diverged_baseline" in rows.columns
              and bool((rows["n_diverged_baseline"] + rows["n_diverged_dataset"]).any()))
    one = bool((rows["verdict"] == ONE_SEED).all())
    count = ("one seed" if one else
             f"n = at most {n} seeds without a failed run; each row's n below" if failed
             else f"n = {n} seeds")
    lines = [f"Paired comparisons beside {name}: {LABELS.get(base, base)} minus each dataset, per "
             f"seed on the same references ({count})", "",
             "| Dataset | Metric | Mean difference | 95 % t CI | ± half-width | "
             "Bootstrap CI (seeds × references) | Verdict | n | Diverged (base / dataset) | "
             "Signed-rank verdict (all seeds) |",
             "|---|---|---:|---:|---:|---:|---|---:|---:|---|"]
    for r in rows.itertuples():
        d = 2 if r.metric == "fb_torque_pct" else decimals
        # fewer than two paired seeds: no interval (the verdict cell says why)
        na = "n/a" if is_undefined(r.verdict) else None
        rank = (r.verdict_rank if is_undefined(r.verdict_rank)
                else f"{r.verdict_rank} (p = {_p(r.rank_p)})")
        lines.append(f"| {LABELS.get(r.dataset, r.dataset)} | "
                     f"{_METRIC_NAMES.get(r.metric, r.metric)} | "
                     f"{'n/a' if r.n_seeds == 0 else _num(r.mean_diff, d)} | "
                     f"{na or f'[{_num(r.ci_low, d)}, {_num(r.ci_high, d)}]'} | "
                     f"{na or _num(r.half_width, d).lstrip('+')} | "
                     f"{na or f'[{_num(r.boot_low, d)}, {_num(r.boot_high, d)}]'} | {r.verdict} | "
                     f"{r.n_seeds} | {r.n_diverged_baseline} / {r.n_diverged_dataset} | "
                     f"{rank} |")
    lines += ["", "Negative: CATALYST's error is lower. The verdict reads the Student t interval "
              "over seeds (the paired seeds are the independent units); the bootstrap resamples "
              "seeds, then references within them, as a check. The half-width is what this "
              "design can resolve. n counts the seeds where neither side diverged; the "
              "signed-rank verdict (Wilcoxon, two-sided) uses every seed and ranks a diverged one "
              "worst, so a model that fails on its hardest seeds cannot read lower."
              + (" With one seed there is no spread across seeds to test against: the intervals, "
                 "the verdicts and the p-values are n/a, and the mean difference is that seed's."
                 if one else "")]
    return "\n".join(lines) + "\n"


def variance_markdown(variance: pd.DataFrame, n_fits: int, decimals: int = 4) -> str:
    """Variance components of the torque error per case and dataset: between seeds, and between
    EM fits within a seed (needs train.n_fits > 1)."""
    rows = variance[variance["metric"] == "torque_error"]
    lines = ["Variance components of the torque error (standard deviations; one-way ANOVA over "
             f"seeds × {n_fits} EM fit{'s' if n_fits > 1 else ''} per seed):", "",
             "| Case | Dataset | between seeds (sd) | between EM fits within a seed (sd) |",
             "|---|---|---:|---:|"]
    for r in rows.itertuples():
        within = ("n/a (one fit)" if not np.isfinite(r.within_seed_sd)
                  else f"{r.within_seed_sd:.{decimals}f}")
        between = (f"{r.between_seeds_sd:.{decimals}f}" if np.isfinite(r.between_seeds_sd)
                   else ONE_SEED if r.n_seeds == 1
                   else f"n/a ({r.n_seeds} seeds without a failed run)" if r.n_seeds < 2
                   else "nan")
        lines.append(f"| {r.case} | {LABELS.get(r.dataset, r.dataset)} | {between} | {within} |")
    if n_fits == 1:
        lines += ["", "With one fit per seed the between-seed figure also holds the EM-fit noise; "
                  "`train.n_fits=K` separates them (variance.csv has every metric)."]
    return "\n".join(lines) + "\n"

"""The catalogue: every artifact's file names, formats and schemas in one place.

As a Kedro data catalog does, a stage names a dataset (``"table.table_csv"``) and the catalogue
knows its file, how to write it (with the store's fsync) and what a reader checks on load. The
schemas are written down once for people in docs/interface.md; a test keeps the two in step.

    save(ctx.out, "table.per_joint_csv", frame)
    frame = load(built.path, "evaluate.metrics")
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from catalyst_cli.store.files import (CorruptArtifact, fsync_file, read_npz, read_parquet,
                                      write_npz, write_parquet)


@dataclass(frozen=True)
class Dataset:
    """One payload file of an artifact.

    ``file`` may hold ``{fields}`` (``table{n}.csv``); ``required`` lists the columns or arrays a
    load checks (fixed names only: per-joint columns are checked by the stage that knows the dof).
    """

    stage: str
    file: str
    format: str  # parquet | npz | csv | text
    schema: str
    required: tuple[str, ...] = ()
    nan_ok: tuple[str, ...] = ()  # columns where NaN records an outcome (a diverged run)
    nan_failed_only: tuple[str, ...] = ()  # of those, NaN only in a failed run's rows
    empty_ok: bool = False  # no rows records an outcome (a model that was never trained)


METRIC_COLUMNS = ("reference", "joint", "torque_nrmse", "tracking_nrmse", "c_fb_pct")
# A diverged or never-trained run's metrics are NaN, and every partial_* twin of a run that did
# not diverge (or the joint-0 C_FB of a run with no torque at all).
OUTCOME_NAN = ("torque_nrmse", "tracking_nrmse", "c_fb_pct", "torque_rmse_nm", "fb_rms_nm",
               "saturation", "torque_nrmse_fixed", "torque_range_fixed")
# NaN in these marks a failed run only: in a run that finished it is damage. (C_FB stays free:
# a run with no torque at all has none; nor the fixed range, NaN for joint 0 by definition.)
FAILED_ONLY = ("torque_nrmse", "tracking_nrmse", "torque_rmse_nm", "fb_rms_nm",
               "torque_nrmse_fixed")

CATALOG: dict[str, Dataset] = {
    "stage1.psi": Dataset("stage1", "psi.npz", "npz",
                          "weights (C,), means (C, d), covariances (C, d, d), q_joints, m_entries",
                          ("weights", "means", "covariances", "q_joints", "m_entries")),
    "stage1.samples": Dataset("stage1", "samples.parquet", "parquet",
                              "q<j> for each joint M depends on; M<i><j> for i <= j"),
    "stage1.aic": Dataset("stage1", "aic.parquet", "parquet",
                          "C, aic, aic_joint, aic_regression, loglik, n_params, e_em, e, rmse, "
                          "fit_s, loglik_joint, loglik_regression, n_iter",
                          ("C", "aic", "aic_joint", "aic_regression")),
    "stage2.trajectory": Dataset("stage2", "trajectory.parquet", "parquet",
                                 "t, q1..qn, qd1..qdn, qdd1..qddn", ("t",)),
    "stage2.alignment": Dataset("stage2", "alignment.npz", "npz",
                                "targets, fitted, fitted_target_init, dep_joints (OPCETs with "
                                "targets only)", ("targets", "fitted", "fitted_target_init")),
    "collect.dataset": Dataset("collect", "dataset.parquet", "parquet",
                               "t, q*, qd*, qdd*, tau* (Eq. 6), tau_applied* (clipped at the URDF effort)",
                               ("t",)),
    "train.model": Dataset("train", "model.npz", "npz",
                           "weights (C,), means (C, D), covariances (C, D, D), n_inputs",
                           ("weights", "means", "covariances", "n_inputs")),
    "evaluate.series": Dataset("evaluate", "series.parquet", "parquet",
                               "reference, t, q_ref*, qd_ref*, qdd_ref*, q*, qd*, qdd*, tau_ff*, "
                               "tau_fb*, tau*, tau_pred*", ("reference", "t"),
                               empty_ok=True),
    "evaluate.metrics": Dataset("evaluate", "metrics.parquet", "parquet",
                                ", ".join(METRIC_COLUMNS) + " (joint 0 = all joints combined), "
                                "torque_rmse_nm, fb_rms_nm, torque_nrmse_fixed, "
                                "torque_range_fixed, status, saturation, partial_*",
                                METRIC_COLUMNS, nan_ok=OUTCOME_NAN, nan_failed_only=FAILED_ONLY),
    "diagnose.diagnostics": Dataset("diagnose", "diagnostics.parquet", "parquet",
                                    "reference, joint (0 = all 9-D), oos_fraction, oos_fraction_9d, "
                                    "slow_test, slow_train, std_rms, torque_rmse, torque_nrmse, ...",
                                    ("reference", "joint"), nan_ok=("torque_nrmse",),
                                    empty_ok=True),
    "diagnose.along": Dataset("diagnose", "along.parquet", "parquet",
                              "reference, t, per joint: tau, tau_pred, std, distance",
                              ("reference", "t"), empty_ok=True),
    "table.metrics_all": Dataset("table", "metrics_all.parquet", "parquet",
                                 ", ".join(METRIC_COLUMNS) + ", dataset, case, seed",
                                 METRIC_COLUMNS + ("dataset", "case", "seed"),
                                 nan_ok=OUTCOME_NAN, nan_failed_only=FAILED_ONLY),
    "table.table_csv": Dataset("table", "table{n}.csv", "csv",
                               "dataset, torque_error, tracking_error, fb_torque_pct, then _std "
                               "columns when several seeds ran, torque_error_targeted (+ _std), "
                               "then paper_torque_error, paper_tracking_error, "
                               "paper_fb_torque_pct (the paper's arm only), then n_seeds, n_runs, "
                               "n_diverged, n_not_collected, saturated_pct, n_not_converged, the 95 % intervals, "
                               "torque_error_fixed (+ _std), the N·m figures",
                               ("dataset", "torque_error", "tracking_error", "fb_torque_pct")),
    "table.table_md": Dataset("table", "table{n}.md", "text", "Table n as Markdown"),
    "table.table_tex": Dataset("table", "table{n}.tex", "text", "Table n as a LaTeX tabular"),
    "table.per_joint_csv": Dataset("table", "per_joint.csv", "csv",
                                   "case, dataset, joint, torque_nrmse, c_fb_pct (+ _std)",
                                   ("dataset", "case", "joint")),
    "table.per_joint_md": Dataset("table", "per_joint.md", "text", "the per-joint table"),
    "table.verdicts": Dataset("table", "verdicts.md", "text",
                              "the paper's claims against ours (the paper's arm only)"),
    "table.tables": Dataset("table", "tables.md", "text", "what `catalyst table` prints"),
    "table.diagnostics": Dataset("table", "diagnostics.csv", "csv",
                                 "diagnose's rows of every dataset, case and seed",
                                 ("dataset", "seed", "case", "joint")),
    "table.diagnostics_correlations": Dataset("table", "diagnostics_correlations.csv", "csv",
                                              "Spearman correlation of each support measure "
                                              "with the torque nRMSE", ("case", "joint")),
    "table.pairs": Dataset("table", "pairs.csv", "csv",
                           "case, baseline, dataset, model, plant, metric, mean_diff, ci_low, "
                           "ci_high, n_seeds, verdict, then half_width, boot_low, boot_high, "
                           "n_references, n_diverged_baseline, n_diverged_dataset, rank_p, "
                           "verdict_rank", ("case", "baseline", "dataset", "model", "plant",
                                            "metric", "mean_diff", "ci_low", "ci_high",
                                            "n_seeds", "verdict")),
    "table.variance": Dataset("table", "variance.csv", "csv",
                              "variance components: between seeds, between EM fits in a seed",
                              ("case", "dataset")),
    "table.report": Dataset("table", "REPORT.md", "text",
                            "provenance, tables, figures, artifacts with build times"),
    "models.metrics_all": Dataset("models", "metrics_all.parquet", "parquet",
                                  ", ".join(METRIC_COLUMNS) + ", dataset, case, seed, fit, model, "
                                  "plant", METRIC_COLUMNS + ("dataset", "case", "seed", "fit",
                                                             "model", "plant"),
                                  nan_ok=OUTCOME_NAN, nan_failed_only=FAILED_ONLY),
    "models.table": Dataset("models", "models.csv", "csv",
                            "plant, case, model, target, dataset (- for cad/oracle), n_seeds, "
                            "torque_error, torque_rmse_nm, fb_torque_pct, tracking_error, "
                            "torque_error_fixed, each with _std", ("plant", "case", "model", "target", "dataset",
                                                    "torque_error")),
    "models.pairs": Dataset("models", "pairs.csv", "csv",
                            "table.pairs' columns and target next to model; model a kind, or "
                            "<kind>-ls / <kind>-cad for a learner minus a prior on one dataset",
                            ("case", "baseline", "dataset", "model", "target", "plant",
                                               "metric", "mean_diff", "ci_low", "ci_high")),
    "models.validation": Dataset("models", "validation.csv", "csv",
                                 "plant, model (row name), dataset, n_seeds, score (validation "
                                 "torque RMSE in N m, mean over seeds and cases), one per case",
                                 ("plant", "model", "dataset", "n_seeds", "score")),
    "models.picks": Dataset("models", "picks.csv", "csv",
                            "plant, model, among (all | catalyst), dataset, score, n_seeds: the "
                            "dataset the validation references pick",
                            ("plant", "model", "among", "dataset", "score", "n_seeds")),
    "models.family": Dataset("models", "family.csv", "csv",
                             "case, dataset, n_seeds, mean_diff, ci_low, ci_high, p, p_holm, "
                             "separated_below, model, plant, picked: the picked CATALYST-family "
                             "dataset minus every other design on test, Holm-corrected",
                             ("case", "dataset", "mean_diff", "p", "p_holm", "model", "plant",
                              "picked")),
    "models.identification": Dataset("models", "identification.csv", "csv",
                                     "plant, dataset, seed, parameter, rel_std_pct, condition, "
                                     "n_base (the LS model's quality)",
                                     ("plant", "dataset", "parameter", "rel_std_pct")),
    "models.tables": Dataset("models", "models.md", "text", "what `catalyst models` prints"),
    "models.report": Dataset("models", "REPORT.md", "text",
                             "provenance, the models tables, pairs, identification, artifacts"),
    "regimes.metrics_all": Dataset("regimes", "metrics_all.parquet", "parquet",
                                   ", ".join(METRIC_COLUMNS) + ", point, model, dataset, case, "
                                   "seed, fit", METRIC_COLUMNS + ("point", "model", "dataset",
                                                                  "case", "seed", "fit"),
                                   nan_ok=OUTCOME_NAN, nan_failed_only=FAILED_ONLY),
    "regimes.axis": Dataset("regimes", "{axis}.csv", "csv",
                            "axis, level, dataset, model, target, case, n_seeds, n_diverged, "
                            "the metrics and their _std, the column named after the axis key, "
                            "the metrics' _ci_low and _ci_high",
                            ("axis", "level", "dataset", "model", "target", "case", "n_seeds",
                             "n_diverged", "torque_rmse_nm", "torque_rmse_nm_std")),
    "regimes.crossover": Dataset("regimes", "crossover.csv", "csv",
                                 "axis, model, target, dataset, case, crossover_level, "
                                 "mean_diff, ci_low, ci_high, n_seeds, separated_levels",
                                 ("axis", "model", "target", "dataset", "case",
                                  "crossover_level", "mean_diff", "ci_low", "ci_high",
                                  "n_seeds")),
    "regimes.verdicts": Dataset("regimes", "verdicts.csv", "csv",
                                "point, case, model, target, best, dataset, against, n_seeds, "
                                "mean_diff, ci_low, ci_high, p, p_holm, separated, verdict",
                                ("point", "case", "model", "target", "best", "dataset",
                                 "against", "n_seeds", "mean_diff", "p", "p_holm",
                                 "separated")),
    "regimes.tables": Dataset("regimes", "regimes.md", "text", "what `catalyst regimes` prints"),
    "regimes.report": Dataset("regimes", "REPORT.md", "text",
                              "the summary, provenance, the axes, crossover, verdicts, figures, "
                              "artifacts"),
}


def entry(name: str) -> Dataset:
    try:
        return CATALOG[name]
    except KeyError:
        raise KeyError(f"no dataset {name!r} in the catalogue") from None


def path(folder: Path, name: str, **fields: Any) -> Path:
    """Where dataset ``name`` lives in an artifact folder."""
    return Path(folder) / entry(name).file.format(**fields)


def save(folder: Path, name: str, obj: Any, **fields: Any) -> Path:
    """Write ``obj`` as dataset ``name`` into ``folder`` (a build's temporary folder).

    parquet and csv take a DataFrame, npz a mapping of arrays, text a string (written as is).
    """
    ds, target = entry(name), path(folder, name, **fields)
    if ds.format == "parquet":
        write_parquet(obj, target)
    elif ds.format == "npz":
        write_npz(target, **obj)
    elif ds.format == "csv":
        obj.to_csv(target, index=False)
        fsync_file(target)
    elif ds.format == "text":
        target.write_text(obj)
        fsync_file(target)
    else:  # pragma: no cover - the catalogue above names every format
        raise ValueError(f"unknown format {ds.format!r}")
    return target


def load(folder: Path, name: str, *, extra: tuple[str, ...] = (), **fields: Any):
    """Read dataset ``name`` from an artifact folder, checking its required columns or arrays
    (plus ``extra``); CorruptArtifact naming the file otherwise."""
    ds, source = entry(name), path(folder, name, **fields)
    need = ds.required + tuple(extra)
    if ds.format == "parquet":
        return read_parquet(source, need, nan_ok=ds.nan_ok, nan_failed_only=ds.nan_failed_only,
                            empty_ok=ds.empty_ok)
    if ds.format == "npz":
        return read_npz(source, need)
    if ds.format == "csv":
        try:
            frame = pd.read_csv(source)
        except (OSError, ValueError) as exc:
            raise CorruptArtifact(f"{source}: unreadable CSV ({type(exc).__name__})") from exc
        missing = [c for c in need if c not in frame.columns]
        if missing:
            raise CorruptArtifact(f"{source}: missing columns {', '.join(missing)}")
        return frame
    try:
        return source.read_text()
    except OSError as exc:
        raise CorruptArtifact(f"{source}: unreadable ({type(exc).__name__})") from exc

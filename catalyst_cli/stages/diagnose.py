"""Diagnose: where a model fails and why, against where its training states lie.

Reads the dataset a model was trained on, the model and one evaluation (trajectory x case x
seed), and writes

- ``diagnostics.parquet``: per reference and joint, the out-of-support fraction of the measured
  test states (per-joint (q_j, qd_j, qdd_j) and all 9 coordinates), the median standardised
  distance and the threshold it is standardised by (scaled units), the fraction of slow states
  (|qd| < slow_qd, |qdd| < slow_qdd) in test and training data, the RMS GMR predictive standard
  deviation along the test states, and the torque error (nRMSE of Eq. 15 and RMSE in N m);
- ``along.parquet``: the same along time (support ratio, predictive std, measured and predicted
  compensated torque) for the report's overlays;
- figures: coverage (training vs test q, qd, qdd per joint), error (predicted vs measured torque
  over time, one reference), std (predictive std beside the actual error).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from catalyst_cli.pipeline.base import BuildContext, Job, Stage
from catalyst_cli.configured import (core_errors, joint_columns, limits, plain, read_states,
                                     robot_section)
from catalyst_cli.store import catalog
from catalyst_cli.store.files import CorruptArtifact

COLUMNS = ("case", "reference", "joint", "oos_fraction", "ratio_median", "threshold",
           "oos_fraction_9d", "ratio_median_9d", "threshold_9d", "slow_test", "slow_train", "std_rms", "torque_rmse",
           "torque_nrmse")


class Diagnose(Stage):
    name = "diagnose"
    version = 1
    reads = ("robot", "diagnose", "seed")
    machine_factors = ("blas",)  # the model's predictions round by the kernel (docs/machines.md)
    summary_fields = ("case", "oos_fraction", "oos_fraction_9d", "std_rms")

    def config(self, cfg):
        return {**super().config(cfg), "robot": robot_section(cfg)}

    def inputs(self, job: Job) -> dict[str, Job]:
        return {"collect": job.upstream("collect"), "train": job.upstream("train"),
                "evaluate": job.upstream("evaluate")}

    def build(self, ctx: BuildContext) -> dict:
        from catalyst_cli import models

        p = plain(ctx.cfg.diagnose)
        dof = len(ctx.cfg.robot.q_min)
        if ctx.inputs["train"].meta["summary"].get("status") == "not_collected":
            catalog.save(ctx.out, "diagnose.diagnostics", pd.DataFrame(
                columns=list(COLUMNS)))
            catalog.save(ctx.out, "diagnose.along", pd.DataFrame(columns=["reference", "t"]))
            return {"case": ctx.inputs["evaluate"].meta["summary"]["case"],
                    "status": "not_collected", "oos_fraction": None, "oos_fraction_9d": None,
                    "std_rms": None, "slow_train": []}
        _, train = read_states(catalog.path(ctx.inputs["collect"].path, "collect.dataset"), dof,
                               ("q", "qd", "qdd"))
        with core_errors("train", CorruptArtifact):
            # a residual PPLM too: its std is its GMR's, its mean the compensated torque
            model = models.load(catalog.path(ctx.inputs["train"].path, "train.model"), ctx.cfg)
        ev = ctx.inputs["evaluate"].path
        names = ("q", "qd", "qdd", "tau", "tau_pred")
        cols = ["reference", "t"] + [c for n in names for c in joint_columns(n, dof)]
        series = catalog.load(ev, "evaluate.series", extra=tuple(cols))
        metrics = catalog.load(ev, "evaluate.metrics")
        case = ctx.inputs["evaluate"].meta["summary"]["case"]
        with ctx.reporter.task(f"diagnose: {case}", None):
            rows, along = diagnose_case(train, series, metrics, limits(ctx.cfg), p, dof, case,
                                        model)
        catalog.save(ctx.out, "diagnose.diagnostics", rows)
        catalog.save(ctx.out, "diagnose.along", along)
        if p["figures"]:
            from catalyst_cli.report import diagnostics as fig

            test = {n: series[joint_columns(n, dof)].to_numpy() for n in ("q", "qd", "qdd")}
            fig.coverage(train, test, ctx.out / "coverage", title=ctx.cfg.trajectory.name)
            first = along[along.reference == along.reference.iloc[0]]
            fig.error({ctx.cfg.trajectory.name: first}, dof, ctx.out / "error")
            fig.std_beside_error(first, dof, ctx.out / "std")
        mean = rows.mean(numeric_only=True)
        return {"case": case, "oos_fraction": float(mean.oos_fraction),
                "oos_fraction_9d": float(mean.oos_fraction_9d), "std_rms": float(mean.std_rms),
                "slow_train": [float(v) for v in rows.groupby("joint").slow_train.first()]}


def diagnose_case(train: dict, series: pd.DataFrame, metrics: pd.DataFrame, lim: dict, p: dict,
                  dof: int, case: str, model) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Per reference and joint the support, slowness, predictive-std and error figures, and the
    same along time. ``train``: q, qd, qdd blocks (n, dof); ``series``: evaluate's series."""
    from catalyst_cli.core.diagnostics import slow_fraction, support_reference

    # Fixed units, the same for every dataset: half the range of motion, the rate limits. The
    # training set's own spread would stretch a fast dataset's units until it covered the slow
    # region in name.
    scale = np.concatenate([(lim["q_max"] - lim["q_min"]) / 2, lim["qd_max"], lim["qdd_max"]])
    X_train = np.hstack([train["q"], train["qd"], train["qdd"]])
    kw = {k: p[k] for k in ("n_blocks", "stride", "quantile")}
    per_joint = [support_reference(X_train[:, [j, dof + j, 2 * dof + j]], scale[[j, dof + j,
                                   2 * dof + j]], **kw) for j in range(dof)]
    full = support_reference(X_train, scale, **kw)
    slow_train = slow_fraction(train["qd"], train["qdd"], p["slow_qd"], p["slow_qdd"])
    # A diverged reference's series stop at the divergence: its error is the one up to there.
    indexed = metrics.set_index(["reference", "joint"])
    nrmse = indexed.torque_nrmse
    if "partial_torque_nrmse" in indexed.columns:
        nrmse = nrmse.fillna(indexed.partial_torque_nrmse)
    rows, along = [], []
    for ref, frame in series.groupby("reference", sort=False):
        blk = {n: frame[joint_columns(n, dof)].to_numpy() for n in ("q", "qd", "qdd", "tau",
                                                                     "tau_pred")}
        X = np.hstack([blk["q"], blk["qd"], blk["qdd"]])
        _, std = model.predict(X, return_std=True)
        r9 = full.ratio(X)
        slow = slow_fraction(blk["qd"], blk["qdd"], p["slow_qd"], p["slow_qdd"])
        out = {"reference": ref, "t": frame["t"].to_numpy(), "ratio_9d": r9}
        for j in range(dof):
            r = per_joint[j].ratio(X[:, [j, dof + j, 2 * dof + j]])
            err = blk["tau"][:, j] - blk["tau_pred"][:, j]
            rows.append({"case": case, "reference": ref, "joint": j + 1,
                         "oos_fraction": float(np.mean(r > 1)),
                         "ratio_median": float(np.median(r)),
                         "threshold": per_joint[j].threshold,
                         "oos_fraction_9d": float(np.mean(r9 > 1)),
                         "ratio_median_9d": float(np.median(r9)),
                         "threshold_9d": full.threshold,
                         "slow_test": float(slow[j]), "slow_train": float(slow_train[j]),
                         "std_rms": float(np.sqrt(np.mean(std[:, j] ** 2))),
                         "torque_rmse": float(np.sqrt(np.mean(err ** 2))),
                         "torque_nrmse": float(nrmse.loc[(ref, j + 1)])})
            out.update({f"ratio{j + 1}": r, f"tau_std{j + 1}": std[:, j],
                        f"tau{j + 1}": blk["tau"][:, j], f"tau_pred{j + 1}": blk["tau_pred"][:, j]})
        along.append(pd.DataFrame(out))
    return pd.DataFrame(rows, columns=list(COLUMNS)), pd.concat(along, ignore_index=True)


STAGE = Diagnose()


def report_section(ctx: BuildContext) -> tuple[str, list[tuple[str, str]]]:
    """The table's REPORT.md section on support (Markdown, figure captions), from its diagnose
    inputs; the error overlay shows each case's first reference of the first seed."""
    from catalyst_cli.report import diagnostics

    frames, along = [], {}
    first = ctx.cfg.seeds[0]
    for name, built in ctx.inputs.items():
        if not name.startswith("diagnose:"):
            continue
        _, dataset, case, seed = name.split(":")
        frames.append(catalog.load(built.path, "diagnose.diagnostics", extra=tuple(COLUMNS))
                      .assign(dataset=dataset, seed=int(seed)))
        if int(seed) == first and ctx.cfg.table.figures:  # the error overlay is a figure
            a = catalog.load(built.path, "diagnose.along")
            if len(a):  # a model that was never trained has no overlay
                along.setdefault(case, {})[dataset] = a[a.reference == a.reference.iloc[0]]
    if not frames:
        return "", []
    dof = len(ctx.cfg.robot.q_min)
    return diagnostics.section(pd.concat(frames, ignore_index=True), along, dof, ctx.out)

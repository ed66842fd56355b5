"""Support diagnostics: coverage, error and predictive-std figures, and the report
section that relates the out-of-support fraction to the torque error.

Pure: frames and arrays in, image files and Markdown out (the stages read the artifacts).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from scipy.stats import spearmanr

from catalyst_cli.report.figures import MAX_LINE, save, stride
from catalyst_cli.report.tables import LABELS
from catalyst_cli.store import catalog

__all__ = ["coverage", "error", "error_figure", "std_beside_error", "correlations", "section"]

_NAMES = {"q": "q [rad]", "qd": "qd [rad/s]", "qdd": "qdd [rad/s²]"}


def coverage(train: dict, test: dict, path, title: str = "") -> str:
    """Per joint (columns) and coordinate (rows q, qd, qdd): training vs test histograms.

    train, test : dicts with (n, dof) blocks q, qd, qdd. Writes <path>.png/.pdf; returns a caption.
    """
    dof = train["q"].shape[1]
    fig = Figure(figsize=(3.2 * dof, 7.5), layout="constrained")
    axes = fig.subplots(3, dof, squeeze=False)
    for r, name in enumerate(("q", "qd", "qdd")):
        for j in range(dof):
            ax = axes[r, j]
            a, b = train[name][:, j], test[name][:, j]
            bins = np.linspace(min(a.min(), b.min()), max(a.max(), b.max()), 60)
            ax.hist(a, bins=bins, density=True, histtype="stepfilled", alpha=0.45,
                    label="training")
            ax.hist(b, bins=bins, density=True, histtype="step", lw=1.5, color="k", label="test")
            ax.set_xlabel(f"{_NAMES[name].split()[0]}{j + 1} {_NAMES[name].split()[1]}")
            if j == 0:
                ax.set_ylabel("density")
    axes[0, 0].legend(fontsize=8)
    if title:
        fig.suptitle(f"{title}: training vs test states")
    save(fig, path)
    return (f"Coverage ({title}): per joint, the distribution of the training states (filled) "
            "and of the measured test states (line) in q, qd and qdd.")


def error(frames: dict[str, pd.DataFrame], dof: int, path, title: str = "") -> str:
    """Measured compensated torque (black) and each model's prediction over time, per joint.

    frames : name -> one reference's ``along`` rows (t, tau<j>, tau_pred<j>). The measured torque
    is drawn from the first frame (every dataset's plant run differs slightly; see the caption).
    """
    fig, caption = error_figure(frames, dof, title)
    save(fig, path)
    return caption


def error_figure(frames: dict[str, pd.DataFrame], dof: int, title: str = ""
                 ) -> tuple[Figure, str]:
    """`error`'s figure (the report's overlay) and caption, unsaved."""
    fig = Figure(figsize=(9, 2.3 * dof), layout="constrained")
    axes = fig.subplots(dof, 1, sharex=True, squeeze=False)[:, 0]
    first = next(iter(frames.values()))
    idx = stride(len(first), MAX_LINE)
    for j, ax in enumerate(axes, start=1):
        ax.plot(first.t.to_numpy()[idx], first[f"tau{j}"].to_numpy()[idx], color="k", lw=1.6,
                label="measured")
        for name, f in frames.items():
            k = stride(len(f), MAX_LINE)
            ax.plot(f.t.to_numpy()[k], f[f"tau_pred{j}"].to_numpy()[k], lw=0.9,
                    label=LABELS.get(name, name))
        ax.set_ylabel(f"τ{j} [N·m]")
    axes[-1].set_xlabel("t [s]")
    axes[0].legend(fontsize=7, ncol=3)
    if title:
        fig.suptitle(title)
    return fig, (f"Error ({title}): predicted against measured compensated torque over time, per "
            "joint (measured: the first model's closed-loop run; each model tracks the same "
            "reference, so the measured states differ slightly between them).")


def std_beside_error(frame: pd.DataFrame, dof: int, path, title: str = "") -> str:
    """Per joint: the GMR predictive std along the test states beside the actual |error|."""
    fig = Figure(figsize=(9, 2.3 * dof), layout="constrained")
    axes = fig.subplots(dof, 1, sharex=True, squeeze=False)[:, 0]
    idx = stride(len(frame), MAX_LINE)
    t = frame.t.to_numpy()[idx]
    for j, ax in enumerate(axes, start=1):
        err = np.abs(frame[f"tau{j}"] - frame[f"tau_pred{j}"]).to_numpy()[idx]
        ax.plot(t, err, color="C3", lw=0.8, label="|measured − predicted|")
        ax.plot(t, frame[f"tau_std{j}"].to_numpy()[idx], color="C0", lw=1.2,
                label="predictive std")
        ax.set_yscale("log")  # the std is often orders of magnitude below the error
        ax.set_ylabel(f"joint {j} [N·m]")
    axes[-1].set_xlabel("t [s]")
    axes[0].legend(fontsize=8)
    if title:
        fig.suptitle(title)
    save(fig, path)
    return (f"Predictive std ({title}): the GMR predictive standard deviation (law of total "
            "variance over the components) beside the actual torque error, per joint.")


def correlations(diag: pd.DataFrame) -> pd.DataFrame:
    """Spearman correlation of each support measure with the torque nRMSE.

    diag : rows of diagnostics.parquet (any datasets, cases, seeds). One row per (case, joint,
    measure): case "all" and joint 0 pool the rows (the nRMSE's normalisation differs between
    cases, so the within-case figures are the fairer test); rho, n.
    """
    out = []
    measures = ("oos_fraction", "ratio_median", "oos_fraction_9d", "ratio_median_9d",
                "slow_train", "std_rms")
    by_case = [("all", diag), *diag.groupby("case")]
    for case, rows in by_case:
        for joint, group in [(0, rows), *rows.groupby("joint")]:
            for m in measures:
                constant = group[m].nunique() < 2 or group.torque_nrmse.nunique() < 2
                rho = (np.nan if len(group) < 3 or constant  # undefined: no ranking to compare
                       else spearmanr(group[m], group.torque_nrmse).statistic)
                out.append({"case": case, "joint": int(joint), "measure": m, "rho": float(rho),
                            "n": len(group)})
    return pd.DataFrame(out)


def section(diag: pd.DataFrame, along: dict[str, dict[str, pd.DataFrame]], dof: int,
            out: Path, decimals: int = 3) -> tuple[str, list[tuple[str, str]]]:
    """The report's diagnostics section and its figures.

    diag : diagnostics.parquet rows with columns dataset, seed added.
    along : case -> dataset -> one reference's along rows (the error overlay per case).
    Returns (Markdown, [(figure name, caption)]); writes diagnostics.csv and the figures to out.
    """
    catalog.save(out, "table.diagnostics", diag)
    d = decimals
    n_seeds = diag.seed.nunique()
    lines = ["## Support diagnostics", "",
             "Out-of-support fraction: the share of measured test states whose nearest training "
             "state is farther than the 99th percentile of the training trajectory's own "
             "leave-one-block-out nearest-neighbour distances (units: half the range of motion, "
             "the rate limits); per joint in (q_j, qd_j, qdd_j), and in all 9 coordinates. "
             f"Slow: |qd| < 0.3 rad/s and |qdd| < 2 rad/s². Means over {n_seeds} seed(s) and the "
             "references.", "",
             "| case | dataset | joint | out of support | out of support (9-D) | slow, test | "
             "slow, training | pred. std [N·m] | torque RMSE [N·m] | torque nRMSE |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    mean = diag.groupby(["case", "dataset", "joint"], sort=False).mean(numeric_only=True)
    for (case, dataset, joint), r in mean.iterrows():
        lines.append(f"| {case} | {LABELS.get(dataset, dataset)} | {joint} | "
                     f"{r.oos_fraction:.{d}f} | {r.oos_fraction_9d:.{d}f} | {r.slow_test:.{d}f} | "
                     f"{r.slow_train:.{d}f} | {r.std_rms:.{d}f} | {r.torque_rmse:.{d}f} | "
                     f"{r.torque_nrmse:.{d}f} |")
    corr = correlations(diag)
    catalog.save(out, "table.diagnostics_correlations", corr)
    lines += ["", "Spearman correlation with the torque nRMSE over the (dataset, seed, reference, "
              "joint) rows of each case (per joint and pooled over the cases in "
              "`diagnostics_correlations.csv`):", ""]
    for case, rows in corr[(corr.joint == 0) & (corr.case != "all")].groupby("case"):
        r = rows.set_index("measure")
        lines.append(f"- {case} (n = {int(r.n.iloc[0])}): "
                     + ", ".join(f"{m} {r.rho[m]:+.2f}" for m in r.index))
    lines.append("")
    captions = []
    for case, frames in along.items():
        name = f"diag_error_{case}"
        captions.append((name, error(frames, dof, out / name, title=f"{case}, first reference, "
                                     "first seed, every dataset")))
    return "\n".join(lines), captions

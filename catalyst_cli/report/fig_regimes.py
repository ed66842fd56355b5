"""The regime map's figure of one axis: torque RMSE [N·m], fixed-range torque nRMSE, tracking
nRMSE and C_FB against the axis's levels, one line per training dataset x learner, the 95 % t
band over seeds, a row of panels per case. Built on a `matplotlib.figure.Figure` as
report/figures.py does; the levels are the ticks (at their values, or evenly spaced), so an
axis of whole-number levels ticks at whole numbers only."""

from __future__ import annotations

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from catalyst_cli.report import figures
from catalyst_cli.report.models_table import DATASET_LABELS, MODEL_LABELS, NO_DATASET, _case
from catalyst_cli.report.models_table import row_name
from catalyst_cli.report.regimes import level_text

PANELS = (("torque_rmse_nm", "torque RMSE [N·m]"),
          ("torque_error_fixed", "torque nRMSE, fixed range"),
          ("tracking_error", "tracking nRMSE"), ("fb_torque_pct", "C_FB [%]"))
STYLES = ("-", "--", ":", "-.")
MARKERS = ("o", "s", "^", "D", "v", "P")


def _positions(axis: dict) -> np.ndarray:
    if axis["spacing"] == "even":
        return np.arange(len(axis["levels"]), dtype=float)
    return np.asarray(axis["levels"], dtype=float)


def axis_figure(table: pd.DataFrame, axis: dict, cases) -> tuple[Figure, str]:
    """The figure of one axis from its ``<axis>.csv`` rows (`report.regimes.axis_table`), and
    its caption."""
    panels = [(m, label) for m, label in PANELS if m in table.columns]
    cases = [c for c in cases if (table["case"] == c).any()]
    x = _positions(axis)
    levels = [level_text(v) for v in axis["levels"]]
    keys = table.drop_duplicates(["dataset", "model", "target"])[["dataset", "model", "target"]]
    datasets = list(dict.fromkeys(keys["dataset"]))
    rows = list(dict.fromkeys(zip(keys["model"], keys["target"])))
    fig = Figure(figsize=(3.0 * len(panels), 2.6 * len(cases) + 1.4), layout="constrained")
    grid = np.atleast_2d(fig.subplots(len(cases), len(panels), squeeze=False))
    colours = {d: f"C{i % 10}" for i, d in enumerate(datasets)}
    for i, case in enumerate(cases):
        t = table[table["case"] == case]
        for j, (metric, label) in enumerate(panels):
            ax = grid[i, j]
            for dataset, model, target in keys.to_numpy():
                r = t[(t["dataset"] == dataset) & (t["model"] == model)
                      & (t["target"] == target)].set_index("level").reindex(levels)
                if r[metric].isna().all():
                    continue
                k = rows.index((model, target))
                name = row_name(model, target)
                ax.plot(x, r[metric].to_numpy(dtype=float), ls=STYLES[k % len(STYLES)],
                        marker=MARKERS[k % len(MARKERS)], ms=3, lw=1.2,
                        color="k" if dataset == NO_DATASET else colours[dataset],
                        label=(MODEL_LABELS.get(name, name) if dataset == NO_DATASET else
                               f"{DATASET_LABELS.get(dataset, dataset)}, "
                               f"{MODEL_LABELS.get(name, name)}"))
                lo, hi = f"{metric}_ci_low", f"{metric}_ci_high"
                if lo in r and r[lo].notna().any():
                    ax.fill_between(x, r[lo].to_numpy(dtype=float), r[hi].to_numpy(dtype=float),
                                    color="k" if dataset == NO_DATASET else colours[dataset],
                                    alpha=0.12, lw=0)
            ax.set_xticks(x, levels)  # the levels themselves: no tick between two of them
            ax.tick_params(labelsize=7)
            ax.set_title(f"{_case(case)}: {label}", fontsize=8)
            ax.grid(alpha=0.3)
            if i == len(cases) - 1:
                ax.set_xlabel(axis["key"], fontsize=8)
    handles, labels = grid[0, 0].get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="outside lower center", ncols=3, fontsize=6)
    n = int(table["n_seeds"].max()) if len(table) else 0
    paper = (f"; the paper point is {axis['key']}={level_text(axis['paper'])}"
             if axis["paper"] is not None else "")
    caption = (f"Regime axis `{axis['name']}`: torque RMSE [N·m], fixed-range torque nRMSE, "
               f"tracking nRMSE and C_FB against {axis['key']} ({', '.join(levels)}){paper}; "
               f"one line per training dataset x learner (CAD only and the oracle in black), "
               f"95 % t bands over n = {n} seed{'s' if n != 1 else ''}.")
    return fig, caption


def axis_plot(table: pd.DataFrame, axis: dict, cases, path) -> str:
    """`axis_figure`, written to ``<path>.png`` and ``<path>.pdf``; returns the caption."""
    fig, caption = axis_figure(table, axis, cases)
    figures.save(fig, path)
    return caption

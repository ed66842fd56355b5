"""Figures 3(b), 3(c), 5 and 6 of the paper (Fig. 3(a) is in `report.fig_inertia`).

Each function takes arrays, writes `<path>.png` and `<path>.pdf` and returns a one-line caption;
its `*_figure` twin returns the unsaved Figure and the caption (what the layout checks draw).
`paper=False` (a robot other than the paper's arm) leaves the paper's numbers out of titles and
captions.
Figures are built on `matplotlib.figure.Figure` objects, never through pyplot's global state, so
the functions are safe to call from worker processes and leave no figure open.
Large point clouds are thinned by an even stride before plotting and drawn rasterized, which keeps
each figure under a couple of seconds and the PDF small at 180,001 samples.
"""

from __future__ import annotations

import itertools
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

# The Agg backend writes files without a display. Switching the backend after pyplot has been
# imported would close the user's open figures, so a session that already chose one keeps it
# (savefig picks the right canvas per format either way).
if "matplotlib.pyplot" not in sys.modules:
    matplotlib.use("Agg")

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator
from scipy.optimize import linear_sum_assignment

from catalyst_cli.errors import BadInput
from catalyst_cli.store.files import write_figure

__all__ = ["PAPER_FIGURES", "fig3b", "fig3b_figure", "fig3c", "fig3c_figure", "fig5",
           "fig5_figure", "fig6", "fig6_figure", "save", "stride"]

PAPER_FIGURES = {
    "fig3a_rmse": 5.64e-8,       # Stage 1 inertia regression RMSE
    "fig3c_rmse": 0.0674,        # rad, GMM means of the OPCET vs the Stage 1 targets
    "c_star": 27, "c_range": (5, 40),
    "fig6_rmse": {0.0: 0.081, 0.2: 0.067, 2.0: 0.144},
}
"""The numbers the paper prints in the captions and text of Figs. 3, 5 and 6."""

MAX_SCATTER = 20_000
MAX_LINE = 6_000


def stride(n: int, max_points: int) -> np.ndarray:
    """Indices of at most `max_points` evenly spaced samples out of n (all of them if fewer)."""
    if n <= max_points:
        return np.arange(n)
    return np.unique(np.linspace(0, n - 1, max_points).round().astype(int))


def save(fig: Figure, path) -> tuple[Path, Path]:
    """Write `<path>.png` (150 dpi) and `<path>.pdf`; a .png/.pdf suffix on `path` is dropped."""
    path = Path(path)
    if path.suffix.lower() in (".png", ".pdf"):
        path = path.with_suffix("")
    path.parent.mkdir(parents=True, exist_ok=True)
    png, pdf = path.with_name(path.name + ".png"), path.with_name(path.name + ".pdf")
    write_figure(fig, png, dpi=150)
    write_figure(fig, pdf, dpi=150, metadata={"CreationDate": None})  # byte-identical reruns
    return png, pdf


def as_2d(name: str, a, ncols: int | None = None, *, min_rows: int = 1) -> np.ndarray:
    """`a` as a finite float array of shape (n, ncols); 1-D input becomes one column."""
    a = np.asarray(a, dtype=float)
    if a.ndim == 1:
        a = a[:, None]
    if a.ndim != 2 or a.shape[0] < min_rows or (ncols is not None and a.shape[1] != ncols):
        want = f"(n >= {min_rows}, {ncols if ncols is not None else 'k'})"
        raise BadInput(f"{name} has shape {a.shape}, expected {want}")
    if not np.isfinite(a).all():
        raise BadInput(f"{name} holds {int((~np.isfinite(a)).sum())} non-finite values")
    return a


def _minmax_decimate(t: np.ndarray, y: np.ndarray, max_points: int):
    """Keep each bucket's min and max, in time order, so thinning never hides an excursion."""
    n = t.size
    if n <= max_points:
        return t, y
    edges = np.linspace(0, n, max_points // 2 + 1).astype(int)
    idx = []
    for a, b in itertools.pairwise(edges):
        seg = y[a:b]
        i, j = a + int(np.argmin(seg)), a + int(np.argmax(seg))
        idx += [min(i, j), max(i, j)]
    idx = np.unique(idx)
    return t[idx], y[idx]


def fig3b(t, q, q_min, q_max, path, *, joint_names: Sequence[str] | None = None) -> str:
    """Fig. 3(b): the OPCET q(t), one subplot per joint, the RoM limits dashed.

    t : (N,) s. q : (N, dof) rad. q_min, q_max : scalars or (dof,) rad.
    joint_names : labels, default q1..q<dof>.
    """
    fig, caption = fig3b_figure(t, q, q_min, q_max, joint_names=joint_names)
    save(fig, path)
    return caption


def fig3b_figure(t, q, q_min, q_max, *, joint_names: Sequence[str] | None = None
                 ) -> tuple[Figure, str]:
    """`fig3b`'s figure and caption, unsaved."""
    t = np.asarray(t, dtype=float).ravel()
    q = as_2d("q", q, min_rows=2)
    if t.size != q.shape[0]:
        raise BadInput(f"t has {t.size} samples but q has {q.shape[0]}")
    dof = q.shape[1]
    lo = np.broadcast_to(np.asarray(q_min, dtype=float), (dof,))
    hi = np.broadcast_to(np.asarray(q_max, dtype=float), (dof,))
    if np.any(lo >= hi):
        raise BadInput(f"q_min ({lo.tolist()}) must be below q_max ({hi.tolist()})")
    names = list(joint_names) if joint_names is not None else [f"q{j + 1}" for j in range(dof)]
    if len(names) != dof:
        raise BadInput(f"joint_names has {len(names)} names for {dof} joints")
    fig = Figure(figsize=(7.0, 1.6 * dof + 0.6), layout="constrained")
    axes = fig.subplots(dof, 1, sharex=True, squeeze=False)[:, 0]
    for j, ax in enumerate(axes):
        tt, yy = _minmax_decimate(t, q[:, j], MAX_LINE)
        ax.plot(tt, yy, color="tab:blue", lw=0.8)
        for b in (lo[j], hi[j]):
            ax.axhline(b, color="k", ls="--", lw=0.8)
        pad = 0.08 * (hi[j] - lo[j])
        ax.set_ylim(min(lo[j], q[:, j].min()) - pad, max(hi[j], q[:, j].max()) + pad)
        ax.set_ylabel(f"{names[j]} [rad]")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    axes[0].set_title("Fig. 3(b): OPCET joint trajectory (dashed: RoM limits)")
    over = float(np.max(np.maximum(q - hi, lo - q)))
    inside = (f"all samples inside the RoM (closest approach {-over:.3g} rad)" if over <= 0
              else f"leaves the RoM by up to {over:.3g} rad")
    return fig, (f"Fig. 3(b): OPCET over {t[-1] - t[0]:.4g} s ({t.size} samples, {dof} "
                 f"joints); dashed lines are the RoM limits; {inside}.")


def match(targets: np.ndarray, fitted: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Hungarian matching of fitted means to targets by Euclidean distance: (rows, cols)."""
    d = np.linalg.norm(targets[:, None, :] - fitted[None, :, :], axis=-1)
    return linear_sum_assignment(d)


def _pair_lines(ax, a: np.ndarray, b: np.ndarray) -> None:
    """One line from each a[i] to b[i], (k, 2) each, drawn as a single NaN-separated path."""
    xy = np.full((3 * len(a), 2), np.nan)
    xy[0::3], xy[1::3] = a, b
    ax.plot(xy[:, 0], xy[:, 1], color="0.2", lw=0.8, label="Hungarian matching")


def _cluster_panel(ax, q_dep, targets, fitted, *, names, extra=None) -> None:
    """Gray trajectory, red x targets, blue o fitted means, lines joining matched pairs.

    For more than two dependent joints the first two are drawn (a projection); for one, the
    trajectory's histogram with the means on the axis.
    """
    dq = q_dep.shape[1]
    idx = stride(q_dep.shape[0], MAX_SCATTER)
    if dq == 1:
        counts, _, _ = ax.hist(q_dep[:, 0], bins=60, color="0.7", density=True,
                               label="trajectory")
        below = -0.06 * float(counts.max())  # the means sit just under the histogram
        zt, zf = np.full(len(targets), below), np.full(len(fitted), below)
        rows, cols = match(targets, fitted)
        _pair_lines(ax, np.c_[targets[rows, 0], zt[rows]], np.c_[fitted[cols, 0], zf[cols]])
        ax.plot(targets[:, 0], zt, "x", color="red", ms=7, mew=1.6, label="target (Stage 1)")
        ax.plot(fitted[:, 0], zf, "o", mfc="none", color="blue", ms=6, label="fitted GMM mean")
        if extra is not None:
            ax.plot(extra[:, 0], np.full(len(extra), 2 * below), "D", mfc="none",
                    color="purple", ms=4, label="fitted, EM started at targets")
        ax.set_ylim(bottom=3 * below)
        ax.set_xlabel(f"{names[0]} [rad]")
        ax.set_ylabel("density")
    else:
        ax.scatter(q_dep[idx, 0], q_dep[idx, 1], s=1, color="0.7", lw=0, rasterized=True,
                   label="trajectory")
        rows, cols = match(targets, fitted)  # on all dq coordinates, drawn in the first two
        _pair_lines(ax, targets[rows, :2], fitted[cols, :2])
        ax.plot(targets[:, 0], targets[:, 1], "x", color="red", ms=7, mew=1.6,
                label="target (Stage 1)")
        ax.plot(fitted[:, 0], fitted[:, 1], "o", mfc="none", color="blue", ms=6,
                label="fitted GMM mean")
        if extra is not None:
            ax.plot(extra[:, 0], extra[:, 1], "D", mfc="none", color="purple", ms=4,
                    label="fitted, EM started at targets")
        ax.set_xlabel(f"{names[0]} [rad]")
        ax.set_ylabel(f"{names[1]} [rad]")
        ax.set_aspect("equal", adjustable="box")
    ax.grid(alpha=0.3)


def settle(fig: Figure) -> Figure:
    """Lay out a figure with equal-aspect axes once before it is saved: constrained layout
    places such axes by their size before the aspect shrinks them, and a single draw (what
    savefig makes) can leave their titles above the canvas; the second layout is right."""
    fig.draw_without_rendering()
    return fig


def _legend_below(fig: Figure, ax) -> None:
    handles, labels = ax.get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=min(len(labels), 3), fontsize=8,
               markerscale=2.0, frameon=False)


def _check_clusters(q_dep, targets, fitted, extra=None):
    q_dep = as_2d("q_dep", q_dep, min_rows=2)
    dq = q_dep.shape[1]
    targets = as_2d("targets", targets, dq)
    fitted = as_2d("fitted", fitted, dq)
    if extra is not None:
        extra = as_2d("fitted_target_init", extra, dq)
    return q_dep, targets, fitted, extra


def _names(q_names, dq):
    names = list(q_names) if q_names is not None else [f"q_dep{i + 1}" for i in range(dq)]
    if len(names) != dq:
        raise BadInput(f"q_names has {len(names)} names for {dq} dependent joints")
    return names


def fig3c(q_dep, targets, fitted, rmse: float, path, fitted_target_init=None,
          rmse_target_init: float | None = None, *, q_names: Sequence[str] | None = None,
          paper: bool = True) -> str:
    """Fig. 3(c): GMM means of the OPCET against the Stage 1 targets.

    q_dep : (N, dq) rad, the trajectory's dependent joints. targets : (C, dq) Stage 1 means.
    fitted : (C', dq) GMM means fitted to q_dep. rmse : rad, as computed upstream.
    fitted_target_init, rmse_target_init : optionally the fit with EM started at the targets.
    Gray: trajectory (thinned to 20,000 points), red x: targets, blue o: fitted means, lines:
    the Hungarian matching. For dq > 2 the first two dependent joints are drawn.
    paper : quote the paper's RMSE (only the paper's arm has one to compare with).
    """
    fig, caption = fig3c_figure(q_dep, targets, fitted, rmse, fitted_target_init,
                                rmse_target_init, q_names=q_names, paper=paper)
    save(fig, path)
    return caption


def fig3c_figure(q_dep, targets, fitted, rmse: float, fitted_target_init=None,
                 rmse_target_init: float | None = None, *, q_names: Sequence[str] | None = None,
                 paper: bool = True) -> tuple[Figure, str]:
    """`fig3c`'s figure and caption, unsaved."""
    q_dep, targets, fitted, extra = _check_clusters(q_dep, targets, fitted, fitted_target_init)
    names = _names(q_names, q_dep.shape[1])
    fig = Figure(figsize=(6.0, 5.6), layout="constrained")
    ax = fig.subplots()
    _cluster_panel(ax, q_dep, targets, fitted, names=names, extra=extra)
    _legend_below(fig, ax)
    both = ("" if rmse_target_init is None
            else f"; EM started at targets: {rmse_target_init:.4g} rad")
    theirs = f" (paper {PAPER_FIGURES['fig3c_rmse']})" if paper else ""
    ax.set_title(f"Fig. 3(c): RMSE {rmse:.4g} rad{both}{theirs}", fontsize=9)
    proj = "" if q_dep.shape[1] <= 2 else f" (projection on {names[0]}, {names[1]})"
    theirs = f" (paper: {PAPER_FIGURES['fig3c_rmse']} rad)" if paper else ""
    return settle(fig), (f"Fig. 3(c): {len(fitted)} GMM means of the OPCET (blue o) against the "
                 f"{len(targets)} Stage 1 targets (red x){proj}; RMSE {rmse:.4g} rad{both}"
                 f"{theirs}.")


def fig5(C, aic_joint, aic_regression, criterion: str, c_star: int, path, *,
         paper: bool = True) -> str:
    """Fig. 5: AIC against the number of components C, C* marked.

    C : (k,) candidate counts. aic_joint, aic_regression : (k,) the two AIC curves (their scales
    differ, hence twin y axes). criterion : "joint" or "regression", the curve that chose C*
    (drawn solid and thick, the other dashed and thin). NaN entries are left as gaps.
    paper : quote the paper's C* (only the paper's arm has one to compare with).
    """
    fig, caption = fig5_figure(C, aic_joint, aic_regression, criterion, c_star, paper=paper)
    save(fig, path)
    return caption


def fig5_figure(C, aic_joint, aic_regression, criterion: str, c_star: int, *,
                paper: bool = True) -> tuple[Figure, str]:
    """`fig5`'s figure and caption, unsaved."""
    C = np.asarray(C, dtype=float).ravel()
    curves = {"joint": np.asarray(aic_joint, dtype=float).ravel(),
              "regression": np.asarray(aic_regression, dtype=float).ravel()}
    if criterion not in curves:
        raise BadInput(f"criterion ({criterion!r}) must be 'joint' or 'regression'")
    for k, v in curves.items():
        if v.shape != C.shape:
            raise BadInput(f"aic_{k} has shape {v.shape} but C has shape {C.shape}")
    if C.size == 0 or c_star not in C:
        raise BadInput(f"c_star ({c_star}) is not among C ({C.astype(int).tolist()})")
    fig = Figure(figsize=(6.4, 4.0), layout="constrained")
    ax1 = fig.subplots()
    ax2 = ax1.twinx()
    colours = {"joint": "tab:blue", "regression": "tab:orange"}
    for ax, k in ((ax1, "joint"), (ax2, "regression")):
        chosen = k == criterion
        ax.plot(C, curves[k], "-" if chosen else "--", marker="o", ms=3 if chosen else 2,
                lw=2.2 if chosen else 1.0, color=colours[k],
                label=f"AIC, {k}" + (" (chose C*)" if chosen else ""))
        ax.set_ylabel(f"AIC ({k})", color=colours[k])
        ax.tick_params(axis="y", colors=colours[k])
    main = ax1 if criterion == "joint" else ax2
    i = int(np.flatnonzero(C == c_star)[0])
    ax1.axvline(c_star, color="k", ls=":", lw=1)
    main.plot([c_star], [curves[criterion][i]], "*", color="red", ms=14, zorder=5,
              label=f"C* = {int(c_star)}")
    ax1.set_xlabel("number of components C")
    ax1.xaxis.set_major_locator(MaxNLocator(integer=True))  # C counts components
    ax1.grid(alpha=0.3)
    h1, l1 = ax1.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax1.legend(h1 + h2, l1 + l2, fontsize=8, loc="upper center")
    theirs = (f"; paper: {PAPER_FIGURES['c_star']} over {list(PAPER_FIGURES['c_range'])}"
              if paper else "")
    ax1.set_title(f"Fig. 5: AIC against C (C* = {int(c_star)}{theirs})", fontsize=9)
    cur = curves[criterion]
    note = ""
    if np.isfinite(cur).any() and C[int(np.nanargmin(cur))] != c_star:
        note = f"; the {criterion} curve's minimum is at C = {int(C[int(np.nanargmin(cur))])}"
    edge = " (on the boundary of the range)" if c_star in (C.min(), C.max()) else ""
    theirs = f" (paper: C* = {PAPER_FIGURES['c_star']})" if paper else ""
    return fig, (f"Fig. 5: AIC against C over [{int(C.min())}, {int(C.max())}], criterion "
                 f"{criterion} AIC, C* = {int(c_star)}{edge}{note}{theirs}.")


def _paper_rmse(paper_rmse: Mapping[float, float], w_s: float):
    for k, v in paper_rmse.items():
        if np.isclose(float(k), w_s, rtol=1e-9, atol=1e-12):
            return float(v)
    return None


def fig6(panels: Sequence[Mapping], paper_rmse: Mapping[float, float] | None, path, *,
         q_names: Sequence[str] | None = None, paper: bool = True) -> str:
    """Fig. 6: the influence of w_s (weight of l_s, Eq. 8), one Fig. 3(c)-style panel per w_s.

    panels : dicts {w_s, q_dep (N, dq), targets (C, dq), fitted (C', dq), rmse}, in display order.
    paper_rmse : w_s -> the paper's RMSE (None: the paper's 0 -> 0.081, 0.2 -> 0.067,
    2.0 -> 0.144). Panel titles: "w_s = 0: RMSE ours 0.0812 (paper 0.081)". Axes are shared.
    paper : False leaves the paper's RMSE out (a robot other than the paper's arm): "w_s = 0:
    RMSE 0.0812".
    """
    fig, caption = fig6_figure(panels, paper_rmse, q_names=q_names, paper=paper)
    save(fig, path)
    return caption


def fig6_figure(panels: Sequence[Mapping], paper_rmse: Mapping[float, float] | None, *,
                q_names: Sequence[str] | None = None, paper: bool = True
                ) -> tuple[Figure, str]:
    """`fig6`'s figure and caption, unsaved."""
    if not panels:
        raise BadInput("panels is empty")
    paper_rmse = PAPER_FIGURES["fig6_rmse"] if paper_rmse is None else paper_rmse
    checked = []
    for i, p in enumerate(panels):
        missing = [k for k in ("w_s", "q_dep", "targets", "fitted", "rmse") if k not in p]
        if missing:
            raise BadInput(f"panels[{i}] lacks {missing}")
        checked.append((float(p["w_s"]), *_check_clusters(p["q_dep"], p["targets"],
                                                          p["fitted"])[:3], float(p["rmse"])))
    dq = {c[1].shape[1] for c in checked}
    if len(dq) != 1:
        raise BadInput(f"panels mix dependent-joint counts {sorted(dq)}")
    names = _names(q_names, dq.pop())
    n = len(checked)
    fig = Figure(figsize=(4.2 * n, 4.4), layout="constrained")
    axes = fig.subplots(1, n, sharex=True, sharey=True, squeeze=False)[0]
    parts = []
    for ax, (w_s, q_dep, targets, fitted, rmse) in zip(axes, checked):
        _cluster_panel(ax, q_dep, targets, fitted, names=names)
        if paper:
            ref = _paper_rmse(paper_rmse, w_s)
            ref_s = "n/a" if ref is None else f"{ref:g}"
            ax.set_title(f"w_s = {w_s:g}: RMSE ours {rmse:.3g} (paper {ref_s})", fontsize=9)
            parts.append(f"w_s = {w_s:g}: {rmse:.3g} rad (paper {ref_s})")
        else:
            ax.set_title(f"w_s = {w_s:g}: RMSE {rmse:.3g}", fontsize=9)
            parts.append(f"w_s = {w_s:g}: {rmse:.3g} rad")
    _legend_below(fig, axes[0])
    return settle(fig), "Fig. 6: influence of l_s on the GMM means of the OPCET; RMSE " + "; ".join(parts) + "."

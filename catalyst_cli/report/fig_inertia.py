"""Fig. 3(a): the Stage 1 GMR of the inertia entries vec_u M(q) (Algorithm 1, Eq. 7)."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from matplotlib.figure import Figure

from catalyst_cli.errors import BadInput
from catalyst_cli.report.figures import PAPER_FIGURES, as_2d, save, stride

__all__ = ["fig3a", "fig3a_figure"]

MAX_DOTS = 3_000       # sample dots per panel
MAX_TRIANGULATED = 1_000
GRID = 30              # grid points per axis for a callable predictor


def _predict(pred: Callable, Q: np.ndarray, m: int) -> np.ndarray:
    out = np.asarray(pred(Q), dtype=float)
    if out.shape != (Q.shape[0], m):
        raise BadInput(f"M_pred(q) returned shape {out.shape} for {Q.shape[0]} points; "
                       f"expected ({Q.shape[0]}, {m})")
    return out


def _nearest(q: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Index of the sample nearest to each point."""
    return np.argmin(((points[:, None, :] - q[None, :, :]) ** 2).sum(-1), axis=1)


def fig3a(q_samples, M_entries, entry_names: Sequence[str], M_pred, centres, rmse: float,
          path, *, q_names: Sequence[str] | None = None, paper: bool = True) -> str:
    """Fig. 3(a): each kept inertia entry over the dependent joints, samples, GMR and centres.

    q_samples : (N, dq) rad, the Stage 1 configurations. M_entries : (N, m) kg·m², vec_u M^CAD.
    entry_names : m names such as "M11". M_pred : (N, m) the GMR prediction at the samples, or a
    callable mapping (G, dq) -> (G, m) (then drawn on a 30 x 30 grid). centres : (C, dq) the
    Stage 1 means mu^opt (green stars, at the predicted height). rmse : of the regression.

    dq == 2: one 3-D panel per entry (black dots: samples, red: GMR, green stars: centres).
    dq == 1: one line plot per entry. dq > 2: 3-D panels over the first two dependent joints;
    the samples are projected (their spread shows the other joints' influence) and a callable
    predictor is drawn on the slice where the other joints sit at the samples' median, an array
    prediction as red dots at the projected samples.
    paper : quote the paper's RMSE (only the paper's arm has one to compare with).
    """
    fig, caption = fig3a_figure(q_samples, M_entries, entry_names, M_pred, centres, rmse,
                                q_names=q_names, paper=paper)
    save(fig, path)
    return caption


def fig3a_figure(q_samples, M_entries, entry_names: Sequence[str], M_pred, centres,
                 rmse: float, *, q_names: Sequence[str] | None = None, paper: bool = True
                 ) -> tuple[Figure, str]:
    """`fig3a`'s figure and caption, unsaved."""
    q = as_2d("q_samples", q_samples, min_rows=3)
    n, dq = q.shape
    M = as_2d("M_entries", M_entries)
    if M.shape[0] != n:
        raise BadInput(f"M_entries has {M.shape[0]} rows but q_samples has {n}")
    m = M.shape[1]
    names = [str(e) for e in entry_names]
    if len(names) != m:
        raise BadInput(f"entry_names has {len(names)} names for {m} entries")
    centres = as_2d("centres", centres, dq)
    qn = list(q_names) if q_names is not None else [f"q_dep{i + 1}" for i in range(dq)]
    if len(qn) != dq:
        raise BadInput(f"q_names has {len(qn)} names for {dq} dependent joints")
    grid_pred = callable(M_pred)
    if not grid_pred:
        P = as_2d("M_pred", M_pred)
        if P.shape != M.shape:
            raise BadInput(f"M_pred has shape {P.shape} but M_entries has {M.shape}")
        at_centres = P[_nearest(q, centres)]
    else:
        at_centres = _predict(M_pred, centres, m)

    ncols = min(3, m)
    nrows = -(-m // ncols)
    three_d = dq >= 2
    if three_d:
        # No constrained layout here: it redraws the 3-D panels several times, tripling the cost.
        fig = Figure(figsize=(4.0 * ncols, 3.6 * nrows + 0.5))
        fig.subplots_adjust(left=0.03, right=0.94, bottom=0.06, top=0.9, wspace=0.25,
                            hspace=0.3)
    else:  # line plots: fixed margins clip a one-row figure's x labels, so lay them out
        fig = Figure(figsize=(4.0 * ncols, 3.6 * nrows + 0.5), layout="constrained")
    idx = stride(n, MAX_DOTS)
    grid = None  # a callable's prediction on the grid, computed once for every panel
    if grid_pred and three_d:
        G0, G1 = np.meshgrid(np.linspace(q[:, 0].min(), q[:, 0].max(), GRID),
                             np.linspace(q[:, 1].min(), q[:, 1].max(), GRID))
        Q = np.tile(np.median(q, axis=0), (G0.size, 1))
        Q[:, 0], Q[:, 1] = G0.ravel(), G1.ravel()
        grid = _predict(M_pred, Q, m)
    elif grid_pred:
        x = np.linspace(q[:, 0].min(), q[:, 0].max(), 200)[:, None]
        grid = _predict(M_pred, x, m)
    for k in range(m):
        ax = fig.add_subplot(nrows, ncols, k + 1, **({"projection": "3d"} if three_d else {}))
        if not three_d:
            order = np.argsort(q[:, 0])
            ax.plot(q[idx, 0], M[idx, k], ".", color="k", ms=2, rasterized=True,
                    label="CAD sample")
            if grid_pred:
                ax.plot(x[:, 0], grid[:, k], color="red", lw=1.5, label="GMR")
            else:
                ax.plot(q[order, 0], P[order, k], color="red", lw=1.5, label="GMR")
            ax.plot(centres[:, 0], at_centres[:, k], "*", color="lime", ms=12, mec="k",
                    mew=0.4, label="centre")
            ax.set_xlabel(f"{qn[0]} [rad]")
            ax.set_ylabel(f"{names[k]} [kg·m²]")
            ax.grid(alpha=0.3)
            if k == 0:
                ax.legend(fontsize=7)
            continue
        ax.scatter(q[idx, 0], q[idx, 1], M[idx, k], s=1, color="k", depthshade=False,
                   rasterized=True)
        if grid_pred:
            ax.plot_surface(G0, G1, grid[:, k].reshape(G0.shape), color="red", alpha=0.45, lw=0,
                            rasterized=True)
        elif dq == 2:
            t = stride(n, MAX_TRIANGULATED)
            ax.plot_trisurf(q[t, 0], q[t, 1], P[t, k], color="red", alpha=0.45, lw=0,
                            rasterized=True)
        else:
            ax.scatter(q[idx, 0], q[idx, 1], P[idx, k], s=0.5, color="red", alpha=0.5,
                       depthshade=False, rasterized=True)
        ax.scatter(centres[:, 0], centres[:, 1], at_centres[:, k], marker="*", s=110,
                   color="lime", edgecolors="k", linewidths=0.3, depthshade=False)
        ax.set_xlabel(f"{qn[0]} [rad]", fontsize=8)
        ax.set_ylabel(f"{qn[1]} [rad]", fontsize=8)
        ax.set_zlabel("kg·m²", fontsize=8)
        ax.set_title(names[k], fontsize=9)
        ax.tick_params(labelsize=6)
    theirs = f" (paper {PAPER_FIGURES['fig3a_rmse']:.3g})" if paper else ""
    fig.suptitle(f"Fig. 3(a): Stage 1 GMR of the inertia entries, RMSE {rmse:.3g}{theirs}",
                 fontsize=10)
    shown = (f"over ({qn[0]}, {qn[1]})" if dq == 2 else f"over {qn[0]}" if dq == 1 else
             f"projected on ({qn[0]}, {qn[1]}) of {dq} dependent joints")
    theirs = f" (paper: {PAPER_FIGURES['fig3a_rmse']:.3g})" if paper else ""
    return fig, (f"Fig. 3(a): Stage 1 GMR of {m} inertia entries {shown}: black dots {n} CAD "
                 f"samples, red the GMR prediction, green stars the {len(centres)} centres; RMSE "
                 f"{rmse:.3g}{theirs}.")

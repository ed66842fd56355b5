"""Every figure the report makes, built for a real robot from inputs of the stages' shapes, and
the layout check: no text outside the canvas, integer axes with integer ticks only.

The inputs come from the robot's own CAD model (its dependent joints, its kept inertia entries
and their values over its joint ranges), the sizes from its config (C range, fig6's w_s), the
trajectories from sinusoids inside its ranges: what the table stage hands the figure functions,
without the minutes of fitting that the real numbers take.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from matplotlib.axis import Axis
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.text import Text

from catalyst_cli.config.compose import compose
from catalyst_cli.configured import cad_model, limits
from catalyst_cli.core import centres as s1
from catalyst_cli.report.diagnostics import error_figure
from catalyst_cli.report.fig_inertia import fig3a_figure
from catalyst_cli.report.figures import fig3b_figure, fig3c_figure, fig5_figure, fig6_figure
from catalyst_cli.sim import dependent_joints

# A 2-joint arm: the paper's arm with its yaw joint held (two pitch joints; M depends on one).
ROBOTS = {
    2: ("robot=yaw_pitch_pitch", "robot.locked_joints={1: 0.0}"),
    3: ("robot=yaw_pitch_pitch",),
    4: ("robot=yaw_pitch_pitch_pitch",),
    7: ("robot=panda",),
}
TINY_C = (2, 4)  # experiment=tiny's Stage 1 range: where fractional ticks showed


def report_figures(overrides, n_samples: int = 400, c_range=None, paper: bool = True):
    """[(name, Figure, caption)] of every figure of REPORT.md, for the robot of ``overrides``."""
    cfg = compose(list(overrides))
    model, lim = cad_model(cfg), limits(cfg)
    dof = model.dof
    dep = np.asarray(dependent_joints(model, lim["q_min"], lim["q_max"]))
    mid = (lim["q_min"] + lim["q_max"]) / 2
    rng = np.random.default_rng(0)
    q_dep = rng.uniform(lim["q_min"][dep], lim["q_max"][dep], (n_samples, len(dep)))

    def entries(Q):
        q = np.tile(mid, (len(Q), 1))
        q[:, dep] = Q
        return s1.upper_triangle(model.mass_matrix(q))

    Y, names = entries(q_dep)
    kept, _ = s1.drop_constant_entries(Y, names, rtol=cfg.stage1.constant_rtol)
    q_names = [f"q{j + 1}" for j in dep]
    c_min, c_max = c_range or (cfg.stage1.c_min, cfg.stage1.c_max)
    c_star = (c_min + c_max) // 2
    centres = q_dep[:c_star]
    out = [("fig3a", *fig3a_figure(q_dep, Y[:, kept], [names[i] for i in kept],
                                   lambda Q: entries(Q)[0][:, kept], centres, 1.2e-3,
                                   q_names=q_names, paper=paper))]
    C = np.arange(c_min, c_max + 1)
    out.append(("fig5", *fig5_figure(C, 1e3 * (C - c_star) ** 2 - 5e4,
                                     2e5 * (C - c_star - 1.0) ** 2 + 1e6, "joint", c_star,
                                     paper=paper)))
    t = np.linspace(0.0, 20.0, 4001)
    half = (lim["q_max"] - lim["q_min"]) / 2
    q = mid + 0.9 * half * np.sin(np.outer(t, 0.3 + 0.1 * np.arange(dof)))
    out.append(("fig3b", *fig3b_figure(t, q, lim["q_min"], lim["q_max"])))
    targets = centres + 0.01
    out.append(("fig3c", *fig3c_figure(q[:, dep], targets, targets[::-1] + 0.02, 0.0712,
                                       targets + 0.005, 0.0123, q_names=q_names,
                                       paper=paper)))
    panels = [{"w_s": float(w), "q_dep": q[:, dep], "targets": targets,
               "fitted": targets + 0.01 * (i + 1), "rmse": 0.05 * (i + 1)}
              for i, w in enumerate(cfg.table.fig6_w_s)]
    out.append(("fig6", *fig6_figure(panels, None, q_names=q_names, paper=paper)))
    along = pd.DataFrame({"t": t[:2001], **{f"tau{j}": np.sin(t[:2001] * j)
                                            for j in range(1, dof + 1)},
                          **{f"tau_pred{j}": 1.1 * np.sin(t[:2001] * j)
                             for j in range(1, dof + 1)}})
    frames = {d: along for d in ("catalyst", "spread", "ill_centered", "chirp", "cubic")}
    out.append(("error_case1", *error_figure(frames, dof, "case1, first reference, seed 0")))
    return out


def _outside(extent, box, tol: float) -> bool:
    return (extent.x0 < box.x0 - tol or extent.y0 < box.y0 - tol or extent.x1 > box.x1 + tol
            or extent.y1 > box.y1 + tol)


def layout_problems(fig, tol: float = 0.5) -> list[str]:
    """After one draw (what savefig makes): each text (labels, tick labels, titles, legends)
    whose extent leaves the canvas, and the figure's tight bbox if it does (tol in pixels)."""
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    box = fig.bbox
    texts = [(t, t.get_window_extent(renderer)) for t in fig.findobj(Text)
             if t.get_visible() and t.get_text().strip() and t.figure is not None]
    tight = fig.get_tightbbox(renderer).transformed(fig.dpi_scale_trans)
    # An axis keeps tick labels it does not draw (ticks beyond its view, spares): only the ticks
    # it draws count. (Asking for them moves a 3-D axis's labels: the extents are taken before.)
    spare = set()
    for axis in fig.findobj(Axis):
        drawn = {id(t) for t in axis._update_ticks()}
        spare |= {id(label) for tick in [*axis.majorTicks, *axis.minorTicks]
                  if id(tick) not in drawn for label in tick.findobj(Text)}
    problems = [f"{text.get_text()!r} at x {e.x0:.0f}..{e.x1:.0f}, y {e.y0:.0f}..{e.y1:.0f} on "
                f"a {box.width:.0f} x {box.height:.0f} canvas"
                for text, e in texts if id(text) not in spare and _outside(e, box, tol)]
    if _outside(tight, box, tol):
        problems.append(f"tight bbox {tuple(round(v) for v in tight.extents)} leaves the canvas "
                        f"{tuple(round(v) for v in box.extents)}")
    return problems


def drawn_ticks(axis) -> np.ndarray:
    """The major tick locations an axis draws (those inside its view interval)."""
    lo, hi = sorted(axis.get_view_interval())
    locs = np.asarray(axis.get_majorticklocs(), dtype=float)
    return locs[(locs >= lo - 1e-9) & (locs <= hi + 1e-9)]

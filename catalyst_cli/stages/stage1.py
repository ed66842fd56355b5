"""Stage 1 (Algorithm 1): the mixture psi_opt over [q, vec_u M] whose centres Stage 2 targets."""

from __future__ import annotations

import numpy as np
import pandas as pd

from catalyst_cli.pipeline.base import BuildContext, Stage, Unused, drop_unused
from catalyst_cli.configured import cad_model, core_errors, limits, plain, robot_section
from catalyst_cli.store import catalog


# The paper's Eq. 7 (no gate_ratio) and the full sweep over C (no c_grid; the schema refuses a
# refine without a grid) are the defaults: their switches then leave the key.
UNUSED = (Unused("gate_ratio", None, ("gate_ratio",)),
          Unused("c_grid", None, ("c_grid", "refine")))


class Stage1(Stage):
    name = "stage1"
    version = 1
    reads = ("robot", "stage1")
    machine_factors = ("blas",)  # the OpenBLAS kernel moves its optimiser's path (docs/machines.md)
    summary_fields = ("c_star", "c_star_on_boundary", "rmse", "aic_criterion", "gate_ratio",
                      "marginal_recovery_rmse")

    def config(self, cfg):
        # n_jobs is left out on purpose: results are identical for any number of workers.
        stage1 = drop_unused(plain(cfg.stage1), UNUSED)
        return {"robot": robot_section(cfg), "stage1": stage1}

    def check(self, cfg):
        cad_model(cfg)

    def seed(self, cfg):
        return cfg.stage1.seed

    def build(self, ctx: BuildContext) -> dict:
        from catalyst_cli.core import centres as s1
        from catalyst_cli.core.mixture._condition import conditional_mean

        cfg, p = ctx.cfg, ctx.cfg.stage1
        model, lim = cad_model(cfg), limits(cfg)
        from catalyst_cli.sim import dependent_joints

        dep = dependent_joints(model, lim["q_min"], lim["q_max"])
        with core_errors("stage1"):
            q_dep = s1.sample_configurations(lim["q_min"][dep], lim["q_max"][dep], p.n_samples,
                                             p.seed, p.sampler)
        # Joints M does not depend on sit at the middle of their range (any value gives the same M).
        q = np.tile((lim["q_min"] + lim["q_max"]) / 2, (len(q_dep), 1))
        q[:, dep] = q_dep
        Y_all, names = s1.upper_triangle(model.mass_matrix(q))
        kept, dropped = s1.drop_constant_entries(Y_all, names, rtol=p.constant_rtol)
        Y = Y_all[:, kept]
        fit_kwargs = dict(n_init=p.n_init, l_tol=p.l_tol, max_iter=p.max_iter,
                          reg_covar=p.reg_covar, gate_ratio=p.gate_ratio)
        grid = None if p.get("c_grid") is None else list(p.c_grid)  # schema-checked
        what = f"C = {p.c_min}..{p.c_max}" if grid is None else f"C on {grid}, refined"
        with ctx.reporter.task(f"stage1: fitting {what}", None), core_errors("stage1"):
            if grid is None:
                fits = s1.sweep(q_dep, Y, p.c_min, p.c_max, seed=p.seed, n_jobs=cfg.n_jobs,
                                **fit_kwargs)
            else:
                fits = s1.search(q_dep, Y, p.c_min, p.c_max, seed=p.seed, c_grid=grid,
                                 refine=p.get("refine") or 0, criterion=p.aic, n_jobs=cfg.n_jobs,
                                 **fit_kwargs)
        pinned = p.c_star
        if pinned is not None and not p.c_min <= pinned <= p.c_max:
            fits += s1.sweep(q_dep, Y, pinned, pinned, seed=p.seed, n_jobs=1, **fit_kwargs)
        elif pinned is not None and pinned not in {f.C for f in fits}:  # skipped by the grid
            fits += s1.sweep(q_dep, Y, p.c_min, p.c_max, seed=p.seed, cs=[pinned], **fit_kwargs)
        with core_errors("stage1"):
            c_best, boundary = s1.select_c_star(fits, p.aic)
        c_star = pinned if pinned is not None else c_best
        best = next(f for f in fits if f.C == c_star)
        if boundary:
            ctx.reporter.warn(f"stage1: argmin AIC ({p.aic}) is C = {c_best}, on the boundary of "
                              f"[{p.c_min}, {p.c_max}]; the true minimum may lie outside it")

        kept_names = [names[i] for i in kept]
        q_joints = np.asarray(dep) + 1
        catalog.save(ctx.out, "stage1.psi", dict(
            weights=best.weights, means=best.means, covariances=best.covariances,
            q_joints=q_joints, m_entries=np.asarray(kept_names)))
        samples = {f"q{j}": q_dep[:, i] for i, j in enumerate(q_joints)}
        samples.update({n: Y_all[:, i] for i, n in enumerate(names)})
        catalog.save(ctx.out, "stage1.samples", pd.DataFrame(samples))
        aic = pd.DataFrame([f.as_row() for f in fits]).sort_values("C")
        aic["aic"] = aic[f"aic_{p.aic}"]
        aic["loglik"] = aic[f"loglik_{p.aic}"]
        aic = aic[["C", "aic", "aic_joint", "aic_regression", "loglik", "n_params", "e_em", "e",
                   "rmse", "fit_s", "loglik_joint", "loglik_regression", "n_iter"]]
        catalog.save(ctx.out, "stage1.aic", aic.reset_index(drop=True))

        residual = conditional_mean(best.weights, best.means, best.covariances, q_dep, len(dep)) - Y
        span = Y.max(axis=0) - Y.min(axis=0)
        recovery = {}
        if p.gate_ratio is not None:  # what the switch is for; the paper's path skips the cost
            with ctx.reporter.task("stage1: EM on draws from psi_opt's q-marginal", None), \
                    core_errors("stage1"):
                recovery = s1.marginal_recovery(best, lim["q_min"][dep], lim["q_max"][dep],
                                                seed=p.seed)
        return {
            "c_star": int(c_star),
            "c_best_aic": int(c_best),
            "c_star_pinned": pinned is not None,
            "c_star_on_boundary": bool(boundary),
            "c_range": [int(p.c_min), int(p.c_max)],
            "c_fitted": sorted(int(f.C) for f in fits),
            "aic_criterion": p.aic,
            "rmse": float(np.sqrt(np.mean(residual ** 2))),
            "rel_rmse": {n: float(np.sqrt(np.mean(residual[:, i] ** 2)) / span[i])
                         for i, n in enumerate(kept_names)},
            "e_em": float(best.e_em),
            "e": float(best.e),
            "q_joints": q_joints.tolist(),
            "m_entries": kept_names,
            "dropped_entries": list(dropped),
            "n_samples": int(len(q_dep)),
            "gate_ratio": p.gate_ratio,
            **s1.gate_geometry(best),
            "marginal_recovery_rmse": recovery.get("align_rmse"),
            "marginal_recovery_rmse_target_init": recovery.get("align_rmse_target_init"),
        }


STAGE = Stage1()

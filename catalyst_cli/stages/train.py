"""Train: fit the PPLM [q, qd, qdd] -> tau on a collected dataset (paper Sec. II-B, IV-B.2)."""

from __future__ import annotations

import time

import numpy as np

from catalyst_cli.stages.base import BuildContext, Job, Stage
from catalyst_cli.stages.common import read_states
from catalyst_cli.store.files import CorruptArtifact


class Train(Stage):
    name = "train"
    version = 1
    reads = ("train", "seed")
    summary_fields = ("n_components", "train_nrmse", "loglik", "fit_s")
    blas_threads = None  # EM on 180,001 x 12 rows gains from every core

    def config(self, cfg):
        from catalyst_cli.stages.parametric import train_config

        return train_config(super().config(cfg), cfg)

    def check(self, cfg):
        if cfg.train.model == "ls":
            from catalyst_cli.stages.parametric import check_ls

            check_ls(cfg)

    def inputs(self, job: Job) -> dict[str, Job]:
        deps = {"collect": job.upstream("collect")}
        if job.cfg.train.model == "pplm" and job.cfg.train.n_components is None:  # C* comes from Stage 1
            deps["stage1"] = job.upstream("stage1")
        return deps

    def build(self, ctx: BuildContext) -> dict:
        from catalyst_cli.core.metrics import nrmse

        p = ctx.cfg.train
        if p.model == "ls":
            from catalyst_cli.stages.parametric import build_ls

            return build_ls(ctx)
        dof = len(ctx.cfg.robot.q_min)
        dataset = ctx.inputs["collect"].path / "dataset.parquet"
        _, s = read_states(dataset, dof, ("q", "qd", "qdd", "tau"))
        X = np.hstack([s["q"], s["qd"], s["qdd"]])
        C = p.n_components if p.n_components is not None else stage1_c_star(ctx.inputs["stage1"])
        if len(X) < C:
            raise CorruptArtifact(f"{dataset}: {len(X)} rows cannot carry {C} components")
        model = pplm_from_config(p, C, random_state=ctx.cfg.seed)
        start = time.perf_counter()
        with ctx.reporter.task(f"train: EM with C = {C} on {len(X)} rows", None):
            model.fit(X, s["tau"])
        fit_s = time.perf_counter() - start
        model.save(ctx.out / "model.npz")
        per_joint = nrmse(s["tau"], model.predict(X))
        for k in getattr(model, "floored_components_", []) or []:
            ctx.reporter.warn(f"train: covariance of component {k} was floored (near-singular)")
        return {
            "n_components": int(C),
            "n_components_from": "config" if p.n_components is not None else "stage1",
            "loglik": float(model.loglik_),
            "n_iter": int(model.n_iter_),
            "converged": bool(model.converged_),
            "fit_s": round(fit_s, 3),
            "train_nrmse": float(np.mean(per_joint)),
            "train_nrmse_per_joint": [float(v) for v in per_joint],
            "n_rows": int(len(X)),
        }


def pplm_from_config(p, n_components: int, *, random_state: int, n_init: int | None = None):
    """An unfitted PPLM as the train config ``p`` describes it (n_init overridable)."""
    from catalyst_cli.core.mixture.gmr import PPLM

    return PPLM(n_components=int(n_components), reg_covar=p.reg_covar,
                n_init=p.n_init if n_init is None else n_init, max_iter=p.max_iter, tol=p.tol,
                random_state=random_state, em=p.em, standardize=p.standardize)


def stage1_c_star(stage1) -> int:
    """C* from a Stage 1 artifact's summary, checked (it is the default component count)."""
    c_star = (stage1.meta.get("summary") or {}).get("c_star")
    if isinstance(c_star, bool) or not isinstance(c_star, int) or c_star < 1:
        raise CorruptArtifact(f"{stage1.path / 'meta.json'}: summary.c_star must be a positive "
                              f"integer, got {c_star!r}")
    return c_star


STAGE = Train()

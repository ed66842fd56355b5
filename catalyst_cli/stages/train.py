"""Train: fit the configured model kind (models/) on a collected dataset; the paper's is the PPLM
[q, qd, qdd] -> tau (Sec. II-B, IV-B.2)."""

from __future__ import annotations

from catalyst_cli import models
from catalyst_cli.pipeline.base import BuildContext, Job, Stage


class Train(Stage):
    name = "train"
    version = 3  # 3: a diverged training run gives a model-less artifact, status not_collected
    reads = ("train", "seed")
    summary_fields = ("status", "n_components", "train_nrmse", "loglik", "fit_s")
    blas_threads = None  # EM on 180,001 x 12 rows gains from every core
    machine_factors = ("blas",)  # EM's sums round by the OpenBLAS kernel (docs/machines.md)

    def config(self, cfg):
        out = super().config(cfg)
        return models.module(cfg.train.model).train_config(out, cfg)

    def check(self, cfg):
        models.module(cfg.train.model).check(cfg)

    def inputs(self, job: Job) -> dict[str, Job]:
        return models.module(job.cfg.train.model).inputs(job)

    def build(self, ctx: BuildContext) -> dict:
        collected = ctx.inputs.get("collect")
        if collected is not None and collected.meta["summary"].get("status") == "diverged":
            # The training run diverged: a result, not a failure. No model is fitted, and the
            # cells it would fill read "not collected".
            s = collected.meta["summary"]
            return {"status": "not_collected", "n_components": None,
                    "why": f"collect/{collected.meta['key']} diverged at t = "
                           f"{s.get('diverged_at_s')} s on joint {s.get('diverged_joint')}"}
        summary = models.module(ctx.cfg.train.model).fit(ctx)
        return {"status": "ok", **summary}


STAGE = Train()

"""Models: the models table of experiment=extended, a report of its own.

Every learned model of ``models.models`` (PPLM, LS, LS + PPLM, consistent LS) on every dataset
of ``models.datasets``, and the fixed feedforwards of ``models.fixed`` (CAD only, oracle) once,
in evaluate's slot with the same Cases 1/2 and metrics, on every plant of ``models.plants`` and
every seed; the LS model's identification quality; paired comparisons with ``model`` and
``plant`` filled in.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from catalyst_cli.core import seeds
from catalyst_cli.pipeline.base import BuildContext, Job, Stage
from catalyst_cli.stages import diagnose
from catalyst_cli.stages.table import (METRIC_COLUMNS, _artifacts, _provenance, _report,
                                       diagnose_inputs, machines_markdown, not_converged)
from catalyst_cli.store import catalog

# The rows whose GMR learns a prior's residual (models.residual_fits fits each).
RESIDUAL_ROWS = ("pplm@residual", "ls_pplm")


class Models(Stage):
    name = "models"
    version = 3  # 3: residual rows, target column, pairs against the priors, validation picks
    reads = ("models", "seeds")
    summary_fields = ("n_rows", "n_pairs")
    printed = "models.md"

    def config(self, cfg):
        return {**super().config(cfg), "robot": cfg.robot.name}

    def inputs(self, job: Job) -> dict[str, Job]:
        from catalyst_cli.report.models_table import NO_DATASET, row_overrides

        cfg = job.cfg
        m = cfg.models
        deps = {"stage1": job.upstream("stage1")}  # the targeted joints of the torque metric
        # A dataset's own train group may set its fits (trajectory=catalyst_plus: one)
        n_fits = {d: job.on_dataset("train", d)[0].cfg.train.n_fits for d in m.datasets}

        def fits(row, d):
            # the LS fits are deterministic: one fit; the paper's PPLM averages n_fits, a
            # residual learner models.residual_fits (the budget's choice: docs/choices.md)
            if row == "pplm":
                return n_fits[d]
            return min(n_fits[d], m.residual_fits) if row in RESIDUAL_ROWS else 1

        for p in m.plants:
            for c in m.cases:
                for s in cfg.seeds:
                    at = (f"plant={p}", f"evaluate={c}", f"seed={s}")
                    for d in m.datasets:
                        for row in m.models:
                            for f in range(fits(row, d)):
                                deps[f"evaluate:{p}:{row}:{d}:{c}:{s}:{f}"], _ = job.on_dataset(
                                    "evaluate", d, *at, *row_overrides(row), f"train.fit={f}")
                        if p in m.pick_plants:  # the references a dataset is picked on
                            for row in (r for r in m.pick if r in m.models):
                                # (an input's name starts with its stage's: evaluate)
                                deps[f"evaluate:{p}:{row}:{d}:{c}:{s}:0:validation"], _ = \
                                    job.on_dataset(
                                        "evaluate", d, *at, *row_overrides(row),
                                        "train.fit=0", "evaluate.split=validation")
                    for model in m.fixed:  # the same key on every dataset: none is read
                        deps[f"evaluate:{p}:{model}:{NO_DATASET}:{c}:{s}:0"], _ = job.on_dataset(
                            "evaluate", m.datasets[0], *at, f"train.model={model}")
        deps.update(diagnose_inputs(job))  # the paper's datasets' PPLMs on the default plant
        return deps

    def build(self, ctx: BuildContext) -> dict:
        from catalyst_cli.report import ablation, priors
        from catalyst_cli.report import models_table as report

        cfg, out, m = ctx.cfg, ctx.out, ctx.cfg.models
        targeted = list(ctx.inputs["stage1"].meta["summary"]["q_joints"])
        frames, ident, validation = [], [], []
        for name, built in ctx.inputs.items():
            if not name.startswith("evaluate:"):
                continue
            _, plant, model, dataset, case, seed, fit, *split = name.split(":")
            frame = catalog.load(built.path, "evaluate.metrics", extra=METRIC_COLUMNS)
            frame = frame.assign(dataset=dataset, case=case, seed=int(seed), fit=int(fit),
                                 model=model, plant=plant, not_converged=not_converged(built))
            if split == ["validation"]:
                validation.append(frame)
                continue
            frames.append(frame)
            if model == "ls" and case == m.cases[0]:
                train = ctx.store.verify("train", built.meta["inputs"]["train"])["summary"]
                if train.get("status") == "not_collected":  # nothing was identified
                    continue
                ident += [{"plant": plant, "dataset": dataset, "seed": int(seed),
                           "parameter": k, "rel_std_pct": v, "condition": train["condition"],
                           "n_base": train["n_base"],
                           # physical consistency of the estimate (None: an older train)
                           "ls_feasible": train.get("ls_feasible"),
                           "ls_infeasible_links_closest": train.get("ls_infeasible_links_closest")}
                          for k, v in train["rel_std_pct"].items()]
        metrics = pd.concat(frames, ignore_index=True)
        catalog.save(out, "models.metrics_all", metrics)
        summary = report.models_summary(metrics, targeted)
        catalog.save(out, "models.table", summary)
        rng = np.random.default_rng(np.random.SeedSequence([m.boot_seed, seeds.BOOT]))
        # The paper report's baseline is CATALYST; here the first dataset (catalyst by default).
        pairs = report.models_pairs(metrics, targeted, rng, baseline=m.datasets[0],
                                    n_boot=m.n_boot)
        extra = ablation.ablation_pairs(metrics, targeted, rng, n_boot=m.n_boot)
        if len(extra):
            pairs = pd.concat([pairs, extra], ignore_index=True)
        pairs = report.split_rows(pairs)
        catalog.save(out, "models.pairs", pairs)
        picked_text = self._picks(ctx, metrics, pd.concat(validation, ignore_index=True)
                                  if validation else None, pairs, targeted)
        ident = pd.DataFrame(ident, columns=["plant", "dataset", "seed", "parameter",
                                             "rel_std_pct", "condition", "n_base", "ls_feasible",
                                             "ls_infeasible_links_closest"])
        catalog.save(out, "models.identification", ident)
        parts = [report.models_markdown(summary, p, list(m.cases), list(m.beyond_paper),
                                        m.decimals) for p in m.plants]
        parts += [priors.priors_markdown(pairs, list(m.plants), list(m.cases), m.decimals),
                  picked_text, ablation.ablation_markdown(pairs, summary),
                  report.pairs_summary_markdown(pairs, m.decimals),
                  report.identification_markdown(ident), consistency_markdown(ident)]
        text = "\n".join(p for p in parts if p)
        catalog.save(out, "models.tables", text)
        diag_text, diag_captions = diagnose.report_section(ctx)
        artifacts = _artifacts(ctx)
        catalog.save(out, "models.report", _report(
            _provenance(ctx) + machines_markdown(artifacts), "\n\n".join(
                p for p in (text, diag_text) if p), diag_captions, artifacts,
            title="CATALYST extended report: the models table (beyond the paper)"))
        return {"n_rows": int(len(summary)), "n_pairs": int(len(pairs)),
                "n_seeds": len(cfg.seeds), "n_fits": int(cfg.train.n_fits)}

    @staticmethod
    def _picks(ctx, metrics, validation, pairs, targeted) -> str:
        """picks.csv (the datasets the validation references pick, per plant and row) and its
        Markdown; "" without validation runs (models.pick empty)."""
        from catalyst_cli.report import priors

        m = ctx.cfg.models
        if validation is None:
            return ""
        scores = priors.validation_scores(validation, targeted)
        chosen = priors.picks(scores)
        catalog.save(ctx.out, "models.validation", scores)
        catalog.save(ctx.out, "models.picks", chosen)
        family = {}
        for r in chosen[chosen["among"] == "catalyst"].itertuples():
            family[(r.model, r.plant, r.dataset)] = priors.family_against_others(
                metrics, targeted, r.model, r.plant, r.dataset, list(m.cases))
        if family:
            catalog.save(ctx.out, "models.family", pd.concat(
                [f.assign(model=k[0], plant=k[1], picked=k[2]) for k, f in family.items()],
                ignore_index=True))
        return priors.picks_markdown(scores, chosen, pairs, family, list(m.cases), m.decimals)


def consistency_markdown(ident: pd.DataFrame) -> str:
    """One line per plant: for each dataset, in how many seeds some physically consistent
    standard vector has plain LS's base parameters (an SDP feasibility check), and the mean
    number of inconsistent links in the CAD-closest such vector (docs/identification.md)."""
    fits = ident.drop_duplicates(["plant", "dataset", "seed"]).dropna(subset=["ls_feasible"])
    lines = []
    for plant, g in fits.groupby("plant", sort=False):
        cells = [f"{d}: {int(h['ls_feasible'].astype(bool).sum())}/{len(h)} feasible, "
                 f"{h['ls_infeasible_links_closest'].astype(float).mean():.1f} links"
                 for d, h in g.groupby("dataset", sort=False)]
        lines.append(f"LS physical consistency, plant={plant} (seeds whose LS base estimate "
                     "some physical standard vector has; mean inconsistent links in the "
                     "CAD-closest one): " + "; ".join(cells) + ".")
    return "\n\n".join(lines)


STAGE = Models()

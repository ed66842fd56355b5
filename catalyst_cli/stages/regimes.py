"""Regimes: the regime map of experiment=regimes, a report of its own.

One factor at a time around the paper point (``regimes.axes``, ``regimes.run``): every learned
row of ``regimes.models`` on every dataset of each axis, and the fixed feedforwards (CAD only,
oracle) once per regime point, in evaluate's slot on Cases 1/2 and every seed. The paper point
is the base configuration, built with no axis override, so every axis shares its artifacts; a
level's overrides reach the whole chain, and what they leave unchanged (a gain read by
evaluate only) is shared by key.
"""

from __future__ import annotations

from dataclasses import dataclass

from omegaconf import OmegaConf

from catalyst_cli.config import with_overrides
from catalyst_cli.config.axes import RESOLVED_AWAY
from catalyst_cli.errors import BadInput
from catalyst_cli.pipeline.base import BuildContext, Job, Stage
from catalyst_cli.stages.table import (METRIC_COLUMNS, _artifacts, _provenance, _report,
                                       machines_markdown, not_converged)
from catalyst_cli.store import catalog

NO_DATASET = "-"  # the dataset of a fixed model (report.models_table.NO_DATASET)
ONE_FIT = ("ls", "ls_consistent")  # deterministic fits: one per seed whatever train.n_fits


@dataclass(frozen=True)
class Point:
    """One regime point: ``paper`` or ``<axis>=<level>``, the overrides that make it and the
    datasets trained there."""

    name: str
    overrides: tuple[str, ...]
    datasets: tuple[str, ...]
    what: str  # how the report names it: "the paper point", "plant.payload_mass=0.5"


def level_overrides(axis, level) -> tuple[str, ...]:
    """The overrides of one level: the axis's ``fixed`` ones, then the level's own list from
    ``overrides`` or else ``key=level``."""
    from catalyst_cli.report.regimes import level_text

    own = axis.overrides.get(level_text(level))
    return tuple(axis.fixed) + (tuple(own) if own is not None else
                                (f"{axis.key}={level_text(level)}",))


def _is_paper(axis, level) -> bool:
    from catalyst_cli.report.regimes import level_text

    return axis.paper is not None and level_text(level) == level_text(axis.paper)


def points(cfg) -> dict[str, Point]:
    """Every regime point of ``regimes.run``, the paper point first (its datasets: every
    axis's, then ``regimes.paper_datasets``)."""
    from catalyst_cli.report.regimes import PAPER, level_text, point_name

    r = cfg.regimes
    out: dict[str, Point] = {}
    paper_data: list[str] = []
    for name in r.run:
        axis = r.axes[name]
        datasets = tuple(axis.datasets if axis.datasets is not None else r.datasets)
        for level in axis.levels:
            if _is_paper(axis, level):
                paper_data += [d for d in datasets if d not in paper_data]
                continue
            ov = level_overrides(axis, level)
            out[point_name(name, level)] = Point(point_name(name, level), ov, datasets,
                                                 " ".join(ov) or f"{axis.key}={level_text(level)}")
    paper_data += [d for d in r.paper_datasets if d not in paper_data]
    if not paper_data:
        return out
    return {PAPER: Point(PAPER, (), tuple(paper_data), "the paper point"), **out}


def axis_specs(cfg) -> list[dict]:
    """The axes of ``regimes.run`` as `report.regimes` takes them (plain values)."""
    from catalyst_cli.report.regimes import PAPER, axis_column, level_text, point_name

    r = cfg.regimes
    specs = []
    for name in r.run:
        axis = r.axes[name]
        levels = list(OmegaConf.to_container(axis.levels))
        specs.append({
            "name": name, "key": axis.key, "column": axis_column(axis.key), "levels": levels,
            "paper": axis.paper, "side": bool(axis.side), "spacing": axis.spacing,
            "notes": dict(axis.notes),
            "datasets": list(axis.datasets if axis.datasets is not None else r.datasets),
            "rows": [*r.models, *r.fixed],
            "points": {level_text(v): PAPER if _is_paper(axis, v) else point_name(name, v)
                       for v in levels}})
    return specs


def check_paper_point(cfg) -> None:
    """BadInput unless the base configuration sits at every axis's paper level: the paper point
    is built with no axis override, so it must be what ``paper`` says."""
    from catalyst_cli.report.regimes import level_text

    for name in cfg.regimes.run:
        axis = cfg.regimes.axes[name]
        if axis.paper is None:
            continue
        value = OmegaConf.select(cfg, axis.key, default=KeyError)
        if value is KeyError:  # resolved when composed (config/axes.py): its identity value
            value = RESOLVED_AWAY.get(axis.key, KeyError)
        if value is KeyError:
            raise BadInput(f"regimes.axes.{name}.key={axis.key}: the configuration has no such "
                           "key or group")
        if OmegaConf.is_config(value):  # a group: its config's name
            if "name" not in value:
                continue
            value = value.name
        same = (float(value) == float(axis.paper)
                if isinstance(value, (int, float)) and isinstance(axis.paper, (int, float))
                else level_text(value) == level_text(axis.paper))
        if not same:
            raise BadInput(f"regimes.axes.{name}.paper={level_text(axis.paper)}: the paper "
                           f"point is the base configuration, which has {axis.key}="
                           f"{level_text(value)}; set the paper level to it, or drop that "
                           "override")


class Regimes(Stage):
    name = "regimes"
    version = 1
    reads = ("regimes", "seeds")
    summary_fields = ("n_points", "n_comparisons", "n_held")
    printed = "regimes.md"

    def config(self, cfg):
        out = {**super().config(cfg), "robot": cfg.robot.name}
        # an axis that does not run changes nothing built: it stays out of the key
        out["regimes"]["axes"] = {a: out["regimes"]["axes"][a] for a in cfg.regimes.run}
        return out

    def inputs(self, job: Job) -> dict[str, Job]:
        from catalyst_cli.report.models_table import row_overrides

        cfg = job.cfg
        r = cfg.regimes
        check_paper_point(cfg)
        every = list(dict.fromkeys(d for p in points(cfg).values() for d in p.datasets))
        n_fits = {d: job.on_dataset("train", d)[0].cfg.train.n_fits for d in every}
        deps: dict[str, Job] = {}
        for point in points(cfg).values():
            at_point = (Job(job.stage, with_overrides(job.overrides, *point.overrides))
                        if point.overrides else job)
            deps[f"stage1:{point.name}"] = at_point.upstream("stage1")  # the targeted joints
            for c in r.cases:
                for s in cfg.seeds:
                    at = (f"evaluate={c}", f"seed={s}")
                    for d in point.datasets:
                        for row in r.models:
                            fits = 1 if row.partition("@")[0] in ONE_FIT else n_fits[d]
                            for f in range(fits):
                                deps[f"evaluate:{point.name}:{row}:{d}:{c}:{s}:{f}"], _ = \
                                    at_point.on_dataset("evaluate", d, *at, *row_overrides(row),
                                                        f"train.fit={f}")
                    for model in r.fixed:  # the same key on every dataset: none is read
                        deps[f"evaluate:{point.name}:{model}:{NO_DATASET}:{c}:{s}:0"], _ = \
                            at_point.on_dataset("evaluate", point.datasets[0], *at,
                                                f"train.model={model}")
        return deps

    def build(self, ctx: BuildContext) -> dict:
        import pandas as pd

        from catalyst_cli.report import fig_regimes
        from catalyst_cli.report import regimes as report

        cfg, out, r = ctx.cfg, ctx.out, ctx.cfg.regimes
        targeted = {name.partition(":")[2]: list(b.meta["summary"]["q_joints"])
                    for name, b in ctx.inputs.items() if name.startswith("stage1:")}
        frames, sizes = [], []
        for name, built in ctx.inputs.items():
            if not name.startswith("evaluate:"):
                continue
            _, point, model, dataset, case, seed, fit = name.split(":")
            frame = catalog.load(built.path, "evaluate.metrics", extra=METRIC_COLUMNS)
            if case == r.cases[0] and fit == "0" and dataset != NO_DATASET:
                sizes.append(self._size(ctx, built, point, model, dataset, int(seed),
                                        int(frame["joint"].max())))
            frames.append(frame.assign(point=point, model=model, dataset=dataset, case=case,
                                       seed=int(seed), fit=int(fit),
                                       not_converged=not_converged(built)))
        metrics = pd.concat(frames, ignore_index=True)
        catalog.save(out, "regimes.metrics_all", metrics)
        ps = report.point_per_seed(metrics, targeted)
        summary = report.point_summary(metrics, targeted)
        sizes = pd.DataFrame([s for s in sizes if s is not None],
                             columns=["point", "model", "target", "dataset", "seed",
                                      "rows_per_parameter"])
        if len(sizes):
            summary = summary.merge(sizes.groupby(["point", "model", "target", "dataset"],
                                                  as_index=False)["rows_per_parameter"].mean(),
                                    how="left", on=["point", "model", "target", "dataset"])
        pts = points(cfg)
        specs = axis_specs(cfg)
        sections, captions, crossings = [], [], []
        for axis in specs:
            table = report.axis_table(summary, axis)
            catalog.save(out, "regimes.axis", table, axis=axis["name"])
            sections.append(report.axis_markdown(table, axis, list(r.cases)))
            captions.append((axis["name"], fig_regimes.axis_plot(
                table, axis, list(r.cases), out / axis["name"])))
            if not axis["side"]:
                crossings.append(report.crossover(report.axis_per_seed(ps, axis), axis["name"],
                                                  axis["levels"]))
        cross = pd.concat(crossings, ignore_index=True) if crossings else pd.DataFrame(
            columns=list(report.CROSSOVER_COLUMNS))
        catalog.save(out, "regimes.crossover", cross)
        side = {p for a in specs if a["side"] for p in a["points"].values()} - {
            p for a in specs if not a["side"] for p in a["points"].values()}
        tables = [report.verdict_table(ps[ps["point"] == p], p, list(r.family))
                  for p in pts if p not in side]
        verdicts = (pd.concat([t for t in tables if len(t)], ignore_index=True)
                    if any(len(t) for t in tables)
                    else pd.DataFrame(columns=list(report.VERDICT_COLUMNS)))
        catalog.save(out, "regimes.verdicts", verdicts)
        what = {p.name: p.what for p in pts.values()}
        lost = {p: report.unusable(ps[ps["point"] == p], list(r.family))
                for p in pts if p not in side}
        lost = {p: d for p, d in lost.items() if d}
        verdict_md = [report.verdict_markdown(verdicts[verdicts["point"] == p], p, what[p],
                                              lost.get(p))
                      for p in pts if p not in side]
        text = "\n".join([*sections, report.crossover_markdown(cross), *verdict_md])
        catalog.save(out, "regimes.tables", text)
        top = report.summary_markdown(verdicts, {p: what[p] for p in pts if p not in side},
                                      lost)
        artifacts = _artifacts(ctx)
        provenance = [top, "## Provenance", "", *_provenance(ctx), *machines_markdown(artifacts)]
        catalog.save(out, "regimes.report", _report(
            provenance, "## The axes, the crossover and the verdicts\n\n" + text, captions,
            artifacts, title="CATALYST regime map: when does physics-guided data help?"))
        return {"n_points": len(pts), "n_comparisons": int(len(verdicts)),
                "n_held": int(verdicts["separated"].astype(bool).sum()) if len(verdicts) else 0,
                "n_seeds": len(cfg.seeds)}

    @staticmethod
    def _size(ctx, built, point, row, dataset, seed, dof) -> dict | None:
        """The training rows per free mixture parameter of a mixture row's train artifact
        (None for a model without a mixture, or one never trained)."""
        from catalyst_cli.report.models_table import row_parts
        from catalyst_cli.report.regimes import rows_per_parameter

        train = ctx.store.verify("train", built.meta["inputs"]["train"])["summary"]
        if not train.get("n_components") or not train.get("n_rows"):
            return None
        model, target = row_parts(row)
        return {"point": point, "model": model, "target": target, "dataset": dataset,
                "seed": seed, "rows_per_parameter": rows_per_parameter(
                    int(train["n_rows"]), int(train["n_components"]), 4 * dof)}


STAGE = Regimes()

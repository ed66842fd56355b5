"""`catalyst reproduce`: every artifact the tables need, in dependency order, then the report.

The missing artifacts form one graph (catalyst_cli/launch): each is built as soon as its inputs
are, on the configured launcher (``launcher=local|dask|slurm``), so stages overlap.

Overrides mean what a user means by them (``report_overrides``): ``seed=3`` is a one-seed run,
``seeds=0,1`` is the list of seeds, ``trajectory.K=V`` changes every training dataset whose
trajectory has K; those it cannot honour (``trajectory=``, ``evaluate=``, other sweeps) are refused
with exit 2 rather than ignored.
"""

from __future__ import annotations

import time
from pathlib import Path

from catalyst_cli.config import parse
from catalyst_cli.errors import BadInput
from catalyst_cli.launch import execute
from catalyst_cli.progress import Reporter
from catalyst_cli.pipeline.base import Job, experiment_name
from catalyst_cli.pipeline.runner import Runner
from catalyst_cli.store import Store
from catalyst_cli.sweep import planning_runner

ORDER = ("stage1", "stage2", "collect", "train", "evaluate", "diagnose", "table", "models",
         "regimes")
# The stage each `report` value makes reproduce build: the paper's tables, the models table or
# the regime map.
REPORT_STAGES = {"paper": "table", "extended": "models", "regimes": "regimes"}
# What the models table sets per artifact, beside SET_BY_REPRODUCE.
SET_BY_MODELS = {
    "plant": "the models table runs every plant of models.plants; choose them with "
             "models.plants=[default]",
    "train.model": "the models table trains every model of models.models and models.fixed",
}
# What the regime map sets per artifact: its axes may move the plant, so plant= stays free.
SET_BY_REGIMES = {
    "train.model": "the regime map trains every model of regimes.models and regimes.fixed",
}
# Groups reproduce sets itself for every artifact; choosing one would be ignored, so it is refused.
SET_BY_REPRODUCE = {
    "trajectory": "reproduce trains on every dataset of table.datasets; choose them with "
                  "table.datasets=[catalyst,cubic], or build one dataset's chain with "
                  "`catalyst evaluate trajectory=NAME`",
    "evaluate": "reproduce evaluates every case of table.cases; choose them with "
                "table.cases=[case1]",
}


def report_overrides(overrides) -> tuple[str, ...]:
    """The overrides of the table job that ``reproduce`` builds, as the user means them.

    ``seed=S`` becomes ``seeds=[S]`` (the table reads ``seeds``; each chain gets its own
    ``seed``); ``seeds=0,1`` or ``seeds=range(3)`` (a sweep in Hydra's grammar) becomes
    ``seeds=[0,1]``. BadInput for what reproduce would ignore: ``trajectory=`` and ``evaluate=``
    (it sets both per artifact), any other sweep, ``seed`` together with ``seeds``.
    """
    out, seed_keys = [], []
    for o in parse(overrides):
        key = o.get_key_element().lstrip("+~")
        if key in SET_BY_REPRODUCE:
            raise BadInput(f"{o.input_line!r} would be ignored: {SET_BY_REPRODUCE[key]}")
        if key in ("seed", "seeds"):
            seed_keys.append(o.input_line)
        if key == "seeds" and o.is_sweep_override():
            out.append(f"seeds=[{','.join(o.sweep_string_iterator())}]")
        elif o.is_sweep_override():
            raise BadInput(f"{o.input_line!r} is a sweep; reproduce runs one configuration (sweep "
                           f"a stage with `catalyst STAGE -m {o.input_line}`)")
        elif key == "seed":
            out.append(f"seeds=[{o.value()}]")  # one-seed run
        else:
            out.append(o.input_line)
    if len(seed_keys) > 1:
        raise BadInput(f"{' and '.join(map(repr, seed_keys))}: give the seeds once (seed=S for "
                       f"one seed, seeds=[0,1] for several)")
    return tuple(out)


def target_job(overrides, runner: Runner | None = None) -> Job:
    """The report job ``catalyst reproduce OVERRIDES`` builds: ``report=paper`` (the default) the
    paper's tables, ``report=extended`` (experiment=extended) the models table. With a runner,
    its plan cache answers for the config."""
    ov = report_overrides(overrides)
    table = Job("table", ov)
    stage = REPORT_STAGES[(runner.cfg(table) if runner is not None else table.cfg).report]
    refused = {"models": SET_BY_MODELS, "regimes": SET_BY_REGIMES}.get(stage, {})
    for o in parse(ov):
        key = o.get_key_element().lstrip("+~")
        if key in refused:
            raise BadInput(f"{o.input_line!r} would be ignored: {refused[key]}")
    return Job(stage, ov)


def plan(runner: Runner, target: Job) -> dict[str, dict[str, Job]]:
    """Every job ``target`` needs, by stage, one per key."""
    waves: dict[str, dict[str, Job]] = {s: {} for s in ORDER}
    todo = [target]
    while todo:
        job = todo.pop()
        key = runner.key(job)
        if key in waves[job.stage]:
            continue
        waves[job.stage][key] = job
        todo.extend(runner.inputs(job).values())
    return waves


def reproduce(store: Store, overrides: tuple[str, ...], *, force: bool, reporter: Reporter,
              runner: Runner | None = None):
    """Build every artifact the report needs (all of them again with ``force``) on the
    configured launcher (one task per artifact, started when its inputs are built), then publish
    the report to ``<root>/report/<experiment>-<robot>-<table key>/`` and ``report/latest``."""
    start = time.perf_counter()
    runner = planning_runner(store, reporter) if runner is None else runner
    target = target_job(overrides, runner)
    [outcome] = execute(runner, [target], force=force, force_upstream=force, reporter=reporter,
                        label="reproduce")
    reporter.close()
    report = publish_report(store, outcome, target, runner.cfg(target))
    print(f"report {report}")
    state = "cached" if outcome.cached else "built"
    print(f"{target.stage} {outcome.key} {state} {time.perf_counter() - start:.2f}s {outcome.path}")
    return outcome


def publish_report(store: Store, built, target: Job, cfg=None):
    """Publish the table artifact as ``report/<experiment>-<robot>-<table key>/`` (the store
    copies it and repoints ``report/latest``), so a tiny run never replaces the paper's report.
    The models table (report=extended) goes to ``report/extended-<robot>-<key>/`` under
    experiment=extended, ``report/<experiment>-extended-<robot>-<key>/`` under another.
    ``cfg``: the target's config when the caller has it (default ``target.cfg``)."""
    cfg = target.cfg if cfg is None else cfg
    experiment = experiment_name(target.overrides)
    if cfg.report != "paper" and experiment != cfg.report:
        experiment = f"{experiment}-{cfg.report}"
    name = f"{experiment}-{cfg.robot.name}-{built.key}"
    return store.publish_report(Path(built.path), name)

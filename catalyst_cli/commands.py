"""What each CLI command does, apart from parsing and printing."""

from __future__ import annotations

import shutil
from pathlib import Path

from catalyst_cli.config import expand_sweep
from catalyst_cli.errors import BadInput
from catalyst_cli.progress import Reporter
from catalyst_cli.stages import STAGES
from catalyst_cli.stages.base import Job
from catalyst_cli.stages.runner import Runner
from catalyst_cli.store import Store, artifact_key
from catalyst_cli.sweep import Outcome, run_many, run_one


def _job(stage: str, overrides: tuple[str, ...]) -> Job:
    if stage not in STAGES:
        raise BadInput(f"unknown stage {stage!r}; expected one of {', '.join(STAGES)}")
    job = Job(stage, overrides)
    # Validate the whole graph now, before anything is built or written.
    seen, todo = set(), [job]
    while todo:
        j = todo.pop()
        if j in seen:
            continue
        seen.add(j)
        spec = STAGES[j.stage]
        spec.check(j.cfg)
        todo.extend(spec.inputs(j).values())
    return job


def run_stage(stage: str, overrides: tuple[str, ...], *, multirun: bool, force: bool,
              reporter: Reporter) -> list[Outcome]:
    store = Store()
    if not multirun:
        job = _job(stage, overrides)
        if job.cfg.launcher.name == "local":  # in this process, with progress bars
            outcome = run_one(job, str(store.root), reporter.quiet, force)
        else:
            [outcome] = run_many([job], str(store.root), reporter, force)
        printed = STAGES[stage].printed
        if printed:
            print((Path(outcome.path) / printed).read_text().rstrip())
        print(outcome.line())
        return [outcome]
    jobs = [_job(stage, tuple(point)) for point in expand_sweep(overrides)]
    reporter.info(f"sweep: {len(jobs)} points on launcher={jobs[0].cfg.launcher.name}, "
                  f"n_jobs={jobs[0].cfg.n_jobs}")
    outcomes = run_many(jobs, str(store.root), reporter, force)
    print_sweep(stage, outcomes)
    return outcomes


def print_sweep(stage: str, outcomes: list[Outcome]) -> None:
    fields = STAGES[stage].summary_fields
    header = ["overrides", "key", "state", "seconds", *fields]
    rows = [[" ".join(o.job.overrides) or "(defaults)", o.key, "cached" if o.cached else "built",
             f"{o.seconds:.2f}", *[_fmt(o.summary.get(f)) for f in fields]] for o in outcomes]
    widths = [max(len(str(x)) for x in col) for col in zip(header, *rows)]
    for row in [header, *rows]:
        print("  ".join(str(x).ljust(w) for x, w in zip(row, widths)).rstrip())
    for o in outcomes:
        print(o.line())


def _fmt(value) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    return "" if value is None else str(value)


def stage_config(stage: str, overrides: tuple[str, ...]):
    job = _job(stage, overrides)
    runner = Runner(Store())
    spec = STAGES[stage]
    inputs = {name: runner.key(j) for name, j in spec.inputs(job).items()}
    return spec.config(job.cfg), inputs, runner.key(job)


def reproduce(overrides: tuple[str, ...], *, force: bool, reporter: Reporter) -> None:
    from catalyst_cli.stages.reproduce import reproduce as run

    run(Store(), overrides, force=force, reporter=reporter)


def list_rows(stage: str | None) -> list[dict]:
    if stage is not None and stage not in STAGES:
        raise BadInput(f"unknown stage {stage!r}; expected one of {', '.join(STAGES)}")
    rows = []
    for meta in Store().metas(stage):
        if "error" in meta:
            rows.append({"stage": meta["stage"], "key": meta["key"], "created": "-",
                         "summary": f"DAMAGED: {meta['error']}"})
            continue
        fields = STAGES[meta["stage"]].summary_fields if meta["stage"] in STAGES else ()
        summary = {f: meta["summary"].get(f) for f in fields if f in meta["summary"]}
        rows.append({"stage": meta["stage"], "key": meta["key"], "created": meta["created"],
                     "summary": " ".join(f"{k}={_fmt(v)}" for k, v in summary.items())})
    return rows


def show_meta(key: str) -> dict:
    store = Store()
    folder = store.find(key)
    if folder is None:
        raise BadInput(f"no artifact with key {key!r} under {store.root}")
    return store.verify(folder.parent.name, key)


def collect_garbage(dry_run: bool) -> list[tuple[str, str]]:
    """Leftover temporary folders, damaged artifacts, and artifacts no config reaches any more:
    those whose recorded config and inputs no longer give their key (a stage's schema changed)
    or whose inputs are gone."""
    store = Store()
    out = [(p, "temporary leftover") for p in store.leftovers()]
    # `reproduce` copies the report through .report-* folders next to report/; a run killed
    # there leaves one behind (see stages/reproduce.py publish_report).
    reports = [p for p in sorted(store.root.glob(".report-*")) if p.is_dir()]
    out += [(p, "temporary leftover") for p in reports]
    metas = store.metas()
    present = {(m["stage"], m["key"]) for m in metas if "error" not in m}
    for meta in metas:
        folder = store.path(meta["stage"], meta["key"])
        if "error" in meta:
            out.append((folder, meta["error"]))
        elif meta["stage"] not in STAGES:
            out.append((folder, "unknown stage"))
        elif artifact_key(meta["stage"], STAGES[meta["stage"]].version, meta["config"],
                          meta["inputs"]) != meta["key"]:
            out.append((folder, "stale: its stage's schema changed"))
        elif any((_input_stage(name), key) not in present for name, key in meta["inputs"].items()
                 if _input_stage(name)):
            out.append((folder, "orphan: an input is gone"))
    if not dry_run:
        for folder, _ in out:
            if folder in reports:
                shutil.rmtree(folder, ignore_errors=True)
            else:
                store.remove(folder)
    return [(str(p), why) for p, why in out]


def _input_stage(name: str) -> str | None:
    """Input names are '<stage>' or '<stage>:<label>'."""
    stage = name.split(":")[0]
    return stage if stage in STAGES else None

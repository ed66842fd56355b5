"""What each CLI command does, apart from parsing and printing."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

from catalyst_cli.config import expand_sweep
from catalyst_cli.errors import BadInput
from catalyst_cli.launch.plancache import conf_snapshot
from catalyst_cli.progress import SILENT, Reporter, count, describe
from catalyst_cli.stages.registry import STAGES
from catalyst_cli.pipeline.base import Job
from catalyst_cli.pipeline.runner import Runner, key_libs, stage_code
from catalyst_cli.store import Store, artifact_key, notes
from catalyst_cli.store.files import FAILED_STATUSES
from catalyst_cli.sweep import Outcome, planning_runner, run_many


def _job(stage: str, overrides: tuple[str, ...], runner: Runner | None = None) -> Job:
    if stage not in STAGES:
        raise BadInput(f"unknown stage {stage!r}; expected one of {', '.join(STAGES)}")
    job = Job(stage, overrides)
    runner = runner if runner is not None else Runner(Store())
    if runner.cache is not None and runner.cache.checked(job):
        return job  # this job and everything upstream passed these checks before
    # Validate the whole graph now, before anything is built or written: each artifact once
    # (a check reads only what its stage's key covers, so equal keys pass or fail alike).
    seen, checked, todo = set(), set(), [job]
    with conf_snapshot():
        while todo:
            j = todo.pop()
            if j in seen:
                continue
            seen.add(j)
            name = (j.stage, runner.key(j))
            if name in checked:
                continue
            checked.add(name)
            STAGES[j.stage].check(j.cfg)
            todo.extend(runner.inputs(j).values())
    if runner.cache is not None:
        runner.cache.mark_checked(job)
    return job


def _save(runner: Runner, create_store: bool = True) -> None:
    if runner.cache is not None:
        runner.cache.save(create_store)


validated_job = _job  # the public name, for the export command (cli.py)


def run_stage(stage: str, overrides: tuple[str, ...], *, multirun: bool, force: bool,
              reporter: Reporter) -> list[Outcome]:
    store = notes.NotingStore()
    if not multirun:
        runner = planning_runner(store, reporter)
        job = _job(stage, overrides, runner)
        if job.cfg.launcher.name == "local":  # in this process, with progress bars
            planned, missing = _to_build(runner, [job], force, upstream=True)
            reporter.plan(planned, stage, missing)
            _save(runner)
            outcome = Outcome.of(job, runner.ensure(job, force=force))
        else:
            [outcome] = run_many([job], str(store.root), reporter, force)
        reporter.close()
        printed = STAGES[stage].printed
        if printed:
            print((Path(outcome.path) / printed).read_text().rstrip())
        print(outcome.line())
        return [outcome]
    jobs = [_job(stage, tuple(point)) for point in expand_sweep(overrides)]
    reporter.info(f"sweep: {count(len(jobs), 'point')} on launcher={jobs[0].cfg.launcher.name}, "
                  f"n_jobs={jobs[0].cfg.n_jobs}")
    outcomes = run_many(jobs, str(store.root), reporter, force)
    reporter.close()
    print_sweep(stage, outcomes)
    return outcomes


def _to_build(runner: Runner, jobs: list[Job], force: bool, upstream: bool
              ) -> tuple[int, dict[tuple[str, str], str]]:
    """How many artifacts building ``jobs`` will publish (``--force`` rebuilds the jobs), and
    (stage, key) -> progress label of those the store lacks now."""
    from catalyst_cli.reproduce import plan

    missing, forced = {}, set()
    for job in jobs:
        graph = plan(runner, job) if upstream else {job.stage: {runner.key(job): job}}
        missing.update({(s, k): j for s, wave in graph.items() for k, j in wave.items()
                        if runner.store.status(s, k) != "ok"})
        if force:
            forced.add((job.stage, runner.key(job)))
    return len(set(missing) | forced), {name: describe(j) for name, j in missing.items()}


def print_sweep(stage: str, outcomes: list[Outcome]) -> None:
    # a field no point has (collect's dataset, on simulated runs) gets no empty column
    fields = [f for f in STAGES[stage].summary_fields if any(f in o.summary for o in outcomes)]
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
    runner = planning_runner(Store(), SILENT)
    job = _job(stage, overrides, runner)
    inputs = {name: runner.key(j) for name, j in runner.inputs(job).items()}
    _save(runner, create_store=False)
    return STAGES[stage].config(job.cfg), inputs, runner.key(job)


def reproduce(overrides: tuple[str, ...], *, force: bool, reporter: Reporter) -> None:
    from catalyst_cli.reproduce import reproduce as run
    from catalyst_cli.reproduce import target_job

    store = notes.NotingStore()
    runner = planning_runner(store, reporter)
    target = target_job(overrides, runner)
    # bad input anywhere in the graph: exit 2, nothing built (the plan cache answers when warm)
    _job(target.stage, target.overrides, runner)
    run(store, overrides, force=force, reporter=reporter, runner=runner)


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


LIST_HEADER = ("stage", "key", "created", "dataset", "summary")
MIN_PREFIX = 4  # hex digits of a key that `show` accepts


def list_table(stage: str | None) -> list[dict]:
    """``ls``'s human rows: list_rows' fields plus ``dataset`` (the training dataset a
    stage2, collect, train, evaluate or diagnose artifact is of; ``-`` for the others), and a
    summary without empty fields or the one the dataset column already shows (an imported
    collect's ``dataset=<id>``)."""
    rows = list_rows(stage)
    store = Store()
    metas = {(m["stage"], m["key"]): m for m in store.metas(stage)}
    known: dict[tuple[str, str], dict | None] = {}

    def meta_of(st: str, key: str) -> dict | None:
        if (st, key) in metas:
            return metas[(st, key)]
        if (st, key) not in known:
            recorded = store.path(st, key) / "meta.json"
            try:
                known[(st, key)] = json.loads(recorded.read_text())
            except (OSError, ValueError):
                known[(st, key)] = None
        return known[(st, key)]

    out = []
    for row in rows:
        meta = metas.get((row["stage"], row["key"]), {})
        summary, dataset = row["summary"], _dataset(meta, meta_of)
        if "error" not in meta:
            fields = STAGES[meta["stage"]].summary_fields if meta["stage"] in STAGES else ()
            parts = (f"{f}={_fmt(meta['summary'].get(f))}" for f in fields
                     if _fmt(meta["summary"].get(f)) != "")
            summary = " ".join(p for p in parts if p != dataset)
        out.append({**row, "dataset": dataset, "summary": summary})
    return out


# Where a stage's dataset comes from: the input to follow, until a stage2 or imported collect.
_DATASET_INPUT = {"collect": "stage2", "train": "collect", "evaluate": "train",
                  "diagnose": "collect"}


def _dataset(meta: dict, meta_of) -> str:
    for _ in range(len(_DATASET_INPUT) + 1):
        if not meta or "error" in meta or "config" not in meta:
            return "?" if meta else "-"
        config = meta["config"]
        if meta["stage"] == "collect" and config.get("dataset"):
            return f"dataset={config['dataset']}"  # logged data, as train takes it
        if meta["stage"] == "stage2":
            trajectory = config.get("trajectory") or {}
            name = trajectory.get("name", "?")
            w_s = trajectory.get("w_s")
            return name if w_s is None else f"{name}(w_s={_fmt(w_s)})"
        upstream = _DATASET_INPUT.get(meta["stage"])
        if upstream is None:
            return "-"
        key = next((k for n, k in meta.get("inputs", {}).items()
                    if n.split(":")[0] == upstream), None)
        if key is None:
            return "?"
        meta = meta_of(upstream, key) or {"stage": upstream, "error": "missing"}
    return "?"


def show_meta(key: str) -> dict:
    """The meta.json of the artifact whose key is ``key`` or starts with it (at least
    MIN_PREFIX hex digits, matching one artifact)."""
    store = Store()
    key = key.strip().lower()  # keys are lower-case hex; a pasted upper-case one still finds it
    if len(key) < MIN_PREFIX:
        raise BadInput(f"key prefix {key!r} is too short: give at least {MIN_PREFIX} hex digits "
                       f"of the key")
    hits = [] if not re.fullmatch(r"[0-9a-f]+", key) else [
        folder for st in store.stages() for folder in sorted((store.root / st).glob(f"{key}*"))
        if folder.is_dir() and not folder.name.startswith(".")]
    if not hits:
        raise BadInput(f"no artifact with key {key!r} under {store.root}")
    if len(hits) > 1:
        names = ", ".join(f"{f.parent.name}/{f.name}" for f in hits)
        raise BadInput(f"key prefix {key!r} matches {len(hits)} artifacts: {names}; give more "
                       f"digits")
    return store.verify(hits[0].parent.name, hits[0].name)


def _target(stage: str | None, overrides: tuple[str, ...], runner: Runner) -> Job:
    """The job of ``catalyst STAGE OVERRIDES``; without a stage, the report reproduce builds."""
    if stage is None:
        from catalyst_cli.reproduce import target_job

        target = target_job(overrides, runner)
        return _job(target.stage, target.overrides, runner)
    return _job(stage, overrides, runner)


def artifact_status(stage: str | None, overrides: tuple[str, ...]) -> list[dict]:
    """Every artifact the command would need, upstream first, each with its state (nothing is
    built): ``cached``, ``build`` (a config never built), ``rebuild (code changed)`` (the same
    config was built by other code), ``rebuild (library versions changed)``, ``rebuild
    (upstream code changed)`` (same config and code, but an input is rebuilt), or ``rebuild
    (damaged: ...)``."""
    from catalyst_cli.reproduce import ORDER, plan

    store = Store()
    runner = planning_runner(store, SILENT)
    target = _target(stage, overrides, runner)
    base = set(target.overrides)
    read: dict[Job, frozenset[str]] = {}
    with conf_snapshot():
        waves = plan(runner, target)
        jobs = [(st, key, job) for st in ORDER for key, job in waves[st].items()]
        paths = {job: _read_paths(runner, job, read) for _, _, job in jobs}
    _save(runner, create_store=False)
    recorded: dict[str, list[dict]] = {}
    rows = []
    for st, key, job in jobs:
        state = _state(store, runner, job, recorded)
        rows.append({"stage": st, "key": key, "state": state,
                     "overrides": " ".join(o for o in job.overrides
                                           if o not in base and _reads(o, paths[job])),
                     "failed": _failed(store, st, key, state)})
    return rows


def _read_paths(runner: Runner, job: Job, memo: dict) -> frozenset[str]:
    """The dotted config paths that enter ``job``'s key: its stage's keyed config and, through
    the input keys, every upstream stage's."""
    if job not in memo:
        own = runner.cache.reads(job) if runner.cache is not None else None
        if own is None:
            own = frozenset(_flat(STAGES[job.stage].config(job.cfg)))
            if runner.cache is not None:
                runner.cache.put_reads(job, own)
        found = set(own)
        for upstream in runner.inputs(job).values():
            found |= _read_paths(runner, upstream, memo)
        memo[job] = frozenset(found)
    return memo[job]


def _flat(section, prefix: str = ""):
    if isinstance(section, dict) and section:
        for k, v in section.items():
            yield from _flat(v, f"{prefix}{k}.")
    elif prefix:
        yield prefix[:-1]


def _reads(override: str, paths: frozenset[str]) -> bool:
    """Whether ``override`` (``a.b=v``, or a group choice ``a=name``) sets a path in ``paths``."""
    key = override.split("=", 1)[0].lstrip("+~")
    return key in paths or any(p.startswith(f"{key}.") or key.startswith(f"{p}.")
                               for p in paths)


def _failed(store: Store, stage: str, key: str, state: str) -> str:
    """How the last run of this artifact failed, or "": a build that raised (its note), or a
    published artifact whose runs failed (status diverged or not_collected, as the catalogue's
    metrics record it)."""
    if state == "cached":
        status = store.verify(stage, key).get("summary", {}).get("status")
        return f"status {status}" if status in FAILED_STATUSES else ""
    return notes.failure(store.root, stage, key) or ""


def _state(store: Store, runner: Runner, job: Job, recorded: dict[str, list[dict]]) -> str:
    keys = runner.keys(job)
    status = store.status(job.stage, keys.key)
    if status == "ok":
        return "cached"
    if status != "missing":
        return f"rebuild (damaged: {status})"
    if job.stage not in recorded:  # each stage's meta.json files are read once
        recorded[job.stage] = store.recorded(job.stage)
    same = [m for m in recorded[job.stage] if m.get("config_key") == keys.config_key]
    if not same:
        return "build"
    if any(m.get("code") != keys.code for m in same):
        return "rebuild (code changed)"
    libs = key_libs(STAGES[job.stage])
    if any(m.get("libs", {}).get("machine") != libs.get("machine") for m in same):
        return "rebuild (built on another machine: its BLAS differs)"
    if any(m.get("libs") != libs for m in same):
        return "rebuild (library versions changed)"
    return "rebuild (upstream code changed)"


def artifact_path(stage: str, overrides: tuple[str, ...]) -> tuple[Path, str]:
    """The folder ``catalyst STAGE OVERRIDES`` builds or reads, and whether it holds a valid
    artifact there (``ok``), none (``missing``) or a damaged one."""
    store = Store()
    job = _job(stage, overrides)
    key = Runner(store).key(job)
    return store.path(stage, key), store.status(stage, key)


def collect_garbage(dry_run: bool, old_code: bool = False) -> list[tuple[str, str, bool]]:
    """(path, why, removed) for everything gc finds: leftover temporary folders, damaged
    artifacts, stale ones (their key no longer follows from what their meta.json records: the
    stage's schema changed), orphans (an input is gone or goes in this run; a damaged input
    is not gone: rebuilt under its key, it is bit-identical), and artifacts built by other code.

    Keys are not recomputed from today's code: each artifact's stored code hash and library
    versions are compared with today's. Artifacts of other code are kept unless ``old_code``
    (an edit must never cost a store as a side effect); ``removed`` says which were (or, with
    ``dry_run``, would be) removed.
    """
    store = Store()
    out = [(p, "temporary leftover") for p in store.leftovers()]
    # Older versions copied the report through .report-* folders in the store root.
    reports = [p for p in sorted(store.root.glob(".report-*")) if p.is_dir()]
    out += [(p, "temporary leftover") for p in reports]
    metas = store.metas()
    present = {(m["stage"], m["key"]) for m in metas if "error" not in m}
    # A damaged artifact's key still holds: rebuilt, its payload is bit-identical, so what was
    # built on it stays valid. Only the damaged one goes (noted, so that a later gc agrees).
    damaged = {(m["stage"], m["key"]) for m in metas if "error" in m and m["stage"] in STAGES}
    rebuildable = notes.rebuildable(store.root)
    reachable = present | damaged | rebuildable
    code = {name: stage_code(spec) for name, spec in STAGES.items()}
    old, live = [], []
    for meta in metas:
        folder = store.path(meta["stage"], meta["key"])
        if "error" in meta:
            out.append((folder, meta["error"]))
        elif meta["stage"] not in STAGES:
            out.append((folder, "unknown stage"))
        elif "code" not in meta or "config_key" not in meta:
            old.append((folder, "built by other code: before code entered the keys"))
        elif artifact_key(meta["stage"], STAGES[meta["stage"]].version, meta["config"],
                          meta["inputs"], code=meta["code"], libs=meta.get("libs")
                          ) != meta["key"]:
            out.append((folder, "stale: its stage's schema changed"))
        elif meta["code"] != code[meta["stage"]]:
            old.append((folder, f"built by other code: {meta['stage']} code {meta['code']}, "
                                f"now {code[meta['stage']]}"))
        elif meta.get("libs") != key_libs(STAGES[meta["stage"]]):
            old.append((folder, f"built by other code or machine: library versions and machine "
                                f"{meta.get('libs')}"))
        else:
            live.append(meta)
    # Orphans: an input is gone, or goes in this run (stale, unknown, an orphan itself, or
    # other code's with --old-code), so the dry run lists all that repeated runs would remove.
    going = {(p.parent.name, p.name) for p, _ in out} - damaged
    going |= {(p.parent.name, p.name) for p, _ in old} if old_code else set()
    while True:
        orphans = [m for m in live if any(
            (_input_stage(name), key) not in reachable or (_input_stage(name), key) in going
            for name, key in m["inputs"].items() if _input_stage(name))]
        if not orphans:
            break
        for meta in orphans:
            live.remove(meta)
            going.add((meta["stage"], meta["key"]))
            out.append((store.path(meta["stage"], meta["key"]), "orphan: an input is gone"))
    found = [(p, why, True) for p, why in out] + [(p, why, old_code) for p, why in old]
    if not dry_run:
        for folder, _, remove in found:
            if not remove:
                continue
            if folder in reports:
                shutil.rmtree(folder, ignore_errors=True)
            else:
                store.remove(folder)
            if (folder.parent.name, folder.name) in damaged:
                notes.mark_rebuildable(store.root, folder.parent.name, folder.name)
        for stage, key in rebuildable & present:  # rebuilt since: the note is spent
            notes.built(store.root, stage, key)
    return [(str(p), why, remove) for p, why, remove in found]


def _input_stage(name: str) -> str | None:
    """Input names are '<stage>' or '<stage>:<label>'."""
    stage = name.split(":")[0]
    return stage if stage in STAGES else None


def import_dataset(store, path, robot: str | None, reporter, overrides: tuple[str, ...] = ()):
    """Check a logged file and store it as a collect artifact: (dataset id, Built, overrides),
    the overrides being what train and evaluate need to find it (those given, robot included)."""
    from catalyst_cli.config import compose
    from catalyst_cli.config.compose import parse
    from catalyst_cli.stages import imported

    keys = {o.get_key_element().lstrip("+~"): o for o in parse(overrides)}
    if "dataset" in keys:
        raise BadInput(f"{keys['dataset'].input_line}: import-dataset sets dataset= itself "
                       f"(the file's id)")
    if robot is not None:
        if "robot" in keys and str(keys["robot"].value()) != robot:
            raise BadInput(f"--robot {robot} and {keys['robot'].input_line} name two robots")
        if "robot" not in keys:
            overrides = (*overrides, f"robot={robot}")
    path = Path(path)
    if not path.is_file():
        raise BadInput(f"{path}: no such file")
    frame, info = imported.check_dataset(path, compose(overrides))
    ident = imported.dataset_id(path)
    overrides = (f"dataset={ident}", *overrides)
    with imported.offered(ident, frame, path.name, info):
        built = Runner(store, reporter).ensure(Job("collect", overrides))
    return ident, built, overrides


def version_text() -> str:
    """`catalyst --version`: the version and commit, then the library versions artifacts record."""
    from catalyst_cli.pipeline.base import git_state
    from catalyst_cli.pipeline.runner import versions

    found = versions()
    commit = git_state()
    state = " (dirty)" if commit["commit"] is not None and commit["dirty"] else ""
    libs = ", ".join(f"{k} {v}" for k, v in found.items() if k != "catalyst-cli" and v is not None)
    return (f"catalyst {found.get('catalyst-cli') or 'unknown'}, commit "
            f"{commit['commit'] or 'unknown'}{state}\n{libs}")

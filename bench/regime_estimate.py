"""What a command would cost cold, from the build times another store measured.

    python -m bench.regime_estimate STORE [--workers 2 16 64] [--out FILE] [override ...]
    python -m bench.regime_estimate STORE --factorial [--robots A B ...] [override ...]

e.g. ``python -m bench.regime_estimate <store of a cold regimes_small run> experiment=regimes``
estimates the default regime grid from the small one's builds.

The command's graph is planned as if the store were empty. Each node gets the median measured
``wall_s`` (meta.json) of the store's artifacts that look like it: the same stage, arm, plant
kind, sensing, trajectory design, model, case and split, read from the node's own
config part and those of its inputs, as the store's meta.json files record them (so a train
node knows its data's design and length through its collect and Stage 2 inputs). Where none
matches, the match is relaxed in a fixed order, and a stage whose cost grows with the data's
length (Stage 2, collect, train) is scaled from the nearest measured length in proportion to T.
Every node says how it was matched; nodes matched without their arm (`robot.name`, one the
store never built) are counted apart, as their estimate is another arm's.

``--factorial`` estimates the full factorial of a regime config instead (``experiment=regimes``
by default: the axes of ``regimes.run`` crossed, every dataset of ``regimes.datasets`` and
``paper_datasets`` on every point, the arms ``--robots``), too large to plan whole (over a
million builds). The evaluate jobs of the first seed at the paper point's plant and gain are
planned for real, the way the regimes stage asks for them (every arm, sensing, length,
dataset, model, fit and case); the seeds, plants and gains then multiply each node by the
sharing rule (tests/test_regimes.py counts a planned grid against it): Stage 2 by the seeds;
collect and the learned models by the seeds and the distinct plants (at mismatch 0 every
payload is the same plant); CAD only once per arm, the oracle per plant; evaluate by the seeds,
plants and gains. That assumes a build costs what it costs at the paper point: a run that
diverges stops early, and a diverged collect leaves its train and evaluate nothing to do, so
where the loop diverges (the softest gains, the largest mismatch) the estimate is high. The
makespan is given by its bounds, Stage 1's sweep (which holds every worker) counted whole:
at least the larger of Stage 1 plus the other build-seconds over W and the longest chain, at
most that plus the longest chain (Graham's bound for a pool that never idles while a build is
ready). With no regimes report in the store, the report is counted at 0 s (``report_s`` null).

The makespan on W workers is bench_schedule's replay of the local pool's rules (longest
remaining path first; Stage 1's sweep alone); beside it the floor, the build-seconds over W.
A replay with the measured times is not a measurement: a loaded machine, other BLAS threads or
another CPU move them, and the pool's own overhead (a few % on 2 cores) is not in it.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from collections import Counter, defaultdict
from pathlib import Path

from bench.bench_schedule import makespan
from catalyst_cli.errors import CatalystError
from catalyst_cli.launch import plan
from catalyst_cli.launch.priority import start_order
from catalyst_cli.store.keys import canonical_json

# The features of an artifact, most specific first; the match drops them from the end.
FEATURES = ("stage", "robot", "plant", "sensing", "trajectory", "model", "case", "split")
# Stages whose cost grows in proportion to the data's length T (a 1 kHz record of T seconds).
SCALES_WITH_T = frozenset({"stage2", "collect", "train"})
# The relaxations, in order: which features a match may ignore.
RELAX = ((), ("split",), ("sensing",), ("sensing", "split"), ("plant", "sensing", "split"),
         ("trajectory", "plant", "sensing", "split"),
         ("trajectory", "model", "case", "plant", "sensing", "split"),
         ("robot", "trajectory", "model", "case", "plant", "sensing", "split"))


def features(lineage: dict[str, dict]) -> tuple[dict, float | None]:
    """(features, T) of an artifact from the config parts of itself and its inputs, by stage."""
    def get(section, key=None):
        for part in lineage.values():
            if section in part and part[section] is not None:
                return part[section] if key is None else part[section].get(key)
        return None

    robots = [part["robot"] for part in lineage.values() if part.get("robot")]
    named = [rb["name"] for rb in robots if "name" in rb]
    # Stage 2 keeps only the arm's limits (unless its design reads the URDF): name it by them
    robot = named[0] if named else (canonical_json(robots[0]) if robots else None)
    plant, trajectory = get("plant"), get("trajectory")
    train, evaluate = get("train"), get("evaluate")
    sensing = get("sensing")
    out = {"stage": next(iter(lineage)),
           "robot": robot,
           "plant": None if plant is None else ("realistic" if "ripple_harmonics" in plant
                                                else f"rigid x{plant.get('substeps', 1)}"),
           "sensing": None if plant is None and sensing is None else
           (sensing or {}).get("name", "gaussian"),
           "trajectory": trajectory.get("name") if trajectory else None,
           # the learner as its key has it (kind, target, EM settings), the fit index aside
           "model": None if train is None else json.dumps(
               {k: v for k, v in train.items() if k != "fit"}, sort_keys=True),
           "case": evaluate.get("name") if evaluate else None,
           "split": evaluate.get("split") if evaluate else None}
    return out, (float(trajectory["t_fin"]) if trajectory and "t_fin" in trajectory else None)


def _measured_lineage(store: Path, stage: str, key: str,
                      cache: dict) -> tuple[dict[str, dict], dict]:
    """(lineage, meta) of an artifact, each meta.json read once through ``cache``."""
    if (stage, key) not in cache:
        meta = json.loads((store / stage / key / "meta.json").read_text())
        lineage = {stage: meta.get("config", {})}
        for label, up in meta.get("inputs", {}).items():
            up_stage = label.split(":")[0]
            try:
                for s, part in _measured_lineage(store, up_stage, up, cache)[0].items():
                    lineage.setdefault(s, part)
            except OSError:
                pass
        cache[(stage, key)] = lineage, meta
    return cache[(stage, key)]


def unit_costs(store: Path) -> list[tuple[dict, float | None, float]]:
    """(features, T, wall_s) of every built artifact of ``store``."""
    from catalyst_cli.store import Store

    cache: dict = {}
    out = []
    built = [(stage, folder.name) for stage in Store(store).stages()
             for folder in sorted((store / stage).iterdir())
             if folder.is_dir() and not folder.name.startswith(".")]
    for stage, key in built:
        try:
            lineage, meta = _measured_lineage(store, stage, key, cache)
            wall = float(meta["wall_s"])
            feats, t = features(lineage)
        except (OSError, ValueError, KeyError, TypeError):
            continue  # a half-written or foreign file: not a measurement
        out.append((feats, t, wall))
    return out


def planned_lineages(graph, runner) -> dict[str, dict[str, dict]]:
    """Each node's config part and its inputs', the way meta.json records them."""
    lineages: dict[str, dict[str, dict]] = {}
    for name, node in graph.nodes.items():  # topological order: inputs come first
        lineage = {node.stage: runner.stage(node.stage).config(node.cfg)}
        for up_stage, up_key in node.inputs.values():
            for s, part in lineages.get(f"{up_stage}-{up_key}", {}).items():
                lineage.setdefault(s, part)
        lineages[name] = lineage
    return lineages


def estimate(feats: dict, t: float | None, costs) -> tuple[float, str]:
    """(seconds, how it was matched) for one node."""
    for ignored in RELAX:
        keep = [f for f in FEATURES if f not in ignored]
        same = [(mt, w) for mf, mt, w in costs if all(mf[f] == feats[f] for f in keep)]
        if not same:
            continue
        how = "exact" if not ignored else "without " + ", ".join(ignored)
        if feats["stage"] in SCALES_WITH_T and t is not None:
            at_t = [w for mt, w in same if mt == t]
            if at_t:
                return statistics.median(at_t), how
            lengths = [mt for mt, _ in same if mt]
            if lengths:
                near = min(lengths, key=lambda mt: abs(mt - t))
                w = statistics.median([w for mt, w in same if mt == near])
                return w * t / near, f"{how}, scaled from T = {near:g} s"
        return statistics.median(w for _, w in same), how
    raise ValueError(f"the store holds no {feats['stage']} artifact")


def run(store: Path, overrides: tuple[str, ...], workers: list[int]) -> dict:
    from catalyst_cli.pipeline.runner import Runner
    from catalyst_cli.reproduce import target_job
    from catalyst_cli.store import Store

    start = time.perf_counter()
    costs = unit_costs(store)
    if not costs:
        raise FileNotFoundError(f"{store}: no built artifact with a meta.json")
    with tempfile.TemporaryDirectory() as empty:
        runner = Runner(Store(Path(empty)))
        graph = plan(runner, [target_job(overrides, runner)])
        lineages = planned_lineages(graph, runner)
    seconds, matched, by_stage = {}, Counter(), defaultdict(lambda: [0, 0.0])
    other_arm = 0
    for name, node in graph.nodes.items():
        feats, t = features(lineages[name])
        seconds[name], how = estimate(feats, t, costs)
        matched[how] += 1
        other_arm += "robot" in how
        by_stage[node.stage][0] += 1
        by_stage[node.stage][1] += seconds[name]
    order = start_order(graph)
    spans = {w: makespan(graph, seconds, w, order) for w in workers}
    return {
        "command": list(overrides), "store": str(store), "measured_artifacts": len(costs),
        "nodes": len(graph.nodes), "build_seconds": round(sum(seconds.values()), 1),
        "by_stage": {s: {"builds": c, "build_seconds": round(w, 1)} for s, (c, w) in
                     by_stage.items()},
        "makespan_s": {str(w): round(spans[w][0], 1) for w in workers},
        "floor_s": {str(w): round(spans[w][1], 1) for w in workers},
        "matched": dict(matched.most_common()), "nodes_from_another_arm": other_arm,
        "estimate_s": round(time.perf_counter() - start, 1)}


def _plants(overrides: tuple[str, ...], robot: str, mismatch, payload) -> int:
    """The number of distinct plants the mismatch and payload levels cross into (at s = 0 the
    payload is scaled away, so every payload is the same plant)."""
    from catalyst_cli.config.compose import compose
    from catalyst_cli.configured import plain
    from catalyst_cli.store.keys import canonical_json

    return len({canonical_json(plain(compose((
        *overrides, f"robot={robot}", f"plant.mismatch_scale={m}",
        f"plant.payload_mass={w}")).plant)) for m in mismatch for w in payload})


def factorial(store: Path, overrides: tuple[str, ...], robots: list[str],
              workers: list[int]) -> dict:
    """The full factorial's builds, their estimated cost and makespan bounds."""
    from catalyst_cli.config.compose import compose
    from catalyst_cli.pipeline.base import Job
    from catalyst_cli.pipeline.runner import Runner
    from catalyst_cli.report.models_table import row_overrides
    from catalyst_cli.stages.regimes import ONE_FIT
    from catalyst_cli.store import Store

    start = time.perf_counter()
    costs = unit_costs(store)
    if not costs:
        raise FileNotFoundError(f"{store}: no built artifact with a meta.json")
    base = compose(overrides)
    r, ax = base.regimes, base.regimes.axes

    def levels(name, default):  # an axis that does not run stays at the base config's value
        return list(ax[name].levels) if name in r.run else [default]

    mismatch = levels("mismatch", base.plant.get("mismatch_scale", 1.0))
    payload = levels("payload", base.plant.payload_mass)
    gains = len(levels("gain", base.evaluate.gain_scale))
    lengths = [(f"trajectory.t_fin={float(t):g}",) for t in levels("budget", None)
               if t is not None] or [()]
    sensings = [("sensing=gaussian",)]
    if "sensing" in r.run or "cutoff" in r.run:
        own = float(compose([*overrides, "sensing=encoder"]).sensing.cutoff_hz)
        cutoffs = [own] * ("sensing" in r.run) + [float(c) for c in levels("cutoff", own)
                                                    if "cutoff" in r.run]
        sensings += [("sensing=encoder",) + (() if c == own else (f"sensing.cutoff_hz={c:g}",))
                     for c in dict.fromkeys(cutoffs)]
    datasets = list(dict.fromkeys([*r.datasets, *r.paper_datasets]))
    # The graph of the first seed at the paper point's plant and gain is planned for real, the
    # way the regimes stage asks for it; the plants, seeds and gains multiply it.
    s0, targets, plants = base.seeds[0], [], {}
    for robot in robots:
        plants[robot] = _plants(overrides, robot, mismatch, payload)
        for sensing in sensings:
            for length in lengths:
                at = Job("evaluate", (*overrides, f"robot={robot}", *sensing, *length))
                for case in r.cases:
                    fixed = (f"evaluate={case}", f"seed={s0}")
                    for d in datasets:
                        for row in r.models:
                            n_fits = 1 if row.partition("@")[0] in ONE_FIT else \
                                at.on_dataset("train", d)[0].cfg.train.n_fits
                            targets += [at.on_dataset("evaluate", d, *fixed, *row_overrides(row),
                                                      f"train.fit={f}")[0]
                                        for f in range(n_fits)]
                    targets += [at.on_dataset("evaluate", datasets[0], *fixed,
                                              f"train.model={m}")[0] for m in r.fixed]
    with tempfile.TemporaryDirectory() as empty:
        runner = Runner(Store(Path(empty)))
        graph = plan(runner, targets)
        lineages = planned_lineages(graph, runner)
    seeds = len(base.seeds)

    def times(node) -> int:
        p = plants[node.cfg.robot.name]
        model = node.cfg.train.model if node.stage in ("train", "evaluate") else None
        return {"stage1": 1, "stage2": seeds, "collect": seeds * p,
                "train": {"cad": 1, "oracle": p}.get(model, seeds * p),
                "evaluate": seeds * p * gains}[node.stage]

    seconds, matched = {}, Counter()
    by_stage, other_arm = defaultdict(lambda: [0, 0.0]), 0
    for name, node in graph.nodes.items():
        feats, t = features(lineages[name])
        seconds[name], how = estimate(feats, t, costs)
        n = times(node)
        matched[how] += n
        other_arm += n * ("robot" in how)
        by_stage[node.stage][0] += n
        by_stage[node.stage][1] += n * seconds[name]
    ends: dict[str, float] = {}  # the longest chain ending at each node (topological order)
    for name, node in graph.nodes.items():
        ends[name] = seconds[name] + max((ends[u] for u in node.needs), default=0.0)
    reports = [w for f, _, w in costs if f["stage"] == "regimes"]
    report = statistics.median(reports) if reports else None
    longest = max(ends.values()) + (report or 0.0)
    total = sum(w for _, w in by_stage.values()) + (report or 0.0)
    stage1 = by_stage["stage1"][1]  # the sweep holds every worker: it does not spread
    return {
        "command": ["--factorial", *overrides], "robots": robots, "store": str(store),
        "measured_artifacts": len(costs), "planned_nodes": len(graph.nodes),
        "plants": plants, "sensings": [" ".join(x) for x in sensings],
        "lengths": [" ".join(x) for x in lengths], "gains": gains, "seeds": seeds,
        "builds": sum(c for c, _ in by_stage.values()) + 1, "build_seconds": round(total, 1),
        "by_stage": {s: {"builds": c, "build_seconds": round(w, 1)} for s, (c, w) in
                     by_stage.items()},
        "report_s": report if report is None else round(report, 1),
        "longest_chain_s": round(longest, 1),
        "makespan_at_least_s": {str(w): round(max(stage1 + (total - stage1) / w, longest), 1)
                                for w in workers},
        "makespan_at_most_s": {str(w): round(stage1 + (total - stage1) / w + longest, 1)
                               for w in workers},
        "matched": dict(matched.most_common()), "builds_from_another_arm": other_arm,
        "estimate_s": round(time.perf_counter() - start, 1)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("store", type=Path)
    p.add_argument("--workers", type=int, nargs="+", default=[2, 16, 64])
    p.add_argument("--out", type=Path)
    p.add_argument("--factorial", action="store_true",
                   help="the full factorial of a regime config (default experiment=regimes)")
    p.add_argument("--robots", nargs="+", default=["yaw_pitch_pitch", "panda_pitch", "panda"])
    p.add_argument("overrides", nargs="*")
    a = p.parse_intermixed_args(argv)
    try:
        if a.factorial:
            r = factorial(a.store, tuple(a.overrides) or ("experiment=regimes",), a.robots,
                          a.workers)
        else:
            r = run(a.store, tuple(a.overrides), a.workers)
    except (FileNotFoundError, ValueError, CatalystError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    text = json.dumps(r, indent=1)
    if a.out:
        a.out.parent.mkdir(parents=True, exist_ok=True)
        a.out.write_text(text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())

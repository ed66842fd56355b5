"""Which machine factors change the payload files Stage 1, Stage 2, collect and train write.

    python -m bench.machine_factors [--sizes tiny|paper|both] [--out PATH] [--root DIR]
                                    [--variants base sandybridge ...] [--paper-seeds 0 1 2]
                                    [--reduced-seeds 0] [--nice 10]

Each variant runs the same `catalyst` commands as subprocesses of this interpreter
(``sys.executable -m catalyst_cli``, so it measures whatever catalyst_cli that interpreter imports,
PYTHONPATH included), one process at a time, in ``ROOT/<variant>/`` with its own fresh store
``ROOT/<variant>/outputs`` (removed first unless --keep), under a changed environment:

    base         nothing set
    haswell      OPENBLAS_CORETYPE=Haswell
    sandybridge  OPENBLAS_CORETYPE=Sandybridge
    nosimd       NPY_DISABLE_CPU_FEATURES = every target NumPy dispatches to (X86_V3 X86_V4 ...;
                 the baseline cannot be disabled, and single features such as AVX2 are refused)
    one_thread   taskset -c <first CPU>: the runner gives every thread pool as many threads as the
                 CPU affinity has cores, so one core means one BLAS and one OpenMP thread

Before its builds, each variant runs a probe in the same environment that enters the runner's own
thread limit (``pinned_threads(build_threads(None))``) and records threadpoolctl's pools
(kernel "architecture", threads, version), NumPy's CPU features and dispatch targets, and hashes of
a few GEMM, LAPACK and ufunc results, so that a variant's effect is seen, not assumed.

Commands: tiny (``experiment=tiny``) ``train`` for every family and seeds 0-2; paper ``train`` for
catalyst and chirp (seeds --paper-seeds in base and sandybridge, --reduced-seeds in the others)
and ``stage2`` for ill_centered and spread at seed 0; in base and sandybridge also paper
``stage2`` for catalyst_s1 and catalyst_plus at seed 0 (the kappa check: align_rmse and
align_rmse_target_init). Every command builds its upstream artifacts.

Artifacts are matched across variants by (stage, config key): the key of a stage that declares
machine factors differs between machines by design, its config key does not. For each
artifact of a variant: whether each payload file's sha256 equals base's, whether its inputs did
(a difference with identical inputs arose in that stage), the summary numbers that differ, and for
differing files the largest absolute difference (parquet: the q columns, and tau for datasets; npz:
every numeric array). ``--compare-only`` rewrites the JSON from the stores and the runs.json each
variant left. Writes outputs/bench/machine_factors.json (or --out).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

TINY_TRAJECTORIES = ("catalyst", "spread", "ill_centered", "chirp", "cubic")
PAPER_TRAIN = ("catalyst", "chirp")
PAPER_STAGE2 = ("ill_centered", "spread")
KAPPA = ("catalyst_s1", "catalyst_plus")
FULL_SEED_VARIANTS = ("base", "sandybridge")
KAPPA_VARIANTS = ("base", "sandybridge")
STAGES = ("stage1", "stage2", "collect", "train")

# Variables that would carry a factor into every variant: each variant starts without them.
CLEARED = ("OPENBLAS_CORETYPE", "NPY_DISABLE_CPU_FEATURES", "NPY_ENABLE_CPU_FEATURES",
           "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "GOTO_NUM_THREADS",
           "CATALYST_OUTPUTS")
TIMING = re.compile(r"(^|\.|_)(cpu_s|wall_s|fit_s|fit_cpu_s|optimiser_cpu_s|optimiser_wall_s)$")
HEADLINE = {
    "stage1": ("c_star", "e", "rmse"),
    "stage2": ("losses.total", "align_rmse", "align_rmse_target_init", "n_iter"),
    "collect": ("tracking_rms_max", "tau_range"),
    "train": ("loglik", "n_iter", "train_nrmse"),
}

PROBE = r"""
import hashlib, json, os, sys
import numpy as np
from numpy._core import _multiarray_umath as mu
import catalyst_cli
from catalyst_cli.pipeline.runner import available_cores, build_threads, pinned_threads
import threadpoolctl

def sha(*arrays):
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()[:16]

threads = build_threads(None)
with pinned_threads(threads):
    import scipy.linalg
    pools = [{k: p.get(k) for k in ("internal_api", "prefix", "version", "architecture",
                                     "num_threads", "threading_layer", "filepath")}
             for p in threadpoolctl.threadpool_info()]
    rng = np.random.default_rng(0)
    a = rng.standard_normal((300, 300))
    x = rng.uniform(0.1, 10.0, 100_003)
    fingerprints = {
        "numpy_gemm": sha(a @ a.T),
        "scipy_lapack": sha(*scipy.linalg.lu_factor(a + 300 * np.eye(300))),
        "ufunc_f64": sha(np.exp(x), np.log(x), np.sin(x), np.sqrt(x), x.sum()),
        "ufunc_f32": sha(*(f(x.astype(np.float32)) for f in (np.exp, np.log, np.sin, np.sqrt))),
    }
print(json.dumps({
    "catalyst_cli": os.path.dirname(catalyst_cli.__file__),
    "numpy": np.__version__,
    "available_cores": available_cores(),
    "build_threads": threads,
    "pools": pools,
    "cpu_baseline": list(mu.__cpu_baseline__),
    "cpu_dispatch": list(mu.__cpu_dispatch__),
    "dispatch_enabled": {t: bool(mu.__cpu_features__.get(t)) for t in mu.__cpu_dispatch__},
    "cpu_features_on": sorted(k for k, v in mu.__cpu_features__.items() if v),
    "fingerprints": fingerprints,
    "env": {k: os.environ.get(k) for k in %r},
}))
""" % (CLEARED,)


def variants() -> dict:
    """name -> (environment overrides, command prefix)."""
    dispatch = subprocess.run(
        [sys.executable, "-c", "from numpy._core import _multiarray_umath as m;"
                               "print(' '.join(m.__cpu_dispatch__))"],
        capture_output=True, text=True, check=True, env=clean_env()).stdout.strip()
    first_cpu = min(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 0
    return {
        "base": ({}, []),
        "haswell": ({"OPENBLAS_CORETYPE": "Haswell"}, []),
        "sandybridge": ({"OPENBLAS_CORETYPE": "Sandybridge"}, []),
        "nosimd": ({"NPY_DISABLE_CPU_FEATURES": dispatch}, []),
        "one_thread": ({}, ["taskset", "-c", str(first_cpu)]),
    }


def clean_env(extra: dict | None = None) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in CLEARED}
    env.update(extra or {})
    return env


def commands(variant: str, sizes: list[str], paper_seeds, reduced_seeds) -> list[dict]:
    out = []
    if "tiny" in sizes:
        out += [{"size": "tiny", "stage": "train", "trajectory": t, "seed": s,
                 "args": ["train", "experiment=tiny", f"trajectory={t}", f"seed={s}"]}
                for t in TINY_TRAJECTORIES for s in (0, 1, 2)]
    if "paper" in sizes:
        seeds = paper_seeds if variant in FULL_SEED_VARIANTS else reduced_seeds
        out += [{"size": "paper", "stage": "train", "trajectory": t, "seed": s,
                 "args": ["train", f"trajectory={t}", f"seed={s}"]}
                for t in PAPER_TRAIN for s in seeds]
        out += [{"size": "paper", "stage": "stage2", "trajectory": t, "seed": 0,
                 "args": ["stage2", f"trajectory={t}", "seed=0"]} for t in PAPER_STAGE2]
        if variant in KAPPA_VARIANTS:
            out += [{"size": "paper", "stage": "stage2", "trajectory": t, "seed": 0, "kappa": True,
                     "args": ["stage2", f"trajectory={t}", "seed=0"]} for t in KAPPA]
    return out


def run_commands(name: str, prefix: list[str], env: dict, folder: Path, cmds: list[dict]):
    runs = []
    for cmd in cmds:
        t0 = time.perf_counter()
        res = subprocess.run([*prefix, sys.executable, "-m", "catalyst_cli", *cmd["args"]],
                             cwd=folder, env=env, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        lines = res.stdout.strip().splitlines()
        key = Path(lines[-1].split()[-1]).name if res.returncode == 0 and lines else None
        run = {**cmd, "rc": res.returncode, "key": key, "wall_s": round(wall, 2)}
        if res.returncode:
            run["stderr"] = res.stderr[-2000:]
        runs.append(run)
        print(f"  {name} {' '.join(cmd['args'])}: rc {res.returncode} key {key} {wall:.1f}s",
              flush=True)
    return runs


def fresh(store: Path, keep: bool):
    if store.exists() and not keep:
        shutil.rmtree(store)
    store.parent.mkdir(parents=True, exist_ok=True)


def run_variant(name: str, env_extra: dict, prefix: list[str], cmds: list[dict], root: Path,
                keep: bool, isolate: list[str]) -> dict:
    folder = root / name
    store = folder / "outputs"
    fresh(store, keep)
    env = clean_env({**env_extra, "CATALYST_OUTPUTS": str(store)})
    probe = subprocess.run([*prefix, sys.executable, "-c", PROBE], cwd=folder, env=env,
                           capture_output=True, text=True)
    if probe.returncode:
        sys.exit(f"{name}: the probe failed:\n{probe.stderr[-2000:]}")
    record = {"variant": name, "env": env_extra, "prefix": prefix, "store": str(store),
              "probe": json.loads(probe.stdout.strip().splitlines()[-1]),
              "probe_stderr": probe.stderr.strip()[-1000:], "isolated": {}}
    pools = [(p["internal_api"], p["architecture"], p["num_threads"])
             for p in record["probe"]["pools"]]
    print(f"# {name}: threads {record['probe']['build_threads']}, pools {pools}, dispatch "
          f"{record['probe']['dispatch_enabled']}", flush=True)
    start = time.perf_counter()
    record["runs"] = run_commands(name, prefix, env, folder, cmds)
    # Each isolated store starts from base's artifacts of every stage before STAGE, so that only
    # STAGE itself is built under this variant: what the factor does to that stage alone.
    base_store = root / "base" / "outputs"
    for stage in isolate if name != "base" else []:
        sub = folder / f"isolated-{stage}"
        sub_store = sub / "outputs"
        fresh(sub_store, keep)
        for upstream in STAGES[:STAGES.index(stage)]:
            if (base_store / upstream).is_dir() and not (sub_store / upstream).exists():
                shutil.copytree(base_store / upstream, sub_store / upstream)
        sub_cmds = [{**c, "stage": stage, "args": [stage, *c["args"][1:]]} for c in cmds
                    if STAGES.index(c["stage"]) >= STAGES.index(stage)]
        record["isolated"][stage] = {
            "store": str(sub_store),
            "runs": run_commands(f"{name}[{stage} alone]", prefix,
                                 {**env, "CATALYST_OUTPUTS": str(sub_store)}, sub, sub_cmds)}
    record["wall_s"] = round(time.perf_counter() - start, 1)
    (folder / "runs.json").write_text(json.dumps(record, indent=2))
    return record


# ---- comparison ------------------------------------------------------------------------------

def index(store: Path) -> dict:
    """key -> meta.json of every artifact in the store."""
    return {p.parent.name: json.loads(p.read_text())
            for stage in STAGES for p in sorted((store / stage).glob("*/meta.json"))}


def by_config(metas: dict) -> dict:
    """(stage, config key) -> meta.json of every artifact."""
    return {(m["stage"], m.get("config_key", k)): m for k, m in metas.items()}


def label(record: dict, metas: dict) -> dict:
    """(stage, config key) -> {size, trajectory, seed, kappa}: what the variant's commands
    built."""
    tags: dict = {}

    def walk(key, run):
        meta = metas.get(key)
        if meta is None:
            return
        tags.setdefault((meta["stage"], meta.get("config_key", key)), []).append(run)
        for upstream in meta.get("inputs", {}).values():
            walk(upstream, run)

    for run in record["runs"]:
        if run["key"]:
            walk(run["key"], run)
    found = by_config(metas)
    out = {}
    for (stage, ck), runs in tags.items():
        trajs = sorted({r["trajectory"] for r in runs})
        out[(stage, ck)] = {
            "stage": stage, "key": found[(stage, ck)]["key"], "config_key": ck,
            "size": "/".join(sorted({r["size"] for r in runs})),
            "trajectory": trajs[0] if len(trajs) == 1 else "-",
            "seed": None if stage == "stage1" else found[(stage, ck)].get("seed"),
            "kappa": all(r.get("kappa") for r in runs)}
    return out


def flatten(d, prefix="") -> dict:
    out = {}
    if isinstance(d, dict):
        for k, v in d.items():
            out.update(flatten(v, f"{prefix}{k}."))
    elif isinstance(d, (list, tuple)):
        for i, v in enumerate(d):
            out.update(flatten(v, f"{prefix}{i}."))
    else:
        out[prefix[:-1]] = d
    return out


def _num(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def file_diff(a: Path, b: Path) -> dict:
    """Largest absolute differences between two payload files of the same name."""
    if a.suffix == ".parquet":
        da, db = pd.read_parquet(a), pd.read_parquet(b)
        if da.shape != db.shape:
            return {"shape": [list(da.shape), list(db.shape)]}
        out = {}
        for group, pattern in (("q", r"q\d+"), ("qd", r"qd\d+"), ("qdd", r"qdd\d+"),
                               ("tau", r"tau\d+")):
            cols = [c for c in da.columns if re.fullmatch(pattern, c)]
            if cols:
                out[f"max_abs_{group}"] = float(np.max(np.abs(da[cols].to_numpy()
                                                              - db[cols].to_numpy())))
        return out
    if a.suffix == ".npz":
        za, zb = np.load(a), np.load(b)
        out = {}
        for k in za.files:
            x, y = za[k], zb[k] if k in zb.files else None
            if y is None or x.shape != y.shape or x.dtype.kind not in "fiu":
                if y is None or x.shape != y.shape or not np.array_equal(x, y):
                    out[f"differs_{k}"] = True
                continue
            d = float(np.max(np.abs(x.astype(float) - y.astype(float)))) if x.size else 0.0
            if d:
                out[f"max_abs_{k}"] = d
        return out
    return {}


def compare_store(rec: dict, base: dict | None, stages=STAGES) -> list[dict]:
    """Every artifact the commands of ``rec`` reached (and, against ``base``, every one base's
    reached) of ``stages``, against base's artifact of the same key."""
    store = Path(rec["store"])
    by_key = index(store)
    metas = by_config(by_key)
    labels = label(rec, by_key)
    if base is not None:
        base_store, base_labels = base["store"], base["labels"]
        base_metas = by_config(base["metas"])
    keys = set(labels) | (set(base_labels) if base is not None else set())
    same: dict = {}
    artifacts = []

    def config_key(key):
        m = by_key.get(key)
        return None if m is None else (m["stage"], m.get("config_key", key))

    for stage, ck in sorted(keys, key=lambda sk: (STAGES.index(sk[0]), sk[1])):
        entry = {**(labels.get((stage, ck)) or base_labels[(stage, ck)])}
        meta = metas.get((stage, ck))
        bmeta = base_metas.get((stage, ck)) if base is not None else meta
        if meta is None or bmeta is None:
            entry["status"] = "missing in variant" if meta is None else "not in base"
            if stage in stages:
                artifacts.append(entry)
            continue
        summ = flatten(meta.get("summary", {}))
        entry["summary"] = {k: summ.get(k) for k in HEADLINE[stage] if k in summ}
        if base is not None:
            entry["files_equal"] = {f: meta["files"].get(f) == h
                                    for f, h in bmeta["files"].items()}
            entry["identical"] = (all(entry["files_equal"].values())
                                  and set(meta["files"]) == set(bmeta["files"]))
            entry["inputs_identical"] = all(same.get(config_key(k), False)
                                            for k in meta.get("inputs", {}).values())
            entry["key_differs"] = meta["key"] != bmeta["key"]
            same[(stage, ck)] = entry["identical"]
            if not entry["identical"]:
                bsumm = flatten(bmeta.get("summary", {}))
                entry["summary_diff"] = {
                    k: [bsumm.get(k), v] for k, v in summ.items()
                    if not TIMING.search(k) and bsumm.get(k) != v
                    and not (_num(v) and _num(bsumm.get(k))
                             and math.isnan(v) and math.isnan(bsumm.get(k)))}
                entry["file_diff"] = {
                    f: file_diff(base_store / stage / bmeta["key"] / f,
                                 store / stage / meta["key"] / f)
                    for f, eq in entry["files_equal"].items() if not eq}
            entry["status"] = "identical" if entry["identical"] else "differs"
        if stage in stages:
            artifacts.append(entry)
    return artifacts


def compare(records: dict) -> dict:
    base_rec = records["base"]
    base_metas = index(Path(base_rec["store"]))
    base = {"store": Path(base_rec["store"]), "metas": base_metas,
            "labels": label(base_rec, base_metas)}
    result = {}
    for name, rec in records.items():
        artifacts = compare_store(rec, None if name == "base" else base)
        result[name] = {"env": rec["env"], "prefix": rec["prefix"], "probe": rec["probe"],
                        "wall_s": rec["wall_s"],
                        "failed_runs": [r for r in rec["runs"] if r["rc"]]
                        + [r for iso in rec.get("isolated", {}).values()
                           for r in iso["runs"] if r["rc"]],
                        "artifacts": artifacts}
        if name == "base":
            continue
        result[name]["table"] = table(artifacts)
        # Built here with base's inputs: only the isolated stage can differ.
        result[name]["isolated"] = {}
        for stage, iso in rec.get("isolated", {}).items():
            iso_artifacts = compare_store(iso, base, stages=(stage,))
            result[name]["isolated"][stage] = {"store": iso["store"],
                                               "table": table(iso_artifacts),
                                               "artifacts": iso_artifacts}
    return result


def table(artifacts: list[dict]) -> list[dict]:
    """One row per (size, stage, trajectory): how many artifacts differ and by how much."""
    groups: dict = {}
    for a in artifacts:
        groups.setdefault((a["size"], a["stage"], a["trajectory"]), []).append(a)
    rows = []
    for (size, stage, traj), items in groups.items():
        diff = [a for a in items if a.get("status") == "differs"]
        row = {"size": size, "stage": stage, "trajectory": traj, "n": len(items),
               "differ": len(diff), "missing": sum(a["status"].startswith("missing")
                                                   for a in items),
               "differ_with_identical_inputs": sum(a["inputs_identical"] for a in diff)}
        mags: dict = {}
        for a in diff:
            for fd in a.get("file_diff", {}).values():
                for k, v in fd.items():
                    if isinstance(v, float):
                        mags[k] = max(mags.get(k, 0.0), v)
            for k in HEADLINE[stage]:
                pair = a.get("summary_diff", {}).get(k)
                if pair and _num(pair[0]) and _num(pair[1]):
                    mags[f"abs_d_{k}"] = max(mags.get(f"abs_d_{k}", 0.0),
                                             abs(pair[1] - pair[0]))
        row["max"] = mags
        rows.append(row)
    return rows


def kappa(result: dict) -> dict:
    out = {}
    for name in KAPPA_VARIANTS:
        for a in result.get(name, {}).get("artifacts", []):
            if a["stage"] == "stage2" and a["trajectory"] in KAPPA and a.get("summary"):
                out.setdefault(name, {})[a["trajectory"]] = {
                    k: a["summary"].get(k) for k in ("align_rmse", "align_rmse_target_init")}
    return out


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", choices=("tiny", "paper", "both"), default="tiny")
    ap.add_argument("--out", type=Path, default=Path("outputs/bench/machine_factors.json"))
    ap.add_argument("--root", type=Path, default=Path("outputs/machine_factors"),
                    help="each variant's folder and store: ROOT/<variant>/outputs")
    ap.add_argument("--variants", nargs="+", default=None, help="default: all; base always runs")
    ap.add_argument("--paper-seeds", nargs="+", type=int, default=[0, 1, 2])
    ap.add_argument("--reduced-seeds", nargs="+", type=int, default=None,
                    help="paper train seeds of the variants other than base and sandybridge "
                         "(default: --paper-seeds)")
    ap.add_argument("--isolate", nargs="*", choices=STAGES[1:], default=["collect", "train"],
                    help="stages also built alone in each variant, from base's upstream artifacts "
                         "(none: --isolate with no stage)")
    ap.add_argument("--keep", action="store_true", help="reuse the stores instead of removing them")
    ap.add_argument("--compare-only", action="store_true",
                    help="no builds: compare the stores ROOT/<variant>/runs.json describe")
    ap.add_argument("--nice", type=int, default=10, help="niceness added to this process (0: none)")
    args = ap.parse_args(argv)
    if args.nice:
        os.nice(args.nice)
    root = args.root.resolve()
    specs = variants()
    names = [n for n in specs if args.variants is None or n in args.variants or n == "base"]
    sizes = ["tiny", "paper"] if args.sizes == "both" else [args.sizes]
    reduced = args.paper_seeds if args.reduced_seeds is None else args.reduced_seeds
    start = time.perf_counter()
    records = {}
    for name in names:
        if args.compare_only:
            records[name] = json.loads((root / name / "runs.json").read_text())
            continue
        env_extra, prefix = specs[name]
        records[name] = run_variant(name, env_extra, prefix,
                                    commands(name, sizes, args.paper_seeds, reduced), root,
                                    args.keep, args.isolate)
    result = {
        "what": __doc__.splitlines()[0],
        "interpreter": sys.executable, "argv": sys.argv,
        "parent_affinity": sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
        else None,
        "cpu_count": os.cpu_count(),
        "sizes": sizes, "root": str(root),
        "wall_s": round(time.perf_counter() - start, 1),
        "commands": {n: [" ".join(["catalyst", *r["args"]]) for r in records[n]["runs"]]
                     for n in records},
        "variants": compare(records),
    }
    result["kappa"] = kappa(result["variants"])
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1, default=str) + "\n")
    for name, v in result["variants"].items():
        for row in v.get("table", []):
            print(f"{name:12s} {row['size']:6s} {row['stage']:8s} {row['trajectory']:14s} "
                  f"{row['differ']}/{row['n']} (own {row['differ_with_identical_inputs']}) "
                  + " ".join(f"{k}={val:.3g}" for k, val in row["max"].items()))
        for _stage, iso in v.get("isolated", {}).items():
            for row in iso["table"]:
                print(f"{name:12s} {row['size']:6s} {row['stage']:8s} {row['trajectory']:14s} "
                      f"{row['differ']}/{row['n']} alone " + " ".join(
                          f"{k}={val:.3g}" for k, val in row["max"].items()))
    print("kappa:", json.dumps(result["kappa"]))
    print(f"wrote {args.out} ({result['wall_s']:.0f} s)")
    return result


if __name__ == "__main__":
    main()

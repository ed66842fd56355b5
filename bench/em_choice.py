"""Which EM-initialisation choice gives the narrowest paired CI per CPU-second.

    python -m bench.em_choice [--seeds 0 1 2] [--restarts 4] [--size paper|third] [--out PATH]
    python -m bench.em_choice --analyse PATH.jsonl      # the analysis alone, on a finished pool

For each seed and each of CATALYST and Cubic, ``--restarts`` single-restart EM fits (random
states ``restart_states(seed, restarts)``, the ones `train.select=validation` compares) are made
on the training data without the held-out block, and each is scored three ways: its training
log-likelihood, its torque nRMSE on the held-out block, and its closed-loop metrics on the
*validation* references of Case 1 and Case 2 (never the test references). Every fit and
evaluation is timed in CPU seconds. The choices are then replayed on this pool over every subset
of the restarts: one fit; the best of k by likelihood (train.n_init=k); the best of k on the
held-out block (train.select=validation); the mean of k fits (train.n_fits=k, n_init=1). For
each, the paired CATALYST - Cubic difference of the validation torque error gets its 95 %
Student t half-width over seeds, and the CPU cost per seed (both datasets, fits and
evaluations). The score is half-width^2 x CPU seconds: the CPU time needed for a given
half-width, since the number of seeds needed grows with the variance. Lower is better.

All fits here leave the block out, likelihood selection included, so that the choices are
compared on the same data (the pipeline's loglik choice fits on every row).
"""

from __future__ import annotations

import argparse
import itertools
import json
import time
from pathlib import Path

import numpy as np

from catalyst_cli.config import with_overrides
from catalyst_cli.core.metrics import nrmse
from catalyst_cli.core.stats import t_interval
from catalyst_cli.pipeline.base import Job
from catalyst_cli.configured import read_states
from catalyst_cli.stages.evaluate import metrics_from_series, track_references
from catalyst_cli.pipeline.runner import Runner
from catalyst_cli.models.pplm import (holdout_block, holdout_rows, pplm_from_config,
                                       restart_states, stage1_c_star)
from catalyst_cli.store import Store

DATASETS = ("catalyst", "cubic")
CASES = ("case1", "case2")
# "third": the training trajectories at a third of the paper's length with the same rates (the
# same frequencies in Hz, so a third of the harmonic numbers; a third of the cubic's waypoints)
# and a held-out block of the same fraction (1/9). Stage 1 and the references at paper size.
SIZES = {
    "tiny": {d: ["experiment=tiny", "train.holdout_s=0.5"] for d in DATASETS},
    "paper": {"catalyst": [], "cubic": []},
    "third": {
        "catalyst": ["trajectory.t_fin=60.0", "trajectory.n_sinu=20", "trajectory.n_grid=1200",
                     "trajectory.harmonics_extra=[30,40,53,67,83]", "train.holdout_s=6.667"],
        "cubic": ["trajectory.t_fin=60.0", "trajectory.n_waypoints=34", "train.holdout_s=6.667"],
    },
}


def _case_values(rows: list[dict], targeted: list[int]) -> dict:
    """Per-reference joint-0 metrics and the targeted-joint torque nRMSE."""
    refs = sorted({r["reference"] for r in rows})
    out = {m: [] for m in ("torque_nrmse", "tracking_nrmse", "c_fb_pct", "torque_targeted")}
    for ref in refs:
        j0 = next(r for r in rows if r["reference"] == ref and r["joint"] == 0)
        for m in ("torque_nrmse", "tracking_nrmse", "c_fb_pct"):
            out[m].append(float(j0[m]))
        out["torque_targeted"].append(float(np.mean(
            [r["torque_nrmse"] for r in rows if r["reference"] == ref and r["joint"] in targeted])))
    return out


def pool(seeds, n_restarts: int, size: str, out: Path) -> None:
    """Fit and score the restarts; one JSON line per (seed, dataset, restart), appended."""
    runner = Runner(Store())
    done = set()
    if out.exists():
        for line in out.read_text().splitlines():
            r = json.loads(line)
            done.add((r["seed"], r["dataset"], r["restart"]))
    cells = {}
    for seed in seeds:
        for d in DATASETS:
            job = Job("collect", (f"trajectory={d}", f"seed={seed}", "n_jobs=1",
                                  *SIZES[size][d]))
            cfg = job.cfg
            dof = len(cfg.robot.q_min)
            built = runner.ensure(job)
            s1 = runner.ensure(job.upstream("stage1"))
            t, s = read_states(built.path / "dataset.parquet", dof, ("q", "qd", "qdd", "tau"))
            n_block = holdout_rows(cfg.train.holdout_s, float(t[1] - t[0]), len(t))
            cells[(seed, d)] = {
                "cfg": cfg, "X": np.hstack([s["q"], s["qd"], s["qdd"]]), "tau": s["tau"],
                "targeted": [int(j) for j in s1.meta["summary"]["q_joints"]],
                "C": cfg.train.n_components or stage1_c_star(s1), "n_block": n_block,
                "states": restart_states(seed, n_restarts),
                "cases": {c: Job("evaluate", with_overrides(
                    job.overrides, f"evaluate={c}", "evaluate.split=validation")).cfg
                    for c in CASES}}
    # Restart-major: every seed gets its first restarts before any gets its last, so that a
    # pool stopped early is still balanced.
    for r in range(n_restarts):
        for (seed, d), cell in cells.items():
            if (seed, d, r) in done:
                continue
            cfg, X, tau, C, n_block = (cell[k] for k in ("cfg", "X", "tau", "C", "n_block"))
            targeted, case_cfgs, state = cell["targeted"], cell["cases"], cell["states"][r]
            keep, block = holdout_block(len(X), n_block)
            model = pplm_from_config(cfg.train, C, random_state=state, n_init=1,
                                     n_rows=int(keep.sum()), dim=X.shape[1] + tau.shape[1])
            c0 = time.process_time()
            model.fit(X[keep], tau[keep])
            c1 = time.process_time()
            hold = float(np.mean(nrmse(tau[block], model.predict(X[block]))))
            c2 = time.process_time()
            rec = {"seed": seed, "dataset": d, "restart": r, "random_state": state,
                   "n_components": int(C), "n_rows_fit": int(keep.sum()),
                   "n_rows_block": int(n_block), "loglik": float(model.loglik_),
                   "holdout_nrmse": hold, "fit_cpu_s": c1 - c0, "holdout_cpu_s": c2 - c1,
                   "cases": {}, "eval_cpu_s": {}}
            for c, ccfg in case_cfgs.items():
                e0 = time.process_time()
                rows = metrics_from_series(*track_references(ccfg, model))
                rec["eval_cpu_s"][c] = time.process_time() - e0
                rec["cases"][c] = _case_values(rows, targeted)
            with out.open("a") as f:
                f.write(json.dumps(rec) + "\n")
            print(f"seed {seed} {d} restart {r}: fit {rec['fit_cpu_s']:.0f} cpu-s, "
                  f"loglik {rec['loglik']:.3f}, block {hold:.4f}, case1 "
                  f"{np.mean(rec['cases']['case1']['torque_nrmse']):.4f}", flush=True)


def _choose(recs: list[dict], how: str, case: str, metric: str) -> tuple[float, float]:
    """(value, CPU s) of one dataset-seed cell under a choice, from its subset of restarts."""
    fit_cpu = sum(r["fit_cpu_s"] for r in recs)
    eval_cpu = [sum(r["eval_cpu_s"].values()) for r in recs]  # both cases, as the table evaluates
    value = [float(np.mean(r["cases"][case][metric])) for r in recs]
    if how == "mean":
        return float(np.mean(value)), fit_cpu + sum(eval_cpu)
    if how == "loglik":
        i = int(np.argmax([r["loglik"] for r in recs]))
        return value[i], fit_cpu + eval_cpu[i]
    if how == "validation":
        i = int(np.argmin([r["holdout_nrmse"] for r in recs]))
        return value[i], fit_cpu + sum(r["holdout_cpu_s"] for r in recs) + eval_cpu[i]
    raise ValueError(how)


CHOICES = {  # name -> (how, k); the config that gives it
    "one fit (n_init=1)": ("loglik", 1),
    "best of 2 by likelihood (n_init=2, select=loglik)": ("loglik", 2),
    "best of 2 on the held-out block (n_init=2, select=validation)": ("validation", 2),
    "best of 3 by likelihood (n_init=3, select=loglik)": ("loglik", 3),
    "best of 3 on the held-out block (n_init=3, select=validation)": ("validation", 3),
    "mean of 3 fits (n_fits=3, n_init=1)": ("mean", 3),
    "mean of 2 fits (n_fits=2, n_init=1)": ("mean", 2),
}


def analyse(path: Path) -> dict:
    recs = list({(r["seed"], r["dataset"], r["restart"]): r for r in reversed(
        [json.loads(line) for line in path.read_text().splitlines()])}.values())  # first wins
    seeds = sorted({r["seed"] for r in recs})
    cell = {(r["seed"], r["dataset"]): [] for r in recs}
    for r in sorted(recs, key=lambda r: r["restart"]):
        cell[(r["seed"], r["dataset"])].append(r)
    seeds = [s for s in seeds if all((s, d) in cell for d in DATASETS)]
    n_r = min(len(cell[(s, d)]) for s in seeds for d in DATASETS)  # the first n_r of every cell
    result = {"seeds": seeds, "restarts": n_r, "choices": {}}
    for name, (how, k) in CHOICES.items():
        if k > n_r:
            continue
        entry = {}
        for case in CASES:
            for metric in ("torque_nrmse", "torque_targeted"):
                hw2, costs, means = [], [], []
                for subset in itertools.combinations(range(n_r), k):
                    diffs, cost = [], 0.0
                    for s in seeds:
                        v = {}
                        for d in DATASETS:
                            v[d], c = _choose([cell[(s, d)][i] for i in subset], how, case, metric)
                            cost += c
                        diffs.append(v["catalyst"] - v["cubic"])
                    mean, lo, hi = t_interval(diffs)
                    hw2.append(((hi - lo) / 2) ** 2)
                    costs.append(cost / len(seeds))
                    means.append(mean)
                hw = float(np.sqrt(np.mean(hw2)))
                cpu = float(np.mean(costs))
                entry[f"{case}.{metric}"] = {"half_width": hw, "cpu_s_per_seed": cpu,
                                             "hw2_x_cpu": hw ** 2 * cpu,
                                             "mean_diff": float(np.mean(means)),
                                             "n_subsets": len(hw2)}
        result["choices"][name] = entry
    base = result["choices"]["one fit (n_init=1)"]
    for entry in result["choices"].values():
        ratios = [entry[m]["hw2_x_cpu"] / base[m]["hw2_x_cpu"] for m in entry
                  if m.endswith("torque_nrmse")]
        entry["score_vs_one_fit"] = float(np.mean(ratios))
    result["winner"] = min(result["choices"], key=lambda n: result["choices"][n]["score_vs_one_fit"])
    return result


def main(argv=None) -> dict | None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    ap.add_argument("--restarts", type=int, default=4)
    ap.add_argument("--size", choices=sorted(SIZES), default="third")
    ap.add_argument("--out", type=Path, default=Path("outputs/bench/em_choice.jsonl"))
    ap.add_argument("--analyse", type=Path, default=None)
    args = ap.parse_args(argv)
    if args.analyse is None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        pool(args.seeds, args.restarts, args.size, args.out)
    path = args.analyse or args.out
    result = {"size": args.size, "pool": str(path), **analyse(path)}
    path.with_suffix(".json").write_text(json.dumps(result, indent=2))
    for name, entry in result["choices"].items():
        print(f"{name:62s} score {entry['score_vs_one_fit']:.3f}  " + "  ".join(
            f"{m} hw {v['half_width']:.4f} cpu {v['cpu_s_per_seed']:.0f}"
            for m, v in entry.items() if isinstance(v, dict) and m.endswith("torque_nrmse")))
    print("winner:", result["winner"])
    return result


if __name__ == "__main__":
    main()

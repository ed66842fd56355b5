"""How far a rounding-sized change carries: the within-seed spread of the OPCET rows.

    python -m bench.within_seed [--draws 2] [--jitter 1e-12] [--root DIR] [--out DIR]
                                [--reuse] [OVERRIDE ...]

Runs the paper's reproduction (``catalyst reproduce``, its 10 default seeds, no figures) once as
it is (draw 0) and once per draw d = 1..--draws with ``trajectory.start_jitter=--jitter
trajectory.jitter_draw=d``: every start of every OPCET (CATALYST, spread, ill-centred) is
multiplied by 1 + jitter * N(0, 1), a change the size of a last-bit rounding difference. The
other datasets have no such key, so their artifacts are the same ones in every draw (cached).
All draws share one store, ``ROOT/outputs``; each draw's report is copied to ``ROOT/draw<d>``.

Writes to --out:
- ``variance.csv``: per case, OPCET dataset and metric, the one-way variance components over
  (seeds x draws) of the per-seed means: between seeds, within a seed (between draws), and the
  within-seed share of the total, with n;
- ``verdicts.csv``: every pairs.csv row (case, dataset, metric) with each draw's mean
  difference, interval and verdict, and whether the verdict is the same in every draw
  (``stable``);
- ``summary.json``: the commands, the machine, wall times and both tables.

This is a measurement, not a default: the reproduction itself never perturbs its starts.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

from catalyst_cli.core.stats import variance_components
from catalyst_cli.report import per_seed
from catalyst_cli.store import machine

OPCET_ROWS = ("catalyst", "spread", "ill_centered")
METRICS = ("torque_error", "torque_error_targeted", "torque_rmse_nm", "tracking_error",
           "fb_torque_pct")
PAIR_METRICS = ("torque_error", "torque_error_targeted", "tracking_error", "fb_torque_pct")


def run_draw(draw: int, jitter: float, root: Path, overrides: list[str], reuse: bool) -> dict:
    folder = root / f"draw{draw}"
    args = ["reproduce", "table.figures=false", *overrides]
    if draw:
        args += [f"trajectory.start_jitter={jitter}", f"trajectory.jitter_draw={draw}"]
    if reuse and (folder / "metrics_all.parquet").exists():
        return {"draw": draw, "args": args, "wall_s": None, "reused": True}
    env = {**os.environ, "CATALYST_OUTPUTS": str(root / "outputs")}
    t0 = time.perf_counter()
    res = subprocess.run([sys.executable, "-m", "catalyst_cli", *args], env=env,
                         capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if res.returncode:
        sys.exit(f"draw {draw}: catalyst {' '.join(args)} exited {res.returncode}:\n"
                 f"{res.stderr[-3000:]}")
    if folder.exists():
        shutil.rmtree(folder)
    shutil.copytree(root / "outputs" / "report" / "latest", folder)
    print(f"draw {draw}: {wall:.0f} s", flush=True)
    return {"draw": draw, "args": args, "wall_s": round(wall, 1), "reused": False}


def targeted(report: Path, store: Path) -> list[int]:
    """Stage 1's targeted joints (1-based), from the Stage 1 artifact the report read."""
    stage1 = json.loads((report / "meta.json").read_text())["inputs"]["stage1"]
    return list(json.loads((store / "stage1" / stage1 / "meta.json").read_text())["summary"][
        "q_joints"])


def variance(per_draw: dict[int, pd.DataFrame]) -> pd.DataFrame:
    rows = []
    draws = sorted(per_draw)
    first = per_draw[draws[0]]
    for (case, dataset), _ in first[first.dataset.isin(OPCET_ROWS)].groupby(["case", "dataset"]):
        for metric in METRICS:
            if metric not in first.columns:
                continue
            values = np.array([[per_draw[d].set_index(["case", "dataset", "seed"]).at[
                (case, dataset, s), metric] for d in draws]
                for s in sorted(first[(first.case == case) & (first.dataset == dataset)].seed)],
                dtype=float)
            usable = values[np.isfinite(values).all(axis=1)]
            comp = variance_components(usable) if len(usable) >= 2 else {}
            within = comp.get("within_seed", np.nan)
            between = comp.get("between_seeds", np.nan)
            rows.append({"case": case, "dataset": dataset, "metric": metric,
                         "n_seeds": len(usable), "n_draws": len(draws),
                         "n_seeds_dropped": len(values) - len(usable),
                         "mean": float(usable.mean()) if usable.size else np.nan,
                         "between_seeds_sd": float(np.sqrt(between)),
                         "within_seed_sd": float(np.sqrt(within)),
                         "within_share": float(within / (within + between))
                         if within + between > 0 else np.nan,
                         "max_within_seed_range": float(np.max(np.ptp(usable, axis=1)))
                         if usable.size else np.nan})
    return pd.DataFrame(rows)


def verdicts(pairs: dict[int, pd.DataFrame]) -> pd.DataFrame:
    draws = sorted(pairs)
    key = ["case", "dataset", "metric"]
    out = pairs[draws[0]][key].copy()
    for d in draws:
        p = pairs[d].set_index(key)
        for col in ("mean_diff", "ci_low", "ci_high", "n_seeds", "verdict", "verdict_rank"):
            if col in p.columns:
                out[f"{col}_draw{d}"] = [p.at[tuple(r), col] for r in out[key].to_numpy()]
    out["stable"] = out[[f"verdict_draw{d}" for d in draws]].nunique(axis=1) == 1
    if all(f"verdict_rank_draw{d}" in out.columns for d in draws):
        out["stable_rank"] = out[[f"verdict_rank_draw{d}" for d in draws]].nunique(axis=1) == 1
    return out[out.metric.isin(PAIR_METRICS)].reset_index(drop=True)


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--draws", type=int, default=2, help="perturbed draws beside draw 0")
    ap.add_argument("--jitter", type=float, default=1e-12)
    ap.add_argument("--root", type=Path, default=Path("outputs/within_seed"))
    ap.add_argument("--out", type=Path, default=Path("outputs/bench/within_seed"))
    ap.add_argument("--reuse", action="store_true", help="keep the draws already copied")
    ap.add_argument("overrides", nargs="*", help="extra overrides for every reproduction")
    args = ap.parse_args(argv)
    root = args.root.resolve()
    runs = [run_draw(d, args.jitter, root, args.overrides, args.reuse)
            for d in range(args.draws + 1)]
    reports = {r["draw"]: root / f"draw{r['draw']}" for r in runs}
    joints = targeted(reports[0], root / "outputs")
    per_draw = {d: per_seed(pd.read_parquet(p / "metrics_all.parquet"), joints)
                for d, p in reports.items()}
    pairs = {d: pd.read_csv(p / "pairs.csv") for d, p in reports.items()}
    var, ver = variance(per_draw), verdicts(pairs)
    args.out.mkdir(parents=True, exist_ok=True)
    var.to_csv(args.out / "variance.csv", index=False)
    ver.to_csv(args.out / "verdicts.csv", index=False)
    result = {"what": __doc__.splitlines()[0], "jitter": args.jitter, "runs": runs,
              "machine": machine.record(), "targeted_joints": joints,
              "variance": var.to_dict(orient="records"),
              "verdicts": ver.to_dict(orient="records")}
    (args.out / "summary.json").write_text(json.dumps(result, indent=1, default=str) + "\n")
    with pd.option_context("display.width", 200, "display.max_columns", 30):
        print(var.to_string(index=False))
        cols = ["case", "dataset", "metric", "stable",
                *[f"verdict_draw{d}" for d in sorted(pairs)]]
        print(ver[cols].to_string(index=False))
    print(f"wrote {args.out}")
    return result


if __name__ == "__main__":
    main()

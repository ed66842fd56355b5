"""Does the variance gate help? The residual PPLM with train.gate=variance against the same model
ungated, on the validation references (never the test ones), paired over seeds.

    python -m bench.gate_study [--seeds 0 1 2 3] [--datasets ...] [--plants ...] [override ...]

For every plant, dataset, case and seed: the residual PPLM (train.target=residual, fit 0) with
and without the gate, evaluated with evaluate.split=validation (built into the store, or read
from it when `catalyst reproduce experiment=extended` has built them). Per plant x dataset x
case, the paired difference gated - ungated over seeds (`report.tables.paired_comparisons`:
mean, 95 % Student t interval, n) of the torque RMSE in N·m and the fixed-range torque nRMSE.

The rule, fixed before the run: the gate is kept as an option only if its torque RMSE is
separated below the ungated model's in both cases on at least half of the (plant, dataset)
cells and separated above in none. Writes outputs/bench/gate_study.json (or --out).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pandas as pd

from catalyst_cli.pipeline.base import Job
from catalyst_cli.pipeline.runner import Runner
from catalyst_cli.progress import Reporter
from catalyst_cli.report.tables import paired_comparisons
from catalyst_cli.stages.table import METRIC_COLUMNS
from catalyst_cli.store import Store, catalog
from catalyst_cli.sweep import run_many

DATASETS = ("catalyst", "catalyst_plus", "spread", "ill_centered", "chirp", "cubic",
            "fourier_optimal")
METRICS = ("torque_rmse_nm", "torque_error_fixed")
GATES = ("none", "variance")


def _job(base, plant, dataset, case, seed, gate) -> Job:
    return Job("evaluate", (*base, f"trajectory={dataset}", f"plant={plant}", f"evaluate={case}",
                            f"seed={seed}", "train.target=residual", "train.fit=0",
                            f"train.gate={gate}", "evaluate.split=validation"))


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3])
    ap.add_argument("--datasets", nargs="+", default=list(DATASETS))
    ap.add_argument("--plants", nargs="+", default=["default", "realistic"])
    ap.add_argument("--cases", nargs="+", default=["case1", "case2"])
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("overrides", nargs="*", default=[])
    args = ap.parse_args(argv)

    store = Store()
    grid = [(p, d, c, s, g) for p in args.plants for d in args.datasets for c in args.cases
            for s in args.seeds for g in GATES]
    jobs = [_job(args.overrides, *point) for point in grid]
    outcomes = run_many(jobs, str(store.root), Reporter(mode="lines"), label="gate study")
    frames = []
    for (plant, dataset, case, seed, gate), out in zip(grid, outcomes):
        m = catalog.load(Path(out.path), "evaluate.metrics", extra=METRIC_COLUMNS)
        frames.append(m.assign(plant=plant, source=dataset, case=case, seed=seed, fit=0,
                               dataset=gate, not_converged=False))
    metrics = pd.concat(frames, ignore_index=True)
    # the targeted joints of the torque metric: Stage 1's, built by the runs above
    stage1 = Runner(store).ensure(Job("stage1", tuple(args.overrides)))
    targeted = list(stage1.meta["summary"]["q_joints"])
    rng = np.random.default_rng(0)
    cells = []
    for (plant, dataset), g in metrics.groupby(["plant", "source"], sort=False):
        p = paired_comparisons(g.drop(columns=["plant", "source"]), targeted, rng,
                               baseline="variance", model="pplm@residual", plant=plant,
                               n_boot=200, metrics_paired=METRICS)
        for r in p.itertuples():
            cells.append({"plant": plant, "dataset": dataset, "case": r.case,
                          "metric": r.metric, "gated_minus_ungated": float(r.mean_diff),
                          "ci_low": float(r.ci_low), "ci_high": float(r.ci_high),
                          "n_seeds": int(r.n_seeds)})
    table = pd.DataFrame(cells)
    nm = table[table["metric"] == "torque_rmse_nm"]
    per_cell = nm.groupby(["plant", "dataset"]).agg(
        below=("ci_high", lambda v: bool((v < 0).all())),
        above=("ci_low", lambda v: bool((v > 0).any())))
    keep = bool(per_cell["below"].sum() * 2 >= len(per_cell) and not per_cell["above"].any())
    result = {"seeds": args.seeds, "datasets": args.datasets, "plants": args.plants,
              "cells": cells, "n_cells": int(len(per_cell)),
              "n_below_both_cases": int(per_cell["below"].sum()),
              "n_above_any_case": int(per_cell["above"].sum()), "keep_gate": keep}
    out = args.out or store.root / "bench" / "gate_study.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1))
    print(table.to_string(index=False))
    print(f"cells separated below in both cases: {result['n_below_both_cases']} of "
          f"{result['n_cells']}; above in a case: {result['n_above_any_case']}; keep: {keep}")
    return result


if __name__ == "__main__":
    main()

"""How much EM's initialisation alone moves the closed-loop results (issue: stable fits).

    python -m bench.fit_stability [--states 5] [--n-init 3] [override ...]

One collected dataset (the overrides pick it; default trajectory=cubic, built or taken from the
store), one component count (train.n_components, else Stage 1's C*), and the train config's
n_init: the PPLM is fitted with ``--states`` different EM random states (the dataset, the plant
noise and the references stay those of ``seed``), and each fit is evaluated on every case as
`catalyst evaluate` does. The spread (max - min and sample std over the states) of the training
log-likelihood and of each case's torque nRMSE, tracking nRMSE and C_FB is what remains of EM's
initialisation at that n_init. Writes outputs/bench/fit_stability.json (or --out).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from catalyst_cli.config import with_overrides
from catalyst_cli.core.metrics import average_over_references
from catalyst_cli.pipeline.base import Job
from catalyst_cli.configured import read_states
from catalyst_cli.stages.evaluate import metrics_from_series, track_references
from catalyst_cli.pipeline.runner import Runner
from catalyst_cli.models.pplm import pplm_from_config, stage1_c_star
from catalyst_cli.store import Store

STATE_BASE = 1000  # EM random states STATE_BASE + i, apart from the seeds the pipeline uses
METRICS = ("torque_nrmse", "tracking_nrmse", "c_fb_pct")


def _spread(values) -> dict:
    v = np.asarray(values, dtype=float)
    return {"mean": float(v.mean()), "std": float(v.std(ddof=1)) if len(v) > 1 else 0.0,
            "min": float(v.min()), "max": float(v.max()), "range": float(np.ptp(v))}


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--states", type=int, default=5, help="EM random states to compare")
    ap.add_argument("--n-init", type=int, default=None, help="default: train.n_init")
    ap.add_argument("--cases", nargs="+", default=["case1", "case2"])
    ap.add_argument("--out", type=Path, default=Path("outputs/bench/fit_stability.json"))
    ap.add_argument("overrides", nargs="*", default=["trajectory=cubic"])
    args = ap.parse_args(argv)

    runner = Runner(Store())
    job = Job("collect", tuple(args.overrides))
    cfg = job.cfg
    p = cfg.train
    dof = len(cfg.robot.q_min)
    dataset = runner.ensure(job).path / "dataset.parquet"
    _, s = read_states(dataset, dof, ("q", "qd", "qdd", "tau"))
    X = np.hstack([s["q"], s["qd"], s["qdd"]])
    C = p.n_components or stage1_c_star(runner.ensure(job.upstream("stage1")))
    n_init = p.n_init if args.n_init is None else args.n_init
    case_cfgs = {c: Job("evaluate", with_overrides(job.overrides, f"evaluate={c}")).cfg
                 for c in args.cases}
    runs = []
    for i in range(args.states):
        state = STATE_BASE + i
        model = pplm_from_config(p, C, random_state=state, n_init=n_init, n_rows=len(X),
                                 dim=X.shape[1] + s["tau"].shape[1])
        start = time.perf_counter()
        model.fit(X, s["tau"])
        run = {"random_state": state, "loglik": float(model.loglik_),
               "fit_s": round(time.perf_counter() - start, 1), "cases": {}}
        for case, case_cfg in case_cfgs.items():
            rows = metrics_from_series(*track_references(case_cfg, model))
            by_joint = average_over_references(rows)
            run["cases"][case] = {m: float(by_joint[0][m]) for m in METRICS}
            run["cases"][case]["torque_nrmse_per_joint"] = [float(r["torque_nrmse"])
                                                            for r in by_joint[1:]]
        runs.append(run)
        print(json.dumps(run), flush=True)
    result = {
        "dataset": str(dataset), "overrides": list(args.overrides), "n_components": int(C),
        "n_init": n_init, "n_rows": int(len(X)), "runs": runs,
        "spread": {"loglik": _spread([r["loglik"] for r in runs]),
                   **{f"{case}.{m}": _spread([r["cases"][case][m] for r in runs])
                      for case in args.cases for m in METRICS}},
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2))
    for name, v in result["spread"].items():
        print(f"{name:28s} mean {v['mean']:.4g}  std {v['std']:.3g}  range {v['range']:.3g}")
    return result


if __name__ == "__main__":
    main()

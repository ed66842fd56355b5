"""g_paper: the largest evaluation gain scale at which the CAD-only feedforward's tracking error
reaches the order the paper's Table II reads (mean tracking nRMSE >= 0.14, a diverged run
counting as reaching), chosen once on Case 2's validation references.

    python -m bench.g_paper [--seeds 0 1 2 3 4] [--target 0.14] [--out FILE] [override ...]

The error at g is the mean, over the seeds and Case 2's validation references, of the tracking
nRMSE (Eq. 16, pooled joint row) with ``train.model=cad`` as feedforward at
``evaluate.gain_scale=g`` (Kp g, Kd sqrt(g)), the paper point's plant and Gaussian sensing.
`core.gain_search.largest_scale_reaching` bisects in log g. Then Case 1's test references are read
at g_paper with the same feedforward, to report what the paper's own Case 1 looks like there.
Nothing is stored: the runs are evaluate's own `track_references`, in this process.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import time
from pathlib import Path

import numpy as np

from catalyst_cli.config.compose import compose
from catalyst_cli.configured import cad_model
from catalyst_cli.core.gain_search import largest_scale_reaching
from catalyst_cli.models.fixed import CadModel
from catalyst_cli.pipeline.runner import versions
from catalyst_cli.stages.evaluate import metrics_from_series, track_references
from catalyst_cli.store import machine


def pooled(overrides: list[str], seeds, case: str, split: str) -> dict:
    """Mean and per-seed pooled-row metrics of the CAD-only feedforward on one case."""
    per_seed = []
    for seed in seeds:
        cfg = compose([*overrides, f"evaluate={case}", f"evaluate.split={split}", f"seed={seed}"])
        series, runs = track_references(cfg, CadModel(cad_model(cfg)))
        rows = [r for r in metrics_from_series(series, runs) if r["joint"] == 0]
        per_seed.append({
            "tracking_nrmse": float(np.mean([r["tracking_nrmse"] for r in rows])),
            "c_fb_pct": float(np.mean([r["c_fb_pct"] for r in rows])),
            "torque_rmse_nm": float(np.mean([r["torque_rmse_nm"] for r in rows])),
            "statuses": [r["status"] for r in rows],
        })
    return {"mean": {k: float(np.mean([s[k] for s in per_seed]))
                     for k in ("tracking_nrmse", "c_fb_pct", "torque_rmse_nm")},
            "per_seed": per_seed}


def _nan_to_null(x):
    """NaN (a diverged run's metric) as JSON null, so the file is strict JSON."""
    if isinstance(x, float) and math.isnan(x):
        return None
    if isinstance(x, dict):
        return {k: _nan_to_null(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_nan_to_null(v) for v in x]
    return x


def _commit() -> str | None:
    try:
        return subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                              cwd=Path(__file__).parent, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    p.add_argument("--target", type=float, default=0.14)
    p.add_argument("--low", type=float, default=1e-4)
    p.add_argument("--high", type=float, default=1.0)
    p.add_argument("--out", default="outputs/bench/g_paper.json")
    p.add_argument("overrides", nargs="*")
    a = p.parse_args(argv)
    start = time.process_time()

    def error(g: float) -> float:
        out = pooled([*a.overrides, f"evaluate.gain_scale={g!r}"], a.seeds, "case2", "validation")
        print(f"g = {g:.5g}: tracking nRMSE {out['mean']['tracking_nrmse']:.4f}", flush=True)
        return out["mean"]["tracking_nrmse"]

    g, trace = largest_scale_reaching(error, a.target, low=a.low, high=a.high)
    at = [f"evaluate.gain_scale={g!r}"]
    result = {
        "g_paper": g,
        "rule": f"largest g with mean tracking nRMSE >= {a.target} (CAD-only feedforward, Case 2 "
                "validation references, Kp g and Kd sqrt(g))",
        "seeds": a.seeds, "n_seeds": len(a.seeds), "overrides": a.overrides,
        "trace": [{"g": x, "tracking_nrmse": e} for x, e in trace],
        "case2_validation_at_g_paper": pooled([*a.overrides, *at], a.seeds, "case2", "validation"),
        "case1_test_at_g_paper": pooled([*a.overrides, *at], a.seeds, "case1", "test"),
        "case1_test_at_g_1": pooled(a.overrides, a.seeds, "case1", "test"),
        "cpu_s": round(time.process_time() - start, 1),
        "versions": versions(), "machine": machine.record(), "commit": _commit(),
    }
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(json.dumps(_nan_to_null(result), indent=1, allow_nan=False) + "\n")
    print(f"g_paper = {g:g}; Case 1 there: tracking nRMSE "
          f"{result['case1_test_at_g_paper']['mean']['tracking_nrmse']:.4f}, C_FB "
          f"{result['case1_test_at_g_paper']['mean']['c_fb_pct']:.1f} % -> {a.out}")


if __name__ == "__main__":
    main()

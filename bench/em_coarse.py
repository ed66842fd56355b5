"""The coarse EM start (train.coarse_stride) against the k-means start on a store's training data.

``python -m bench.em_coarse STORE [STRIDE] [MAX_SEED]`` fits every collect artifact of STORE (a
3-joint store at the paper's size, as `catalyst reproduce` builds it) of seeds 0..MAX_SEED (default
5, so six seeds) twice, as the train stage does at that size (z-scored [q, qd, qdd, tau], C = 39,
Stage 1's C*; tol 1e-3, max_iter 200, `onepass`, one thread): from k-means on every row, and from
the mixture fitted to every STRIDE-th row (default 8). It prints one line per dataset and the
paired difference of the final log-likelihood per sample (z-scored units; coarse - k-means, mean
and 95 % t interval), the CPU seconds of both and the iterations, and writes
<outputs>/bench/em_coarse.json. Each start draws its k-means from random state 1000 + seed.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
from threadpoolctl import threadpool_limits

from bench.bench_planning import OUTPUTS
from catalyst_cli.core.mixture.em import fit_gaussian_mixture
from catalyst_cli.core.stats import t_interval

COLUMNS = [f"{p}{j}" for p in ("q", "qd", "qdd", "tau") for j in (1, 2, 3)]


def datasets(store: Path, max_seed: int):
    for meta_path in sorted((store / "collect").glob("*/meta.json")):
        meta = json.loads(meta_path.read_text())
        if meta["config"]["seed"] <= max_seed:
            yield meta_path.parent, int(meta["config"]["seed"])


def fit_both(folder: Path, seed: int, stride: int) -> dict:
    Z = pd.read_parquet(folder / "dataset.parquet", columns=COLUMNS).to_numpy(float)
    Z = (Z - Z.mean(axis=0)) / Z.std(axis=0)
    row = {"dataset": folder.name, "seed": seed}
    for name, s in (("kmeans", 1), ("coarse", stride)):
        cpu = time.process_time()
        fit = fit_gaussian_mixture(Z, 39, reg_covar=1e-6, max_iter=200, tol=1e-3,
                                   random_state=1000 + seed, engine="onepass", coarse_stride=s)
        row[name] = {"cpu_s": time.process_time() - cpu, "loglik": fit.lower_bound,
                     "n_iter": fit.n_iter, "n_iter_start": fit.n_iter_start,
                     "converged": fit.converged}
    return row


def paired(rows: list[dict]) -> dict:
    d = np.array([r["coarse"]["loglik"] - r["kmeans"]["loglik"] for r in rows])
    mean, low, high = t_interval(d)
    cpu = {k: sum(r[k]["cpu_s"] for r in rows) for k in ("kmeans", "coarse")}
    return {"n": len(d), "loglik_diff_mean": mean, "loglik_diff_ci": [low, high],
            "n_lower": int((d < 0).sum()), "cpu_s": cpu, "cpu_ratio": cpu["coarse"] / cpu["kmeans"],
            "n_iter": {k: sum(r[k]["n_iter"] for r in rows) for k in ("kmeans", "coarse")},
            "n_iter_start": sum(r["coarse"]["n_iter_start"] for r in rows),
            "not_converged": {k: sum(not r[k]["converged"] for r in rows)
                              for k in ("kmeans", "coarse")}}


if __name__ == "__main__":
    store = Path(sys.argv[1])
    stride = int(sys.argv[2]) if len(sys.argv) > 2 else 8
    max_seed = int(sys.argv[3]) if len(sys.argv) > 3 else 5
    rows = []
    with threadpool_limits(1):
        for folder, seed in datasets(store, max_seed):
            rows.append(fit_both(folder, seed, stride))
            r = rows[-1]
            print(f"{r['dataset']} seed {seed}: loglik {r['kmeans']['loglik']:.4f} -> "
                  f"{r['coarse']['loglik']:.4f}, CPU {r['kmeans']['cpu_s']:.1f} -> "
                  f"{r['coarse']['cpu_s']:.1f} s, iterations {r['kmeans']['n_iter']} -> "
                  f"{r['coarse']['n_iter_start']} coarse + {r['coarse']['n_iter']}", flush=True)
    summary = paired(rows)
    print(json.dumps(summary, indent=1))
    out = OUTPUTS / "bench" / "em_coarse.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"stride": stride, "summary": summary, "rows": rows}, indent=1))

"""Where one CATALYST OPCET's SLSQP iterations go: the objective after every iteration, by round.

``python -m bench.opcet_trace [SEED]`` (paper size, the real Stage 1 targets, one thread; it builds
or reads the paper-size Stage 1 like bench_stage2) prints one line per SLSQP round (iterations,
status, constraint rows, objective at its start and end, and the iteration after which the
objective stays within 1e-4 and 1e-6 of the round's end) and writes
<outputs>/bench/opcet_trace_seed<SEED>.json. SciPy's callback only reads the iterate, so the path
is the untraced one (check: the iteration count equals the stage2 artifact's ``n_iter``); the
extra objective evaluations make the CPU time about 1.5x the untraced one.
"""

from __future__ import annotations

import json
import sys

import numpy as np
import scipy.optimize
from threadpoolctl import threadpool_limits

import catalyst_cli.core.excitation.optimise as optimise
from bench import bench_stage2
from bench.bench_planning import OUTPUTS


def traced_opcet(seed: int):
    rounds = []
    minimize = scipy.optimize.minimize

    def traced(fun, x0, **kw):
        values = []
        res = minimize(fun, x0, callback=lambda xk: values.append(float(fun(xk)[0])), **kw)
        con = kw.get("constraints") or []
        rows = len(con[0]["fun"](x0)) if con else 0
        rounds.append({"f0": float(fun(x0)[0]), "values": values, "nit": int(res.nit),
                       "status": int(res.status), "rows": rows})
        return res

    optimise.minimize = traced
    try:
        targets, _ = bench_stage2.stage1_targets()
        with threadpool_limits(1):
            result = optimise.optimize_opcet(bench_stage2._settings("catalyst"),
                                             bench_stage2._limits(), targets, seed=seed)
    finally:
        optimise.minimize = minimize
    return result, rounds


def settled_after(values, tol: float) -> int:
    """The iteration after which the objective stays within ``tol`` (relative) of its last value."""
    v = np.asarray(values)
    off = np.flatnonzero(np.abs(v - v[-1]) > tol * max(abs(v[-1]), 1e-12))
    return 0 if len(off) == 0 else int(off[-1]) + 1


if __name__ == "__main__":
    seed = int(sys.argv[1]) if len(sys.argv) > 1 else 0
    result, rounds = traced_opcet(seed)
    for i, r in enumerate(rounds):
        v = r["values"] or [r["f0"]]
        print(f"round {i:2d}: {r['nit']:3d} iterations, status {r['status']}, {r['rows']:3d} rows, "
              f"{r['f0']:.6g} -> {v[-1]:.6g}, within 1e-4 after {settled_after(v, 1e-4)}, "
              f"1e-6 after {settled_after(v, 1e-6)}")
    print(f"{result.n_iter} iterations, starts' objectives {result.start_objectives}")
    out = OUTPUTS / "bench" / f"opcet_trace_seed{seed}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"n_iter": result.n_iter, "cpu_s": result.cpu_s, "rounds": rounds}))

"""Two stores' test results, paired over seeds: what a change of code did to the tables.

``python -m bench.compare_stores OLD NEW [OUT.csv]`` compares two paper stores (one plant, the
paper's datasets, as `catalyst reproduce` builds them; it stops with a message on a store where
one name would cover several trajectories or plants, such as the extended report's). It reads
every test-split evaluate artifact of both stores whose model was trained on data (the fixed cad
and oracle models are left out), names each by its dataset (the stage2 artifact's trajectory,
with w_s when it is not the default 0.2, and the model when it is not pplm), case and seed,
averages the EM fits of a cell, and prints for each dataset and case the difference NEW - OLD of
the torque nRMSE, tracking nRMSE and C_FB: mean, 95 % Student t interval over the seeds both
stores hold, n, both means, and on how many seeds NEW is higher.
"""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

import numpy as np

from catalyst_cli.core.stats import t_interval

METRICS = ("torque_nrmse", "tracking_nrmse", "c_fb_pct")


def cells(store: Path) -> dict:
    """(dataset, case, seed) -> mean over the cell's fits of each metric."""
    def meta(stage, key):
        return json.loads((store / stage / key / "meta.json").read_text())

    out: dict = {}
    seen: dict = {}
    for path in sorted((store / "evaluate").glob("*/meta.json")):
        m = json.loads(path.read_text())
        s = m["summary"]
        if s.get("split") != "test":
            continue
        train = meta("train", m["inputs"]["train"])
        if "collect" not in train["inputs"]:  # cad, oracle: no training data
            continue
        collect = meta("collect", train["inputs"]["collect"])
        traj = meta("stage2", collect["inputs"]["stage2"])["config"]["trajectory"]
        name = traj["name"]
        if traj.get("w_s") not in (None, 0.2):
            name += f" w_s={traj['w_s']}"
        model = (train["config"].get("train") or {}).get("model", "pplm")
        if model != "pplm":
            name += f" {model}"
        what = json.dumps([traj, m["config"].get("plant")], sort_keys=True)
        if seen.setdefault(name, what) != what:
            sys.exit(f"{store}: {name!r} names several trajectories or plants; "
                     "compare_stores compares paper stores")
        out.setdefault((name, s["case"], m["config"]["seed"]), []).append([s[k] for k in METRICS])
    return {k: np.mean(v, axis=0) for k, v in out.items()}


def compare(old: dict, new: dict) -> list[dict]:
    rows = []
    for dataset, case in sorted({k[:2] for k in set(old) & set(new)}):
        seeds = sorted(k for k in set(old) & set(new) if k[:2] == (dataset, case))
        for i, metric in enumerate(METRICS):
            o = np.array([old[k][i] for k in seeds])
            n = np.array([new[k][i] for k in seeds])
            d = n - o
            mean, low, high = t_interval(d)
            rows.append({"dataset": dataset, "case": case, "metric": metric, "n": len(d),
                         "diff": mean, "ci_low": low, "ci_high": high,
                         "old": o.mean(), "new": n.mean(), "new_higher": int((d > 0).sum()),
                         "separated": bool(low > 0 or high < 0)})
    return rows


if __name__ == "__main__":
    rows = compare(cells(Path(sys.argv[1])), cells(Path(sys.argv[2])))
    for r in rows:
        print(f"{r['dataset']:>22} {r['case']} {r['metric']:>14} n={r['n']}: "
              f"{r['diff']:+.4f} [{r['ci_low']:+.4f}, {r['ci_high']:+.4f}] "
              f"({r['old']:.4f} -> {r['new']:.4f}, higher on {r['new_higher']})"
              f"{'  separated' if r['separated'] else ''}")
    if len(sys.argv) > 3:
        with open(sys.argv[3], "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()}
                             for r in rows)

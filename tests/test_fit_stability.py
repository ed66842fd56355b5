"""bench/fit_stability.py on the tiny pipeline: it fits several EM states on one dataset and
reports their spread (the README's fit-stability figures come from its paper-size run).

The bench is not part of the installed package, so it is run the way `make fit-stability` runs
it (``python -m bench.fit_stability`` from the repository root), not imported.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

from catalyst_cli.config import compose

ROOT = Path(__file__).resolve().parents[1]
METRICS = ("torque_nrmse", "tracking_nrmse", "c_fb_pct")


def test_fit_stability_reports_the_spread_over_em_states(tmp_path):
    out = tmp_path / "fit_stability.json"
    env = {**os.environ, "CATALYST_OUTPUTS": str(tmp_path / "store")}
    proc = subprocess.run(
        [sys.executable, "-m", "bench.fit_stability", "--states", "2", "--n-init", "1",
         "--cases", "case1", "--out", str(out), "experiment=tiny", "trajectory=cubic"],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr
    result = json.loads(out.read_text())
    assert [r["random_state"] for r in result["runs"]] == [1000, 1001]
    cfg = compose(("experiment=tiny",))
    assert result["n_init"] == 1
    assert result["n_rows"] == round(cfg.trajectory.t_fin / cfg.trajectory.dt) + 1
    logliks = [r["loglik"] for r in result["runs"]]
    assert result["spread"]["loglik"]["range"] == max(logliks) - min(logliks)
    for run in result["runs"]:
        case = run["cases"]["case1"]
        assert all(math.isfinite(case[m]) for m in METRICS)
        assert len(case["torque_nrmse_per_joint"]) == len(cfg.robot.q_min)

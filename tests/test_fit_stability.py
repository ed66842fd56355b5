"""bench/fit_stability.py on the tiny pipeline: it fits several EM states on one dataset and
reports their spread (the README's fit-stability figures come from its paper-size run)."""

from __future__ import annotations

import json
import math

from bench import fit_stability
from catalyst_cli.config import compose


def test_fit_stability_reports_the_spread_over_em_states(tmp_path, monkeypatch):
    monkeypatch.setenv("CATALYST_OUTPUTS", str(tmp_path / "store"))
    out = tmp_path / "fit_stability.json"
    result = fit_stability.main(["--states", "2", "--n-init", "1", "--cases", "case1",
                                 "--out", str(out), "experiment=tiny", "trajectory=cubic"])
    assert json.loads(out.read_text()) == json.loads(json.dumps(result))
    assert [r["random_state"] for r in result["runs"]] == [1000, 1001]
    cfg = compose(("experiment=tiny",))
    assert result["n_init"] == 1
    assert result["n_rows"] == round(cfg.trajectory.t_fin / cfg.trajectory.dt) + 1
    logliks = [r["loglik"] for r in result["runs"]]
    assert result["spread"]["loglik"]["range"] == max(logliks) - min(logliks)
    for run in result["runs"]:
        case = run["cases"]["case1"]
        assert all(math.isfinite(case[m]) for m in fit_stability.METRICS)
        assert len(case["torque_nrmse_per_joint"]) == len(cfg.robot.q_min)

"""The tiny reproduction on the Franka Emika Panda: three free joints (robot=panda_pitch, the
others locked) and all seven (robot=panda). Joint 4's range lies below 0 and joint 6's almost
all above it, so trajectories and references must rest at the range's centre, not at q = 0."""

from __future__ import annotations

import json
import re

import numpy as np
import pandas as pd
import pytest
from reliability_tools import in_process

# The Panda's published ranges (Franka's documentation), per joint.
Q_MIN = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
Q_MAX = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])
# The libfranka acceleration limit of joint 2 is 7.5 rad/s^2 (the paper's arm: 30): the tiny
# 2 s references and 4 s cubic training trajectory would have to shrink below their min_scale to
# meet it, so these runs are 4 s and 5 s long.
SIZES = ("experiment=tiny", "evaluate.t_fin=4", "trajectory.t_fin=5", "n_jobs=1")
# The tiny PPLMs of cubic (panda_pitch), spread and chirp (panda) extrapolate to 100-270 N m of
# feedforward on the Case 2 references and the evaluation diverges (exit 1); the 4-DoF arm's
# test drops datasets alike (docs/performance.md, cost against DoF).
PITCH = ("robot=panda_pitch", "table.datasets=[catalyst,spread,ill_centered,chirp]")
FULL = ("robot=panda", "table.datasets=[catalyst,ill_centered]")


def artifacts(root, stage):
    for folder in sorted((root / stage).glob("[0-9a-f]" * 16)):
        yield folder, json.loads((folder / "meta.json").read_text())


def check_run(root, free):
    """Tables finite; every trajectory and reference rests at the range's centre inside the
    range; every dataset has the free joints' columns only."""
    lo, hi = Q_MIN[free], Q_MAX[free]
    centre = (lo + hi) / 2
    dof = len(free)
    for n in (1, 2):
        table = pd.read_csv(root / "report" / "latest" / f"table{n}.csv")
        assert np.isfinite(table.select_dtypes("number").to_numpy()).all()
    for folder, _ in artifacts(root, "stage2"):
        traj = pd.read_parquet(folder / "trajectory.parquet")
        q = traj[[f"q{j}" for j in range(1, dof + 1)]].to_numpy()
        qd = traj[[f"qd{j}" for j in range(1, dof + 1)]].to_numpy()
        np.testing.assert_allclose(q[[0, -1]], [centre, centre], atol=1e-6)
        np.testing.assert_allclose(qd[[0, -1]], 0.0, atol=1e-6)
        assert np.all(q >= lo - 1e-6) and np.all(q <= hi + 1e-6), folder
    for folder, _ in artifacts(root, "evaluate"):
        series = pd.read_parquet(folder / "series.parquet")
        q_ref = series[[f"q_ref{j}" for j in range(1, dof + 1)]].to_numpy()
        assert np.all(q_ref >= lo) and np.all(q_ref <= hi), folder
    n_datasets = 0
    for folder, _ in artifacts(root, "collect"):
        columns = pd.read_parquet(folder / "dataset.parquet").columns
        assert {f"tau{j}" for j in range(1, dof + 1)} <= set(columns)
        joints = {int(m.group()) for c in columns if (m := re.search(r"\d+$", c))}
        assert joints == set(range(1, dof + 1)), columns  # no column of a locked joint
        n_datasets += 1
    assert n_datasets > 0


def test_tiny_reproduction_on_the_panda_with_joints_2_4_6_free(tmp_path):
    root = tmp_path / "out"
    code, _, err = in_process(["reproduce", *SIZES, *PITCH], root)
    assert code == 0, err
    ((_, stage1),) = artifacts(root, "stage1")
    # Joint 2 is the first free joint: M depends on the other two (q4, q6), numbered 2 and 3.
    assert stage1["summary"]["q_joints"] == [2, 3]
    check_run(root, [1, 3, 5])
    (_, collect), *_ = artifacts(root, "collect")
    assert collect["config"]["robot"]["locked_joints"] == {"1": 0.0, "3": 0.0, "5": 0.0, "7": 0.0}


@pytest.mark.slow
def test_tiny_reproduction_on_the_seven_joint_panda(tmp_path):
    root = tmp_path / "out"
    code, _, err = in_process(["reproduce", *SIZES, *FULL], root)
    assert code == 0, err
    ((_, stage1),) = artifacts(root, "stage1")
    assert stage1["summary"]["q_joints"] == [2, 3, 4, 5, 6, 7]
    check_run(root, list(range(7)))


def test_experiment_panda_plans_without_diagnostics():
    from pathlib import Path

    from catalyst_cli.pipeline.base import Job
    from catalyst_cli.reproduce import plan, report_overrides
    from catalyst_cli.pipeline.runner import Runner
    from catalyst_cli.store import Store

    runner = Runner(Store(Path("/nonexistent")))
    waves = plan(runner, Job("table", report_overrides(("robot=panda", "experiment=panda"))))
    # table.diagnostics=false: no diagnose artifact; fig6_w_s=[0.2]: one OPCET per dataset and
    # seed; 3 EM fits per dataset and seed; one Stage 1 for all seeds
    assert not waves.get("diagnose")
    assert len(waves["stage1"]) == 1
    assert len(waves["stage2"]) == 5 * 3 and len(waves["train"]) == 5 * 3 * 3
    pitch = plan(runner, Job("table", report_overrides(("robot=panda_pitch",
                                                          "experiment=panda_pitch"))))
    assert not pitch.get("diagnose") and len(pitch["train"]) == 5 * 3
    # the paper report has no diagnostics either; table.diagnostics=true adds them
    assert not plan(runner, Job("table", report_overrides(("experiment=tiny",)))).get("diagnose")
    assert plan(runner, Job("table", report_overrides(("experiment=tiny",
                                                        "table.diagnostics=true"))))["diagnose"]

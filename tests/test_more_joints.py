"""The pipeline on a robot with more than three joints: the tiny reproduction on the 4-DoF test arm
(robots/yaw_pitch_pitch_pitch), whose inertia depends on three joints instead of two."""

from __future__ import annotations

import numpy as np
import pandas as pd
from reliability_tools import in_process

from catalyst_cli.store.files import read_json

# The evaluation's PD gains are in torque units; the light wrist needs its own (see the robot's
# README: with Kd = 30 N m s/rad at 1 kHz its feedback loop alone is unstable).
FOUR = ("experiment=tiny", "robot=yaw_pitch_pitch_pitch", "evaluate.kp=[225,225,225,60]",
        "evaluate.kd=[30,30,30,8]", "table.datasets=[catalyst,spread,cubic]", "n_jobs=1")


def test_the_tiny_reproduction_runs_on_a_four_joint_arm(tmp_path):
    """The reproduction evaluates the LS model: a PPLM fitted to 4 s of tiny data on this arm
    extrapolates to hundreds of N m and its evaluation diverges for most seeds and Stage 2 paths
    (seen: seeds 1 and 2 at commit 6864852), which says nothing about the pipeline. The PPLM's
    fit on four joints is checked on its own below."""
    root = tmp_path / "out"
    code, out, err = in_process(["reproduce", *FOUR, "train.model=ls"], root)
    assert code == 0, err
    code, out, err = in_process(["train", *FOUR[:2], "trajectory=catalyst"], root)
    assert code == 0, err
    (pplm,) = [f for f in (root / "train").glob("[0-9a-f]" * 16)
               if read_json(f / "meta.json")["config"]["train"].get("model", "pplm") == "pplm"]
    with np.load(pplm / "model.npz") as model:
        assert model["means"].shape[1] == 4 * 4      # [q, qd, qdd, tau] of four joints
    (stage1,) = (root / "stage1").glob("[0-9a-f]" * 16)
    assert read_json(stage1 / "meta.json")["summary"]["q_joints"] == [2, 3, 4]
    with np.load(stage1 / "psi.npz") as psi:
        assert psi["means"].shape[1] == 3 + len(psi["m_entries"])
    for n in (1, 2):
        table = pd.read_csv(root / "report" / "latest" / f"table{n}.csv")
        assert set(table.dataset) == {"catalyst", "spread", "cubic"}
        assert np.isfinite(table.select_dtypes("number").to_numpy()).all()
    per_joint = pd.read_csv(root / "report" / "latest" / "per_joint.csv")
    assert sorted(per_joint.joint.unique()) == [1, 2, 3, 4]
    for folder in (root / "collect").glob("[0-9a-f]" * 16):
        columns = pd.read_parquet(folder / "dataset.parquet").columns
        assert {"q4", "qd4", "qdd4", "tau4", "tau_applied4"} <= set(columns)

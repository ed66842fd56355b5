"""The joint-torque regressor: Pinocchio against exact differencing of MuJoCo's mj_inverse.

Both on the 3-DoF arm's URDF at 2,000 random states (q in the range of motion, |q̇| <= 3 rad/s,
|q̈| <= 20 rad/s²). Rows: regressor_err_<backend> = max |Y θ − τ_mujoco| (N·m) against
RobotModel.inverse_dynamics; regressor_s_180001_<backend> = seconds for 180,001 rows (the time
for 2,000 rows scaled up; the loop is per row). The train stage uses the faster one.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from catalyst_cli.sim import RobotModel
from catalyst_cli.sim.regressor import InertialRegressor

from bench.differencing_regressor import DifferencingRegressor

URDF = Path(__file__).resolve().parents[1] / "robots" / "yaw_pitch_pitch" / "robot.urdf"
N = 2000


def run() -> list[dict]:
    robot = RobotModel.from_file(URDF)
    rng = np.random.default_rng(0)
    q, qd, qdd = (rng.uniform(-b, b, (N, robot.dof)) for b in (1.5, 3.0, 20.0))
    tau = robot.inverse_dynamics(q, qd, qdd)
    rows = []
    for name, reg in (("pinocchio", InertialRegressor.for_robot(robot)),
                      ("mujoco_diff", DifferencingRegressor(robot))):
        start = time.perf_counter()
        Y = reg(q, qd, qdd)
        seconds = time.perf_counter() - start
        rows.append({"name": f"regressor_err_{name}", "value": float(np.abs(Y @ reg.theta - tau).max()),
                     "unit": "N m"})
        rows.append({"name": f"regressor_s_180001_{name}", "value": seconds / N * 180_001,
                     "unit": "s"})
    rows[-1]["reference"] = rows[1]["value"]
    rows[-1]["ratio"] = rows[-1]["value"] / rows[1]["value"]
    return rows

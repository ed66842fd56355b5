"""The CAD part of a feedforward torque for one state: Ĉ(q, q̇)q̇ + ĝ(q) at control-loop speed.

A controller that embeds the PPLM adds these terms to its output (the PPLM predicts the Eq. 6
torque M(q)q̈ + N, the measured torque with the nominal Coriolis, centrifugal and gravity terms
removed; see stages/collect.py). `RigidBodyBias` reads them from the robot's URDF model with the
same MuJoCo calls the data collection made (kinematics, COM positions and velocities, RNE without
acceleration) on preallocated buffers, so one call costs a few microseconds.
"""

from __future__ import annotations

import mujoco
import numpy as np

from catalyst_cli.sim.robot import RobotModel

_UNITS = {  # joint type -> units of q, q̇, q̈ and the generalised force
    int(mujoco.mjtJoint.mjJNT_HINGE): ("rad", "rad/s", "rad/s^2", "N m"),
    int(mujoco.mjtJoint.mjJNT_SLIDE): ("m", "m/s", "m/s^2", "N"),
}


def column_units(model: RobotModel) -> list[str]:
    """Units of the columns [q, q̇, q̈, τ] (4·dof entries) of a model over this robot's joints."""
    kinds = [_UNITS[int(t)] for t in model._model.jnt_type]
    return [kind[block] for block in range(4) for kind in kinds]


class RigidBodyBias:
    """Nominal bias torque b̂(q, q̇) = Ĉ(q, q̇)q̇ + ĝ(q) of a `RobotModel`, one state per call.

    Owns its own MjData, so it is independent of the model's batch methods (and of other
    instances); not thread-safe, like any one controller's state.
    """

    def __init__(self, model: RobotModel):
        self.model = model
        self.dof = model.dof
        self._m = model._model  # compiled with constraints, springs and dampers off
        self._d = mujoco.MjData(self._m)
        self._out = np.empty(self.dof)

    def __call__(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """b̂ for q, q̇ of shape (dof,) (finite float64, unchecked) -> a new (dof,) array."""
        m, d = self._m, self._d
        d.qpos[:] = q
        d.qvel[:] = qd
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_comVel(m, d)
        mujoco.mj_rne(m, d, 0, self._out)
        return self._out.copy()

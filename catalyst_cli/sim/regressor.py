"""The joint-torque regressor of the CAD robot, from Pinocchio (computeJointTorqueRegressor).

τ_rigid(q, q̇, q̈) = Y(q, q̇, q̈) θ with θ each moving link's 10 standard inertial parameters
[m, m c_x, m c_y, m c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz] (Pinocchio's order; c and I in the
joint frame, I about its origin). Pinocchio was chosen over exact differencing of MuJoCo's
inverse dynamics by measurement (bench/bench_regressor.py, docs/identification.md): both agree
with mj_inverse (2.8e-14 and 1.3e-12 N·m on the 3-DoF arm), and Pinocchio is 73x faster
(0.82 s against 59 s for 180,001 rows). Armature, viscous and Coulomb columns are added in core.identification.
"""

from __future__ import annotations

import os


import numpy as np
import pinocchio as pin

from catalyst_cli.errors import BadInput
from catalyst_cli.sim.robot import RobotModel

PARAMETER_NAMES = ("m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")


class InertialRegressor:
    """Y(q, q̇, q̈) and the rigid-body bias of a robot's URDF (the CAD model).

    Parameters
    ----------
    urdf : str
        The URDF text (the CAD model's file, as stored in model.npz).
    gravity : array (3,)
        Gravity in the world frame (the CAD model's, so the two libraries agree).
    source : str
        The file the text came from, for messages.
    locked : mapping, optional
        Joint number (1-based, in the file's joint order) -> the angle it is held at
        (robot.locked_joints). The regressor is then the free joints' only: each locked joint's
        links are merged into their parent at that angle (Pinocchio's reduced model), so their
        inertia enters the free joints' torques as in ``sim.robot.lock_joints``.
    """

    def __init__(self, urdf: str, gravity=(0.0, 0.0, -9.81), source: str = "robot file",
                 locked=None):
        try:
            model = pin.buildModelFromXML(urdf)
        except Exception as exc:  # Pinocchio raises ValueError/RuntimeError with long text
            raise BadInput(f"{source}: Pinocchio cannot read it ({' '.join(str(exc).split())})") from exc
        if model.nq != model.nv:
            raise BadInput(f"{source}: the parametric model supports revolute/prismatic joints "
                           "only (one coordinate each)")
        self.locked = {int(j): float(a) for j, a in (locked or {}).items()}
        if self.locked:
            model = _reduced(model, self.locked, source)
        model.gravity.linear[:] = np.asarray(gravity, dtype=float)
        self.model, self.data = model, model.createData()
        self.urdf, self.gravity = urdf, np.asarray(gravity, dtype=float)
        self.dof = int(model.nv)
        self.joint_names = [model.names[j] for j in range(1, model.njoints)]
        self.theta = np.concatenate([model.inertias[j].toDynamicParameters()
                                     for j in range(1, model.njoints)])
        massless = [n for j, n in enumerate(self.joint_names) if model.inertias[j + 1].mass <= 0]
        if massless:
            raise BadInput(f"{source}: the links moved by {massless} have no inertial (zero "
                           "mass); train.model=ls identifies inertial parameters and needs them")
        self.names = [f"{n}.{p}" for n in self.joint_names for p in PARAMETER_NAMES]

    @classmethod
    def for_robot(cls, robot: RobotModel, locked=None) -> InertialRegressor:
        """The regressor of a CAD RobotModel read from a URDF (same file, same gravity, the same
        ``locked`` joints it was loaded with); BadInput if the two libraries disagree on the
        joints."""
        reg = cls.from_file(robot.path, np.array(robot._model.opt.gravity), locked)
        if reg.joint_names != robot.joint_names:
            raise BadInput(f"robot file {robot.path}: Pinocchio orders the joints "
                           f"{reg.joint_names}, MuJoCo {robot.joint_names}")
        return reg

    @classmethod
    def from_file(cls, path, gravity=(0.0, 0.0, -9.81), locked=None) -> InertialRegressor:
        path = os.fspath(path)
        if not path.lower().endswith(".urdf"):
            raise BadInput(f"robot file {path}: train.model=ls needs the robot as URDF")
        with open(path, encoding="utf-8") as f:
            return cls(f.read(), gravity, f"robot file {path}", locked)

    def _check(self, *arrays):
        arrays = [np.ascontiguousarray(a, dtype=float) for a in arrays]
        if any(a.ndim != 2 or a.shape != arrays[0].shape or a.shape[1] != self.dof for a in arrays):
            raise ValueError(f"states must share shape (n, {self.dof}); got "
                             f"{[a.shape for a in arrays]}")
        return arrays

    def __call__(self, q, qd, qdd) -> np.ndarray:
        """Y at n states: q, qd, qdd of shape (n, dof) -> array (n, dof, 10 · dof)."""
        q, qd, qdd = self._check(q, qd, qdd)
        out = np.empty((q.shape[0], self.dof, self.theta.size))
        reg, m, d = pin.computeJointTorqueRegressor, self.model, self.data
        for i in range(q.shape[0]):
            out[i] = reg(m, d, q[i], qd[i], qdd[i])
        return out

    def bias(self, q, qd) -> np.ndarray:
        """The CAD model's Ĉ(q, q̇) q̇ + ĝ(q): (n, dof) -> (n, dof)."""
        q, qd = self._check(q, qd)
        zero, out = np.zeros(self.dof), np.empty_like(q)
        rnea, m, d = pin.rnea, self.model, self.data
        for i in range(q.shape[0]):
            out[i] = rnea(m, d, q[i], qd[i], zero)
        return out


def _reduced(model, locked: dict[int, float], source: str):
    """Pinocchio's model with the ``locked`` joints (1-based) held at their angles."""
    n = model.njoints - 1
    bad = [j for j in locked if not 1 <= j <= n]
    if bad:
        raise BadInput(f"{source}: robot.locked_joints names joint {bad[0]}; the file has {n}")
    q_held = pin.neutral(model)
    for j, angle in locked.items():
        q_held[model.joints[j].idx_q] = angle
    return pin.buildReducedModel(model, sorted(locked), q_held)

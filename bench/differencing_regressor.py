"""The measured alternative to sim.regressor.InertialRegressor: the joint-torque regressor by
exact differencing of MuJoCo's mj_inverse (bench/bench_regressor.py compares the two;
docs/identification.md). Not used by any stage: Pinocchio's regressor is faster."""

from __future__ import annotations

import copy

import mujoco
import numpy as np

from catalyst_cli.errors import BadInput
from catalyst_cli.sim.robot import _RIGID_BODY_ONLY, RobotModel

# --- The measured alternative: exact differencing of MuJoCo's inverse dynamics ----------------

N_INERTIAL = 10
_DELTA = 0.25  # keeps every perturbed body physical (positive mass, triangle inequality)
_REF = np.array([1.0, 0, 0, 0, 1.0, 1.0, 1.0, 0, 0, 0])


def _skew(c):
    return np.array([[0, -c[2], c[1]], [c[2], 0, -c[0]], [-c[1], c[0], 0]])


def body_parameters(model: mujoco.MjModel, body: int) -> np.ndarray:
    """The 10 standard inertial parameters of ``body`` in ``model``, in the order of
    sim.regressor.PARAMETER_NAMES."""
    m, c = float(model.body_mass[body]), np.array(model.body_ipos[body], dtype=float)
    rot = np.empty(9)
    mujoco.mju_quat2Mat(rot, np.array(model.body_iquat[body], dtype=float))
    rot = rot.reshape(3, 3)
    i_o = rot @ np.diag(model.body_inertia[body]) @ rot.T - m * _skew(c) @ _skew(c)
    return np.array([m, *(m * c), i_o[0, 0], i_o[1, 1], i_o[2, 2], i_o[0, 1], i_o[0, 2],
                     i_o[1, 2]])


def _set_body(model: mujoco.MjModel, body: int, theta: np.ndarray) -> None:
    """Write standard parameters into MuJoCo's (mass, ipos, iquat, principal inertia)."""
    m = theta[0]
    c = theta[1:4] / m
    i_o = np.array([[theta[4], theta[7], theta[8]], [theta[7], theta[5], theta[9]],
                    [theta[8], theta[9], theta[6]]])
    i_c = i_o + m * _skew(c) @ _skew(c)
    eig, vec = np.linalg.eigh(i_c)
    if np.linalg.det(vec) < 0:
        vec[:, 0] = -vec[:, 0]
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, vec.reshape(-1))
    model.body_mass[body], model.body_ipos[body] = m, c
    model.body_iquat[body], model.body_inertia[body] = quat, eig


class DifferencingRegressor:
    """The measured alternative to :class:`InertialRegressor` (bench/bench_regressor.py):
    Y(q, q̇, q̈) by exact differencing of MuJoCo's mj_inverse, θ in MuJoCo's body frames
    [m, m c, I_xx, I_yy, I_zz, I_xy, I_xz, I_yz]. Column k of body b is
    (τ(θ_ref + δ e_k) − τ(θ_ref)) / δ with every body at a well-conditioned reference (unit mass
    at the origin, unit inertia): linearity makes this exact up to round-off, and every perturbed
    set is a physical body. 31 mj_inverse calls per state on the 3-DoF arm.

    Parameters
    ----------
    robot : RobotModel
        The rigid-body model whose kinematics the regressor uses (its inertials give
        :attr:`theta`, the model's own parameter vector; armature, damping and friction are not
        in Y).
    """

    def __init__(self, robot: RobotModel):
        if not isinstance(robot, RobotModel):
            raise TypeError(f"robot must be a RobotModel; got {type(robot).__name__}")
        source = robot._model
        self.dof = robot.dof
        self.bodies = [b for b in range(1, source.nbody) if _moves(source, b)]
        if not any(source.body_mass[b] > 0 for b in self.bodies):
            raise BadInput(f"robot file {robot.path}: no moving body has an inertial (mass); "
                           "a parametric model needs the links' inertial parameters")
        self.body_names = [source.body(b).name for b in self.bodies]
        self.theta = np.concatenate([body_parameters(source, b) for b in self.bodies])
        model = copy.copy(source)
        model.opt.disableflags |= int(_RIGID_BODY_ONLY)
        model.dof_armature[:] = 0.0  # armature has its own columns (core.identification)
        model.body_sameframe[:] = 0  # else MuJoCo skips ipos/iquat of bodies compiled coincident
        for b in range(1, model.nbody):
            _set_body(model, b, _REF)
        self._model, self._data = model, mujoco.MjData(model)

    @property
    def n_parameters(self) -> int:
        return N_INERTIAL * len(self.bodies)

    def _torques(self, q, qd, qdd, out):
        m, d = self._model, self._data
        qpos, qvel, qacc, res, inv = d.qpos, d.qvel, d.qacc, d.qfrc_inverse, mujoco.mj_inverse
        for i in range(q.shape[0]):
            qpos[:], qvel[:], qacc[:] = q[i], qd[i], qdd[i]
            inv(m, d)
            out[i] = res

    def __call__(self, q, qd, qdd) -> np.ndarray:
        """Y at n states: q, qd, qdd of shape (n, dof) -> array (n, dof, 10 · n_bodies)."""
        q, qd, qdd = (np.ascontiguousarray(a, dtype=float) for a in (q, qd, qdd))
        if not (q.shape == qd.shape == qdd.shape and q.ndim == 2 and q.shape[1] == self.dof):
            raise ValueError(f"q, qd, qdd must share shape (n, {self.dof}); got "
                             f"{q.shape}, {qd.shape}, {qdd.shape}")
        n = q.shape[0]
        base = np.empty((n, self.dof))
        self._torques(q, qd, qdd, base)
        out = np.empty((n, self.dof, self.n_parameters))
        col = np.empty((n, self.dof))
        for i, b in enumerate(self.bodies):
            for k in range(N_INERTIAL):
                step = _REF.copy()
                step[k] += _DELTA
                _set_body(self._model, b, step)
                self._torques(q, qd, qdd, col)
                out[:, :, N_INERTIAL * i + k] = (col - base) / _DELTA
            _set_body(self._model, b, _REF)
        return out


def _moves(model: mujoco.MjModel, body: int) -> bool:
    """Whether a joint sits on ``body`` or one of its ancestors."""
    while body > 0:
        if model.body_jntnum[body] > 0:
            return True
        body = model.body_parentid[body]
    return False

"""Rigid-body model of a robot read from a URDF or MJCF file (the CAD / nominal model).

MuJoCo is used as a rigid-body dynamics library here: the model is compiled once, and
M(q), Ĉ(q, q̇)q̇ + ĝ(q) and the inverse dynamics are read out of it per sample. Contacts, joint
limits, equality constraints, friction loss, springs and dampers are switched off in the model
used for these read-outs, so that what comes out is the rigid-body part only (Eq. 6 with N = 0).
"""

from __future__ import annotations

import copy
import os
import xml.etree.ElementTree as ET

import mujoco
import numpy as np

from catalyst_cli.errors import BadInput
from catalyst_cli.sim.inertials import check_inertials

_SUPPORTED_JOINTS = {
    int(mujoco.mjtJoint.mjJNT_HINGE): "hinge",
    int(mujoco.mjtJoint.mjJNT_SLIDE): "slide",
}
_RIGID_BODY_ONLY = (
    mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    | mujoco.mjtDisableBit.mjDSBL_SPRING
    | mujoco.mjtDisableBit.mjDSBL_DAMPER
)


def _one_line(text) -> str:
    line = " ".join(str(text).split())
    return line.removeprefix("Error: ")


def load_mujoco_spec(path) -> mujoco.MjSpec:
    """Parse a .urdf / .xml / .mjcf file into an MjSpec; BadInput (one line) if unreadable."""
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise BadInput(f"robot file {path}: no such file")
    ext = os.path.splitext(path)[1].lower()
    if ext not in (".urdf", ".xml", ".mjcf"):
        raise BadInput(f"robot file {path}: unknown extension {ext!r} (expected .urdf, .xml or .mjcf)")
    try:
        ET.parse(path)
    except ET.ParseError as exc:
        raise BadInput(f"robot file {path}: malformed XML ({_one_line(exc)})") from exc
    try:
        return mujoco.MjSpec.from_file(path)
    except Exception as exc:  # mujoco raises ValueError with a multi-line message
        raise BadInput(f"robot file {path}: {_one_line(exc)}") from exc


def urdf_effort_limits(path) -> dict[str, float]:
    """Joint name -> the actuator's effort limit (N·m, or N for a slide joint) that the URDF's
    ``<limit effort="...">`` states; inf where a joint gives none or ``effort="0"`` (URDF's
    "not given"). The MJCF carries no ``forcerange`` (robots/README.md): the limit lives in the
    URDF alone, and the plant applies it in code.
    """
    path = os.fspath(path)
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise BadInput(f"robot file {path}: malformed XML ({_one_line(exc)})") from exc
    out = {}
    for joint in root.iter("joint"):
        if joint.get("type") in (None, "fixed", "floating", "planar"):
            continue
        limit = joint.find("limit")
        text = None if limit is None else limit.get("effort")
        try:
            value = float(text) if text is not None else 0.0
        except ValueError as exc:
            raise BadInput(f"robot file {path}: joint {joint.get('name')} effort {text!r} is "
                           "not a number") from exc
        if not (np.isfinite(value) and value >= 0):
            raise BadInput(f"robot file {path}: joint {joint.get('name')} effort ({text}) must "
                           "be a non-negative number")
        out[joint.get("name")] = value if value > 0 else np.inf
    return out


def lock_joints(spec: mujoco.MjSpec, locked, path) -> None:
    """Fix joints of a parsed model at given angles, in place: each becomes part of its link.

    locked : mapping joint number (1-based, in the file's joint order) -> angle (rad, or m for
    a slide joint). The link keeps its mass and inertia, so its gravity and its coupling with the
    free joints act on them exactly as in the full model at that angle; the held joint has no
    dof, so no holding torque appears anywhere (robot.locked_joints; docs/choices.md). The
    motors of locked joints are removed too.
    """
    if not locked:
        return
    joints = list(spec.joints)
    for key, angle in locked.items():
        j = int(key)
        if not 1 <= j <= len(joints):
            raise BadInput(f"robot file {os.fspath(path)}: robot.locked_joints names joint {j}; "
                           f"the file has {len(joints)}")
        joint = joints[j - 1]
        body, angle = joint.parent, float(angle)
        pos, quat = np.asarray(body.pos, dtype=float), np.asarray(body.quat, dtype=float)
        if body.alt.type != mujoco.mjtOrientation.mjORIENTATION_QUAT:
            raise BadInput(f"robot file {os.fspath(path)}: body {body.name} of locked joint "
                           f"{joint.name} must give its orientation as a quaternion")
        quat = quat / np.linalg.norm(quat)
        rot = np.empty(9)
        mujoco.mju_quat2Mat(rot, quat)
        axis = np.asarray(joint.axis, dtype=float)
        axis = axis / np.linalg.norm(axis)
        if joint.type == mujoco.mjtJoint.mjJNT_SLIDE:
            body.pos = pos + rot.reshape(3, 3) @ (axis * angle)
        else:  # a rotation by angle about the joint axis through the joint's anchor
            turn, turned = np.empty(4), np.empty(4)
            mujoco.mju_axisAngle2Quat(turn, axis, angle)
            anchor = np.asarray(joint.pos, dtype=float)
            spun = np.empty(3)
            mujoco.mju_rotVecQuat(spun, anchor, turn)
            body.pos = pos + rot.reshape(3, 3) @ (anchor - spun)
            mujoco.mju_mulQuat(turned, quat, turn)
            body.quat = turned
        for actuator in list(spec.actuators):
            if actuator.target == joint.name:
                spec.delete(actuator)
        spec.delete(joint)


def compile_spec(spec: mujoco.MjSpec, path) -> mujoco.MjModel:
    """Compile an MjSpec and check that it is a physically valid serial robot: its stated
    inertials first (:func:`~catalyst_cli.sim.inertials.check_inertials`, in the robot's terms
    rather than the compiler's), then the compiled model (:func:`validate_model`)."""
    check_inertials(spec, path)
    for joint in spec.joints:  # the compiler silently treats min > max as "no limits"
        lo, hi = joint.range
        if (lo, hi) != (0.0, 0.0) and not lo < hi:
            raise BadInput(
                f"robot file {os.fspath(path)}: joint {joint.name} range min ({lo:g}) must be "
                f"below max ({hi:g})"
            )
    try:
        model = spec.compile()
    except Exception as exc:
        raise BadInput(f"robot file {os.fspath(path)}: {_one_line(exc)}") from exc
    validate_model(model, path)
    return model


def validate_model(model: mujoco.MjModel, path) -> None:
    """Raise BadInput naming the file and the first physical problem found in a compiled model.

    Checks: at least one joint; only hinge/slide joints; each with a range min < max; every body
    that moves has a positive mass and a positive-definite inertia (the principal moments are
    positive and satisfy the triangle inequality, which is what positive definiteness of a
    physical inertia tensor requires).
    """
    path = os.fspath(path)
    if model.njnt == 0:
        raise BadInput(f"robot file {path}: the model has no joints")
    for j in range(model.njnt):
        name = model.joint(j).name or f"#{j}"
        jtype = int(model.jnt_type[j])
        if jtype not in _SUPPORTED_JOINTS:
            kind = mujoco.mjtJoint(jtype).name.removeprefix("mjJNT_").lower()
            raise BadInput(
                f"robot file {path}: joint {name} is a {kind} joint; only hinge and slide joints "
                "are supported"
            )
        lo, hi = model.jnt_range[j]
        if not model.jnt_limited[j]:
            raise BadInput(f"robot file {path}: joint {name} has no range; give it limits")
        if not lo < hi:
            raise BadInput(
                f"robot file {path}: joint {name} range min ({lo:g}) must be below max ({hi:g})"
            )
    moving = {int(model.jnt_bodyid[j]) for j in range(model.njnt)}
    for b in range(1, model.nbody):
        # A body moves when it or an ancestor carries a joint.
        a, moves = b, False
        while a > 0 and not moves:
            moves, a = a in moving, int(model.body_parentid[a])
        if not moves:
            continue
        name = model.body(b).name or f"#{b}"
        mass, inertia = float(model.body_mass[b]), np.asarray(model.body_inertia[b])
        if b in moving and not mass > 0.0:
            raise BadInput(f"robot file {path}: link {name} has non-positive mass {mass:g}")
        if mass > 0.0:
            i_sorted = np.sort(inertia)
            if not (i_sorted[0] > 0.0 and i_sorted[0] + i_sorted[1] >= i_sorted[2] * (1 - 1e-9)):
                raise BadInput(
                    f"robot file {path}: link {name} has an inertia tensor that is not positive "
                    f"definite (principal moments {np.array2string(inertia, precision=4)})"
                )


class RobotModel:
    """A compiled MuJoCo model used as a rigid-body model M(q) q̈ + C(q, q̇) q̇ + g(q).

    Build it with :meth:`from_file`. All methods take batches: ``q`` of shape (n, dof).
    """

    def __init__(self, model: mujoco.MjModel, path: str):
        """Wrap a compiled model (copied, so the caller's model is left as it is)."""
        self.path = os.fspath(path)
        self._model = copy.copy(model)
        self._model.opt.disableflags |= int(_RIGID_BODY_ONLY)
        self._data = mujoco.MjData(self._model)
        self.dof = int(model.nv)
        self.joint_names = [model.joint(j).name for j in range(model.njnt)]
        self.q_range = np.array(model.jnt_range, dtype=float).copy()

    @classmethod
    def from_file(cls, path, locked=None) -> RobotModel:
        """Load a .urdf or .xml/.mjcf file, with the joints ``locked`` fixed (see
        :func:`lock_joints`). BadInput (one line naming the file) if it is missing, malformed,
        fails to compile or is physically invalid (see :func:`validate_model`)."""
        spec = load_mujoco_spec(path)
        lock_joints(spec, locked, path)
        return cls(compile_spec(spec, path), os.fspath(path))

    def __repr__(self) -> str:
        return f"RobotModel({self.path!r}, dof={self.dof})"

    def _check(self, name: str, x) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if x.ndim != 2 or x.shape[1] != self.dof:
            raise ValueError(f"{name} must have shape (n, {self.dof}); got {x.shape}")
        if not np.all(np.isfinite(x)):
            raise ValueError(f"{name} contains NaN or inf")
        return x

    def mass_matrix(self, q) -> np.ndarray:
        """Joint-space inertia matrix M(q) (Eq. 6; M^CAD of Algorithm 1).

        q : array, shape (n, dof)  ->  M : array, shape (n, dof, dof), symmetric positive definite.
        Includes any rotor armature the file declares.
        """
        q = self._check("q", q)
        m, d = self._model, self._data
        out = np.empty((q.shape[0], self.dof, self.dof))
        qpos = d.qpos
        kin, com, crb, full = mujoco.mj_kinematics, mujoco.mj_comPos, mujoco.mj_crb, mujoco.mj_fullM
        for i in range(q.shape[0]):
            qpos[:] = q[i]
            kin(m, d)
            com(m, d)
            crb(m, d)
            full(m, d, out[i])
        return out

    def inverse_dynamics(self, q, qd, qdd) -> np.ndarray:
        """Rigid-body inverse dynamics τ = M(q) q̈ + C(q, q̇) q̇ + g(q).

        q, qd, qdd : arrays, shape (n, dof)  ->  tau : array, shape (n, dof).
        """
        q, qd, qdd = self._check("q", q), self._check("qd", qd), self._check("qdd", qdd)
        if not q.shape == qd.shape == qdd.shape:
            raise ValueError(f"q, qd, qdd shapes differ: {q.shape}, {qd.shape}, {qdd.shape}")
        m, d = self._model, self._data
        out = np.empty_like(q)
        qpos, qvel, qacc, res = d.qpos, d.qvel, d.qacc, d.qfrc_inverse
        inv = mujoco.mj_inverse
        for i in range(q.shape[0]):
            qpos[:] = q[i]
            qvel[:] = qd[i]
            qacc[:] = qdd[i]
            inv(m, d)
            out[i] = res
        return out

    def bias(self, q, qd) -> np.ndarray:
        """Nominal bias torque Ĉ(q, q̇) q̇ + ĝ(q) (Coriolis, centrifugal and gravity).

        q, qd : arrays, shape (n, dof)  ->  array, shape (n, dof).
        """
        q = self._check("q", q)
        return self.inverse_dynamics(q, qd, np.zeros_like(q))


def dependent_joints(model: RobotModel, q_min, q_max, *, n_probe: int = 64, seed: int = 0,
                     rtol: float = 1e-9) -> list[int]:
    """0-based indices of the joints that M(q) depends on, found numerically.

    For each probe configuration drawn uniformly in [q_min, q_max], joint j is moved to another
    random value inside its range with the other joints kept; j counts as a dependency if M
    changes by more than ``rtol`` relative to max |M| in any probe. (For a serial arm the first
    joint never appears: M is invariant to a rotation of the whole chain about its first axis.)
    """
    q_min = np.asarray(q_min, dtype=float).reshape(-1)
    q_max = np.asarray(q_max, dtype=float).reshape(-1)
    if q_min.shape != (model.dof,) or q_max.shape != (model.dof,):
        raise ValueError(f"q_min and q_max must have {model.dof} entries; got {q_min.size}, {q_max.size}")
    if np.any(q_min >= q_max):
        j = int(np.argmax(q_min >= q_max))
        raise ValueError(f"q_min[{j}] ({q_min[j]}) must be below q_max[{j}] ({q_max[j]})")
    if n_probe < 1:
        raise ValueError(f"n_probe ({n_probe}) must be at least 1")
    if not rtol > 0:
        raise ValueError(f"rtol ({rtol}) must be positive")
    rng = np.random.default_rng(seed)
    q0 = rng.uniform(q_min, q_max, size=(n_probe, model.dof))
    m0 = model.mass_matrix(q0)
    scale = max(float(np.max(np.abs(m0))), np.finfo(float).tiny)
    deps = []
    for j in range(model.dof):
        q1 = q0.copy()
        q1[:, j] = rng.uniform(q_min[j], q_max[j], size=n_probe)
        if np.max(np.abs(model.mass_matrix(q1) - m0)) > rtol * scale:
            deps.append(j)
    return deps

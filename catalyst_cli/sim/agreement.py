"""The URDF (the CAD model) and the MJCF (the plant) describe the same robot.

Stage 1 and the controllers read the URDF, the plant simulates the MJCF; a link that is 2.5 kg
in one and 2.0 kg in the other would build every artifact without a word. Each file is read by
the library that states its meaning: the URDF by Pinocchio, the MJCF by MuJoCo's compiler. Both
are put at q = 0 in their world frame (the URDF's root link is its world) and compared joint by
joint along the chain, each joint with the link it moves, in the frame of the URDF's link (where
the URDF's numbers are written; a placement that differs shows as a COM or an axis that does):

- the joints' names and order, type (hinge or slide), range (1e-6 rad or m), axis direction
  (1e-6) and, for a hinge, the axis line (1e-6 m);
- the mass (relative 1e-6), centre of mass (1e-6 m) and inertia tensor about the centre of mass
  (relative 1e-6 of its largest entry, all six entries: a diaginertia + quat and a fullinertia
  or ixx..izz with an rpy compare alike) of the links each joint carries, that link with the
  links fixed to it (Pinocchio merges those, as a rigid body does).

Links that no joint moves carry no dynamics and are not compared. Effort limits live in the
URDF alone (the plant applies them in code), so there is nothing to compare.
"""

from __future__ import annotations

import functools
import hashlib
import os

import mujoco
import numpy as np
import pinocchio as pin

from catalyst_cli.errors import BadInput
from catalyst_cli.sim.inertials import number
from catalyst_cli.sim.robot import compile_spec, load_mujoco_spec

MASS_RTOL = 1e-6
COM_ATOL = 1e-6      # m
INERTIA_RTOL = 1e-6  # of the tensor's largest entry
AXIS_ATOL = 1e-6     # unit vector; the axis line: m
RANGE_ATOL = 1e-6    # rad or m


def check_files_agree(urdf, mjcf) -> None:
    """BadInput, one line naming the first difference, unless the two files describe the same
    robot (see the module text); both are checked as physically valid first. Cached by the
    files' paths and contents: repeated checks of unchanged files cost a hash of each."""
    urdf, mjcf = os.fspath(urdf), os.fspath(mjcf)
    problem = _difference(urdf, _digest(urdf), mjcf, _digest(mjcf))
    if problem:
        raise BadInput(problem)


def _digest(path: str) -> str | None:
    try:
        with open(path, "rb") as f:
            return hashlib.sha256(f.read()).hexdigest()
    except OSError:
        return None  # the loaders below say what is wrong with it


@functools.lru_cache(maxsize=16)
def _difference(urdf: str, _urdf_sha, mjcf: str, _mjcf_sha) -> str | None:
    left, right = _urdf_robot(urdf), _mjcf_robot(mjcf)
    same_dir = os.path.dirname(urdf) == os.path.dirname(mjcf)
    a, b = (os.path.basename(urdf), os.path.basename(mjcf)) if same_dir else (urdf, mjcf)
    where = f"{os.path.dirname(urdf)}: " if same_dir else ""
    found = _first_difference(left, right, a, b)
    return f"{where}URDF and MJCF disagree: {found}" if found else None


def _first_difference(left: dict, right: dict, a: str, b: str) -> str | None:
    for x, y, xf, yf in ((left, right, a, b), (right, left, b, a)):
        for name in x["joints"]:
            if name not in y["joints"]:
                return f"joint {name} is in {xf} but not in {yf}"
    if list(left["joints"]) != list(right["joints"]):
        return (f"joint order {', '.join(left['joints'])} in {a}, "
                f"{', '.join(right['joints'])} in {b}")
    for name, u in left["joints"].items():
        m = right["joints"][name]
        # Both sides in the frame of the URDF's link that this joint moves, at q = 0: the frame
        # its numbers are written in (the same frame-free comparison, read-back values).
        rot, origin = u["frame"]
        u, m = _in_frame(u, rot, origin), _in_frame(m, rot, origin)
        if u["type"] != m["type"]:
            return f"{name} is a {u['type']} joint in {a}, a {m['type']} joint in {b}"
        if np.max(np.abs(u["range"] - m["range"])) > RANGE_ATOL:
            return f"{name} range {_vec(u['range'])} in {a}, {_vec(m['range'])} in {b}"
        frame = f" (in the frame of {u['link']} in {a}, at q = 0)"
        if np.max(np.abs(u["axis"] - m["axis"])) > AXIS_ATOL:
            return f"{name} axis {_vec(u['axis'])} in {a}, {_vec(m['axis'])} in {b}{frame}"
        if u["type"] == "hinge" and np.max(np.abs(u["through"] - m["through"])) > AXIS_ATOL:
            return (f"{name} axis passes through {_vec(u['through'])} m in {a}, "
                    f"{_vec(m['through'])} m in {b}{frame}")
        if u["link"] != m["link"]:
            absent = "" if u["link"] in right["links"] else f"; link {u['link']} is not in {b}"
            return f"{name} moves link {u['link']} in {a}, link {m['link']} in {b}{absent}"
        fixed = u["fixed"] + [f for f in m["fixed"] if f not in u["fixed"]]
        link = u["link"] + (f" (with {', '.join(fixed)} fixed to it)" if fixed else "")
        if abs(u["mass"] - m["mass"]) > MASS_RTOL * max(abs(u["mass"]), abs(m["mass"])):
            return f"{link} mass {number(u['mass'])} kg in {a}, {number(m['mass'])} kg in {b}"
        if u["mass"] == 0:
            continue
        if np.max(np.abs(u["com"] - m["com"])) > COM_ATOL:
            return f"{link} COM {_vec(u['com'])} m in {a}, {_vec(m['com'])} m in {b}{frame}"
        scale = max(np.max(np.abs(u["inertia"])), np.max(np.abs(m["inertia"])))
        if np.max(np.abs(u["inertia"] - m["inertia"])) > INERTIA_RTOL * scale:
            return (f"{link} inertia about its COM (Ixx Iyy Izz Ixy Ixz Iyz) "
                    f"{_tensor(u['inertia'])} kg m^2 in {a}, {_tensor(m['inertia'])} kg m^2 "
                    f"in {b}{frame}")
    return None


def _in_frame(joint: dict, rot: np.ndarray, origin: np.ndarray) -> dict:
    """A joint's world quantities at q = 0 in the frame (``rot``, ``origin``) given in world."""
    return {**joint, "axis": rot.T @ joint["axis"],
            "through": _closest_to_origin(rot.T @ (joint["through"] - origin),
                                          rot.T @ joint["axis"]),
            "com": rot.T @ (joint["com"] - origin),
            "inertia": rot.T @ joint["inertia"] @ rot}


def _vec(v) -> str:
    return "(" + " ".join(f"{0.0 if abs(x) < 1e-15 else x:.6g}" for x in v) + ")"


def _tensor(t: np.ndarray) -> str:
    return _vec([t[0, 0], t[1, 1], t[2, 2], t[0, 1], t[0, 2], t[1, 2]])


def _urdf_robot(path: str) -> dict:
    """The URDF's joints and the rigid body each moves, at q = 0 in its world frame, as
    Pinocchio reads them. The file is checked as the MJCF is first (its inertials in the
    project's words, its joints' types and ranges): Pinocchio takes a negative mass or a joint
    without limits without a word."""
    compile_spec(load_mujoco_spec(path), path)
    try:
        model = pin.buildModelFromUrdf(path)
    except Exception as exc:  # Pinocchio raises ValueError/RuntimeError with long text
        raise BadInput(f"robot file {path}: Pinocchio cannot read it "
                       f"({' '.join(str(exc).split())})") from exc
    data = model.createData()
    q = pin.neutral(model)
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    pin.computeJointJacobians(model, data, q)
    joints = {}
    for j in range(1, model.njoints):
        if model.joints[j].nv != 1:
            raise BadInput(f"robot file {path}: joint {model.names[j]} has "
                           f"{model.joints[j].nq} coordinates; only revolute and prismatic "
                           "joints with limits are supported")
        v = model.joints[j].idx_v
        column = pin.getJointJacobian(model, data, j, pin.ReferenceFrame.WORLD)[:, v]
        hinge = np.linalg.norm(column[3:]) > 0.5
        bodies = [f for f in model.frames if f.type == pin.FrameType.BODY and f.parentJoint == j]
        child = [f.name for f in bodies if model.frames[f.parentFrame].type == pin.FrameType.JOINT]
        inertia = data.oMi[j].act(model.inertias[j])
        q_index = model.joints[j].idx_q
        joints[model.names[j]] = {
            "type": "hinge" if hinge else "slide",
            "range": np.array([model.lowerPositionLimit[q_index],
                               model.upperPositionLimit[q_index]]),
            "axis": column[3:] if hinge else column[:3],
            "through": _closest_to_origin(data.oMi[j].translation, column[3:]),
            "frame": (np.array(data.oMi[j].rotation), np.array(data.oMi[j].translation)),
            "link": child[0] if child else model.names[j],
            "fixed": [f.name for f in bodies if f.name not in child],
            "mass": float(inertia.mass),
            "com": np.array(inertia.lever),
            "inertia": np.array(inertia.inertia),
        }
    names = {f.name for f in model.frames if f.type == pin.FrameType.BODY}
    return {"joints": joints, "links": names}


def _mjcf_robot(path: str) -> dict:
    """The MJCF's joints and the bodies each moves, at q = 0 in its world frame, compiled by
    MuJoCo (which checks the file first: :func:`~catalyst_cli.sim.robot.compile_spec`)."""
    model = compile_spec(load_mujoco_spec(path), path)
    data = mujoco.MjData(model)
    data.qpos[:] = 0.0
    mujoco.mj_kinematics(model, data)
    # Each moving body belongs to the last joint on its way to the world: its own, or that of
    # the link it is fixed to.
    owner = {}
    for b in range(1, model.nbody):
        a = b
        while a > 0 and model.body_jntnum[a] == 0:
            a = int(model.body_parentid[a])
        if a > 0:
            owner[b] = int(model.body_jntadr[a] + model.body_jntnum[a] - 1)
    joints = {}
    for j in range(model.njnt):
        hinge = int(model.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_HINGE)
        parts = [b for b, k in owner.items() if k == j]
        mass, com, inertia = _combined(
            [float(model.body_mass[b]) for b in parts], [data.xipos[b] for b in parts],
            [data.ximat[b].reshape(3, 3) @ np.diag(model.body_inertia[b])
             @ data.ximat[b].reshape(3, 3).T for b in parts])
        axis = np.array(data.xaxis[j])
        joints[model.joint(j).name] = {
            "type": "hinge" if hinge else "slide",
            "range": np.array(model.jnt_range[j]),
            "axis": axis,
            "through": _closest_to_origin(data.xanchor[j], axis),
            "link": model.body(int(model.jnt_bodyid[j])).name,
            "fixed": [model.body(b).name for b in parts if b != int(model.jnt_bodyid[j])],
            "mass": mass, "com": com, "inertia": inertia,
        }
    return {"joints": joints, "links": {model.body(b).name for b in range(1, model.nbody)}}


def _combined(masses, coms, tensors):
    """One rigid body from several: total mass, centre of mass, inertia tensor about it."""
    total = float(sum(masses))
    if total <= 0:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    com = sum(m * np.asarray(c) for m, c in zip(masses, coms)) / total
    out = np.zeros((3, 3))
    for m, c, t in zip(masses, coms, tensors):
        d = np.asarray(c) - com
        out += t + m * (d @ d * np.eye(3) - np.outer(d, d))  # parallel-axis theorem
    return total, com, out


def _closest_to_origin(point, axis) -> np.ndarray:
    """The point of the line through ``point`` along ``axis`` that is closest to the origin: one
    point per line, so two descriptions of one axis give the same."""
    axis = np.asarray(axis, dtype=float)
    norm = np.linalg.norm(axis)
    point = np.asarray(point, dtype=float)
    if norm == 0:
        return point
    axis = axis / norm
    return point - (point @ axis) * axis

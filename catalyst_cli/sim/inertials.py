"""The links' masses and inertia tensors as a robot file states them, checked before compiling.

MuJoCo's compiler refuses a bad inertial in its own words: a negative mass gets "mass and
inertia of moving bodies must be larger than mjMINVAL", a tensor that breaks the triangle
inequality gets the advice to "use 'balanceinertia'", which would change the robot's physics
(robots/README.md forbids it). So the parsed, not yet compiled, model is checked first, and the
problem is named in the robot's terms: the link, the value, the inequality that fails.
"""

from __future__ import annotations

import os

import mujoco
import numpy as np

from catalyst_cli.errors import BadInput

_AXES = ("Ixx", "Iyy", "Izz")


def number(x: float) -> str:
    """A value as the files write it: 6 significant digits, ``-2.0`` rather than ``-2``."""
    text = f"{float(x):.6g}"
    return text if any(c in text for c in ".en") else text + ".0"


def stated_tensor(body: mujoco.MjsBody) -> np.ndarray:
    """A parsed body's inertia tensor (kg m^2) about its COM, in its inertial frame, as written:
    ``fullinertia`` (MJCF, and what MuJoCo's URDF reader makes of ixx..izz) or ``diaginertia``."""
    full = np.asarray(body.fullinertia, dtype=float)
    if np.isfinite(full[0]):
        xx, yy, zz, xy, xz, yz = full
        return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
    return np.diag(np.asarray(body.inertia, dtype=float))


def inertial_problem(mass: float, tensor: np.ndarray, jointed: bool) -> str | None:
    """What is physically wrong with one link's mass (kg) and inertia tensor about its COM, in
    words naming the value; None if nothing. A link that carries a joint needs a positive mass;
    any link with mass needs a positive-definite tensor whose principal moments satisfy the
    triangle inequality (each at most the sum of the other two)."""
    if mass < 0 or (jointed and not mass > 0):
        return f"mass {number(mass)} kg must be positive"
    if mass == 0:
        return None
    tensor = (tensor + tensor.T) / 2
    diagonal = not np.any(tensor[~np.eye(3, dtype=bool)])
    moments = np.diag(tensor) if diagonal else np.linalg.eigvalsh(tensor)
    if not np.all(moments > 0):
        if diagonal:
            k = int(np.argmax(~(moments > 0)))
            return f"inertia {_AXES[k]} = {number(moments[k])} kg m^2 must be positive"
        return ("inertia tensor is not positive definite (principal moments "
                f"{', '.join(number(m) for m in moments)} kg m^2)")
    big = int(np.argmax(moments))
    a, b = (k for k in range(3) if k != big)
    if moments[a] + moments[b] < moments[big] * (1 - 1e-9):
        if diagonal:
            return (f"inertia breaks the triangle inequality: {_AXES[a]} + {_AXES[b]} = "
                    f"{number(moments[a])} + {number(moments[b])} kg m^2 is less than "
                    f"{_AXES[big]} = {number(moments[big])} kg m^2")
        lo = sorted(moments)
        return ("inertia breaks the triangle inequality: its principal moments "
                f"{number(lo[0])} + {number(lo[1])} kg m^2 sum to less than the third, "
                f"{number(lo[2])} kg m^2")
    return None


def check_inertials(spec: mujoco.MjSpec, path) -> None:
    """BadInput, one line naming the file, the link and the value, for the first link that moves
    (it or a link it hangs from has a joint) whose stated mass or inertia is invalid
    (:func:`inertial_problem`). Links that never move are left alone: they carry no dynamics."""
    from_geoms = spec.compiler.inertiafromgeom
    for body in list(spec.bodies)[1:]:
        a, moves = body, False
        while a is not None and a.name != "world" and not moves:
            moves, a = bool(a.joints), a.parent
        if not moves:
            continue
        if not body.explicitinertial:
            # The compiler may take it from the geoms (inertiafromgeom true, or auto with
            # geoms); robots/README.md asks for false, and then a moving link has none.
            if body.joints and (from_geoms == mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
                                or (from_geoms == mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_AUTO
                                    and not body.geoms)):
                raise BadInput(f"robot file {os.fspath(path)}: {body.name} has no inertial; a "
                               "link that a joint moves needs a positive mass and inertia")
            continue
        problem = inertial_problem(float(body.mass), stated_tensor(body), bool(body.joints))
        if problem:
            raise BadInput(f"robot file {os.fspath(path)}: {body.name}: {problem}")

"""Joint locking (``robot.locked_joints``): the pipeline runs on the free joints only.

``robot.locked_joints`` maps a joint of the robot files (1-based, as the robot's lists count)
to the angle it is held at. The robot section's per-joint lists list every joint of the files;
this module keeps only the free joints' entries, before interpolations resolve, so every stage,
and every section that refers to the robot's lists (``evaluate.kp: ${robot.eval_kp}``), sees a
robot of the free joints alone. Per-joint entries given in other sections count free joints.
``sim.robot.lock_joints`` makes the models match: each locked joint becomes part of its link.
"""

from __future__ import annotations

from omegaconf import DictConfig, ListConfig

from catalyst_cli.errors import BadInput

# The robot section's per-joint entries; a scalar stands for every joint and stays as it is.
PER_JOINT = ("q_min", "q_max", "qd_max", "qdd_max", "eval_kp", "eval_kd",
             "friction_phi1", "friction_phi2", "friction_phi3")


def keep_free_joints(cfg: DictConfig) -> None:
    """Reduce ``cfg.robot``'s per-joint lists to the free joints, in place (BadInput if
    ``robot.locked_joints`` names a joint the lists do not have or an angle outside its range)."""
    robot = cfg.get("robot")
    if not isinstance(robot, DictConfig):
        return
    # Keys added to the robot configs after the first ones were written: named here, before an
    # interpolation misses them.
    missing = [k for k in ("eval_kp", "eval_kd", "locked_joints") if k not in robot]
    if missing:
        raise BadInput(f"robot config {robot.get('name')!r} lacks {', '.join(missing)} (e.g. "
                       "eval_kp: 225.0, eval_kd: 30.0, locked_joints: null: the paper arm's "
                       "evaluation gains, no joint locked; robots/README.md)")
    locked = robot.get("locked_joints")
    if not locked:
        return
    q_min, q_max = list(robot.q_min), list(robot.q_max)
    n = len(q_min)
    held = {}
    for key, angle in locked.items():
        try:
            j = int(key)
            angle = float(angle)
        except (TypeError, ValueError):
            raise BadInput(f"robot.locked_joints: {key}: {angle} must map a joint number to an "
                           "angle in rad") from None
        if not 1 <= j <= n:
            raise BadInput(f"robot.locked_joints: joint {j} is not one of the robot's joints "
                           f"1..{n}")
        if not q_min[j - 1] <= angle <= q_max[j - 1]:
            raise BadInput(f"robot.locked_joints[{j}] = {angle:g} lies outside "
                           f"[robot.q_min, robot.q_max] = [{q_min[j - 1]:g}, {q_max[j - 1]:g}]")
        held[j] = angle
    if len(held) == n:
        raise BadInput(f"robot.locked_joints locks every joint ({sorted(held)}); leave one free")
    robot.locked_joints = {str(j): held[j] for j in sorted(held)}  # JSON-safe keys
    for key in PER_JOINT:
        value = robot.get(key)
        if isinstance(value, (list, ListConfig)):
            if len(value) != n:
                raise BadInput(f"robot.{key} has {len(value)} entries; robot.q_min has {n} "
                               "(with robot.locked_joints, list every joint of the files)")
            robot[key] = [v for j, v in enumerate(value, start=1) if j not in held]


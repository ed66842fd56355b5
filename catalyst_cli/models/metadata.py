"""The metadata every model.npz carries (docs/interface.md): kind, robot, joint names, units,
and what its prediction means."""

from __future__ import annotations

import numpy as np

# What a model's prediction means (its `output` string): a controller adds the CAD terms.
MODEL_OUTPUT = ("Eq. 6 compensated torque tau_applied - C^(q, qd) qd - g^(q) = M(q) qdd + N per "
                "joint; add the CAD Coriolis/centrifugal and gravity terms (catalyst_cli."
                "Feedforward) for the torque to apply")


def model_metadata(cfg) -> dict:
    """model.npz's robot, joint_names, units and output for the robot of ``cfg``."""
    from catalyst_cli.configured import cad_model  # not at import: Feedforward loads no Hydra
    from catalyst_cli.sim import column_units

    robot = cad_model(cfg)
    return {"robot": cfg.robot.name, "joint_names": robot.joint_names,
            "units": column_units(robot), "output": MODEL_OUTPUT}


def metadata_of(arrays: dict) -> dict:
    """The robot, joint_names and units a model.npz's arrays record (those present)."""
    out = {}
    if "robot" in arrays:
        out["robot"] = str(arrays["robot"])
    for name in ("joint_names", "units"):
        if name in arrays and np.ndim(arrays[name]) == 1:
            out[name] = [str(v) for v in arrays[name]]
    return out

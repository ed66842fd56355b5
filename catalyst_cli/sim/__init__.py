"""MuJoCo side: rigid-body models, the simulated plant and the controllers that drive it.

The only package that imports mujoco.
"""

from catalyst_cli.sim.control import (
    Divergence,
    SimulationDiverged,
    run_computed_torque,
    run_feedforward_tracking,
)
from catalyst_cli.sim.bias import RigidBodyBias, column_units
from catalyst_cli.sim.plant import Plant, PlantSpec
from catalyst_cli.sim.robot import RobotModel, dependent_joints, urdf_effort_limits

__all__ = [
    "Divergence",
    "Plant",
    "PlantSpec",
    "RigidBodyBias",
    "RobotModel",
    "SimulationDiverged",
    "column_units",
    "dependent_joints",
    "run_computed_torque",
    "run_feedforward_tracking",
    "urdf_effort_limits",
]

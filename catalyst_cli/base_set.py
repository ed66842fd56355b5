"""The LS base set of a configured robot: its inertial regressor, seeded random states in its
limits, and the base map of the regressor on them. Train's LS model and Stage 2's
fourier_optimal trajectory both start from it."""

from __future__ import annotations

import numpy as np

from catalyst_cli.config import resolve_path
from catalyst_cli.configured import cad_model, limits, locked_joints
from catalyst_cli.core import seeds


def regressor(cfg):
    """The robot's inertial regressor over its free joints (BadInput for a link without an
    inertial)."""
    from catalyst_cli.sim.regressor import InertialRegressor

    locked = dict(locked_joints(cfg))  # the free joints' regressor, the others held
    InertialRegressor.from_file(resolve_path(cfg.robot.urdf), locked=locked)  # names a missing inertial first
    return InertialRegressor.for_robot(cad_model(cfg), locked)



def base_states(cfg, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """n seeded random states uniform in the robot's position, rate and acceleration limits."""
    lim = limits(cfg)
    rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, seeds.BASE_STATES]))
    dof = lim["q_min"].size
    q = rng.uniform(lim["q_min"], lim["q_max"], (n, dof))
    qd = rng.uniform(-lim["qd_max"], lim["qd_max"], (n, dof))
    qdd = rng.uniform(-lim["qdd_max"], lim["qdd_max"], (n, dof))
    return q, qd, qdd


def full_regressor(reg):
    """(q, qd, qdd) -> [Y_inertial | armature | viscous | Coulomb] columns, (n, dof, p + 3 dof)."""
    from catalyst_cli.core.identification import joint_columns

    def full(q, qd, qdd):
        return np.concatenate([reg(q, qd, qdd), joint_columns(qd, qdd)], axis=2)

    return full


def base_set(cfg, reg, rank_tol: float, n_states: int):
    """The base map from the regressor on seeded random states (train and fourier_optimal)."""
    from catalyst_cli.core.identification import base_map

    W = full_regressor(reg)(*base_states(cfg, n_states))
    return base_map(W.reshape(-1, W.shape[-1]), rank_tol)

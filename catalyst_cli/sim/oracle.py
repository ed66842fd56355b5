"""The plant's own inverse dynamics: the motor torque that makes the plant follow a motion.

For the oracle feedforward (``train.model=oracle``): the best a feedforward can do on
this plant, so what an evaluation with it leaves is the feedback's share and the noise.
"""

from __future__ import annotations

import numpy as np

from catalyst_cli.sim.plant import Plant


def plant_inverse_dynamics(plant: Plant, q, qd, qdd) -> np.ndarray:
    """τ_motor(q, q̇, q̈) of ``plant``, arrays (n, dof) -> (n, dof).

    The plant's rigid body (its heavier links, shifted COMs, payload and armature), its viscous
    damping and Coulomb friction (MuJoCo's frictionloss, taken as f_c sign(q̇): the soft
    constraint it is in the simulation deviates from that only near q̇ = 0), and the effects of
    ``PlantSpec.effect_torque`` (plant=realistic). Those effects are e0(q, q̇) + μ s |τ_motor|
    with s = tanh(q̇ / v), so τ_motor − e0 − μ s |τ_motor| = a (the rest) is solved in closed
    form: τ_motor = (a + e0) / (1 − μ s sign(a + e0)), as |μ s| < 1.
    """
    q, qd, qdd = (np.asarray(a, dtype=float) for a in (q, qd, qdd))
    model = plant.model
    tau = (plant.rigid_body_model().inverse_dynamics(q, qd, qdd)
           + model.dof_damping * qd + model.dof_frictionloss * np.sign(qd))
    spec = plant.spec
    if not spec.has_effects:
        return tau
    # every state at once: the effects are elementwise in (q, q̇, τ_motor)
    e0 = spec.effect_torque(q, qd, np.zeros_like(tau))
    mu_s = spec.effect_torque(q, qd, np.ones_like(tau)) - e0  # the load term per N·m of |τ_motor|
    a = tau + e0
    tau = a / (1.0 - mu_s * np.sign(a))
    return tau


def compensated_inverse_dynamics(plant: Plant, nominal, q, qd, qdd) -> np.ndarray:
    """The plant's noise-free compensated torque τ*(q, q̇, q̈) − Ĉ(q, q̇)q̇ − ĝ(q), (n, dof).

    τ* is `plant_inverse_dynamics` (every deterministic effect of the plant, no measurement
    noise); Ĉq̇ + ĝ is ``nominal``'s (a RobotModel of the CAD URDF), the terms the loop adds
    itself. What a perfect feedforward predicts along a motion: the oracle's prediction, and,
    along a reference, the fixed range of the torque error (stages/evaluate.py).
    """
    return plant_inverse_dynamics(plant, q, qd, qdd) - nominal.bias(q, qd)

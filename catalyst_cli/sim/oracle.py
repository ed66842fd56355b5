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
    zero, one = np.zeros(plant.dof), np.ones(plant.dof)
    for i in range(len(q)):
        e0 = spec.effect_torque(q[i], qd[i], zero)
        mu_s = spec.effect_torque(q[i], qd[i], one) - e0  # the load term per N·m of |τ_motor|
        a = tau[i] + e0
        tau[i] = a / (1.0 - mu_s * np.sign(a))
    return tau

"""train.model=ls: least squares on base inertial parameters plus joint friction (issue 19).

The maths is in core.identification, the regressor in sim.regressor; this module reads the
dataset, draws the random states of the base set, and writes model.npz and the summary.
"""

from __future__ import annotations

import time

import numpy as np

from catalyst_cli.config import resolve_path
from catalyst_cli.stages.common import cad_model, limits, read_states, robot_section

BASE_STATES_TAG = 501  # seed space of the base-set states: SeedSequence([seed, BASE_STATES_TAG])
_LS_KEYS = ("model", "rank_tol", "n_base_states")


def train_config(keyed: dict, cfg) -> dict:
    """Train's keyed config: the PPLM's exactly as before issue 19, the LS model's own keys."""
    train = dict(keyed["train"])
    if train.get("model", "pplm") == "pplm":
        keyed["train"] = {k: v for k, v in train.items() if k not in _LS_KEYS}
        return keyed
    keyed["train"] = {k: train[k] for k in _LS_KEYS}
    return {**keyed, "robot": robot_section(cfg)}


def _regressor(cfg):
    from catalyst_cli.sim.regressor import InertialRegressor

    InertialRegressor.from_file(resolve_path(cfg.robot.urdf))  # names a missing inertial first
    return InertialRegressor.for_robot(cad_model(cfg))


def check_ls(cfg) -> None:
    """BadInput before anything is built: a robot the LS model cannot identify."""
    _regressor(cfg)


def base_states(cfg, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """n seeded random states uniform in the robot's position, rate and acceleration limits."""
    lim = limits(cfg)
    rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, BASE_STATES_TAG]))
    dof = lim["q_min"].size
    q = rng.uniform(lim["q_min"], lim["q_max"], (n, dof))
    qd = rng.uniform(-lim["qd_max"], lim["qd_max"], (n, dof))
    qdd = rng.uniform(-lim["qdd_max"], lim["qdd_max"], (n, dof))
    return q, qd, qdd


def build_ls(ctx) -> dict:
    from catalyst_cli.core.identification import (base_map, identify, joint_column_names,
                                                  joint_columns)
    from catalyst_cli.core.metrics import nrmse
    from catalyst_cli.sim.regressor import ParametricModel

    cfg, p = ctx.cfg, ctx.cfg.train
    reg = _regressor(cfg)
    dof = reg.dof
    names = reg.names + joint_column_names(reg.joint_names)

    def full(q, qd, qdd):
        return np.concatenate([reg(q, qd, qdd), joint_columns(qd, qdd)], axis=2)

    W_rand = full(*base_states(cfg, int(p.n_base_states))).reshape(-1, len(names))
    bm = base_map(W_rand, float(p.rank_tol))
    dataset = ctx.inputs["collect"].path / "dataset.parquet"
    _, s = read_states(dataset, dof, ("q", "qd", "qdd", "tau", "tau_applied"))
    start = time.perf_counter()
    with ctx.reporter.task(f"train: regressor on {len(s['q'])} rows", None):
        W = full(s["q"], s["qd"], s["qdd"])[:, :, bm.independent]
    regressor_s = time.perf_counter() - start
    base_names = [_base_name(names, i, bm) for i in range(bm.rank)]
    # The full torque is identified (the rigid body is linear in θ); predict subtracts the CAD
    # bias to return Eq. 6's compensated torque, the PPLM's output.
    fit = identify(W.reshape(-1, bm.rank), s["tau_applied"], float(p.rank_tol), base_names)
    theta_cad = np.concatenate([reg.theta, np.zeros(3 * dof)])
    terms = {}
    for kind, offset in (("armature", 0), ("viscous", dof), ("coulomb", 2 * dof)):
        col = reg.theta.size + offset + np.arange(dof)
        terms[kind] = np.array([fit.beta[list(bm.independent).index(c)]
                                if c in bm.independent else np.nan for c in col])
    for kind in ("viscous", "coulomb"):
        for j in np.flatnonzero(terms[kind] < 0):
            ctx.reporter.warn(f"train: identified {kind} friction of {reg.joint_names[j]} is "
                              f"negative ({terms[kind][j]:.3g}); not a physical value")
    arrays = dict(beta=fit.beta, independent=bm.independent, dependent=bm.dependent, K=bm.K,
                  rank_tol=bm.rank_tol, theta_cad=theta_cad, beta_cad=bm.base(theta_cad),
                  rel_std=fit.rel_std, condition=fit.condition, sigma=fit.sigma,
                  names=np.array(names), base_names=np.array(base_names),
                  robot_urdf=np.array(reg.urdf), gravity=reg.gravity, **terms)
    model = ParametricModel(arrays, reg, reg.bias)
    model.save(ctx.out / "model.npz")
    per_joint = nrmse(s["tau"], W @ fit.beta - reg.bias(s["q"], s["qd"]))
    return {
        "model": "ls",
        "n_components": None,
        "n_parameters": len(names),
        "n_base": bm.rank,
        "rank_tol": bm.rank_tol,
        "condition": fit.condition,
        "residual_std": fit.sigma,
        "rel_std_pct": {n: float(v) for n, v in zip(base_names, fit.rel_std)},
        "beta": {n: float(v) for n, v in zip(base_names, fit.beta)},
        **{kind: [None if np.isnan(v) else float(v) for v in terms[kind]] for kind in terms},
        "regressor_s": round(regressor_s, 3),
        "train_nrmse": float(np.mean(per_joint)),
        "train_nrmse_per_joint": [float(v) for v in per_joint],
        "n_rows": int(len(s["q"])),
    }


def _base_name(names, i, bm) -> str:
    """A base parameter's name: its independent column plus the dependent ones folded into it."""
    folded = [names[bm.dependent[k]] for k in np.flatnonzero(np.abs(bm.K[i]) > 1e-9)]
    return names[bm.independent[i]] + "".join(f" +{n}" for n in folded[:3]) + \
        (f" +{len(folded) - 3} more" if len(folded) > 3 else "")


def load_feedforward(path):
    """The trained model in a train artifact: the LS-parametric model or the PPLM."""
    import zipfile

    with zipfile.ZipFile(path) as z:
        parametric = "robot_urdf.npy" in z.namelist()
    if parametric:
        from catalyst_cli.sim.regressor import ParametricModel

        return ParametricModel.load(path)
    from catalyst_cli.core.mixture.gmr import PPLM

    return PPLM.load(path)

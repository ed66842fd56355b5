"""train.model=ls: least squares on base inertial parameters plus joint friction (issue 19).

The maths is in core.identification, the regressor in sim.regressor; this module reads the
dataset, draws the random states of the base set, and writes model.npz and the summary.
"""

from __future__ import annotations

import time

import numpy as np

from catalyst_cli.config import resolve_path
from catalyst_cli.stages.common import (cad_model, centred_limits, core_errors, limits,
                                        locked_joints, read_states, rest_pose, robot_section)
from catalyst_cli.store import catalog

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

    locked = dict(locked_joints(cfg))  # the free joints' regressor, the others held (issue 22)
    InertialRegressor.from_file(resolve_path(cfg.robot.urdf), locked=locked)  # names a missing inertial first
    return InertialRegressor.for_robot(cad_model(cfg), locked)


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


def build_fourier_optimal(ctx):
    """Stage 2 of trajectory=fourier_optimal: (t, q, qd, qdd) and the summary."""
    from catalyst_cli.core.excitation import OpcetParams
    from catalyst_cli.core.excitation.information import optimize_information

    cfg, t = ctx.cfg, ctx.cfg.trajectory
    reg = _regressor(cfg)
    with core_errors("trajectory"):
        bm = base_set(cfg, reg, float(t.rank_tol), int(t.n_base_states))
    full = full_regressor(reg)

    rest = rest_pose(cfg)  # core plans around q = 0; the regressor needs the arm's own angles

    def base_regressor(q, qd, qdd):
        return full(q + rest, qd, qdd)[:, :, bm.independent]

    # The OPCET's settings object carries the basis, limit and optimiser keys; its loss weights
    # are unused (the information objective replaces Eq. 8).
    # (OpcetParams has no defaults: the OPCET-only ones are set to values it does not use here.
    # hessian_init stays SLSQP's own 1: the OPCETs' 0.01 was measured on Eq. 8, not on log det.)
    settings = OpcetParams(
        t_fin=t.t_fin, dt=t.dt, n_sinu=0, harmonic_first=1, harmonic_step=1, harmonics_extra=[],
        harmonics=list(t.harmonics), n_grid=t.n_grid, n_con=0, add_band=t.add_band,
        max_rows=t.max_rows, guard=t.guard, max_exchange=t.max_exchange,
        limit_margin=t.limit_margin, q_hard=True, n_starts=t.n_starts, n_starts_free=t.n_starts,
        max_iter=t.max_iter, ftol=t.ftol, hessian_init=1.0, start="sines", start_fill=t.start_fill,
        tour_transit=0.5, min_reach_fraction=t.min_reach_fraction, lambda_mu=0.0,
        lambda_l2=0.0, lambda_nll=0.0, lambda_iso=0.0, lambda_decol=0.0, w_r=0.0, w_s=0.0,
        eps=1e-6, eps_iso=1e-6, seed_offset=t.tag, start_jitter=0.0, jitter_draw=0)
    start = time.perf_counter()
    with ctx.reporter.task(f"stage2 {t.name}: log det over {bm.rank} base parameters", None):
        with core_errors("trajectory"):
            res = optimize_information(settings, list(centred_limits(cfg).values()),
                                       base_regressor, cfg.seed)
    summary = {"objective": "logdet", "n_base": bm.rank, "logdet": res.logdet,
               "logdet_start": res.logdet_start, "condition": res.condition,
               "condition_start": res.condition_start, "repair_scale": res.repair_scale,
               "n_iter": res.n_iter, "wall_s": round(time.perf_counter() - start, 3)}
    return (res.t, res.q + rest, res.qd, res.qdd), summary


def build_ls(ctx) -> dict:
    """Train with train.model=ls: writes model.npz, returns the summary (identification quality:
    scaled condition number, relative standard deviations, friction terms)."""
    from catalyst_cli.core.identification import identify, joint_column_names
    from catalyst_cli.core.metrics import nrmse
    from catalyst_cli.parametric import ParametricModel

    cfg, p = ctx.cfg, ctx.cfg.train
    t0 = time.perf_counter()
    reg = _regressor(cfg)
    dof = reg.dof
    names = reg.names + joint_column_names(reg.joint_names)
    full = full_regressor(reg)
    with core_errors("train"):
        bm = base_set(cfg, reg, float(p.rank_tol), int(p.n_base_states))
    dataset = catalog.path(ctx.inputs["collect"].path, "collect.dataset")
    _, s = read_states(dataset, dof, ("q", "qd", "qdd", "tau", "tau_applied"))
    start = time.perf_counter()
    with ctx.reporter.task(f"train: regressor on {len(s['q'])} rows", None):
        W = full(s["q"], s["qd"], s["qdd"])[:, :, bm.independent]
    regressor_s = time.perf_counter() - start
    base_names = [_base_name(names, i, bm) for i in range(bm.rank)]
    # The full torque is identified (the rigid body is linear in θ); predict subtracts the CAD
    # bias to return Eq. 6's compensated torque, the PPLM's output.
    with core_errors("train"):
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
                  robot_urdf=np.array(reg.urdf), gravity=reg.gravity, **terms,
                  # (joint, angle) rows of robot.locked_joints: load rebuilds the same regressor
                  **({"locked_joints": np.array(sorted(reg.locked.items()), dtype=float)}
                     if reg.locked else {}),
                  # The metadata INTERFACE.md lists for every model.npz.
                  robot=np.array(str(cfg.robot.name)), joint_names=np.array(reg.joint_names),
                  units=np.array("q rad, qd rad/s, qdd rad/s^2, tau N m"),
                  output=np.array("tau_applied - C_cad(q, qd) qd - g_cad(q): the compensated "
                                  "torque of Eq. 6"))
    model = ParametricModel(arrays, reg, reg.bias)
    catalog.save(ctx.out, "train.model", {k: np.asarray(v) for k, v in model.arrays.items()})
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
        "fit_s": round(time.perf_counter() - t0, 3),  # base set, regressor, solve and save
        "train_nrmse": float(np.mean(per_joint)),
        "train_nrmse_per_joint": [float(v) for v in per_joint],
        "n_rows": int(len(s["q"])),
    }


def _base_name(names, i, bm) -> str:
    """A base parameter's name: its independent column plus the dependent ones folded into it."""
    folded = [names[bm.dependent[k]] for k in np.flatnonzero(np.abs(bm.K[i]) > 1e-9)]
    return names[bm.independent[i]] + "".join(f" +{n}" for n in folded[:3]) + \
        (f" +{len(folded) - 3} more" if len(folded) > 3 else "")


def load_feedforward(path, cfg):
    """The model in a train artifact: the LS-parametric model, the PPLM, or a fixed model
    (train.model=cad|oracle, bound to ``cfg``'s robot files)."""
    import zipfile

    from catalyst_cli.stages.fixed_models import is_fixed, load_fixed

    with zipfile.ZipFile(path) as z:
        names = z.namelist()
    if is_fixed(names):
        return load_fixed(path, cfg)
    if "robot_urdf.npy" in names:
        from catalyst_cli.parametric import ParametricModel

        return ParametricModel.load(path)
    from catalyst_cli.core.mixture.gmr import PPLM

    return PPLM.load(path)

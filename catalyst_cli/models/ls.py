"""train.model=ls: least squares on the base inertial parameters plus joint armature, viscous
and Coulomb friction. The maths is in core.identification, the regressor in sim.regressor; this
module fits it on a collected dataset and binds the model to its robot (`ParametricModel`,
``from catalyst_cli import ParametricModel``)."""

from __future__ import annotations

import os
import time

import numpy as np

from catalyst_cli.core.identification import ParametricModel as _Parametric
from catalyst_cli.errors import BadInput
from catalyst_cli.sim.regressor import InertialRegressor

# The pipeline's modules (config, store, the base set) load inside the functions that train, so
# that `from catalyst_cli import ParametricModel` loads neither Hydra nor pandas.

KEYS = ("model", "rank_tol", "n_base_states")  # train's keys the LS model reads


def train_config(keyed: dict, cfg) -> dict:
    """Train's keyed config for the LS model: its own keys and the robot."""
    from catalyst_cli.configured import robot_section

    return {**keyed, "train": {k: cfg.train[k] for k in KEYS}, "robot": robot_section(cfg)}


def inputs(job) -> dict:
    """The collected dataset."""
    return {"collect": job.upstream("collect")}


def check(cfg) -> None:
    """BadInput before anything is built: a robot the LS model cannot identify."""
    from catalyst_cli.base_set import regressor

    regressor(cfg)


def load(path, cfg):
    """The LS model of a model.npz, with the regressor and CAD terms of the URDF it names."""
    return ParametricModel.load(path)


def fit(ctx) -> dict:
    """Fit the LS model: writes model.npz, returns the summary (identification quality:
    scaled condition number, relative standard deviations, friction terms)."""
    from catalyst_cli.store import catalog

    model, summary, _, _ = identify_dataset(ctx)
    catalog.save(ctx.out, "train.model", {k: np.asarray(v) for k, v in model.arrays.items()})
    return summary


def identify_dataset(ctx):
    """The LS model fitted on ``ctx``'s collected dataset: (model, summary, states, tau_ls) with
    the dataset's states (q, qd, qdd, tau, tau_applied) and the model's compensated torque on
    them."""
    from catalyst_cli.base_set import base_set, full_regressor, regressor
    from catalyst_cli.configured import core_errors, read_states
    from catalyst_cli.core.identification import feasibility, identify, joint_column_names
    from catalyst_cli.core.metrics import nrmse
    from catalyst_cli.store import catalog

    cfg, p = ctx.cfg, ctx.cfg.train
    t0 = time.perf_counter()
    reg = regressor(cfg)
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
    arrays = dict(kind=np.array("ls"), beta=fit.beta, rel_std=fit.rel_std,
                  condition=fit.condition, sigma=fit.sigma,
                  **model_arrays(cfg, reg, bm, theta_cad, names, base_names, terms))
    model = ParametricModel(arrays, reg, reg.bias)
    tau_ls = W @ fit.beta - reg.bias(s["q"], s["qd"])
    per_joint = nrmse(s["tau"], tau_ls)
    check_ = feasibility(bm, fit.beta, theta_cad, reg.theta.size // 10, dof)
    return model, {
        "model": "ls",
        **feasibility_summary(check_),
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
    }, s, tau_ls


def model_arrays(cfg, reg, bm, theta_cad, names, base_names, terms) -> dict:
    """The model.npz members every parametric kind shares: the base set, the CAD parameters, the
    names, the robot it was identified on and the metadata every model.npz carries."""
    return dict(independent=bm.independent, dependent=bm.dependent, K=bm.K,
                rank_tol=bm.rank_tol, theta_cad=theta_cad, beta_cad=bm.base(theta_cad),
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


def feasibility_summary(check) -> dict:
    """The train summary's account of the plain LS estimate's physical consistency: whether any
    standard vector with its base parameters has every pseudo-inertia PSD and friction ≥ 0 (an
    SDP feasibility problem), and the links (and joint terms) that break it in the CAD-closest
    such vector."""
    return {"ls_feasible": bool(check.feasible), "ls_feasibility_status": check.status,
            "ls_infeasible_links_closest": int(check.n_links_infeasible_closest),
            "ls_negative_joint_terms_closest": int(check.n_negative_joint_terms_closest)}


def _base_name(names, i, bm) -> str:
    """A base parameter's name: its independent column plus the dependent ones folded into it."""
    folded = [names[bm.dependent[k]] for k in np.flatnonzero(np.abs(bm.K[i]) > 1e-9)]
    return names[bm.independent[i]] + "".join(f" +{n}" for n in folded[:3]) + \
        (f" +{len(folded) - 3} more" if len(folded) > 3 else "")




class ParametricModel(_Parametric):
    """The LS-parametric model bound to its robot; build it with `load`.

    Parameters
    ----------
    arrays, regressor, bias
        As core.identification.ParametricModel; `load` takes the regressor and the CAD bias
        terms from the URDF the file names.
    """

    @property
    def metadata_(self) -> dict:
        """The robot and joint names its model.npz records (as `PPLM.metadata_`)."""
        from catalyst_cli.models.metadata import metadata_of

        return metadata_of(self.arrays)

    @classmethod
    def load(cls, path) -> ParametricModel:
        """Read a model.npz written by ``train.model=ls``.

        Parameters
        ----------
        path : str or path-like

        Returns
        -------
        model : ParametricModel
            With the robot's regressor and CAD bias terms from the URDF the file names.

        Raises
        ------
        BadInput
            If the file is not an LS-parametric model (no robot_urdf).
        """
        return cls.from_arrays(cls.read_arrays(path), os.fspath(path))

    @classmethod
    def from_arrays(cls, arrays: dict, source: str) -> ParametricModel:
        """The model of an LS model.npz's arrays (train.model=ls_pplm stores them with the
        prefix ``ls_``).

        Parameters
        ----------
        arrays : dict of str to array
            As `load` reads them.
        source : str
            How messages name the file.

        Returns
        -------
        model : ParametricModel

        Raises
        ------
        BadInput
            If the arrays hold no robot_urdf.
        """
        if "robot_urdf" not in arrays:
            raise BadInput(f"{source}: not an LS-parametric model (no robot_urdf)")
        locked = {int(j): a for j, a in arrays.get("locked_joints", [])}  # files of arms with no locked joint have none
        reg = InertialRegressor(str(arrays["robot_urdf"]), arrays["gravity"], source, locked)
        return cls(arrays, reg, reg.bias)

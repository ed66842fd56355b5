"""train.model=ls_consistent: least squares on the full standard parameters (10 per link, plus
joint armature, viscous and Coulomb friction ≥ 0) through the base map, with every link's
pseudo-inertia positive semidefinite and a small log-det pull toward the CAD parameters
(core.identification.fit_consistent). Its weight is chosen on a held-out block of the training
data. The model predicts like the LS model (`ParametricModel`, its β = P θ̂)."""

from __future__ import annotations

import time

import numpy as np

from catalyst_cli.models import ls

# cvxpy and Clarabel load inside fit, so that loading a model file never imports them.
KEYS = ls.KEYS + ("consistent_weights", "consistent_holdout")
SLACK = 0.01  # the largest weight whose validation RMSE is within 1 % of the best is chosen


def train_config(keyed: dict, cfg) -> dict:
    """Train's keyed config: the LS keys, the candidate weights and the held-out fraction."""
    from catalyst_cli.configured import plain, robot_section

    return {**keyed, "train": {k: plain(cfg.train[k]) for k in KEYS}, "robot": robot_section(cfg)}


inputs = ls.inputs
check = ls.check
load = ls.load


def fit(ctx) -> dict:
    """Fit the consistent LS model: writes model.npz, returns the summary (the LS fit's figures,
    the weight chosen and every candidate's validation RMSE, the pseudo-inertias' smallest
    eigenvalues, and the plain LS estimate's feasibility)."""
    from catalyst_cli.base_set import base_set, full_regressor, regressor
    from catalyst_cli.configured import core_errors, read_states
    from catalyst_cli.core.identification import (feasibility, fit_consistent, identify,
                                                  joint_column_names, min_eigenvalues)
    from catalyst_cli.core.metrics import nrmse
    from catalyst_cli.store import catalog

    cfg, p = ctx.cfg, ctx.cfg.train
    t0 = time.perf_counter()
    reg = regressor(cfg)
    dof, n_links = reg.dof, reg.theta.size // 10
    names = reg.names + joint_column_names(reg.joint_names)
    with core_errors("train"):
        bm = base_set(cfg, reg, float(p.rank_tol), int(p.n_base_states))
    dataset = catalog.path(ctx.inputs["collect"].path, "collect.dataset")
    _, s = read_states(dataset, dof, ("q", "qd", "qdd", "tau", "tau_applied"))
    W = full_regressor(reg)(s["q"], s["qd"], s["qdd"])[:, :, bm.independent]
    y = s["tau_applied"]
    base_names = [ls._base_name(names, i, bm) for i in range(bm.rank)]
    theta_cad = np.concatenate([reg.theta, np.zeros(3 * dof)])
    with core_errors("train"):
        plain = identify(W.reshape(-1, bm.rank), y, float(p.rank_tol), base_names)
        keep, block = holdout(len(y), float(p.consistent_holdout))
        weights = [float(w) for w in p.consistent_weights]
        val = []
        with ctx.reporter.task(f"train: consistent LS, {len(weights)} weights on validation",
                               None):
            for w in weights:
                f = fit_consistent(W[keep].reshape(-1, bm.rank), y[keep], bm, theta_cad,
                                   n_links, dof, w)
                val.append(float(np.sqrt(np.mean((W[block] @ f.beta - y[block]) ** 2))))
        chosen = choose(weights, val)
        fit_ = fit_consistent(W.reshape(-1, bm.rank), y, bm, theta_cad, n_links, dof, chosen)
    check_plain = feasibility(bm, plain.beta, theta_cad, n_links, dof)
    eig = min_eigenvalues(fit_.theta, n_links)
    terms = {kind: fit_.theta[n_links * 10 + k * dof: n_links * 10 + (k + 1) * dof]
             for k, kind in enumerate(("armature", "viscous", "coulomb"))}
    arrays = dict(kind=np.array("ls_consistent"), beta=fit_.beta, theta=fit_.theta,
                  beta_ls=plain.beta, rel_std=plain.rel_std, condition=plain.condition,
                  sigma=plain.sigma, weight=chosen, weights=np.array(weights),
                  validation_rmse=np.array(val), min_eigenvalue=eig,
                  **ls.model_arrays(cfg, reg, bm, theta_cad, names, base_names, terms))
    catalog.save(ctx.out, "train.model", {k: np.asarray(v) for k, v in arrays.items()})
    bias = reg.bias(s["q"], s["qd"])
    per_joint = nrmse(s["tau"], W @ fit_.beta - bias)
    return {
        "model": "ls_consistent",
        "n_components": None,
        "n_parameters": len(names),
        "n_base": bm.rank,
        "rank_tol": bm.rank_tol,
        "condition": plain.condition,
        "weight": chosen,
        "weights": weights,
        "validation_rmse_nm": val,
        "holdout_rows": int(block.stop - block.start),
        "solver_status": fit_.status,
        "divergence": fit_.divergence,
        "min_pseudo_inertia_eigenvalue": [float(v) for v in eig],
        "beta": {n: float(v) for n, v in zip(base_names, fit_.beta)},
        **{kind: [float(v) for v in terms[kind]] for kind in terms},
        **ls.feasibility_summary(check_plain),
        "rmse_nm": float(np.sqrt(np.mean((W @ fit_.beta - y) ** 2))),
        "ls_rmse_nm": float(np.sqrt(np.mean((W @ plain.beta - y) ** 2))),
        "fit_s": round(time.perf_counter() - t0, 3),
        "train_nrmse": float(np.mean(per_joint)),
        "train_nrmse_per_joint": [float(v) for v in per_joint],
        "n_rows": int(len(y)),
    }


def holdout(n_rows: int, fraction: float) -> tuple[np.ndarray, slice]:
    """The rows kept for fitting and the held-out validation block: the middle ``fraction`` of
    the training trajectory (a contiguous block, so neighbouring samples do not leak)."""
    n_block = max(1, int(round(fraction * n_rows)))
    start = (n_rows - n_block) // 2
    block = slice(start, start + n_block)
    keep = np.ones(n_rows, dtype=bool)
    keep[block] = False
    return keep, block


def choose(weights: list[float], rmse: list[float]) -> float:
    """The largest weight whose validation RMSE is within SLACK of the best: the strongest pull
    to CAD that the validation data cannot tell from the best fit."""
    best = min(rmse)
    return max(w for w, e in zip(weights, rmse) if e <= (1 + SLACK) * best)

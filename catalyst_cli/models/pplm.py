"""train.model=pplm: the paper's GMM/GMR model [q, q̇, q̈] -> τ (Sec. II-B, IV-B.2): EM on the
collected dataset with C from Stage 1, its restarts, starts and held-out selection. With
train.target=residual its GMR learns what the CAD model's M̂(q)q̈ leaves (models/residual.py)."""

from __future__ import annotations

import time

import numpy as np

from catalyst_cli.core import seeds
from catalyst_cli.configured import core_errors, read_states
from catalyst_cli.errors import BadInput
from catalyst_cli.models.metadata import model_metadata
from catalyst_cli.pipeline.base import ALWAYS, Unused, drop_unused
from catalyst_cli.store import catalog
from catalyst_cli.store.files import CorruptArtifact

# What the PPLM's GMR learns (train.target): Eq. 6's compensated torque (the paper's), or the
# residual r = τ − M̂(q)q̈ the CAD model leaves (models/residual.py); both predict the former.
TARGETS = ("paper", "residual")


def fit(ctx) -> dict:
    """Fit the PPLM on ``ctx``'s collected dataset; writes model.npz, returns the summary."""
    from catalyst_cli.configured import cad_model

    p = ctx.cfg.train
    t, X, tau = training_data(ctx)
    prior = None
    if p.target == "residual":  # the loop's own nominal model, for imported data too
        from catalyst_cli.models.residual import CAD_OUTPUT, CadInertia

        prior = CadInertia(cad_model(ctx.cfg)).predict(X)
    model, summary = fit_mixture(ctx, t, X, tau, prior)
    meta = {**model_metadata(ctx.cfg), "kind": "pplm", "target": p.target}
    if prior is not None:
        meta["output"] = CAD_OUTPUT
    catalog.save(ctx.out, "train.model", model.to_arrays(meta))
    return summary


def training_data(ctx):
    """(t, X = [q, q̇, q̈], τ) of ``ctx``'s collected dataset."""
    dof = len(ctx.cfg.robot.q_min)
    dataset = catalog.path(ctx.inputs["collect"].path, "collect.dataset")
    t, s = read_states(dataset, dof, ("q", "qd", "qdd", "tau"))
    return t, np.hstack([s["q"], s["qd"], s["qdd"]]), s["tau"]


def fit_mixture(ctx, t, X, tau, prior=None):
    """The GMR of train's config fitted to τ (prior None) or to τ − prior: (model, summary).
    The summary's train_nrmse is the whole model's (prior + GMR) against τ."""
    from catalyst_cli.core.metrics import nrmse

    p = ctx.cfg.train
    y = tau if prior is None else tau - prior
    C = p.n_components if p.n_components is not None else stage1_c_star(ctx.inputs["stage1"])
    if len(X) < C:
        dataset = catalog.path(ctx.inputs["collect"].path, "collect.dataset")
        raise CorruptArtifact(f"{dataset}: {len(X)} rows cannot carry {C} components")
    state = fit_state(ctx.cfg.seed, p.fit)
    start, cpu = time.perf_counter(), time.process_time()
    with ctx.reporter.task(f"train: EM with C = {C} on {len(X)} rows", None), \
            core_errors("train"):
        if p.select == "validation":
            n_block = holdout_rows(p.holdout_s, float(t[1] - t[0]), len(X))
            model, chosen = select_on_holdout(p, C, state, X, y, n_block, prior)
        else:
            em_start = stage1_start_of(p, ctx.inputs, X, y, C) \
                if p.init == "stage1" else {}
            model = pplm_from_config(p, C, random_state=state, n_rows=len(X),
                                     dim=X.shape[1] + y.shape[1])
            model.fit(X, y, **em_start)
            chosen = {}
    fit_s = time.perf_counter() - start
    fit_cpu_s = time.process_time() - cpu
    pred = model.predict(X)
    per_joint = nrmse(tau, pred if prior is None else prior + pred)
    for k in getattr(model, "floored_components_", []) or []:
        ctx.reporter.warn(f"train: covariance of component {k} was floored (near-singular)")
    if not model.converged_:  # a result, not a failure: said here, counted in the tables
        cfg = ctx.cfg
        data = (f"dataset={cfg.dataset}" if cfg.get("dataset") is not None else
                f"trajectory={cfg.trajectory.name}")
        ctx.reporter.warn(f"train {data} seed {cfg.seed}: EM stopped at train.max_iter = "
                          f"{p.max_iter} iterations before its log-likelihood gain fell below "
                          f"train.tol = {p.tol:g}; the model is evaluated as it stands")
    return model, {
        # EM that stops at max_iter still gives a model; it is evaluated like any other
        "status": "ok" if model.converged_ else "not_converged",
        "n_components": int(C),
        "n_components_from": "config" if p.n_components is not None else "stage1",
        "loglik": float(model.loglik_),
        "n_iter": int(model.n_iter_),
        "coarse_stride": int(model.coarse_stride),
        "n_iter_start": int(model.n_iter_start_),
        "converged": bool(model.converged_),
        "fit_s": round(fit_s, 3),
        "fit_cpu_s": round(fit_cpu_s, 3),
        "fit": int(p.fit),
        "random_state": int(state),
        "select": p.select,
        **chosen,
        "train_nrmse": float(np.mean(per_joint)),
        "train_nrmse_per_joint": [float(v) for v in per_joint],
        "n_rows": int(len(X)),
    }


# Train keys the PPLM does not read, or whose option is off (pipeline.base.Unused): n_fits is
# how many fits the table asks for (fit i is its own artifact), the LS model's keys, the
# held-out block of select=validation, the options of the stage1 start, and the coarse start's
# keys where it changes nothing (coarse_stride 1, or init=stage1); the paper's target, so that
# its key reads as before train.target existed.
UNUSED = (Unused("n_fits", ALWAYS, ("n_fits",)),
          Unused("target", "paper", ("target",)),
          Unused("model", ALWAYS, ("model", "rank_tol", "n_base_states", "consistent_weights",
                                    "consistent_holdout")),
          Unused("select", "loglik", ("holdout_s",)),
          Unused("init", "kmeans", ("init", "init_min_count")),
          Unused("init", "stage1", ("coarse_stride", "coarse_rows_per_parameter")),
          Unused("coarse_stride", 1, ("coarse_stride", "coarse_rows_per_parameter")))


def train_config(keyed: dict, cfg) -> dict:
    """Train's keyed config for the PPLM; the residual target's prior is the robot's URDF, so
    its key holds the robot (with the files' hashes) as the LS model's does."""
    out = {**keyed, "train": drop_unused(dict(keyed["train"]), UNUSED)}
    if cfg.train.target == "residual":
        from catalyst_cli.configured import robot_section

        out["robot"] = robot_section(cfg)
    return out


def inputs(job) -> dict:
    """The collected dataset, and Stage 1 when C* or the start of init=stage1 comes from it."""
    deps = {"collect": job.upstream("collect")}
    p = job.cfg.train
    if p.n_components is None or p.init == "stage1":
        deps["stage1"] = job.upstream("stage1")
    return deps


def check(cfg) -> None:
    """BadInput before anything is built: a held-out block the data cannot spare."""
    p = cfg.train
    if p.select == "validation":
        traj = cfg.trajectory
        holdout_rows(p.holdout_s, traj.dt, int(round(traj.t_fin / traj.dt)) + 1)


def load(path, cfg):
    """The PPLM of a model.npz, its prediction the compensated torque: the GMR itself for the
    paper's target, M̂(q)q̈ of ``cfg``'s URDF plus the GMR for the residual target."""
    from catalyst_cli.core.mixture.gmr import PPLM
    from catalyst_cli.models import residual

    arrays = residual.read_arrays(path)
    target = str(arrays["target"]) if "target" in arrays else "paper"
    if target == "paper":
        return PPLM.load(path)
    if target != "residual":
        raise ValueError(f"model file {path}: target {target!r} is none of {', '.join(TARGETS)}")
    from catalyst_cli.configured import cad_model

    source = f"model file {path}"
    gmr = residual.gmr_of(arrays, source)
    return residual.PriorPlusGMR(residual.CadInertia(cad_model(cfg)), gmr, "pplm", target,
                                 gmr.metadata_)


def pplm_from_config(p, n_components: int, *, random_state: int, n_rows: int, dim: int,
                     n_init: int | None = None):
    """An unfitted PPLM as the train config ``p`` describes it for n_rows training rows of
    [x, y] with dim columns (n_init overridable)."""
    from catalyst_cli.core.mixture.gmr import PPLM

    with core_errors("train"):
        return PPLM(n_components=int(n_components), reg_covar=p.reg_covar,
                    n_init=p.n_init if n_init is None else n_init, max_iter=p.max_iter,
                    tol=p.tol, random_state=random_state, em=p.em, standardize=p.standardize,
                    coarse_stride=coarse_stride(p, n_rows, dim, n_components))


def coarse_stride(p, n_rows: int, dim: int, n_components: int) -> int:
    """The stride of the EM start: p.coarse_stride when the k-means start is configured and every
    coarse_stride-th row still gives p.coarse_rows_per_parameter rows per free parameter of the
    mixture (C means, C full covariances, C - 1 weights), else 1 (k-means on every row, the
    paper's start). Choice: the rule keeps small or high-dimensional data, where a
    subsample fit would be poorly determined, on the paper's start."""
    if p.init != "kmeans" or p.coarse_stride == 1:
        return 1
    n_free = n_components * (dim + dim * (dim + 1) // 2) + n_components - 1
    n_coarse = -(-n_rows // p.coarse_stride)  # the rows every coarse_stride-th row keeps
    enough = n_coarse >= p.coarse_rows_per_parameter * n_free
    return int(p.coarse_stride) if enough else 1


def fit_state(seed: int, fit: int) -> int:
    """The EM random state of fit ``fit`` (0-based) of a seed: the seed itself for fit 0."""
    if fit == 0:
        return int(seed)
    return int(np.random.SeedSequence([int(seed), seeds.FIT, int(fit)]).generate_state(1)[0])


def holdout_rows(holdout_s: float, dt: float, n_rows: int) -> int:
    """Rows of the held-out block (``holdout_s`` seconds at step ``dt``); BadInput unless EM keeps
    at least half of the training rows (a block longer than the data is the extreme case)."""
    n_block = int(round(float(holdout_s) / float(dt)))
    if n_block < 1 or 2 * n_block > n_rows:
        raise BadInput(f"train.holdout_s={holdout_s!r}: the held-out block ({n_block} rows) must "
                       f"be at most half of the training data ({n_rows} rows)")
    return n_block


def holdout_block(n_rows: int, n_block: int) -> tuple[np.ndarray, slice]:
    """(mask of the rows EM fits on, slice of the held-out contiguous block).

    Choice (the paper selects no restart on data): the block is centred in the trajectory, away
    from the rest phases and window tapers at its ends.
    """
    if not 1 <= n_block < n_rows:
        raise BadInput(f"held-out block ({n_block} rows) must be shorter than the data "
                       f"({n_rows} rows)")
    begin = (n_rows - n_block) // 2
    block = slice(begin, begin + n_block)
    keep = np.ones(n_rows, dtype=bool)
    keep[block] = False
    return keep, block


def restart_states(state: int, n_init: int) -> list[int]:
    """The EM random states of the n_init restarts that select=validation compares."""
    return [int(np.random.SeedSequence([int(state), seeds.RESTART, r]).generate_state(1)[0])
            for r in range(1, n_init + 1)]


def select_on_holdout(p, n_components: int, state: int, X: np.ndarray, tau: np.ndarray,
                      n_block: int, prior: np.ndarray | None = None):
    """Fit p.n_init single-restart PPLMs without the held-out block; keep the one with the lowest
    torque nRMSE (mean over joints) on the block. ``tau`` is what the GMR learns; with a
    ``prior`` the nRMSE is the whole model's on the compensated torque, prior + tau, which it
    predicts. Returns (model, summary entries)."""
    from catalyst_cli.core.metrics import nrmse

    keep, block = holdout_block(len(X), n_block)
    offset = 0.0 if prior is None else prior[block]
    errors, best = [], None
    for r_state in restart_states(state, p.n_init):
        model = pplm_from_config(p, n_components, random_state=r_state, n_init=1,
                                 n_rows=int(keep.sum()), dim=X.shape[1] + tau.shape[1])
        model.fit(X[keep], tau[keep])
        if prior is None:
            err = float(np.mean(nrmse(tau[block], model.predict(X[block]))))
        else:
            err = float(np.mean(nrmse(tau[block] + offset, model.predict(X[block]) + offset)))
        if best is None or err < min(errors):
            best = model
        errors.append(err)
    return best, {"holdout_rows": int(n_block), "holdout_nrmse": errors,
                  "chosen_restart": int(np.argmin(errors))}


def stage1_start_of(p, inputs, X: np.ndarray, tau: np.ndarray, C: int) -> dict:
    """``labels_init`` and ``means_init`` of train.init=stage1 from the Stage 1 artifact."""
    from catalyst_cli.core.mixture._physics_start import stage1_start

    stage1 = inputs["stage1"]
    psi = catalog.load(stage1.path, "stage1.psi")
    dep = psi["q_joints"].astype(int) - 1
    d = dep.size
    if psi["weights"].size != C:
        raise BadInput(f"train.init=stage1 starts one component per Stage 1 centre "
                       f"({psi['weights'].size}), but train.n_components={C}")
    with core_errors("train", CorruptArtifact):
        labels, means = stage1_start(np.hstack([X, tau]), dep, psi["weights"],
                                     psi["means"][:, :d], psi["covariances"][:, :d, :d],
                                     min_count=p.init_min_count)
    return {"labels_init": labels, "means_init": means}


def stage1_c_star(stage1) -> int:
    """C* from a Stage 1 artifact's summary, checked (it is the default component count)."""
    c_star = (stage1.meta.get("summary") or {}).get("c_star")
    if isinstance(c_star, bool) or not isinstance(c_star, int) or c_star < 1:
        raise CorruptArtifact(f"{stage1.path / 'meta.json'}: summary.c_star must be a positive "
                              f"integer, got {c_star!r}")
    return c_star

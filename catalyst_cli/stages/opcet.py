"""The OPCET family of stage2 (Algorithm 2): catalyst, spread and ill_centered."""

from __future__ import annotations

import numpy as np

from catalyst_cli.core import seeds
from catalyst_cli.config.opcet_settings import OpcetSettings
from catalyst_cli.core.excitation import HarmonicBasis, check_reach, optimize_opcet
from catalyst_cli.core.excitation.targets import align_rmse, density_alignment, ill_centered_targets
from catalyst_cli.core.trajectories import Trajectory, as_limits, time_grid
from catalyst_cli.errors import BadInput
from catalyst_cli.pipeline.base import BuildContext
from catalyst_cli.configured import (cad_model, centred_limits, core_errors, is_paper_arm, limits,
                                     plain, rest_pose)
from catalyst_cli.store import catalog

# The paper's alignment RMSE (rad): Fig. 3(c) at w_s = 0.2, Fig. 6 for the w_s sweep.
PAPER_ALIGN_RMSE = {0.0: 0.081, 0.2: 0.0674, 2.0: 0.144}


def check_opcet(cfg) -> None:
    """The settings and the rate limits' reach over the range, before any upstream is built.

    The targets' own reach is checked again inside the build, once Stage 1 has placed them.
    """
    settings = OpcetSettings.from_mapping(plain(cfg.trajectory))
    with core_errors("trajectory"):
        time_grid(settings.t_fin, settings.dt)
    with core_errors("robot"):
        lim = as_limits(centred_limits(cfg))
    dof = len(lim.q_min)
    if any(j > dof for j in settings.ill_joints):
        raise BadInput(f"trajectory.ill_joints {settings.ill_joints} names a joint beyond the "
                       f"robot's {dof}")
    with core_errors("trajectory"):
        check_reach(HarmonicBasis(settings.t_fin, settings.harmonic_k), lim, None, settings)


def targets(ctx: BuildContext, settings: OpcetSettings):
    """(weights, means, covariances, dep_joints) that l_m pulls towards, or None (spread)."""
    if not settings.weights.uses_targets:
        return None
    if settings.uses_stage1:
        psi = catalog.load(ctx.inputs["stage1"].path, "stage1.psi")
        dep = psi["q_joints"].astype(int) - 1
        d = len(dep)
        return psi["weights"], psi["means"][:, :d], psi["covariances"][:, :d, :d], dep
    # ill_centered omits Stage 1, so no centre comes from it. Its targets sit on
    # trajectory.ill_joints, or by default on the joints M depends on, read from the model (a
    # property of the robot, not of Stage 1's fit), so that it differs from the OPCET only there.
    from catalyst_cli.sim import dependent_joints

    lim = limits(ctx.cfg)
    dep = (np.asarray(settings.ill_joints, dtype=int) - 1 if settings.ill_joints else
           np.asarray(dependent_joints(cad_model(ctx.cfg), lim["q_min"], lim["q_max"])))
    rng = np.random.default_rng(np.random.SeedSequence([ctx.cfg.seed, seeds.ILL_CENTRED]))
    w, mu, cov = ill_centered_targets(lim["q_min"][dep], lim["q_max"][dep],
                                      settings.ill_n_targets, rng,
                                      centre_box=settings.ill_centre_box,
                                      spread=settings.ill_spread, sigma=settings.ill_sigma)
    return w, mu, cov, dep


def build_opcet(ctx: BuildContext) -> tuple[Trajectory, dict]:
    settings = OpcetSettings.from_mapping(plain(ctx.cfg.trajectory))
    lim, centred, rest = limits(ctx.cfg), centred_limits(ctx.cfg), rest_pose(ctx.cfg)
    with core_errors("trajectory"):
        target = targets(ctx, settings)
    # The OPCET rests at 0 in core; the targets move with the range (configured.rest_pose).
    # Only when the pose is not 0: a copied array of the same values changes SLSQP's path (the
    # BLAS rounds a contiguous copy differently from Stage 1's strided slice).
    relative = target
    if target is not None and np.any(rest != 0):
        relative = (target[0], target[1] - rest[target[3]], *target[2:])
    with ctx.reporter.task(f"stage2: OPCET, {settings.n_starts} starts", None), \
            core_errors(f"trajectory={settings.name}", keys="trajectory"):
        res = optimize_opcet(settings, tuple(centred[k] for k in ("q_min", "q_max", "qd_max",
                                                                   "qdd_max")), relative,
                             seed=ctx.cfg.seed)
    res_q = res.q + rest
    summary = {
        "losses": res.losses, "start_losses": res.start_losses, "margins": res.margins,
        "n_iter": res.n_iter, "n_starts": res.n_starts, "optimiser_wall_s": res.wall_s,
        "optimiser_cpu_s": res.cpu_s,
        "repair_scale": res.repair_scale, "n_constraints": res.n_constraints,
        "exchange_rounds": res.exchange_rounds, "w_s": settings.w_s,
        "align_rmse": None, "align_rmse_target_init": None,
    }
    if target is not None:
        dep, means = target[3], target[1]
        al = align_rmse(res_q[:, dep], means, seed=ctx.cfg.seed, n_init=settings.align_n_init,
                        max_samples=settings.align_max_samples)
        catalog.save(ctx.out, "stage2.alignment", dict(
            targets=means, fitted=al["means_fresh"], fitted_target_init=al["means_target_init"],
            dep_joints=dep + 1))
        density = density_alignment(target[0], means, target[2], lim["q_min"][dep],
                                    lim["q_max"][dep], seed=ctx.cfg.seed,
                                    n_samples=settings.align_max_samples,
                                    n_init=settings.align_n_init)
        paper = next((v for k, v in PAPER_ALIGN_RMSE.items() if np.isclose(k, settings.w_s)),
                     None) if settings.uses_stage1 and is_paper_arm(ctx.cfg) else None
        summary.update(align_rmse=al["align_rmse"],
                       align_rmse_target_init=al["align_rmse_target_init"],
                       paper_align_rmse=paper, align_rmse_density=density["align_rmse"],
                       align_rmse_density_target_init=density["align_rmse_target_init"])
        ctx.reporter.info(f"stage2: align_rmse {al['align_rmse']:.4f} rad (fresh EM), "
                          f"{al['align_rmse_target_init']:.4f} rad (EM started at the targets); "
                          + (f"paper {paper}; " if paper is not None else "")
                          + f"data distributed like the targets' mixture gives "
                          f"{density['align_rmse']:.4f} rad")
    return Trajectory(res.t, res_q, res.qd, res.qdd), summary

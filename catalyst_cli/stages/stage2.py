"""Stage 2: a training trajectory of any family (paper Sec. III-2 and IV-A).

``opcet`` covers the OPCET (Algorithm 2) and its variants spread and ill_centered; ``chirp`` and
``cubic`` are the baselines that are not Stage 2 variants. All give the same trajectory.parquet.
"""

from __future__ import annotations

from catalyst_cli.pipeline.base import BuildContext, Job, Stage
from catalyst_cli.configured import (centred_limits, check_robot_limits, core_errors, plain,
                                     rest_pose, robot_section, state_frame)
from catalyst_cli.store import catalog


LOW_COVERAGE = 0.5  # a baseline covering less of a joint's range than this gets a warning


class Stage2(Stage):
    name = "stage2"
    version = 1
    reads = ("robot", "trajectory", "seed")
    machine_factors = ("blas",)  # the OpenBLAS kernel moves its optimiser's path (docs/machines.md)
    summary_fields = ("family", "w_s", "align_rmse", "align_rmse_target_init", "align_rmse_density",
                      "paper_align_rmse")

    def config(self, cfg):
        # A trajectory is pure kinematics: only the limits matter, except for an OPCET whose
        # targets are placed without Stage 1 on the joints M depends on, which reads the URDF.
        check_robot_limits(cfg)
        robot = {k: list(cfg.robot[k]) for k in ("q_min", "q_max", "qd_max", "qdd_max")}
        t = plain(cfg.trajectory)
        if t["family"] == "fourier_optimal":  # the base regressor needs the URDF
            robot = robot_section(cfg)
        elif t["family"] == "opcet" and not t["uses_stage1"] and not t["ill_joints"]:
            from catalyst_cli.config.opcet_settings import OpcetSettings

            if OpcetSettings.from_mapping(t).weights.uses_targets:
                robot = robot_section(cfg)
        return {"robot": robot, "trajectory": t, "seed": cfg.seed}

    def check(self, cfg):
        if cfg.trajectory.family == "opcet":
            from catalyst_cli.stages.opcet import check_opcet

            check_opcet(cfg)

    def inputs(self, job: Job) -> dict[str, Job]:
        return {"stage1": job.upstream("stage1")} if job.cfg.trajectory.uses_stage1 else {}

    def build(self, ctx: BuildContext) -> dict:
        from catalyst_cli.core import trajectories as baselines

        cfg = ctx.cfg
        family = cfg.trajectory.family
        if family == "opcet":
            from catalyst_cli.stages.opcet import build_opcet

            traj, summary = build_opcet(ctx)
        elif family == "fourier_optimal":
            from catalyst_cli.stages.fourier_optimal import build_fourier_optimal

            traj, summary = build_fourier_optimal(ctx)
        else:
            with core_errors(f"trajectory={cfg.trajectory.name}", keys="trajectory"):
                lim = centred_limits(cfg)  # core's families rest at 0; the arm at rest_pose
                traj = baselines.training_trajectory(plain(cfg.trajectory), lim, cfg.seed)
                summary = baselines.describe(traj, lim)
                traj = traj._replace(q=traj.q + rest_pose(cfg))
            for j, c in enumerate(summary["coverage"], start=1):
                if c < LOW_COVERAGE:  # e.g. a chirp whose end frequency the qdd limit caps
                    ctx.reporter.warn(f"stage2 {cfg.trajectory.name}: joint {j} covers only "
                                      f"{100 * c:.0f} % of its range (the rate limits shrink it)")
        t, q, qd, qdd = traj
        catalog.save(ctx.out, "stage2.trajectory", state_frame(t, q=q, qd=qd, qdd=qdd))
        return {"family": family, "name": cfg.trajectory.name, "rows": int(len(t)), **summary}


STAGE = Stage2()

"""Collect: run a trajectory on the plant under computed-torque control at 1 kHz (Sec. IV-B.2)."""

from __future__ import annotations

import numpy as np

from catalyst_cli.stages import imported, sensing
from catalyst_cli.pipeline.base import BuildContext, Job, Stage
from catalyst_cli.configured import (cad_model, check_plant, check_within_limits, make_plant,
                                     plain, read_states, robot_section, run_outcome,
                                     state_frame)
from catalyst_cli.store import catalog


class Collect(Stage):
    name = "collect"
    version = 2  # 2: torques clipped at the URDF's effort; a diverged run is published
    reads = ("robot", "plant", "sensing", "collect", "seed")
    # an imported log's summary has no status or tracking error, but its dataset id
    summary_fields = ("dataset", "status", "rows", "tracking_rms_max", "tau_range")

    # `dataset=<id>` selects logged data registered by import-dataset (stages/imported.py)
    # instead of a simulated run: no trajectory, plant or seed then enters the key.
    def config(self, cfg):
        if cfg.dataset is not None:
            return imported.config(cfg)
        return sensing.keyed({**super().config(cfg), "robot": robot_section(cfg)})

    def check(self, cfg):
        if cfg.dataset is None:
            check_plant(cfg)
        else:
            cad_model(cfg)

    def inputs(self, job: Job) -> dict[str, Job]:
        return {} if job.cfg.dataset is not None else {"stage2": job.upstream("stage2")}

    def seed(self, cfg):
        return None if cfg.dataset is not None else super().seed(cfg)

    def build(self, ctx: BuildContext) -> dict:
        if ctx.cfg.dataset is not None:
            return imported.build(ctx)
        from catalyst_cli.sim import run_computed_torque

        cfg, p = ctx.cfg, plain(ctx.cfg.collect)
        nominal = cad_model(cfg)
        path = catalog.path(ctx.inputs["stage2"].path, "stage2.trajectory")
        t, ref = read_states(path, nominal.dof, ("q", "qd", "qdd"))
        check_within_limits(path, cfg, ref)
        plant = make_plant(cfg)
        rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, p["tag"]]))
        dt = float(t[1] - t[0])
        with ctx.reporter.task(f"collect: {len(t)} steps at {1 / dt:.0f} Hz", None):
            out = run_computed_torque(plant, nominal, ref["q"], ref["qd"], ref["qdd"],
                                      kp=p["kp"], kd=p["kd"], dt=dt, rng=rng,
                                      range_margin=p["range_margin"], on_divergence="stop",
                                      sensor=sensing.sensor(cfg, dt))
        n = len(out["q"])
        frame = state_frame(t[:n], q=out["q"], qd=out["qd"], qdd=out["qdd"], tau=out["tau"],
                            tau_applied=out["tau_applied"])
        catalog.save(ctx.out, "collect.dataset", frame)
        outcome = run_outcome([out], plant.joint_names)
        if out["divergence"] is not None:  # a result: the models it would train read "not collected"
            ctx.reporter.warn(f"collect trajectory={cfg.trajectory.name}, seed {cfg.seed}: "
                              f"{out['divergence'].message}; its models are not trained")
        err = ref["q"][:n] - out["q"]
        rms = np.sqrt(np.mean(err ** 2, axis=0)) if n else np.full(nominal.dof, np.nan)
        tau = out["tau"] if n else np.full((1, nominal.dof), np.nan)
        return {
            "rows": int(n),
            **outcome,
            "tracking_rms": rms.tolist(),
            "tracking_rms_max": float(rms.max()),
            "tracking_max_abs": np.abs(err).max(axis=0).tolist() if n else rms.tolist(),
            "tau_min": tau.min(axis=0).tolist(),
            "tau_max": tau.max(axis=0).tolist(),
            "tau_range": float(np.ptp(tau, axis=0).max()),
        }

STAGE = Collect()

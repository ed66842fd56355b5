"""Evaluate: the PPLM as the feedforward model in joint tracking (paper Sec. IV-C, Fig. 4).

For each of the case's references the same true plant as `collect` (its unmodeled effects and
noise) runs under tau = tau_FF + tau_FB + C^(q, qd) qd + g^(q), with tau_FF = PPLM(q_ref, qd_ref,
qdd_ref) and tau_FB = Kp e + Kd de/dt.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from catalyst_cli.stages.base import BuildContext, Job, Stage
from catalyst_cli.stages.common import (cad_model, centred_limits, check_plant, core_errors,
                                        make_plant, plain, rest_pose, robot_section, state_frame)
from catalyst_cli.store import catalog
from catalyst_cli.store.files import CorruptArtifact

SERIES = ("q_ref", "qd_ref", "qdd_ref", "q", "qd", "qdd", "tau_ff", "tau_fb", "tau", "tau_pred")
NOISE_TAG = 401  # seed space of the plant noise during evaluation: [seed, NOISE_TAG, case tag, r]


class Evaluate(Stage):
    name = "evaluate"
    version = 2  # 2: metrics.parquet gains torque_rmse_nm and fb_rms_nm
    reads = ("robot", "plant", "collect", "evaluate", "seed")
    summary_fields = ("case", "torque_nrmse", "tracking_nrmse", "c_fb_pct", "n_components")

    def config(self, cfg):
        return {**super().config(cfg), "robot": robot_section(cfg)}

    def check(self, cfg):
        check_plant(cfg)

    def inputs(self, job: Job) -> dict[str, Job]:
        return {"train": job.upstream("train")}

    def build(self, ctx: BuildContext) -> dict:
        from catalyst_cli.stages.parametric import load_feedforward

        case = plain(ctx.cfg.evaluate)
        with core_errors("train", CorruptArtifact):  # PPLM, LS, CAD or oracle (issue 19)
            model = load_feedforward(catalog.path(ctx.inputs["train"].path, "train.model"),
                                     ctx.cfg)
        from catalyst_cli.sim import SimulationDiverged

        with ctx.reporter.task(f"evaluate: {case['name']}", case["n_references"]) as advance:
            try:
                series = track_references(ctx.cfg, model, advance)
            except SimulationDiverged as exc:  # name the model: a reproduction runs many
                raise SimulationDiverged(
                    f"evaluate {case['name']}, trajectory={ctx.cfg.trajectory.name}, seed "
                    f"{ctx.cfg.seed}: the {ctx.cfg.train.model} model of "
                    f"train/{ctx.inputs['train'].meta['key']} as feedforward: {exc}") from exc
        frames = []
        for name, arrays in series.items():
            frame = state_frame(arrays["t"], **{k: arrays[k] for k in SERIES})
            frame.insert(0, "reference", name)
            frames.append(frame)
        catalog.save(ctx.out, "evaluate.series", pd.concat(frames, ignore_index=True))
        rows = pd.DataFrame(metrics_from_series(series))
        catalog.save(ctx.out, "evaluate.metrics", rows)
        combined = rows[rows.joint == 0].mean(numeric_only=True)
        return {
            "case": case["name"],
            "split": case.get("split", "test"),
            "references": list(series),
            "torque_nrmse": float(combined.torque_nrmse),
            "tracking_nrmse": float(combined.tracking_nrmse),
            "c_fb_pct": float(combined.c_fb_pct),
            "n_components": int(model.weights_.shape[0]) if hasattr(model, "weights_") else None,
        }


def track_references(cfg, model, advance=lambda n: None) -> dict[str, dict[str, np.ndarray]]:
    """Track each of the case's references with ``model`` as feedforward: name -> arrays.

    The same true plant as `collect` (its unmodeled effects and noise, seeded per reference).
    """
    from catalyst_cli.core.trajectories import reference_tag, references
    from catalyst_cli.sim import SimulationDiverged, run_feedforward_tracking

    case = plain(cfg.evaluate)
    nominal = cad_model(cfg)
    plant = make_plant(cfg)
    tag = reference_tag(case)  # validation references get plant noise of their own seed space too
    series = {}
    with core_errors(f"evaluate={case['name']}", keys="evaluate"):
        refs = [(name, t, q + rest_pose(cfg), qd, qdd)  # rest at the range's centre (common)
                for name, t, q, qd, qdd in references(case, centred_limits(cfg), cfg.seed)]
    for r, (name, t, q_ref, qd_ref, qdd_ref) in enumerate(refs, start=1):
        tau_ff = model.predict(np.hstack([q_ref, qd_ref, qdd_ref]))
        rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, NOISE_TAG, tag, r]))
        try:
            out = run_feedforward_tracking(
                plant, nominal, q_ref, qd_ref, qdd_ref, tau_ff, kp=case["kp"], kd=case["kd"],
                dt=float(t[1] - t[0]), rng=rng, range_margin=cfg.collect.range_margin)
        except SimulationDiverged as exc:
            peak = np.abs(tau_ff).max(axis=0)
            raise SimulationDiverged(
                f"reference {name}: {exc} (feedforward peaks at "
                f"{', '.join(f'{v:.3g}' for v in peak)} N m per joint)") from exc
        # Torque error: the model at the measured states against the measured compensated
        # torque tau_applied - C^ qd - g^ (Eq. 15).
        tau_pred = model.predict(np.hstack([out["q"], out["qd"], out["qdd"]]))
        series[name] = dict(t=t, q_ref=q_ref, qd_ref=qd_ref, qdd_ref=qdd_ref, q=out["q"],
                            qd=out["qd"], qdd=out["qdd"], tau_ff=tau_ff, tau_fb=out["tau_fb"],
                            tau=out["tau"], tau_pred=tau_pred)
        advance(1)
    return series


def metrics_from_series(series: dict[str, dict[str, np.ndarray]]) -> list[dict]:
    """metrics.parquet rows from the stored series: what `evaluate` writes, and how a reader
    recomputes it.

    Beside Eqs. 15-16 each row carries two absolute figures in N m, because C_FB alone can
    mislead (a badly wrong feedforward forces an equally large feedback and reads about 50 %):
    torque_rmse_nm = RMS(tau - tau_pred) and fb_rms_nm = RMS(tau_fb), per joint, and for joint 0
    pooled over every joint and sample.
    """
    from catalyst_cli.core.metrics import metrics_rows

    keys = ("q_ref", "q", "tau", "tau_pred", "tau_ff", "tau_fb")
    rows = metrics_rows({name: {k: s[k] for k in keys} for name, s in series.items()})
    absolute = {}
    for name, s in series.items():
        err2 = (np.asarray(s["tau"]) - np.asarray(s["tau_pred"])) ** 2
        fb2 = np.asarray(s["tau_fb"]) ** 2
        absolute[(name, 0)] = (np.sqrt(err2.mean()), np.sqrt(fb2.mean()))
        for j in range(err2.shape[1]):
            absolute[(name, j + 1)] = (np.sqrt(err2[:, j].mean()), np.sqrt(fb2[:, j].mean()))
    for row in rows:
        rmse, fb = absolute[(row["reference"], int(row["joint"]))]
        row["torque_rmse_nm"], row["fb_rms_nm"] = float(rmse), float(fb)
    return rows


STAGE = Evaluate()

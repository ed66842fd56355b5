"""Evaluate: the PPLM as the feedforward model in joint tracking (paper Sec. IV-C, Fig. 4).

For each of the case's references the same true plant as `collect` (its unmodeled effects, and
its sensing: the Gaussian noise or the encoder of conf/sensing/) runs under
tau = tau_FF + tau_FB + C^(q, qd) qd + g^(q), with tau_FF = PPLM(q_ref, qd_ref, qdd_ref) and
tau_FB = Kp e + Kd de/dt.
"""

from __future__ import annotations

import hashlib

import numpy as np
import pandas as pd

from catalyst_cli.core import seeds
from catalyst_cli.pipeline.base import BuildContext, Job, Stage, Unused, drop_unused
from catalyst_cli.configured import (cad_model, centred_limits, check_plant, core_errors,
                                     make_plant, plain, rest_pose, robot_section, run_outcome,
                                     state_frame)
from catalyst_cli.stages import sensing
from catalyst_cli.store import catalog
from catalyst_cli.store.files import CorruptArtifact

SERIES = ("q_ref", "qd_ref", "qdd_ref", "q", "qd", "qdd", "tau_ff", "tau_fb", "tau", "tau_pred")


# The metrics of a run, and their partial_* twins: a diverged run's values up to the divergence,
# kept for the reader and never averaged into a table cell.
NON_FINITE_FF = "the model's feedforward is NaN or inf"
RUN_METRICS = ("torque_nrmse", "tracking_nrmse", "c_fb_pct", "torque_rmse_nm", "fb_rms_nm",
               "torque_nrmse_fixed")
# The fixed range's column: the reference's, never the run's, so it is not NaN when a run fails.
FIXED_RANGE = "torque_range_fixed"
NOT_COLLECTED = "not_collected"
# evaluate.gain_scale = 1 runs the gains as given: the key reads as it did before the axis existed.
UNUSED = (Unused("gain_scale", 1.0, ("gain_scale",)),)


class Evaluate(Stage):
    name = "evaluate"
    version = 4  # 3: clipped torques, diverged references published (status, partial_*);
    # 4: the fixed-range torque error (torque_nrmse_fixed, torque_range_fixed)
    reads = ("robot", "plant", "sensing", "collect", "evaluate", "seed")
    machine_factors = ("blas",)  # the model's predictions round by the kernel (docs/machines.md)
    summary_fields = ("case", "status", "torque_nrmse", "tracking_nrmse", "c_fb_pct",
                      "n_components")

    def config(self, cfg):
        out = sensing.keyed({**super().config(cfg), "robot": robot_section(cfg)})
        out["evaluate"] = drop_unused(out["evaluate"], UNUSED)
        return out

    def check(self, cfg):
        check_plant(cfg)

    def inputs(self, job: Job) -> dict[str, Job]:
        return {"train": job.upstream("train")}

    def build(self, ctx: BuildContext) -> dict:
        from catalyst_cli import models

        case = plain(ctx.cfg.evaluate)
        if ctx.inputs["train"].meta["summary"].get("status") == NOT_COLLECTED:
            return _not_collected(ctx, case)
        with core_errors("train", CorruptArtifact):  # any kind in models/
            model = models.load(catalog.path(ctx.inputs["train"].path, "train.model"), ctx.cfg)
        with ctx.reporter.task(f"evaluate: {case['name']}", case["n_references"]) as advance:
            series, runs = track_references(ctx.cfg, model, advance)
        outcome = run_outcome(list(runs.values()), cad_model(ctx.cfg).joint_names,
                              names=list(runs))
        if outcome["status"] == "diverged":  # a result, published like any other
            ctx.reporter.warn(
                f"evaluate {case['name']}, trajectory={ctx.cfg.trajectory.name}, seed "
                f"{ctx.cfg.seed}: the {ctx.cfg.train.model} model of train/"
                f"{ctx.inputs['train'].meta['key']} as feedforward diverged on "
                + "; ".join(f"{n} ({runs[n]['why']})" for n in outcome["diverged_references"]))
        frames = []
        for name, arrays in series.items():
            frame = state_frame(arrays["t"], **{k: arrays[k] for k in SERIES})
            frame.insert(0, "reference", name)
            frames.append(frame)
        catalog.save(ctx.out, "evaluate.series", pd.concat(frames, ignore_index=True))
        rows = pd.DataFrame(metrics_from_series(series, runs))
        catalog.save(ctx.out, "evaluate.metrics", rows)
        combined = rows[rows.joint == 0].mean(numeric_only=True)  # NaN (diverged) skipped
        return {
            "case": case["name"],
            "split": case.get("split", "test"),
            "references": list(series),
            **outcome,
            **{k: _finite(combined[k]) for k in ("torque_nrmse", "tracking_nrmse", "c_fb_pct")},
            "n_components": int(model.weights_.shape[0]) if hasattr(model, "weights_") else None,
            # the model's own outcome (not_converged: EM stopped at max_iter), for the tables
            "model_status": ctx.inputs["train"].meta["summary"].get("status", "ok"),
        }


def _finite(x) -> float | None:
    x = float(x)
    return x if np.isfinite(x) else None


def _not_collected(ctx: BuildContext, case: dict) -> dict:
    """The cell of a model whose training run diverged: every reference's metrics are NaN with
    status ``not_collected``, and no series is simulated."""
    from catalyst_cli.core.trajectories import references

    dof = len(ctx.cfg.robot.q_min)
    with core_errors(f"evaluate={case['name']}", keys="evaluate"):
        refs = [(name, q + rest_pose(ctx.cfg), qd, qdd)
                for name, _, q, qd, qdd in references(case, centred_limits(ctx.cfg), ctx.cfg.seed)]
    names = [r[0] for r in refs]
    # the fixed range is the reference's: known without a model
    plant, nominal = make_plant(ctx.cfg), cad_model(ctx.cfg)
    spans = {name: fixed_range(plant, nominal, q, qd, qdd) for name, q, qd, qdd in refs}
    empty = np.empty((0, dof))
    frame = state_frame(np.empty(0), **{k: empty for k in SERIES})
    frame.insert(0, "reference", pd.Series(dtype=str))
    catalog.save(ctx.out, "evaluate.series", frame)
    rows = [{"reference": n, "joint": j, **{m: np.nan for m in RUN_METRICS},
             FIXED_RANGE: float(spans[n][j - 1]) if j else np.nan,
             **{f"partial_{m}": np.nan for m in RUN_METRICS}, "status": NOT_COLLECTED,
             "saturation": np.nan} for n in names for j in range(dof + 1)]
    catalog.save(ctx.out, "evaluate.metrics", pd.DataFrame(rows))
    return {"case": case["name"], "split": case.get("split", "test"), "references": names,
            "status": NOT_COLLECTED, "saturation": [None] * dof, "diverged_references": [],
            "diverged_at_s": [], "diverged_joint": [], "torque_nrmse": None,
            "tracking_nrmse": None, "c_fb_pct": None, "n_components": None}


def track_references(cfg, model, advance=lambda n: None):
    """Track each of the case's references with ``model`` as feedforward.

    Returns (series, runs): name -> arrays (cut at a divergence), and name -> the run's outcome
    {clipped (n, dof) bool, divergence (None or sim.Divergence), why, torque_range_fixed (dof,):
    `fixed_range` of the whole reference}. The same true plant as `collect` (its unmodeled
    effects and sensing, noise seeded per reference, its effort limits). With sensing=encoder
    the loop's feedback sees the causal q̇ and the series (and tau_pred along them) hold the
    zero-phase q̇, q̈.
    """
    from catalyst_cli.core.trajectories import reference_tag, references
    from catalyst_cli.sim import Divergence, run_feedforward_tracking

    case = plain(cfg.evaluate)
    nominal = cad_model(cfg)
    plant = make_plant(cfg)
    tag = reference_tag(case)  # validation references get plant noise of their own seed space too
    kp, kd = feedback_gains(case)
    series, runs = {}, {}
    with core_errors(f"evaluate={case['name']}", keys="evaluate"):
        refs = [(name, t, q + rest_pose(cfg), qd, qdd)  # rest at the range's centre (common)
                for name, t, q, qd, qdd in references(case, centred_limits(cfg), cfg.seed)]
    for r, (name, t, q_ref, qd_ref, qdd_ref) in enumerate(refs, start=1):
        tau_ff = model.predict(np.hstack([q_ref, qd_ref, qdd_ref]))
        rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, seeds.EVALUATE_NOISE, tag, r]))
        # A model whose feedforward is NaN or inf somewhere has no torque to apply from there:
        # the run is tracked up to that sample and counts as diverged (a result of the model).
        bad = ~np.isfinite(tau_ff).all(axis=1)
        stop = int(np.argmax(bad)) if bad.any() else len(t)
        if stop:
            out = run_feedforward_tracking(
                plant, nominal, q_ref[:stop], qd_ref[:stop], qdd_ref[:stop], tau_ff[:stop],
                kp=kp, kd=kd, dt=float(t[1] - t[0]), rng=rng,
                range_margin=cfg.collect.range_margin, on_divergence="stop",
                sensor=sensing.sensor(cfg, float(t[1] - t[0])))
        else:
            empty = np.empty((0, plant.dof))
            out = {"q": empty, "qd": empty, "qdd": empty, "tau_fb": empty, "tau": empty,
                   "clipped": np.zeros((0, plant.dof), bool), "divergence": None}
        if bad.any() and out["divergence"] is None:
            joint = plant.joint_names[int(np.argmax(~np.isfinite(tau_ff[stop])))]
            out["divergence"] = Divergence(float(t[stop]), joint, NON_FINITE_FF, len(out["q"]))
        n, d = len(out["q"]), out["divergence"]
        why = None
        if d is not None and d.why == NON_FINITE_FF:
            why = d.message
        elif d is not None:
            peak = np.abs(tau_ff[:stop]).max(axis=0)
            why = (f"{d.message}; feedforward peaks at "
                   f"{', '.join(f'{v:.3g}' for v in peak)} N m per joint")
        # Torque error: the model at the measured states against the measured compensated
        # torque tau_applied - C^ qd - g^ (Eq. 15).
        X = np.hstack([out["q"], out["qd"], out["qdd"]])
        tau_pred = model.predict(X) if n else np.empty((0, plant.dof))
        series[name] = dict(t=t[:n], q_ref=q_ref[:n], qd_ref=qd_ref[:n], qdd_ref=qdd_ref[:n],
                            q=out["q"], qd=out["qd"], qdd=out["qdd"], tau_ff=tau_ff[:n],
                            tau_fb=out["tau_fb"], tau=out["tau"], tau_pred=tau_pred)
        runs[name] = {"clipped": out["clipped"], "divergence": d, "why": why,
                      FIXED_RANGE: fixed_range(plant, nominal, q_ref, qd_ref, qdd_ref)}
        advance(1)
    return series, runs


def feedback_gains(case: dict) -> tuple[np.ndarray, np.ndarray]:
    """The loop's Kp (N·m/rad) and Kd (N·m·s/rad) for an evaluate section: ``kp`` g and ``kd``
    sqrt(g), g = ``gain_scale`` (1 when absent), scalars or one per joint.

    Scaling Kd by sqrt(g) keeps each joint's damping ratio: on an inertia m the error dynamics
    m e'' + Kd e' + Kp e = 0 have zeta = Kd / (2 sqrt(Kp m)), which g leaves unchanged; only the
    bandwidth sqrt(Kp / m) moves, by sqrt(g). Collection's gains (collect.kp, collect.kd) are a
    different loop and are not scaled.
    """
    g = float(case.get("gain_scale", 1.0))
    kp, kd = np.asarray(case["kp"], dtype=float), np.asarray(case["kd"], dtype=float)
    if g == 1.0:
        return kp, kd
    return kp * g, kd * np.sqrt(g)


_FIXED_RANGES: dict[str, np.ndarray] = {}
_FIXED_RANGES_KEPT = 512  # (dof,) arrays: a few references x seeds x cases x plants per worker


def fixed_range(plant, nominal, q_ref, qd_ref, qdd_ref) -> np.ndarray:
    """Per joint, the range along the whole reference of the plant's noise-free compensated
    torque τ*(ref) − Ĉ(q_ref, q̇_ref)q̇_ref − ĝ(q_ref): the denominator of torque_nrmse_fixed.

    It reads the reference, the plant and the CAD model only, so every model evaluated on the
    reference is scaled by the same figure (Eq. 15's own-run range is the measured torque's, which
    a bad feedforward widens). ``plant`` is `make_plant`'s, ``nominal`` the loop's CAD model.
    """
    from catalyst_cli.core.metrics import value_range
    from catalyst_cli.sim.oracle import compensated_inverse_dynamics

    # Every model of a cell is evaluated on the same references, plant and CAD model, and a
    # worker builds many of them: the range is kept per exact input (the models' parameters,
    # the plant's effects and the reference's bytes), so a repeat costs a hash, not 2 inverse
    # dynamics passes of every sample.
    key = hashlib.sha256()
    for part in (_model_bytes(plant.model), _model_bytes(nominal._model),
                 repr(plant.spec).encode(), *(np.ascontiguousarray(a, dtype=float).tobytes()
                                              for a in (q_ref, qd_ref, qdd_ref))):
        key.update(len(part).to_bytes(8, "little"))
        key.update(part)
    key = key.hexdigest()
    if key not in _FIXED_RANGES:
        if len(_FIXED_RANGES) >= _FIXED_RANGES_KEPT:
            _FIXED_RANGES.pop(next(iter(_FIXED_RANGES)))
        _FIXED_RANGES[key] = value_range(
            compensated_inverse_dynamics(plant, nominal, q_ref, qd_ref, qdd_ref))
    return _FIXED_RANGES[key].copy()


def _model_bytes(model) -> bytes:
    """A MuJoCo model's parameters as MJB bytes (what it computes with, not its state)."""
    import mujoco  # here, not at the top: every command imports this module, few evaluate

    buf = np.empty(mujoco.mj_sizeModel(model), dtype=np.uint8)
    mujoco.mj_saveModel(model, None, buf)
    return buf.tobytes()


def metrics_from_series(series: dict[str, dict[str, np.ndarray]],
                        runs: dict[str, dict] | None = None) -> list[dict]:
    """metrics.parquet rows from the stored series: what `evaluate` writes, and how a reader
    recomputes it.

    Beside Eqs. 15-16 each row carries two absolute figures in N m, because C_FB alone can
    mislead (a badly wrong feedforward forces an equally large feedback and reads about 50 %):
    torque_rmse_nm = RMS(tau - tau_pred) and fb_rms_nm = RMS(tau_fb), per joint, and for joint 0
    pooled over every joint and sample.

    With each run's ``torque_range_fixed`` (``runs``, as `track_references` gives it; stored in
    metrics.parquet, so a reader recomputes from the rows' values) the rows also carry
    torque_nrmse_fixed = RMS(tau - tau_pred) / that range, joint 0 the mean over joints
    (`core.metrics.fixed_range_rows`), and the range itself (NaN for joint 0).

    ``runs`` (name -> {clipped, divergence}, as `track_references` returns) adds per row the
    ``status`` and the ``saturation`` (fraction of control steps clipped on that joint; joint 0:
    on any joint). A diverged reference's metrics are NaN; its values up to the divergence
    (NaN below two samples) go in the ``partial_*`` columns, which are NaN for every other run.
    """
    from catalyst_cli.core.metrics import fixed_range_rows, metrics_rows

    keys = ("q_ref", "q", "tau", "tau_pred", "tau_ff", "tau_fb")
    runs = runs or {}
    rows = []
    for name, s in series.items():
        run = runs.get(name, {})
        diverged = run.get("divergence") is not None
        span = run.get(FIXED_RANGE)
        if len(s["q"]) >= 2:
            own = metrics_rows({name: {k: s[k] for k in keys}})
            _add_absolute(own, s)
            if span is not None:
                for row, fixed in zip(own, fixed_range_rows(name, tau=s["tau"],
                                                            tau_pred=s["tau_pred"], span=span)):
                    row.update(fixed)
        else:
            own = [{"reference": name, "joint": j, **{m: np.nan for m in RUN_METRICS}}
                   for j in range(s["q"].shape[1] + 1)]
            if span is not None:
                for row in own:
                    row[FIXED_RANGE] = float(span[row["joint"] - 1]) if row["joint"] else np.nan
        clipped = run.get("clipped")
        for row in own:
            for m in (m for m in RUN_METRICS if m in row):
                row[f"partial_{m}"] = row[m] if diverged else np.nan
                if diverged:
                    row[m] = np.nan
            if runs:
                j = int(row["joint"])
                hit = (clipped.any(axis=1) if j == 0 else clipped[:, j - 1]) if len(clipped) \
                    else np.zeros(0, bool)
                row["status"] = ("diverged" if diverged else
                                 "saturated" if clipped.any() else "ok")
                row["saturation"] = float(hit.mean()) if hit.size else 0.0
        rows.extend(own)
    return rows


def _add_absolute(rows: list[dict], s: dict[str, np.ndarray]) -> None:
    err2 = (np.asarray(s["tau"]) - np.asarray(s["tau_pred"])) ** 2
    fb2 = np.asarray(s["tau_fb"]) ** 2
    for row in rows:
        j = int(row["joint"])
        e, f = (err2, fb2) if j == 0 else (err2[:, j - 1], fb2[:, j - 1])
        row["torque_rmse_nm"], row["fb_rms_nm"] = float(np.sqrt(e.mean())), float(np.sqrt(f.mean()))


STAGE = Evaluate()

"""Embed a trained model in a 1 kHz control loop on the MuJoCo plant.

    python examples/feedforward_loop.py [--model PATH] [--seconds 4] [OVERRIDES...]

Without ``--model`` it trains one first (``catalyst train OVERRIDES``). Each 1 ms period the
controller applies

    tau = Feedforward(q_ref, qd_ref, qdd_ref) + Kp (q_ref - q) + Kd (qd_ref - qd),

where Feedforward is the PPLM's Eq. 6 torque plus the CAD Coriolis, centrifugal and gravity
terms, on the plant of the config (the robot's MJCF with its unmodelled effects), integrated at
0.5 ms. For comparison it runs the same loop with the CAD terms alone (no PPLM). Prints one JSON
line: tracking RMS per joint of both runs and the Feedforward's per-call latency.
"""

from __future__ import annotations

import argparse
import json
import time

import mujoco
import numpy as np
from omegaconf import OmegaConf

from _catalyst import artifact
from catalyst_cli import Feedforward
from catalyst_cli.config import compose, resolve_path
from catalyst_cli.sim import Plant, PlantSpec

DT = 1e-3  # the control period


def reference(t: np.ndarray, dof: int):
    """Smooth motions from rest, q_j = a (1 - cos 2 pi f_j t), with exact derivatives."""
    f = np.linspace(0.5, 0.3, dof)
    w = 2 * np.pi * f
    a = 0.4
    q = a * (1 - np.cos(np.outer(t, w)))
    qd = a * w * np.sin(np.outer(t, w))
    qdd = a * w ** 2 * np.cos(np.outer(t, w))
    return q, qd, qdd


def run_loop(plant: Plant, feedforward, q_ref, qd_ref, qdd_ref, kp, kd):
    """The 1 kHz loop; returns the tracking errors (n, dof) and per-call latencies (ns)."""
    m, d = plant.model, plant.data
    substeps = plant.spec.substeps
    m.opt.timestep = DT / substeps
    mujoco.mj_resetData(m, d)
    d.qvel[:] = qd_ref[0]
    n = len(q_ref)
    err, latency = np.empty_like(q_ref), np.empty(n)
    for k in range(n):
        q, qd = d.qpos.copy(), d.qvel.copy()  # a real arm: read the encoders here
        start = time.perf_counter_ns()
        tau_ff = feedforward(q_ref[k], qd_ref[k], qdd_ref[k])
        latency[k] = time.perf_counter_ns() - start
        d.ctrl[:] = tau_ff + kp * (q_ref[k] - q) + kd * (qd_ref[k] - qd)
        mujoco.mj_step(m, d, substeps)  # the torque is held over the period
        err[k] = q_ref[k] - q
    return err, latency


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", help="a train model.npz (default: train one)")
    parser.add_argument("--seconds", type=float, default=4.0)
    parser.add_argument("overrides", nargs="*", help="Hydra overrides, e.g. experiment=tiny")
    args = parser.parse_args(argv)
    model = args.model or str(artifact("train", *args.overrides) / "model.npz")
    cfg = compose(tuple(args.overrides))
    ff = Feedforward.load(model, robot=cfg.robot.name)
    plant = Plant(resolve_path(cfg.robot.mjcf),
                  PlantSpec.from_dict(OmegaConf.to_container(cfg.plant, resolve=True)))
    kp, kd = np.asarray(cfg.evaluate.kp, float), np.asarray(cfg.evaluate.kd, float)
    t = np.arange(int(round(args.seconds / DT))) * DT
    q_ref, qd_ref, qdd_ref = reference(t, ff.dof)
    err, latency = run_loop(plant, ff, q_ref, qd_ref, qdd_ref, kp, kd)
    err_cad, _ = run_loop(plant, lambda q, qd, qdd: ff.bias(q, qd), q_ref, qd_ref, qdd_ref,
                          kp, kd)
    rms = lambda e: np.sqrt(np.mean(e ** 2, axis=0)).round(6).tolist()  # noqa: E731
    print(json.dumps({
        "steps": len(t), "control_hz": 1 / DT, "model": model,
        "tracking_rms_rad": rms(err), "tracking_rms_rad_cad_only": rms(err_cad),
        "latency_us": {"median": float(np.median(latency) / 1e3),
                       "p99": float(np.percentile(latency, 99) / 1e3),
                       "max": float(latency.max() / 1e3), "budget": DT * 1e6},
    }))


if __name__ == "__main__":
    main()

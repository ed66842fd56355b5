"""Collect-loop speed: 180,001 computed-torque control steps (the paper's 180 s at 1 kHz) against a
bare Python loop of the same number of ``mj_step`` calls on the same plant model.

Plant: robots/yaw_pitch_pitch/robot.xml with conf/plant/default.yaml (friction, noise, payload);
nominal: robot.urdf; gains from conf/collect/default.yaml. The reference is a fixed multi-sine
within +-1.2 rad. Each timing is the median of REPEATS runs, bare and collect interleaved. A second
pair of rows repeats the comparison with the cheapest physics (one implicitfast step per control
step), the hardest case for the ratio.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import mujoco
import numpy as np
import yaml

from catalyst_cli.config.axes import resolve_mismatch
from catalyst_cli.sim import Plant, PlantSpec, RobotModel, run_computed_torque

ROOT = Path(__file__).resolve().parents[1]
N_STEPS = 180_001
DT = 1e-3
REPEATS = 3


def _reference(n: int, dof: int):
    t = np.arange(n)[:, None] * DT
    w = 2 * np.pi * np.array([0.11, 0.23, 0.37])[None, :]
    amp = np.array([0.5, 0.4, 0.3])[None, :]
    j = np.arange(dof)[None, :] % 3
    phase = 0.7 * np.arange(dof)[None, :]
    q = sum(amp[:, i] * np.sin(w[:, i] * (1 + 0.1 * j) * t + phase) for i in range(3))
    qd = sum(amp[:, i] * w[:, i] * (1 + 0.1 * j) * np.cos(w[:, i] * (1 + 0.1 * j) * t + phase)
             for i in range(3))
    qdd = sum(-amp[:, i] * (w[:, i] * (1 + 0.1 * j)) ** 2 * np.sin(w[:, i] * (1 + 0.1 * j) * t + phase)
              for i in range(3))
    return q, qd, qdd


def _bare(plant: Plant, q0, n: int) -> float:
    m, d = plant.model, plant.data
    mujoco.mj_resetData(m, d)
    d.qpos[:] = q0
    step, sub = mujoco.mj_step, plant.spec.substeps
    start = time.perf_counter()
    for _ in range(n):
        step(m, d, sub)
    return time.perf_counter() - start


def _collect(plant, nominal, refs, collect_cfg) -> float:
    start = time.perf_counter()
    run_computed_torque(plant, nominal, *refs, kp=collect_cfg["kp"], kd=collect_cfg["kd"],
                        dt=DT, rng=np.random.default_rng(0),
                        range_margin=collect_cfg["range_margin"])
    return time.perf_counter() - start


def _pair(spec: PlantSpec, collect_cfg) -> tuple[float, float]:
    plant = Plant(ROOT / "robots/yaw_pitch_pitch/robot.xml", spec)
    plant.model.opt.timestep = DT / spec.substeps
    nominal = RobotModel.from_file(ROOT / "robots/yaw_pitch_pitch/robot.urdf")
    refs = _reference(N_STEPS, plant.dof)
    bare, coll = [], []
    for _ in range(REPEATS):
        bare.append(_bare(plant, refs[0][0], N_STEPS))
        coll.append(_collect(plant, nominal, refs, collect_cfg))
    return float(np.median(bare)), float(np.median(coll))


def run() -> list[dict]:
    # as composed: plant.mismatch_scale (1 here) applied and left out
    plant_cfg = resolve_mismatch(yaml.safe_load((ROOT / "conf/plant/default.yaml").read_text()))
    collect_cfg = yaml.safe_load((ROOT / "conf/collect/default.yaml").read_text())
    spec = PlantSpec.from_dict(plant_cfg)
    rows = []
    cheapest = dataclasses.replace(spec, substeps=1, integrator="implicitfast")
    for label, s in (("", spec), ("_implicitfast_substeps1", cheapest)):
        bare, coll = _pair(s, collect_cfg)
        ref = f"bare_mj_step_loop{label}"
        note = f"{N_STEPS} control steps, substeps={s.substeps}, integrator={s.integrator}"
        rows.append({"name": ref, "value": bare, "unit": "s", "reference": None, "ratio": None,
                     "note": f"{N_STEPS} mj_step(m, d, {s.substeps}) calls"})
        rows.append({"name": f"collect_computed_torque{label}", "value": coll, "unit": "s",
                     "reference": ref, "ratio": coll / bare, "note": note})
    return rows


if __name__ == "__main__":
    for row in run():
        print(row)

"""The regime axes as config names (docs/interface.md, "The regime axes"): plant.mismatch_scale,
plant.payload_mass, evaluate.gain_scale and trajectory.t_fin, each checked at tiny size."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from reliability_tools import TINY, error_lines, in_process

from catalyst_cli.config import compose, resolve_path
from catalyst_cli.configured import make_plant, plain
from catalyst_cli.pipeline.base import Job
from catalyst_cli.pipeline.runner import Runner
from catalyst_cli.sim import RobotModel
from catalyst_cli.sim.oracle import plant_inverse_dynamics
from catalyst_cli.store import Store

CUBIC = (TINY, "trajectory=cubic")


def _runner() -> Runner:
    return Runner(Store(Path("/nonexistent")))


def _states(n, seed=1):
    rng = np.random.default_rng(seed)
    # |q̇| >= 0.5 rad/s: MuJoCo's soft Coulomb constraint is saturated there (f_c sign q̇)
    qd = rng.uniform(0.5, 2.0, (n, 3)) * rng.choice([-1, 1], (n, 3))
    return rng.uniform(-1, 1, (n, 3)), qd, rng.uniform(-5, 5, (n, 3))


# -- plant.mismatch_scale -------------------------------------------------------------------------
def test_mismatch_scale_one_is_plant_default_with_the_same_keys():
    default, one = compose(CUBIC), compose((*CUBIC, "plant.mismatch_scale=1"))
    assert plain(one.plant) == plain(default.plant)
    assert "mismatch_scale" not in default.plant  # resolved: no key sees the knob itself
    runner = _runner()
    for stage in ("collect", "evaluate"):
        assert (runner.keys(Job(stage, (*CUBIC, "plant.mismatch_scale=1")))
                == runner.keys(Job(stage, CUBIC)))
        assert (runner.keys(Job(stage, (*CUBIC, "plant.mismatch_scale=3"))).key
                != runner.keys(Job(stage, CUBIC)).key)


def test_mismatch_scale_three_scales_each_effect_by_hand():
    p = plain(compose((*CUBIC, "plant.mismatch_scale=3")).plant)
    d = plain(compose(CUBIC).plant)
    assert p["mass_scale"] == pytest.approx(1.06)            # 1 + 3 (1.02 - 1)
    assert p["com_offset"] == pytest.approx([0.0, 0.0, 0.006])  # 3 x 2 mm
    assert p["armature"] == pytest.approx(0.015)
    assert p["damping"] == pytest.approx(0.15)
    assert p["frictionloss"] == pytest.approx(0.15)
    assert p["payload_mass"] == pytest.approx(0.15)
    for key in ("q_noise", "qd_noise", "qdd_noise", "tau_noise", "payload_radius",
                "payload_com", "substeps", "integrator"):
        assert p[key] == d[key], key  # the noise and the rest untouched
    plant = make_plant(compose((*CUBIC, "plant.mismatch_scale=3")))
    assert np.allclose(plant.model.dof_damping, 0.15) and np.allclose(plant.model.dof_armature,
                                                                      0.015)


def test_mismatch_scale_zero_is_the_cad_model():
    zero = make_plant(compose((*CUBIC, "plant.mismatch_scale=0")))
    exact = make_plant(compose((*CUBIC, "plant=exact")))
    for field in ("body_mass", "body_inertia", "body_ipos", "dof_damping", "dof_armature",
                  "dof_frictionloss"):
        np.testing.assert_array_equal(getattr(zero.model, field), getattr(exact.model, field))
    assert zero.spec.has_noise and not exact.spec.has_noise  # the noise is not the mismatch's
    q, qd, qdd = _states(30)
    cad = RobotModel.from_file(resolve_path(compose(CUBIC).robot.urdf))
    np.testing.assert_allclose(plant_inverse_dynamics(zero, q, qd, qdd),
                               cad.inverse_dynamics(q, qd, qdd), atol=1e-9)


@pytest.mark.parametrize("plant", ["exact", "realistic"])
def test_mismatch_scale_on_another_plant_exits_2_with_one_line(tmp_path, plant):
    code, _, err = in_process(["collect", *CUBIC, f"plant={plant}", "plant.mismatch_scale=3"],
                              tmp_path)
    lines = error_lines(err)
    assert code == 2 and len(lines) == 1, err
    assert f"plant.mismatch_scale applies to plant=default only; plant={plant}" in lines[0]
    assert "struct" not in err and "Traceback" not in err
    assert not list(tmp_path.glob("*/*"))  # nothing written


def test_a_negative_mismatch_scale_exits_2(tmp_path):
    code, _, err = in_process(["collect", *CUBIC, "plant.mismatch_scale=-1"], tmp_path)
    assert code == 2 and error_lines(err) == [
        "error: plant.mismatch_scale (-1) must be a number >= 0 (1: plant=default, 0: the CAD "
        "model's rigid body)"], err


# -- plant.payload_mass ---------------------------------------------------------------------------
@pytest.mark.parametrize("mass", [0, 0.05, 0.25, 0.5, 1.0])
def test_payload_levels_compose_and_build_the_plant(mass):
    cfg = compose((*CUBIC, f"plant.payload_mass={mass}"))
    assert cfg.plant.payload_mass == mass
    plant, default = make_plant(cfg), make_plant(compose((*CUBIC, "plant.payload_mass=0")))
    # the payload body is the only mass the level adds (none at 0: MuJoCo builds no body)
    assert plant.model.body_mass.sum() == pytest.approx(default.model.body_mass.sum() + mass)
    assert plant.model.nbody == default.model.nbody + (mass > 0)


def test_a_zero_payload_collects(tmp_path):
    code, out, err = in_process(["collect", *CUBIC, "plant.payload_mass=0", "--quiet"], tmp_path)
    assert code == 0, err
    line = out.strip().splitlines()[-1]
    assert line.startswith("collect ")
    meta = json.loads((Path(line.split()[-1]) / "meta.json").read_text())
    assert meta["summary"]["status"] == "ok" and meta["summary"]["rows"] == 4001


# -- evaluate.gain_scale --------------------------------------------------------------------------
def _fitted_gains(series: dict) -> tuple[np.ndarray, np.ndarray]:
    """Per joint, the (Kp, Kd) that the loop's recorded tau_fb = Kp e + Kd ė was made with."""
    s = {k: np.vstack([run[k] for run in series.values()])
         for k in ("q_ref", "q", "qd_ref", "qd", "tau_fb")}
    e, ed = s["q_ref"] - s["q"], s["qd_ref"] - s["qd"]
    fits = [np.linalg.lstsq(np.column_stack([e[:, j], ed[:, j]]), s["tau_fb"][:, j],
                            rcond=None)[0] for j in range(e.shape[1])]
    return np.array([f[0] for f in fits]), np.array([f[1] for f in fits])


def test_the_evaluate_loop_runs_kp_g_and_kd_sqrt_g():
    from catalyst_cli.configured import cad_model
    from catalyst_cli.models.fixed import CadModel
    from catalyst_cli.stages.evaluate import track_references

    base = compose(CUBIC)
    kp, kd = float(base.robot.eval_kp), float(base.robot.eval_kd)  # 225 and 30: conf/robot
    for g in (1.0, 0.3):
        cfg = compose((*CUBIC, f"evaluate.gain_scale={g}"))
        series, runs = track_references(cfg, CadModel(cad_model(cfg)))
        assert all(r["divergence"] is None for r in runs.values())
        fitted_kp, fitted_kd = _fitted_gains(series)
        np.testing.assert_allclose(fitted_kp, g * kp, rtol=1e-9)
        np.testing.assert_allclose(fitted_kd, np.sqrt(g) * kd, rtol=1e-9)
        # each joint's damping ratio on a unit inertia, zeta = Kd / (2 sqrt(Kp m)), is g's free
        zeta = fitted_kd / (2 * np.sqrt(fitted_kp * 1.0))
        np.testing.assert_allclose(zeta, kd / (2 * np.sqrt(kp)), rtol=1e-9)
    # collection's computed-torque gains are not the axis's
    assert compose((*CUBIC, "evaluate.gain_scale=0.3")).collect == base.collect


def test_gain_scale_one_keeps_the_evaluate_key_and_others_change_evaluate_only():
    runner = _runner()
    plain_key = runner.keys(Job("evaluate", CUBIC))
    assert runner.keys(Job("evaluate", (*CUBIC, "evaluate.gain_scale=1"))) == plain_key
    soft = (*CUBIC, "evaluate.gain_scale=0.3")
    assert runner.keys(Job("evaluate", soft)).key != plain_key.key
    for stage in ("stage2", "collect", "train"):  # the gain axis rebuilds only evaluate
        assert runner.keys(Job(stage, soft)) == runner.keys(Job(stage, CUBIC))


@pytest.mark.parametrize("g", ["0", "-0.5"])
def test_a_gain_scale_not_above_zero_exits_2(tmp_path, g):
    code, _, err = in_process(["evaluate", *CUBIC, f"evaluate.gain_scale={g}"], tmp_path)
    lines = error_lines(err)
    assert code == 2 and len(lines) == 1 and "evaluate.gain_scale" in lines[0], err
    assert "must be > 0" in lines[0] and not list(tmp_path.glob("*/*"))

"""train.model=ls: the Pinocchio regressor against MuJoCo, the base set, the LS fit,
and the LS-parametric model through train and evaluate on the tiny pipeline."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np
import yaml
import pytest

from reliability_tools import TINY, artifact_dirs, error_lines, in_process

from catalyst_cli import ParametricModel
from catalyst_cli.config.axes import resolve_mismatch
from catalyst_cli.core.identification import base_map, identify, joint_columns
from catalyst_cli.sim import Plant, PlantSpec, RobotModel
from catalyst_cli.sim.regressor import InertialRegressor

ROBOTS = Path(__file__).resolve().parents[1] / "robots"
ARM3 = ROBOTS / "yaw_pitch_pitch"
ARM4 = ROBOTS / "yaw_pitch_pitch_pitch"
LS = (TINY, "trajectory=cubic", "train.model=ls")


def _states(dof, n, seed):
    rng = np.random.default_rng(seed)
    return (rng.uniform(-1.5, 1.5, (n, dof)), rng.uniform(-3, 3, (n, dof)),
            rng.uniform(-20, 20, (n, dof)))


def _artifact(root: Path, stage: str) -> Path:
    (path,) = [p for p in (root / stage).iterdir() if (p / "meta.json").is_file()]
    return path


def _full(reg, q, qd, qdd):
    return np.concatenate([reg(q, qd, qdd), joint_columns(qd, qdd)], axis=2)


@pytest.mark.parametrize("arm", [ARM3, ARM4], ids=["3dof", "4dof"])
def test_regressor_times_theta_is_mujoco_inverse_dynamics(arm):
    robot = RobotModel.from_file(arm / "robot.urdf")
    reg = InertialRegressor.for_robot(robot)
    q, qd, qdd = _states(robot.dof, 300, 1)
    tau = robot.inverse_dynamics(q, qd, qdd)  # MuJoCo's mj_inverse, the oracle
    assert np.abs(reg(q, qd, qdd) @ reg.theta - tau).max() < 1e-10
    assert np.abs(reg.bias(q, qd) - robot.bias(q, qd)).max() < 1e-10


def test_armature_columns_match_mujoco_armature():
    spec = _default_plant("exact")
    armature = [0.01, 0.02, 0.03]
    plant = Plant(ARM3 / "robot.xml", PlantSpec(**{**spec, "armature": armature}))
    robot = RobotModel.from_file(ARM3 / "robot.urdf")
    reg = InertialRegressor.for_robot(robot)
    q, qd, qdd = _states(3, 100, 2)
    theta = np.concatenate([reg.theta, armature, np.zeros(6)])
    tau = plant.rigid_body_model().inverse_dynamics(q, qd, qdd)
    assert np.abs(_full(reg, q, qd, qdd) @ theta - tau).max() < 1e-10


def test_base_parameter_count_is_stable_across_state_sets():
    reg = InertialRegressor.for_robot(RobotModel.from_file(ARM3 / "robot.urdf"))
    maps = [base_map(_full(reg, *_states(3, 400, seed)).reshape(-1, 39), 1e-8)
            for seed in range(4)]
    # 30 inertial + 9 joint terms; 22 base parameters on the 3-DoF arm (docs/identification.md)
    assert [m.rank for m in maps] == [22] * 4
    # Pivots may pick other but equivalent columns; each set spans every other state set's W.
    W = _full(reg, *_states(3, 400, 9)).reshape(-1, 39)
    assert all(np.linalg.matrix_rank(W[:, m.independent]) == 22 for m in maps)
    # A wide tolerance gap: the largest dropped pivot is round-off, the smallest kept is not.
    d = np.abs(np.linalg.qr(W[:, np.r_[maps[0].independent, maps[0].dependent]], mode="r")
               .diagonal())
    assert d[22:].max() < 1e-12 * d[0] and d[:22].min() > 1e-4 * d[0]


def test_friction_is_recovered_exactly_from_noise_free_data():
    robot = RobotModel.from_file(ARM3 / "robot.urdf")
    reg = InertialRegressor.for_robot(robot)
    q, qd, qdd = _states(3, 500, 3)
    viscous, coulomb, armature = np.array([0.3, 0.2, 0.1]), np.array([0.5, 0.4, 0.25]), 0.02
    # Hand-made torque: MuJoCo's rigid body plus closed-form joint terms.
    tau = (robot.inverse_dynamics(q, qd, qdd) + armature * qdd + viscous * qd
           + coulomb * np.sign(qd))
    bm = base_map(_full(reg, *_states(3, 400, 4)).reshape(-1, 39), 1e-8)
    W = _full(reg, q, qd, qdd)[:, :, bm.independent].reshape(-1, bm.rank)
    fit = identify(W, tau, 1e-8)
    idx = list(bm.independent)
    for kind, offset, true in (("viscous", 3, viscous), ("coulomb", 6, coulomb)):
        got = [fit.beta[idx.index(30 + offset + j)] for j in range(3)]
        np.testing.assert_allclose(got, true, rtol=0, atol=1e-9, err_msg=kind)
    assert abs(fit.beta[idx.index(32)] - armature) < 1e-9  # joint 3's armature is its own
    theta = np.concatenate([reg.theta, [armature] * 3, viscous, coulomb])
    np.testing.assert_allclose(fit.beta, bm.base(theta), atol=1e-8)


def test_identify_refuses_a_rank_deficient_regressor():
    W = np.random.default_rng(0).normal(size=(200, 3))
    with pytest.raises(ValueError, match="rank-deficient"):
        identify(np.hstack([W, W[:, :1] * 2.0]), W.sum(axis=1), 1e-8)


@pytest.fixture(scope="module")
def ls_chain(tmp_path_factory):
    root = tmp_path_factory.mktemp("ls")
    code, out, err = in_process(["evaluate", *LS], root)
    assert code == 0, err
    return root


def test_ls_model_npz_predicts_the_compensated_torque(ls_chain):
    import pandas as pd

    train = _artifact(ls_chain, "train")
    model = ParametricModel.load(train / "model.npz")
    with np.load(train / "model.npz") as f:
        assert {"beta", "independent", "dependent", "K", "rank_tol", "viscous", "coulomb",
                "armature", "rel_std", "condition", "robot", "joint_names", "units",
                "output"} <= set(f.files)
    data = pd.read_parquet(_artifact(ls_chain, "collect") / "dataset.parquet")
    cols = [[f"{k}{j}" for j in (1, 2, 3)] for k in ("q", "qd", "qdd", "tau")]
    X = np.hstack([data[c].to_numpy() for c in cols[:3]])
    tau = data[cols[3]].to_numpy()
    pred = model.predict(X)
    # The plant lies inside the parametric class (docs/identification.md): only noise and
    # MuJoCo's soft Coulomb constraint near q̇ = 0 remain.
    assert pred.shape == tau.shape and np.sqrt(np.mean((pred - tau) ** 2)) < 0.1
    with pytest.raises(ValueError):
        model.predict(X[:, :6])


def test_evaluate_takes_the_ls_model(ls_chain):
    import json

    meta = json.loads((_artifact(ls_chain, "evaluate") / "meta.json").read_text())
    s = meta["summary"]
    assert s["n_components"] is None and np.isfinite(s["torque_nrmse"])
    train = json.loads((_artifact(ls_chain, "train") / "meta.json").read_text())
    assert train["summary"]["n_base"] == 22 and train["summary"]["condition"] > 1


_NO_INERTIAL = re.compile(r"\s*<inertial>\s*<.*?</inertial>", re.S)


@pytest.mark.parametrize("override,fragment", [
    ("train.model=nope", "train.model"),
    ("train.rank_tol=0.5", "rank-deficient"),
    ("plant.damping=-0.05", "plant.damping"),
    ("NO_INERTIAL", "inertia"),  # "no inertial" (LS) or MuJoCo's "mass and inertia"
], ids=["unknown-model", "rank-deficient", "negative-friction", "no-inertials"])
def test_ls_bad_input_is_one_error_line_and_writes_no_model(override, fragment, tmp_path):
    if override == "NO_INERTIAL":
        urdf = tmp_path / "bare.urdf"
        urdf.write_text(_NO_INERTIAL.sub("", (ARM3 / "robot.urdf").read_text()))
        override = f"robot.urdf={urdf}"
    code, out, err = in_process(["train", *LS, override], tmp_path / "out")
    assert code == 2, err
    assert len(error_lines(err)) == 1 and fragment in err and "Traceback" not in err, err
    assert not [d for d in artifact_dirs(tmp_path / "out") if d[0] == "train"]


def test_fourier_optimal_is_rest_to_rest_within_limits_and_raises_log_det(tmp_path):
    import json

    import pandas as pd

    from catalyst_cli.config import compose

    code, out, err = in_process(["train", TINY, "trajectory=fourier_optimal", "train.model=ls"],
                                tmp_path)
    assert code == 0, err
    stage2 = _artifact(tmp_path, "stage2")
    summary = json.loads((stage2 / "meta.json").read_text())["summary"]
    assert summary["objective"] == "logdet" and summary["n_base"] == 22
    assert summary["logdet"] > summary["logdet_start"]
    traj = pd.read_parquet(stage2 / "trajectory.parquet")
    cfg = compose([TINY, "trajectory=fourier_optimal"])
    assert len(traj) == round(cfg.trajectory.t_fin / cfg.trajectory.dt) + 1
    for kind, bound in (("q", None), ("qd", cfg.robot.qd_max), ("qdd", cfg.robot.qdd_max)):
        block = traj[[f"{kind}{j}" for j in (1, 2, 3)]].to_numpy()
        np.testing.assert_allclose(block[[0, -1]], 0.0, atol=1e-8)  # rest to rest
        if bound is None:
            assert np.all(block >= np.array(cfg.robot.q_min)) and np.all(block <= cfg.robot.q_max)
        else:
            assert np.all(np.abs(block) <= np.array(bound))
    # The LS model identifies on it (the base regressor is full rank there).
    train = json.loads((_artifact(tmp_path, "train") / "meta.json").read_text())["summary"]
    assert train["n_base"] == 22 and np.isfinite(train["condition"])


def _default_plant(name: str = "default") -> dict:
    """A plant config's values (they live only in conf/), every effect of plant=realistic off."""
    cfg = resolve_mismatch(  # as composed: plant.mismatch_scale applied and left out
        yaml.safe_load((ROBOTS.parent / "conf" / "plant" / f"{name}.yaml").read_text()))
    return {**{f.name: f.default for f in PlantSpec.__dataclass_fields__.values()
               if f.default is not dataclasses.MISSING}, **cfg}


def _spec(**kw):
    return PlantSpec(**{**_default_plant(), **kw})


def test_realistic_effects_follow_their_closed_forms():
    spec = _spec(sigmoid_phi1=0.3, sigmoid_phi2=8.0, sigmoid_phi3=0.03,
                 ripple_harmonics=[1, 2], ripple_amplitude=[0.1, 0.05], load_friction=0.02,
                 load_friction_velocity=0.05)
    q, qd, tau = np.array([0.4, -0.2, 1.0]), np.array([0.5, -1.0, 0.0]), np.array([2., -5., 1.])
    sig = 0.3 / (1 + np.exp(-8.0 * (qd + 0.03))) - 0.3 / (1 + np.exp(-8.0 * 0.03))
    ripple = 0.1 * np.sin(q) + 0.05 * np.sin(2 * q)
    load = 0.02 * np.abs(tau) * np.tanh(qd / 0.05)
    np.testing.assert_allclose(spec.effect_torque(q, qd, tau), sig + ripple + load, rtol=1e-12)
    assert spec.has_effects and not _spec().has_effects  # plant=default has none
    rest = _spec(sigmoid_phi1=0.3, sigmoid_phi2=8.0, sigmoid_phi3=0.03)
    assert np.all(rest.effect_torque(q, np.zeros(3), tau) == 0.0)  # Gaz form: zero at rest


@pytest.mark.parametrize("override,fragment", [
    ("plant.sigmoid_phi1=-0.3", "plant.sigmoid_phi1"),
    ("plant.load_friction=-0.01", "plant.load_friction"),
], ids=["negative-sigmoid", "negative-load-friction"])
def test_realistic_plant_refuses_negative_friction(override, fragment, tmp_path):
    code, out, err = in_process(["collect", TINY, "trajectory=cubic", "plant=realistic", override],
                                tmp_path / "out")
    assert code == 2 and len(error_lines(err)) == 1 and fragment in err, err
    assert not (tmp_path / "out").exists() or not artifact_dirs(tmp_path / "out")


def test_realistic_plant_changes_the_data_and_default_does_not_change(tmp_path):
    import pandas as pd

    frames = {}
    for plant in ("default", "realistic"):
        code, out, err = in_process(["collect", TINY, "trajectory=cubic", f"plant={plant}"],
                                    tmp_path / plant)
        assert code == 0, err
        frames[plant] = pd.read_parquet(_artifact(tmp_path / plant, "collect") / "dataset.parquet")
    tau = [frames[p][[f"tau{j}" for j in (1, 2, 3)]].to_numpy() for p in frames]
    assert np.abs(tau[0] - tau[1]).max() > 0.05  # the effects reach the recorded torque

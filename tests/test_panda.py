"""The Franka Emika Panda (robots/panda): its MJCF against Pinocchio on its URDF, joint locking
against the full model, its friction and its configs."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest
from numpy.testing import assert_allclose

from catalyst_cli.config import compose
from catalyst_cli.errors import BadInput
from catalyst_cli.sim import Plant, PlantSpec, RobotModel

try:  # the independent oracle; a dependency of the package (train.model=ls)
    import pinocchio as pin
except ImportError:
    pin = None
needs_pinocchio = pytest.mark.skipif(pin is None, reason="pinocchio is not installed")

ROOT = Path(__file__).resolve().parents[1]
PANDA = ROOT / "robots" / "panda"
Q_MIN = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
Q_MAX = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])


@pytest.fixture(scope="module")
def pinocchio_model():
    if pin is None:
        pytest.skip("pinocchio is not installed")
    model = pin.buildModelFromUrdf(str(PANDA / "robot.urdf"))
    return model, model.createData()


def pin_mass(model, data, q):
    out = []
    for qi in q:
        m = pin.crba(model, data, qi).copy()
        out.append(np.triu(m) + np.triu(m, 1).T)  # crba fills the upper triangle
    return np.array(out)


def pin_rnea(model, data, q, qd, qdd):
    return np.array([pin.rnea(model, data, *x).copy() for x in zip(q, qd, qdd)])


def states(n, seed, q_min=Q_MIN, q_max=Q_MAX):
    rng = np.random.default_rng(seed)
    q = rng.uniform(q_min, q_max, size=(n, len(q_min)))
    return q, rng.normal(scale=1.5, size=q.shape), rng.normal(scale=8.0, size=q.shape)


def test_mjcf_agrees_with_pinocchio_on_the_urdf(pinocchio_model):
    model, data = pinocchio_model
    plant_model = RobotModel.from_file(PANDA / "robot.xml")
    assert plant_model.joint_names == [f"panda_joint{j}" for j in range(1, 8)]
    assert_allclose(plant_model.q_range, np.column_stack([Q_MIN, Q_MAX]))
    q, qd, qdd = states(200, 0)
    assert_allclose(plant_model.mass_matrix(q), pin_mass(model, data, q), rtol=0, atol=1e-10)
    zero = np.zeros_like(q)
    assert_allclose(plant_model.bias(q, qd), pin_rnea(model, data, q, qd, zero), rtol=0, atol=1e-10)
    assert_allclose(plant_model.inverse_dynamics(q, qd, qdd), pin_rnea(model, data, q, qd, qdd),
                    rtol=0, atol=1e-10)
    # The published masses (Gaz et al. 2019) reached the plant at full precision.
    masses = mujoco.MjModel.from_xml_path(str(PANDA / "robot.xml")).body_mass[1:]
    assert_allclose(masses, [4.970684, 0.646926, 3.228604, 3.587895, 1.225946, 1.666555,
                             0.735522], rtol=0, atol=0)


LOCK = {"1": 0.3, "3": -0.5, "5": 0.7, "7": 1.1}
FREE = [1, 3, 5]  # 0-based: joints 2, 4, 6


def full_states(q_free, qd_free=None):
    q = np.tile([LOCK.get(str(j + 1), 0.0) for j in range(7)], (len(q_free), 1))
    q[:, FREE] = q_free
    qd = np.zeros_like(q)
    if qd_free is not None:
        qd[:, FREE] = qd_free
    return q, qd


@pytest.mark.parametrize("name", ["robot.urdf", "robot.xml"])
def test_locked_model_is_the_full_model_held_at_the_locked_angles(name, pinocchio_model):
    model, data = pinocchio_model
    locked = RobotModel.from_file(PANDA / name, LOCK)
    assert locked.dof == 3 and locked.joint_names == ["panda_joint2", "panda_joint4", "panda_joint6"]
    q_free, qd_free, _ = states(60, 1, Q_MIN[FREE], Q_MAX[FREE])
    q, qd = full_states(q_free, qd_free)
    m_full = pin_mass(model, data, q)
    assert_allclose(locked.mass_matrix(q_free), m_full[:, FREE][:, :, FREE], rtol=0, atol=1e-10)
    # Gravity and the coupling of the held links act on the free joints as in the full arm.
    bias = pin_rnea(model, data, q, qd, np.zeros_like(q))
    assert_allclose(locked.bias(q_free, qd_free), bias[:, FREE], rtol=0, atol=1e-10)


def test_a_locked_joint_never_moves_in_the_plant(pinocchio_model):
    model, data = pinocchio_model
    spec = PlantSpec.from_dict(compose(("plant=exact",)).plant)
    plant = Plant(PANDA / "robot.xml", spec, LOCK)
    assert plant.dof == plant.model.nu == 3  # the held joints have no dof and no motor
    # Free fall from a state of the free joints: their accelerations are those of the full arm
    # with the locked joints held (q̈_locked = 0): M_ff q̈_f = τ_f − b_f.
    q_free, qd_free, _ = states(20, 2, Q_MIN[FREE], Q_MAX[FREE])
    q, qd = full_states(q_free, qd_free)
    for i in range(len(q)):
        plant.data.qpos[:], plant.data.qvel[:], plant.data.ctrl[:] = q_free[i], qd_free[i], 0.0
        mujoco.mj_forward(plant.model, plant.data)
        m = pin_mass(model, data, q[i:i + 1])[0][np.ix_(FREE, FREE)]
        b = pin_rnea(model, data, q[i:i + 1], qd[i:i + 1], np.zeros((1, 7)))[0][FREE]
        assert_allclose(plant.data.qacc, np.linalg.solve(m, -b), rtol=1e-9, atol=1e-9)


def test_panda_configs_compose_with_free_joint_lists():
    full = compose(("robot=panda",))
    assert list(full.robot.q_min) == list(Q_MIN) and full.robot.locked_joints is None
    pitch = compose(("robot=panda_pitch",))
    assert dict(pitch.robot.locked_joints) == {"1": 0.0, "3": 0.0, "5": 0.0, "7": 0.0}
    assert list(pitch.robot.q_min) == list(Q_MIN[FREE])
    assert list(pitch.robot.qdd_max) == [7.5, 12.5, 20.0]
    # The evaluation's per-joint gains follow the robot's free joints.
    assert list(pitch.evaluate.kd) == [20.0, 10.0, 3.0]
    assert list(full.evaluate.kd) == [20.0, 20.0, 10.0, 10.0, 3.0, 3.0, 1.5]
    # The same lock given on the command line on the 7-joint robot.
    cli = compose(("robot=panda", "robot.locked_joints={1:0.0,3:0.0,5:0.0,7:0.0}"))
    assert list(cli.robot.q_max) == list(pitch.robot.q_max)


@pytest.mark.parametrize("lock, message", [
    ("{9:0.0}", "joint 9 is not one of the robot's joints 1..7"),
    ("{4:0.5}", r"robot.locked_joints\[4\] = 0.5 lies outside"),
    ("{1:0,2:0,3:0,4:-1,5:0,6:1,7:0}", "locks every joint"),
])
def test_bad_locks_are_bad_input(lock, message):
    with pytest.raises(BadInput, match=message):
        compose(("robot=panda", f"robot.locked_joints={lock}"))


def test_realistic_plant_takes_the_panda_s_published_friction():
    plant = compose(("plant=realistic", "robot=panda_pitch")).plant
    # Gaz et al. 2019, joints 2, 4 and 6.
    phi1, phi2, phi3 = [0.87224, 1.2794, 0.30301], [9.0657, 5.5903, 17.133], [0.025882, 0.036194,
                                                                            -0.021047]
    assert (list(plant.sigmoid_phi1), list(plant.sigmoid_phi2), list(plant.sigmoid_phi3)) == \
        (phi1, phi2, phi3)
    spec = PlantSpec.from_dict({k: v for k, v in plant.items() if not k.startswith(("ripple",
                                                                                    "load"))})
    qd = np.array([0.4, -1.0, 2.0])
    tau = spec.effect_torque(np.zeros(3), qd, np.zeros(3))
    for j in range(3):
        sigmoid = phi1[j] / (1 + np.exp(-phi2[j] * (qd[j] + phi3[j])))
        assert tau[j] == pytest.approx(sigmoid - phi1[j] / (1 + np.exp(-phi2[j] * phi3[j])))
    # The paper's arm keeps the generic values.
    generic = compose(("plant=realistic",)).plant
    assert (generic.sigmoid_phi1, generic.sigmoid_phi2, generic.sigmoid_phi3) == (0.3, 8.0, 0.03)


@needs_pinocchio
def test_the_ls_regressor_of_a_locked_arm_gives_the_locked_plants_torques():
    # Pinocchio's reduced model (the LS regressor) against MuJoCo's locked model (the plant's
    # dynamics): Y(q, qd, qdd) theta of the free joints equals the locked model's inverse dynamics.
    from catalyst_cli.sim.regressor import InertialRegressor

    locked = {int(j): a for j, a in LOCK.items()}
    cad = RobotModel.from_file(PANDA / "robot.urdf", LOCK)
    reg = InertialRegressor.for_robot(cad, locked)
    assert reg.dof == 3 and reg.joint_names == cad.joint_names
    q, qd, qdd = states(50, 4, Q_MIN[FREE], Q_MAX[FREE])
    assert_allclose(reg(q, qd, qdd) @ reg.theta, cad.inverse_dynamics(q, qd, qdd), rtol=0,
                    atol=1e-10)
    assert_allclose(reg.bias(q, qd), cad.bias(q, qd), rtol=0, atol=1e-10)


@needs_pinocchio
def test_ls_identifies_the_locked_panda_exactly_on_the_exact_plant(tmp_path):
    # On plant=exact the plant is the CAD model (no friction, no noise), so the identified
    # model fits the training torques as well as on the paper's arm, whose same tiny run gives
    # an nRMSE of 5e-4 (what is left comes from the dataset, not the model: the regressor
    # itself matches the locked plant to 1e-10, above); and the model loads for evaluation.
    import json

    from reliability_tools import in_process

    args = ("robot=panda_pitch", "experiment=tiny", "trajectory=cubic", "trajectory.t_fin=5",
            "plant=exact", "train.model=ls", "n_jobs=1")
    code, _, err = in_process(["train", *args], tmp_path)
    assert code == 0, err
    (meta,) = [json.loads(p.read_text()) for p in (tmp_path / "train").glob("*/meta.json")]
    assert meta["summary"]["train_nrmse"] < 1e-2
    assert meta["summary"]["n_base"] < 10 * 3 + 3 * 3  # base set of the 3 free joints' columns
    code, _, err = in_process(["evaluate", *args, "evaluate.t_fin=4"], tmp_path)
    assert code == 0, err

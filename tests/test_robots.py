"""Every robot in robots/: it compiles, steps cleanly, has its README and config; the paper's arm
has the inertia structure the paper relies on; broken robot files are refused clearly."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest
import yaml
from numpy.testing import assert_allclose

from catalyst_cli.config.axes import resolve_mismatch
from catalyst_cli.errors import BadInput
from catalyst_cli.sim import Plant, PlantSpec, RobotModel, dependent_joints

ROOT = Path(__file__).resolve().parents[1]
ROBOTS = sorted(p for p in (ROOT / "robots").iterdir() if p.is_dir())
ARM = ROOT / "robots" / "yaw_pitch_pitch"
EXACT_PLANT = yaml.safe_load((ROOT / "conf" / "plant" / "exact.yaml").read_text())


def robot_conf(name: str) -> dict:
    return yaml.safe_load((ROOT / "conf" / "robot" / f"{name}.yaml").read_text())


def test_there_are_robots():
    assert ARM in ROBOTS and (ROOT / "robots" / "README.md").is_file()


@pytest.mark.parametrize("robot", ROBOTS, ids=lambda p: p.name)
def test_robot_folder_is_complete(robot):
    for name in ("README.md", "robot.xml", "robot.urdf"):
        assert (robot / name).is_file(), f"{robot.name} lacks {name}"
    conf = robot_conf(robot.name)
    assert conf["name"] == robot.name
    assert (ROOT / conf["urdf"]).resolve() == robot / "robot.urdf"
    assert (ROOT / conf["mjcf"]).resolve() == robot / "robot.xml"
    model = RobotModel.from_file(robot / "robot.xml")
    for key in ("q_min", "q_max", "qd_max", "qdd_max"):
        assert len(conf[key]) == model.dof, key
    assert np.all(np.asarray(conf["qd_max"]) > 0) and np.all(np.asarray(conf["qdd_max"]) > 0)
    # The configured range of motion lies inside the range the files declare.
    assert np.all(np.asarray(conf["q_min"]) >= model.q_range[:, 0] - 1e-12)
    assert np.all(np.asarray(conf["q_max"]) <= model.q_range[:, 1] + 1e-12)


@pytest.mark.parametrize("robot", ROBOTS, ids=lambda p: p.name)
def test_robot_steps_without_warnings(robot):
    # As written (limits on), under gravity with zero torque: the arm falls onto its limits.
    model = mujoco.MjModel.from_xml_path(str(robot / "robot.xml"))
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data, 2000)
    assert all(w.number == 0 for w in data.warning), [w.number for w in data.warning]
    assert np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))
    # And as the default plant, holding the start pose with the nominal gravity torque.
    spec = PlantSpec.from_dict(resolve_mismatch(
        yaml.safe_load((ROOT / "conf/plant/default.yaml").read_text())))
    plant = Plant(robot / "robot.xml", spec)
    nominal = RobotModel.from_file(robot / "robot.urdf")
    data = plant.data
    data.ctrl[:] = nominal.bias(data.qpos[None, :], data.qvel[None, :])[0]
    mujoco.mj_step(plant.model, data, 1000)
    assert all(w.number == 0 for w in data.warning)
    assert np.all(np.isfinite(data.qpos))


@pytest.mark.parametrize("robot", ROBOTS, ids=lambda p: p.name)
def test_urdf_and_mjcf_describe_the_same_robot(robot):
    urdf, mjcf = RobotModel.from_file(robot / "robot.urdf"), RobotModel.from_file(robot / "robot.xml")
    assert urdf.joint_names == mjcf.joint_names
    assert_allclose(urdf.q_range, mjcf.q_range)
    rng = np.random.default_rng(0)
    q = rng.uniform(urdf.q_range[:, 0], urdf.q_range[:, 1], size=(100, urdf.dof))
    qd = rng.normal(scale=2.0, size=q.shape)
    assert_allclose(urdf.mass_matrix(q), mjcf.mass_matrix(q), rtol=1e-10, atol=1e-12)
    assert_allclose(urdf.bias(q, qd), mjcf.bias(q, qd), rtol=1e-10, atol=1e-10)


# --------------------------------------------------------------- the paper's 3-DoF arm


@pytest.fixture(scope="module")
def arm():
    return RobotModel.from_file(ARM / "robot.urdf")


def test_arm_inertia_is_spd_and_independent_of_q1(arm):
    g = np.linspace(-1.5, 1.5, 13)
    q23 = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2)
    q = np.column_stack([np.zeros(len(q23)), q23])
    M = arm.mass_matrix(q)
    assert_allclose(M, np.swapaxes(M, 1, 2), atol=1e-14)
    assert np.min(np.linalg.eigvalsh(M)) > 1e-3
    for q1 in (-1.5, 0.7, 1.5):
        assert_allclose(arm.mass_matrix(q + [q1, 0, 0]), M, rtol=1e-12, atol=1e-14)
    assert dependent_joints(arm, [-1.5] * 3, [1.5] * 3) == [1, 2]


def test_arm_inertia_matches_its_readme_numbers(arm):
    # Pitch inertias from the README table by the parallel-axis theorem (y axis, q = 0):
    # M33 = Iyy3 + m3 (0.17^2) ; M22 = Iyy2 + m2 0.22^2 + M33-part at distance 0.40 + 0.17.
    M = arm.mass_matrix(np.zeros((1, 3)))[0]
    assert_allclose(M[2, 2], 0.032 + 3.0 * 0.17**2, rtol=1e-12)
    assert_allclose(M[1, 1], 0.060 + 4.0 * 0.22**2 + 0.032 + 3.0 * 0.57**2, rtol=1e-12)
    assert_allclose(M[1, 2], 0.032 + 3.0 * 0.17 * 0.57, rtol=1e-12)


def test_arm_inertia_varies_and_couples(arm):
    q = np.random.default_rng(1).uniform(-1.5, 1.5, size=(400, 3))
    M = arm.mass_matrix(q)
    m11 = M[:, 0, 0]
    assert m11.max() / m11.min() > 10          # yaw inertia: arm upright vs stretched out
    assert np.ptp(M[:, 1, 2]) > 0.1            # elbow coupling M23 follows cos(q3)
    # The 1 cm lateral COM offset and I_yz of link 3 couple yaw with the pitch joints, weakly.
    for i, j in ((0, 1), (0, 2)):
        assert 1e-3 < np.max(np.abs(M[:, i, j])) < 0.05


# ------------------------------------------------------------------- broken robot files

BROKEN_MJCF = {
    "malformed": (lambda s: s[:400], "malformed XML"),
    "non_pd_inertia": (lambda s: s.replace('fullinertia="0.060 0.060 0.008 0 0 0"',
                                           'fullinertia="0.060 0.060 0.008 0.1 0 0"'),
                       r"link2: inertia tensor is not positive definite \(principal moments "
                       r"-0.04, 0.008, 0.16 kg m\^2\)"),
    "triangle_inequality": (lambda s: s.replace('fullinertia="0.060 0.060 0.008 0 0 0"',
                                                'fullinertia="0.010 0.010 0.030 0 0 0"'),
                            r"link2: inertia breaks the triangle inequality: Ixx \+ Iyy"),
    "zero_mass": (lambda s: s.replace('mass="4.0"', 'mass="0"'),
                  r"link2: mass 0.0 kg must be positive"),
    "no_range": (lambda s: s.replace('<joint name="joint2" axis="0 1 0" range="-1.5 1.5"/>',
                                     '<joint name="joint2" axis="0 1 0"/>'),
                 "joint joint2 has no range"),
    "inverted_range": (lambda s: s.replace('name="joint2" axis="0 1 0" range="-1.5 1.5"',
                                           'name="joint2" axis="0 1 0" range="1.5 -1.5"'),
                       r"joint joint2 range min \(1.5\) must be below max \(-1.5\)"),
    "ball_joint": (lambda s: s.replace('<joint name="joint2" axis="0 1 0" range="-1.5 1.5"/>',
                                       '<joint name="joint2" type="ball" range="0 1"/>'),
                   "ball joint; only hinge and slide"),
}


@pytest.mark.parametrize("case", sorted(BROKEN_MJCF))
def test_broken_mjcf_is_bad_input(case, tmp_path):
    edit, pattern = BROKEN_MJCF[case]
    path = tmp_path / f"{case}.xml"
    text = edit((ARM / "robot.xml").read_text())
    assert text != (ARM / "robot.xml").read_text()
    path.write_text(text)
    with pytest.raises(BadInput, match=pattern) as exc:
        RobotModel.from_file(path)
    message = str(exc.value)
    assert "\n" not in message and str(path) in message


def test_broken_urdf_and_missing_files_are_bad_input(tmp_path):
    text = (ARM / "robot.urdf").read_text()
    cases = {
        "continuous.urdf": (text.replace('<joint name="joint3" type="revolute">',
                                         '<joint name="joint3" type="continuous">'),
                            "joint joint3 has no range"),
        "non_pd.urdf": (text.replace('izz="0.008" ixy="0"', 'izz="0.008" ixy="0.1"'),
                        "link2: inertia tensor is not positive definite"),
        "robot.txt": (text, "unknown extension"),
    }
    for name, (body, pattern) in cases.items():
        (tmp_path / name).write_text(body)
        with pytest.raises(BadInput, match=pattern):
            RobotModel.from_file(tmp_path / name)
    with pytest.raises(BadInput, match="no such file"):
        RobotModel.from_file(tmp_path / "absent.urdf")
    with pytest.raises(BadInput, match="no such file"):
        Plant(tmp_path / "absent.xml", PlantSpec.from_dict(EXACT_PLANT))

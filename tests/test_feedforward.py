"""The full feedforward (PPLM + CAD Coriolis/centrifugal and gravity), checked against MuJoCo.

Oracles: MuJoCo's inverse dynamics of the plant (MJCF, `plant=exact`) for a model whose PPLM part
is exactly M(q0) q̈; `PPLM.predict` for the learnt part; `qfrc_bias` of a forward pass on the URDF
compiled here, for the CAD part.
"""

from __future__ import annotations

import warnings

import mujoco
import numpy as np
import pytest

from catalyst_cli import Feedforward, PPLM
from catalyst_cli.config import compose, resolve_path
from catalyst_cli.errors import BadInput
from catalyst_cli.sim import Plant, PlantSpec, RobotModel, column_units
from catalyst_cli.configured import plain
from catalyst_cli.models.metadata import MODEL_OUTPUT

ROBOT = "yaw_pitch_pitch"


@pytest.fixture(scope="module")
def cfg():
    return compose((f"robot={ROBOT}", "plant=exact"))


@pytest.fixture(scope="module")
def urdf_model(cfg):
    return RobotModel.from_file(resolve_path(cfg.robot.urdf))


def metadata(robot_model, robot=ROBOT):
    return {"robot": robot, "joint_names": robot_model.joint_names,
            "units": column_units(robot_model), "output": MODEL_OUTPUT}


def linear_model(A: np.ndarray, B: np.ndarray) -> PPLM:
    """A one-component GMR whose prediction is exactly A x + B (Eq. 4 with h = 1)."""
    dy, dx = A.shape
    Sxx = np.eye(dx)
    cov = np.block([[Sxx, Sxx @ A.T], [A @ Sxx, A @ Sxx @ A.T + 1e-3 * np.eye(dy)]])
    mu_x = np.zeros(dx)
    means = np.concatenate([mu_x, A @ mu_x + B])[None, :]
    return PPLM.from_arrays(np.ones(1), means, cov[None], dx, eig_floor=0)


def states(rng, n, dof=3):
    return (rng.uniform(-1.2, 1.2, (n, dof)), rng.uniform(-4, 4, (n, dof)),
            rng.uniform(-25, 25, (n, dof)))


def test_exact_model_equals_mujoco_inverse_dynamics_of_the_exact_plant(cfg, urdf_model,
                                                                        tmp_path):
    plant = Plant(resolve_path(cfg.robot.mjcf), PlantSpec.from_dict(plain(cfg.plant)))
    m = plant.model
    d = mujoco.MjData(m)
    rng = np.random.default_rng(0)
    Q, QD, QDD = states(rng, 6)
    for q0, qd, qdd in zip(Q, QD, QDD):
        d.qpos[:] = q0
        mujoco.mj_forward(m, d)
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M)
        # The PPLM part of an exact model at q0: M(q0) q̈ (Eq. 6 with N = 0).
        A = np.hstack([np.zeros((3, 6)), M])
        path = tmp_path / "exact.npz"
        linear_model(A, np.zeros(3)).save(path, metadata(urdf_model))
        ff = Feedforward.load(path, robot=ROBOT)
        d.qpos[:], d.qvel[:], d.qacc[:] = q0, qd, qdd
        mujoco.mj_inverse(m, d)
        np.testing.assert_allclose(ff(q0, qd, qdd), d.qfrc_inverse, rtol=1e-9, atol=1e-9)


def test_pieces_equal_pplm_predict_and_mujoco_bias(cfg, urdf_model, tmp_path):
    rng = np.random.default_rng(1)
    Q, QD, QDD = states(rng, 400)
    X = np.hstack([Q, QD, QDD])
    Y = 0.3 * QDD + np.sin(Q) + 0.05 * QD
    model = PPLM(n_components=3, random_state=0, max_iter=30).fit(X, Y)
    path = tmp_path / "model.npz"
    model.save(path, metadata(urdf_model))
    ff = Feedforward.load(path)  # the robot named in the file
    assert ff.robot == ROBOT
    raw = mujoco.MjModel.from_xml_path(str(resolve_path(cfg.robot.urdf)))
    raw.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
    data = mujoco.MjData(raw)
    for i in range(0, 400, 37):
        data.qpos[:], data.qvel[:] = Q[i], QD[i]
        mujoco.mj_forward(raw, data)
        np.testing.assert_allclose(ff.bias(Q[i], QD[i]), data.qfrc_bias, rtol=1e-12, atol=1e-12)
        assert np.array_equal(ff.pplm(Q[i], QD[i], QDD[i]), model.predict_one(X[i]))
        np.testing.assert_allclose(ff(Q[i], QD[i], QDD[i]), model.predict(X[i:i + 1])[0]
                                   + data.qfrc_bias, rtol=1e-12, atol=1e-12)
    # a batch equals the calls made state by state
    batch = ff(Q, QD, QDD)
    one = np.array([ff(q, qd, qdd) for q, qd, qdd in zip(Q, QD, QDD)])
    np.testing.assert_allclose(batch, one, rtol=1e-12, atol=1e-12)


def test_refuses_a_model_of_another_robot(urdf_model, tmp_path):
    model = linear_model(np.ones((3, 9)), np.zeros(3))
    cases = {
        "robot": ({**metadata(urdf_model), "robot": "panda"}, "has robot 'panda'"),
        "joints": ({**metadata(urdf_model), "joint_names": ["a", "b", "c"]}, "has joint_names"),
        "units": ({**metadata(urdf_model), "units": ["deg"] * 12}, "has units"),
    }
    for name, (meta, message) in cases.items():
        path = tmp_path / f"{name}.npz"
        model.save(path, meta)
        with pytest.raises(BadInput, match=message):
            Feedforward.load(path, robot=ROBOT)
    four = linear_model(np.ones((4, 12)), np.zeros(4))  # a 4-DoF model on the 3-DoF arm
    four.save(tmp_path / "four.npz", {"robot": ROBOT})
    with pytest.raises(BadInput, match="maps 12 inputs to 4 outputs"):
        Feedforward.load(tmp_path / "four.npz", robot=ROBOT)
    with pytest.raises(BadInput, match="robot/nonexistent|nonexistent"):
        Feedforward.load(tmp_path / "four.npz", robot="nonexistent")


def test_older_model_without_metadata_still_loads(urdf_model, tmp_path):
    model = linear_model(np.ones((3, 9)), np.zeros(3))
    path = tmp_path / "old.npz"
    np.savez(path, weights=model.weights_, means=model.means_, covariances=model.covariances_,
             n_inputs=np.int64(9))  # the four arrays the file held before the metadata
    assert PPLM.load(path).metadata_ == {}
    with pytest.raises(BadInput, match="names no robot"):
        Feedforward.load(path)
    with pytest.warns(UserWarning, match="carries no robot metadata"):
        ff = Feedforward.load(path, robot=ROBOT)
    assert ff(np.zeros(3), np.zeros(3), np.zeros(3)).shape == (3,)


def test_bad_metadata_is_refused_on_load(tmp_path):
    model = linear_model(np.ones((3, 9)), np.zeros(3))
    arrays = model.to_arrays()
    np.savez(tmp_path / "m.npz", **arrays, units=np.array(["rad"] * 5))
    with pytest.raises(ValueError, match="one unit per column"):
        PPLM.load(tmp_path / "m.npz")
    np.savez(tmp_path / "n.npz", **arrays, robot=np.arange(3))
    with pytest.raises(ValueError, match="robot must be a string"):
        PPLM.load(tmp_path / "n.npz")
    with pytest.raises(ValueError, match="unknown"):
        model.to_arrays({"colour": "red"})


def test_train_writes_the_metadata(cheap_chain):
    root, first, _ = cheap_chain
    assert first["train"][0] == 0, first["train"][2]
    (path,) = root.glob("train/*/model.npz")
    with np.load(path, allow_pickle=False) as data:
        assert str(data["robot"]) == ROBOT
        assert [str(v) for v in data["units"]] == (["rad"] * 3 + ["rad/s"] * 3
                                                   + ["rad/s^2"] * 3 + ["N m"] * 3)
        assert "C^(q, qd) qd" in str(data["output"])
    urdf = RobotModel.from_file(resolve_path(compose(()).robot.urdf))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ff = Feedforward.load(path)
    assert PPLM.load(path).metadata_["joint_names"] == urdf.joint_names
    assert ff(np.zeros(3), np.zeros(3), np.zeros(3)).shape == (3,)


def test_every_kind_names_itself_and_loads_back_bound_to_its_robot(cheap_chain, tmp_path):
    import shutil

    from reliability_tools import CHEAP, in_process

    from catalyst_cli import models

    root, _, _ = cheap_chain
    store = tmp_path / "store"
    shutil.copytree(root, store)
    for kind in ("cad", "ls"):
        code, _, err = in_process(["train", *CHEAP, f"train.model={kind}", "--quiet"], store)
        assert code == 0, err
    paths = {models.kind_of(p): p for p in store.glob("train/*/model.npz")}
    assert set(paths) == {"pplm", "ls", "cad"}
    with np.load(paths["pplm"], allow_pickle=False) as data:
        assert (str(data["kind"]), str(data["target"])) == ("pplm", "paper")
    for kind in ("ls", "cad"):
        with pytest.raises(ValueError, match=f"holds a {kind} model.*Feedforward.load"):
            PPLM.load(paths[kind])
    urdf = RobotModel.from_file(resolve_path(compose(()).robot.urdf))
    rng = np.random.default_rng(3)
    q, qd, qdd = (rng.uniform(-b, b, (5, 3)) for b in (1.0, 2.0, 10.0))
    # CAD only: M̂(q) q̈ + Ĉq̇ + ĝ is the URDF's own inverse dynamics (the oracle)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # every kind carries its robot metadata
        cad = Feedforward.load(paths["cad"])
        ls = Feedforward.load(paths["ls"])
    np.testing.assert_allclose(cad(q, qd, qdd), urdf.inverse_dynamics(q, qd, qdd), rtol=1e-9,
                               atol=1e-9)
    np.testing.assert_allclose(cad(q[0], qd[0], qdd[0]), cad(q, qd, qdd)[0], rtol=0, atol=1e-12)
    # LS: its own prediction plus the same CAD terms
    model = models.load(paths["ls"], compose(()))
    np.testing.assert_allclose(ls(q, qd, qdd),
                               model.predict(np.hstack([q, qd, qdd])) + urdf.bias(q, qd),
                               rtol=1e-12, atol=1e-12)


def test_a_file_of_no_known_kind_is_one_clear_error(tmp_path):
    from catalyst_cli import models

    np.savez(tmp_path / "m.npz", kind=np.array("spline"))
    with pytest.raises(ValueError, match="kind .*spline.* is none of pplm, ls, ls_pplm, ls_consistent, cad, oracle"):
        models.kind_of(tmp_path / "m.npz")
    (tmp_path / "x.npz").write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="cannot read model file"):
        models.kind_of(tmp_path / "x.npz")

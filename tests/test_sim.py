"""sim/: rigid-body read-outs against closed forms, the plant's effects, and the controllers."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import yaml
from numpy.testing import assert_allclose

from catalyst_cli.config.axes import resolve_mismatch
from catalyst_cli.errors import BadInput, RuntimeFailure
from catalyst_cli.sim import (
    Plant,
    PlantSpec,
    RobotModel,
    SimulationDiverged,
    dependent_joints,
    run_computed_torque,
    run_feedforward_tracking,
)
from catalyst_cli.sim.plant import EFFECT_KEYS

ROOT = Path(__file__).resolve().parents[1]
ARM = ROOT / "robots" / "yaw_pitch_pitch"
DT = 1e-3

# Planar pitch-pitch arm: link i has mass m_i, COM c_i along the link, inertia I_i about its COM
# for the pitch axis (y); gravity along -z, q = 0 points up.
L1, M1, C1, I1 = 0.5, 2.0, 0.2, 0.05
M2, C2, I2 = 1.5, 0.3, 0.02
PLANAR = f"""
<mujoco model="planar2">
  <compiler angle="radian" inertiafromgeom="false"/>
  <option gravity="0 0 -9.81"/>
  <worldbody>
    <body name="l1">
      <joint name="j1" type="hinge" axis="0 1 0" range="-3 3"/>
      <inertial pos="0 0 {C1}" mass="{M1}" diaginertia="{I1} {I1} 0.001"/>
      <body name="l2" pos="0 0 {L1}">
        <joint name="j2" type="hinge" axis="0 1 0" range="-3 3"/>
        <inertial pos="0 0 {C2}" mass="{M2}" diaginertia="{I2} {I2} 0.001"/>
      </body>
    </body>
  </worldbody>
  <actuator><motor joint="j1"/><motor joint="j2"/></actuator>
</mujoco>
"""


def planar_closed_form(q):
    """M(q) and g(q) of the planar arm (textbook two-link result), q : (n, 2)."""
    c2 = np.cos(q[:, 1])
    m11 = I1 + I2 + M1 * C1**2 + M2 * (L1**2 + C2**2 + 2 * L1 * C2 * c2)
    m12 = I2 + M2 * (C2**2 + L1 * C2 * c2)
    m22 = np.full_like(c2, I2 + M2 * C2**2)
    M = np.stack([np.stack([m11, m12], -1), np.stack([m12, m22], -1)], -2)
    # A hinge about +y tilts the +z link towards +x, so the COM heights are c cos(q): the
    # potential is V = 9.81 (M1 C1 cos q1 + M2 (L1 cos q1 + C2 cos(q1 + q2))) and g = dV/dq.
    s1, s12 = np.sin(q[:, 0]), np.sin(q.sum(1))
    g2 = -M2 * 9.81 * C2 * s12
    g1 = -(M1 * C1 + M2 * L1) * 9.81 * s1 + g2
    return M, np.stack([g1, g2], -1)


@pytest.fixture(scope="module")
def planar(tmp_path_factory):
    path = tmp_path_factory.mktemp("planar") / "planar.xml"
    path.write_text(PLANAR)
    return path


@pytest.fixture(scope="module")
def nominal():
    return RobotModel.from_file(ARM / "robot.urdf")


def plant_spec(name: str, **changes) -> PlantSpec:
    # as composed: plant.mismatch_scale is applied and left out (config/axes.py)
    cfg = resolve_mismatch(yaml.safe_load((ROOT / "conf" / "plant" / f"{name}.yaml").read_text()))
    cfg.update(changes)
    return PlantSpec.from_dict(cfg)


def smooth_reference(n: int, dof: int, amp=0.6, w0=1.0):
    """Smooth reference q = amp sin²(w t) starting at rest at 0, with exact derivatives."""
    t = np.arange(n)[:, None] * DT
    w = w0 * (1.0 + 0.3 * np.arange(dof))[None, :]
    q = amp * np.sin(w * t) ** 2
    qd = amp * w * np.sin(2 * w * t)
    qdd = 2 * amp * w**2 * np.cos(2 * w * t)
    return q, qd, qdd


# ---------------------------------------------------------------------------- rigid body


def test_mass_matrix_and_gravity_match_closed_form(planar):
    model = RobotModel.from_file(planar)
    q = np.random.default_rng(0).uniform(-3, 3, size=(50, 2))
    M_ref, g_ref = planar_closed_form(q)
    assert_allclose(model.mass_matrix(q), M_ref, rtol=1e-12, atol=1e-12)
    assert_allclose(model.bias(q, np.zeros_like(q)), g_ref, rtol=1e-10, atol=1e-10)


def test_inverse_dynamics_is_M_qdd_plus_bias(nominal):
    rng = np.random.default_rng(1)
    q, qd, qdd = (rng.uniform(-1.5, 1.5, (20, 3)) for _ in range(3))
    M = nominal.mass_matrix(q)
    tau = nominal.inverse_dynamics(q, qd, qdd)
    assert_allclose(tau, np.einsum("nij,nj->ni", M, qdd) + nominal.bias(q, qd), rtol=1e-10,
                    atol=1e-10)


def test_batched_read_outs_equal_per_sample_calls(nominal):
    rng = np.random.default_rng(2)
    q, qd = rng.uniform(-1.5, 1.5, (7, 3)), rng.normal(size=(7, 3))
    M, b = nominal.mass_matrix(q), nominal.bias(q, qd)
    for i in range(len(q)):
        assert_allclose(nominal.mass_matrix(q[i:i + 1])[0], M[i], rtol=0, atol=0)
        assert_allclose(nominal.bias(q[i:i + 1], qd[i:i + 1])[0], b[i], rtol=0, atol=0)


def test_dependent_joints(planar, nominal):
    assert dependent_joints(nominal, [-1.5] * 3, [1.5] * 3) == [1, 2]
    assert dependent_joints(RobotModel.from_file(planar), [-3, -3], [3, 3]) == [1]


def test_shape_and_argument_errors(nominal):
    with pytest.raises(ValueError, match=r"shape \(n, 3\)"):
        nominal.mass_matrix(np.zeros((4, 2)))
    with pytest.raises(ValueError, match="must be below"):
        dependent_joints(nominal, [0, 0, 0], [1, 0, 1])


# ------------------------------------------------------------------------------- plant


def test_plant_configs_have_the_same_keys_and_parse():
    keys = {name: set(yaml.safe_load((ROOT / "conf/plant" / f"{name}.yaml").read_text()))
            for name in ("default", "exact")}
    required = {f.name for f in dataclasses.fields(PlantSpec)} - set(EFFECT_KEYS)
    # default.yaml alone holds the regime axis plant.mismatch_scale, resolved when composed
    assert keys["default"] - {"mismatch_scale"} == keys["exact"] == required
    assert not plant_spec("exact").has_noise and plant_spec("default").has_noise


def test_plant_spec_rejects_bad_entries():
    cfg = yaml.safe_load((ROOT / "conf/plant/exact.yaml").read_text())
    with pytest.raises(BadInput, match="unknown keys"):
        PlantSpec.from_dict({**cfg, "stiction": 1.0})
    with pytest.raises(BadInput, match="lacks keys"):
        PlantSpec.from_dict({k: v for k, v in cfg.items() if k != "damping"})
    with pytest.raises(BadInput, match="integrator"):
        PlantSpec.from_dict({**cfg, "integrator": "leapfrog"})
    with pytest.raises(BadInput, match="non-negative"):
        PlantSpec.from_dict({**cfg, "damping": [0.1, -0.1, 0.0]})
    with pytest.raises(BadInput, match="3 joints"):
        Plant(ARM / "robot.xml", PlantSpec.from_dict({**cfg, "damping": [0.1, 0.1]}))


def test_plant_effects_reach_the_model(nominal):
    exact = Plant(ARM / "robot.xml", plant_spec("exact"))
    spec = plant_spec("exact", damping=[0.1, 0.2, 0.3], frictionloss=0.05, armature=0.01,
                      mass_scale=1.1)
    plant = Plant(ARM / "robot.xml", spec)
    assert_allclose(plant.model.dof_damping, [0.1, 0.2, 0.3])
    assert_allclose(plant.model.dof_frictionloss, 0.05)
    q = np.random.default_rng(3).uniform(-1.5, 1.5, (10, 3))
    # Every moving link 10 % heavier: M scales by 1.1, then armature adds to the diagonal.
    M_plant = plant.rigid_body_model().mass_matrix(q)
    assert_allclose(M_plant, 1.1 * nominal.mass_matrix(q) + 0.01 * np.eye(3), rtol=1e-10)
    assert_allclose(exact.rigid_body_model().mass_matrix(q), nominal.mass_matrix(q),
                    rtol=1e-12)


def test_payload_adds_its_gravity_torque(nominal):
    spec = plant_spec("exact", payload_mass=0.5, payload_com=[0.0, 0.0, 0.0])
    plant = Plant(ARM / "robot.xml", spec)
    q = np.array([[0.0, 0.4, 0.3]])
    extra = plant.rigid_body_model().bias(q, np.zeros_like(q)) - nominal.bias(q, 0 * q)
    # Point at the ee site: 0.40 m and 0.35 m links from joint2; lever arm horizontal distance.
    lever3 = 0.35 * np.sin(0.7)
    lever2 = 0.40 * np.sin(0.4) + lever3
    assert_allclose(extra[0], [0.0, -0.5 * 9.81 * lever2, -0.5 * 9.81 * lever3], atol=1e-10)


def test_plant_without_motors_is_rejected(planar, tmp_path):
    path = tmp_path / "nomotor.xml"
    path.write_text(PLANAR.replace('<actuator><motor joint="j1"/><motor joint="j2"/></actuator>',
                                   ""))
    with pytest.raises(BadInput, match="one <motor> per joint"):
        Plant(path, plant_spec("exact"))


# --------------------------------------------------------------------------- controllers


def test_computed_torque_tracks_and_records_M_qdd(nominal):
    plant = Plant(ARM / "robot.xml", plant_spec("exact"))
    q_d, qd_d, qdd_d = smooth_reference(3001, 3)
    out = run_computed_torque(plant, nominal, q_d, qd_d, qdd_d, kp=400.0, kd=40.0,
                              rng=np.random.default_rng(0), range_margin=0.1)
    assert set(out) == {"q", "qd", "qdd", "tau_applied", "tau", "clipped", "divergence"}
    assert out["divergence"] is None and not out["clipped"].any()
    assert all(v.shape == (3001, 3) for k, v in out.items() if k != "divergence")
    assert_allclose(out["q"][0], q_d[0])       # sample 0: the initial state
    assert_allclose(out["qd"][0], qd_d[0])
    assert np.max(np.abs(out["q"] - q_d)) < 5e-4        # rad
    assert np.max(np.abs(out["qd"] - qd_d)) < 5e-3      # rad/s
    M = nominal.mass_matrix(out["q"])
    resid = out["tau"] - np.einsum("nij,nj->ni", M, out["qdd"])
    # Exact plant: the compensated torque is M(q) q̈ up to the gravity change within one 1 ms
    # control period (q̈ is the period's mean acceleration).
    assert np.max(np.abs(resid)) < 5e-3 * np.max(np.abs(out["tau"]))
    assert_allclose(out["tau"], out["tau_applied"] - nominal.bias(out["q"], out["qd"]),
                    atol=1e-9)


def test_mismatch_shows_up_in_the_compensated_torque(nominal):
    q_d, qd_d, qdd_d = smooth_reference(2001, 3)
    kw = {"kp": 400.0, "kd": 40.0, "range_margin": 0.1}
    plant = Plant(ARM / "robot.xml", plant_spec("default"))
    a = run_computed_torque(plant, nominal, q_d, qd_d, qdd_d, rng=np.random.default_rng(5), **kw)
    b = run_computed_torque(plant, nominal, q_d, qd_d, qdd_d, rng=np.random.default_rng(5), **kw)
    c = run_computed_torque(plant, nominal, q_d, qd_d, qdd_d, rng=np.random.default_rng(6), **kw)
    for key in ("q", "qd", "qdd", "tau", "tau_applied"):
        assert_allclose(a[key], b[key], rtol=0, atol=0)     # seeded: reproducible
    assert not np.allclose(a["q"], c["q"])                   # and the seed matters
    resid = a["tau"] - np.einsum("nij,nj->ni", nominal.mass_matrix(a["q"]), a["qdd"])
    assert 0.02 < np.sqrt(np.mean(resid**2)) < 1.0           # N·m: a mild but visible N of Eq. 6


def test_feedforward_with_exact_model_needs_no_feedback(nominal):
    plant = Plant(ARM / "robot.xml", plant_spec("exact"))
    q_r, qd_r, qdd_r = smooth_reference(2001, 3)
    tau_ff = np.einsum("nij,nj->ni", nominal.mass_matrix(q_r), qdd_r)
    out = run_feedforward_tracking(plant, nominal, q_r, qd_r, qdd_r, tau_ff, kp=50.0, kd=5.0,
                                   dt=DT, rng=np.random.default_rng(0), range_margin=0.1)
    assert set(out) == {"q", "qd", "qdd", "tau_fb", "tau_applied", "tau", "clipped", "divergence"}
    assert np.max(np.abs(out["q"] - q_r)) < 1e-3
    c_fb = np.sum(out["tau_fb"] ** 2) / (np.sum(out["tau_fb"] ** 2) + np.sum(tau_ff**2))
    assert c_fb < 1e-3
    assert_allclose(out["tau"], out["tau_applied"] - nominal.bias(out["q"], out["qd"]), atol=1e-9)
    # Without the feedforward the same gains leave a large error: the test can fail.
    out0 = run_feedforward_tracking(plant, nominal, q_r, qd_r, qdd_r, 0 * tau_ff, kp=50.0,
                                    kd=5.0, dt=DT, rng=np.random.default_rng(0), range_margin=0.5)
    assert np.max(np.abs(out0["q"] - q_r)) > 20 * np.max(np.abs(out["q"] - q_r))


def test_absurd_gains_diverge_with_time_and_joint(nominal):
    plant = Plant(ARM / "robot.xml", plant_spec("exact"))
    q_d, qd_d, qdd_d = smooth_reference(2001, 3)
    with pytest.raises(SimulationDiverged, match=r"at t = \d+\.\d{3} s on joint joint\d") as exc:
        run_computed_torque(plant, nominal, q_d, qd_d, qdd_d, kp=4e6, kd=0.0,
                            rng=np.random.default_rng(0), range_margin=0.1)
    assert isinstance(exc.value, RuntimeFailure) and "\n" not in str(exc.value)


def test_reference_leaving_the_range_diverges(nominal):
    plant = Plant(ARM / "robot.xml", plant_spec("exact"))
    q_d, qd_d, qdd_d = smooth_reference(3001, 3, amp=0.4)
    t = np.arange(3001) * DT
    q_d[:, 2] = 0.8 * t**2          # joint3 leaves +1.5 rad at t = 1.37 s, +1.6 at t = 1.41 s
    qd_d[:, 2], qdd_d[:, 2] = 1.6 * t, 1.6
    with pytest.raises(SimulationDiverged, match="on joint joint3: q = 1.6") as exc:
        run_computed_torque(plant, nominal, q_d, qd_d, qdd_d, kp=400.0, kd=40.0,
                            rng=np.random.default_rng(0), range_margin=0.1)
    t_hit = float(str(exc.value).split("t = ")[1].split(" s")[0])
    assert abs(t_hit - np.sqrt(1.6 / 0.8)) < 0.01


def test_controller_argument_checks(nominal):
    plant = Plant(ARM / "robot.xml", plant_spec("exact"))
    q_d, qd_d, qdd_d = smooth_reference(10, 3)
    kw = {"kp": 1.0, "kd": 1.0, "rng": np.random.default_rng(0), "range_margin": 0.1}
    with pytest.raises(ValueError, match="qd_d has shape"):
        run_computed_torque(plant, nominal, q_d, qd_d[:5], qdd_d, **kw)
    with pytest.raises(ValueError, match="kp"):
        run_computed_torque(plant, nominal, q_d, qd_d, qdd_d, **{**kw, "kp": [1.0, -1.0, 1.0]})
    with pytest.raises(TypeError, match="Generator"):
        run_computed_torque(plant, nominal, q_d, qd_d, qdd_d, **{**kw, "rng": 0})


def test_mujoco_warning_diverges_with_time_and_joint(nominal, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo's default handler would write MUJOCO_LOG.TXT here
    plant = Plant(ARM / "robot.xml", plant_spec("exact"))
    q_r, qd_r, qdd_r = smooth_reference(1001, 3)
    tau_ff = np.zeros_like(q_r)
    tau_ff[500:, 1] = 1e12           # finite, but past MuJoCo's bound on controls
    with pytest.raises(SimulationDiverged,
                       match=r"at t = 0\.500 s on joint joint2: MuJoCo warning: .*CTRL"):
        run_feedforward_tracking(plant, nominal, q_r, qd_r, qdd_r, tau_ff, kp=1.0, kd=1.0,
                                 rng=np.random.default_rng(0), range_margin=0.1)
    assert not list(tmp_path.iterdir())


def test_computed_torque_with_a_nominal_that_has_armature():
    # The nominal model is the plant's own rigid body, armature included: tracking is exact
    # again only if the controller adds armature * q̈_cmd (RNE alone leaves it out).
    plant = Plant(ARM / "robot.xml", plant_spec("exact", armature=0.05))
    nominal = plant.rigid_body_model()
    q_d, qd_d, qdd_d = smooth_reference(2001, 3, w0=2.0)
    out = run_computed_torque(plant, nominal, q_d, qd_d, qdd_d, kp=400.0, kd=40.0,
                              rng=np.random.default_rng(0), range_margin=0.1)
    assert np.max(np.abs(out["q"] - q_d)) < 5e-4
    resid = out["tau"] - np.einsum("nij,nj->ni", nominal.mass_matrix(out["q"]), out["qdd"])
    assert np.max(np.abs(resid)) < 5e-3 * np.max(np.abs(out["tau"]))


def test_urdf_effort_limits_read_and_refused(tmp_path):
    from catalyst_cli.errors import BadInput
    from catalyst_cli.sim import urdf_effort_limits

    assert urdf_effort_limits(ARM / "robot.urdf") == {"joint1": 80.0, "joint2": 80.0,
                                                       "joint3": 80.0}
    hand = tmp_path / "hand.urdf"
    hand.write_text("""<robot name="r"><link name="a"/><link name="b"/><link name="c"/>
      <joint name="j1" type="revolute"><parent link="a"/><child link="b"/>
        <limit lower="-1" upper="1" effort="12.5" velocity="1"/></joint>
      <joint name="j2" type="revolute"><parent link="b"/><child link="c"/>
        <limit lower="-1" upper="1" effort="0" velocity="1"/></joint>
      <joint name="j3" type="continuous"><parent link="b"/><child link="c"/></joint>
      <joint name="fix" type="fixed"><parent link="a"/><child link="c"/></joint></robot>""")
    assert urdf_effort_limits(hand) == {"j1": 12.5, "j2": np.inf, "j3": np.inf}
    hand.write_text(hand.read_text().replace('effort="12.5"', 'effort="-3"'))
    with pytest.raises(BadInput, match="joint j1 effort"):
        urdf_effort_limits(hand)


def test_the_plant_clips_the_motor_torque_at_its_effort(nominal):
    # tau_ff far past a 2 N m limit on joint 2 only: the applied torque sits at the limit
    # there, and the compensated torque is what was applied less the CAD bias (RNE at the
    # measured state, an independent read-out), not the commanded tau_ff + tau_fb.
    plant = Plant(ARM / "robot.xml", plant_spec("exact"), effort={"joint2": 2.0})
    assert plant.effort.tolist() == [np.inf, 2.0, np.inf]
    q_r, qd_r, qdd_r = smooth_reference(400, 3, amp=0.05)
    tau_ff = np.zeros_like(q_r)
    tau_ff[100:150, 1] = 50.0
    out = run_feedforward_tracking(plant, nominal, q_r, qd_r, qdd_r, tau_ff, kp=50.0, kd=5.0,
                                   rng=np.random.default_rng(0), range_margin=0.5)
    applied = out["tau_applied"]
    assert np.max(np.abs(applied[:, 1])) <= 2.0 + 1e-12
    assert out["clipped"][100:150, 1].all() and not out["clipped"][:, [0, 2]].any()
    assert_allclose(out["tau"], applied - nominal.bias(out["q"], out["qd"]), atol=1e-9)
    commanded = tau_ff + out["tau_fb"]
    assert np.max(np.abs(out["tau"][100:150, 1] - commanded[100:150, 1])) > 40.0
    free = ~out["clipped"].any(axis=1)
    assert np.array_equal(out["tau"][free], commanded[free])  # bit for bit where unclipped


def test_computed_torque_is_clipped_too(nominal):
    plant = Plant(ARM / "robot.xml", plant_spec("exact"), effort={"joint1": 1e-3,
                                                                   "joint2": 1e-3,
                                                                   "joint3": 1e-3})
    q_d, qd_d, qdd_d = smooth_reference(200, 3, amp=0.01)
    out = run_computed_torque(plant, nominal, q_d, qd_d, qdd_d, kp=400.0, kd=40.0,
                              rng=np.random.default_rng(0), range_margin=10.0,
                              on_divergence="stop")
    assert np.max(np.abs(out["tau_applied"])) <= 1e-3 + 1e-15
    assert out["clipped"].mean() > 0.5  # gravity alone needs far more than 1 mN m
    with pytest.raises(BadInput, match="joint2 effort limit"):
        Plant(ARM / "robot.xml", plant_spec("exact"), effort={"joint2": 0.0})


def test_a_divergence_can_stop_the_run_instead_of_raising(nominal):
    plant = Plant(ARM / "robot.xml", plant_spec("exact"))
    q_d, qd_d, qdd_d = smooth_reference(3001, 3, amp=0.4)
    t = np.arange(3001) * DT
    q_d[:, 2] = 0.8 * t**2          # as test_reference_leaving_the_range_diverges
    qd_d[:, 2], qdd_d[:, 2] = 1.6 * t, 1.6
    out = run_computed_torque(plant, nominal, q_d, qd_d, qdd_d, kp=400.0, kd=40.0,
                              rng=np.random.default_rng(0), range_margin=0.1,
                              on_divergence="stop")
    d = out["divergence"]
    assert d.joint == "joint3" and abs(d.t - np.sqrt(1.6 / 0.8)) < 0.01
    assert d.samples == round(d.t / DT) - 1
    assert all(len(out[k]) == d.samples for k in ("q", "qd", "qdd", "tau", "tau_applied",
                                                  "clipped"))
    assert np.all(np.isfinite(out["q"])) and np.max(out["q"][:, 2]) <= 1.6
    with pytest.raises(ValueError, match="on_divergence"):
        run_computed_torque(plant, nominal, q_d, qd_d, qdd_d, kp=1.0, kd=1.0,
                            rng=np.random.default_rng(0), range_margin=0.1, on_divergence="x")

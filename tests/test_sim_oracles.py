"""Independent oracles for sim/: closed forms of a planar two-link arm, the computed-torque error
dynamics, and the recorded data against inverse dynamics (dm_control lqr_test style)."""

from __future__ import annotations

import re

import numpy as np
import pytest
from numpy.testing import assert_allclose

from catalyst_cli.sim import Plant, RobotModel, run_computed_torque
from catalyst_cli.sim.control import _check_divergence
from test_sim import ARM, C2, DT, L1, M2, PLANAR, plant_spec, smooth_reference


@pytest.fixture(scope="module")
def planar_path(tmp_path_factory):
    path = tmp_path_factory.mktemp("planar_oracles") / "planar.xml"
    path.write_text(PLANAR)
    return path


@pytest.fixture(scope="module")
def nominal():
    return RobotModel.from_file(ARM / "robot.urdf")


def test_coriolis_and_centrifugal_terms_match_the_two_link_closed_form(planar_path):
    # From the Christoffel symbols of the closed-form M(q) (test_sim.planar_closed_form):
    # h = m2 l1 c2 sin q2, C(q, qd) qd = [-h (2 qd1 qd2 + qd2^2), h qd1^2].
    model = RobotModel.from_file(planar_path)
    rng = np.random.default_rng(3)
    q, qd = rng.uniform(-3, 3, (40, 2)), rng.uniform(-4, 4, (40, 2))
    h = M2 * L1 * C2 * np.sin(q[:, 1])
    expected = np.column_stack([-h * (2 * qd[:, 0] * qd[:, 1] + qd[:, 1] ** 2), h * qd[:, 0] ** 2])
    coriolis = model.bias(q, qd) - model.bias(q, np.zeros_like(qd))
    assert_allclose(coriolis, expected, rtol=1e-10, atol=1e-10)


def test_computed_torque_error_follows_the_critically_damped_closed_form(nominal):
    # Exact model, kp = w^2, kd = 2 w: e'' + 2 w e' + w^2 e = 0, so after a step e0 of the
    # reference e(t) = e0 (1 + w t) exp(-w t) (dm_control lqr_test: a closed form, not a rerun).
    w, e0, n = 20.0, 1e-3, 501
    plant = Plant(ARM / "robot.xml", plant_spec("exact"))
    q_d = np.zeros((n, 3))
    q_d[1:] = e0                      # the step arrives after the first control period
    zeros = np.zeros_like(q_d)
    out = run_computed_torque(plant, nominal, q_d, zeros, zeros, kp=w**2, kd=2 * w,
                              rng=np.random.default_rng(0), range_margin=0.1)
    t = np.arange(n - 1) * DT
    e = q_d[1:] - out["q"][1:]
    closed = e0 * (1 + w * t) * np.exp(-w * t)
    err = np.max(np.abs(e - closed[:, None])) / e0
    print(f"computed-torque error dynamics: max deviation {100 * err:.3f} % of e0")
    # zero-order hold of a 1 kHz controller: the discrete response lags by O(w dt) = 2 % at most
    assert err < 0.01


def test_collected_torque_equals_inverse_dynamics_at_the_period_midpoint(nominal):
    # Exact plant: tau_applied[k] is held over period k and qdd[k] is that period's mean
    # acceleration, so inverse dynamics at the period's midpoint state reproduces tau_applied to
    # O(dt^2); a one-sample shift of tau against qdd would not (it is O(dt * dtau/dt) off).
    plant = Plant(ARM / "robot.xml", plant_spec("exact"))
    q_d, qd_d, qdd_d = smooth_reference(2001, 3)
    out = run_computed_torque(plant, nominal, q_d, qd_d, qdd_d, kp=400.0, kd=40.0,
                              rng=np.random.default_rng(0), range_margin=0.1)
    q, qd, qdd, tau = out["q"], out["qd"], out["qdd"], out["tau_applied"]
    q_mid, qd_mid = 0.5 * (q[:-1] + q[1:]), 0.5 * (qd[:-1] + qd[1:])
    scale = np.max(np.abs(tau))
    aligned = np.max(np.abs(nominal.inverse_dynamics(q_mid, qd_mid, qdd[:-1]) - tau[:-1])) / scale
    shifted = np.max(np.abs(nominal.inverse_dynamics(q_mid[1:], qd_mid[1:], qdd[1:-1])
                            - tau[:-2])) / scale
    print(f"midpoint inverse dynamics: aligned {aligned:.2e}, shifted by one sample {shifted:.2e}")
    assert aligned < 1e-5
    assert shifted > 10 * aligned


def test_a_warning_stamped_past_the_chunk_end_still_reports_divergence(planar_path):
    plant = Plant(planar_path, plant_spec("exact"))
    S = np.zeros((11, 3 * plant.dof))          # every sample finite and inside the range
    found = _check_divergence(plant, S, 0, 11, DT, 0.1, [(0.012, "Nan, Inf or huge value in QACC")])
    assert found is not None
    assert re.search(r"t = 0\.012 s .*MuJoCo warning: Nan", found.message)

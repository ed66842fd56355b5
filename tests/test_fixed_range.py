"""The torque error over a fixed range: its denominator is the reference's, never the model's.

torque_range_fixed is the range along the reference of the plant's noise-free compensated torque
τ*(ref) − Ĉq̇ − ĝ; these tests check that every model kind evaluated on a reference gets the same
figure, that it is not the own-run range of Eq. 15, and τ* itself against Pinocchio's RNEA on the
plant's parameters (the code computes it with MuJoCo's mj_inverse).
"""

from __future__ import annotations

import shutil

import mujoco
import numpy as np
import pandas as pd
import pinocchio as pin
import pytest

from reliability_tools import CHEAP, LINE, in_process

from catalyst_cli.config import compose, resolve_path
from catalyst_cli.configured import cad_model, make_plant, plain, rest_pose
from catalyst_cli.core.trajectories import references
from catalyst_cli.configured import centred_limits
from catalyst_cli.sim.oracle import compensated_inverse_dynamics, plant_inverse_dynamics

KINDS = ("pplm", "ls", "cad", "oracle")


def _metrics_by_kind(store) -> dict[str, pd.DataFrame]:
    """Train the fixed and LS kinds beside the chain's PPLM, evaluate each, and read back the
    metrics.parquet of every kind's evaluate artifact."""
    out = {}
    for kind in KINDS:
        extra = () if kind == "pplm" else (f"train.model={kind}",)
        if kind != "pplm":
            code, _, err = in_process(["train", *CHEAP, *extra, "--quiet"], store)
            assert code == 0, err
        code, stdout, err = in_process(["evaluate", *CHEAP, *extra], store)
        assert code == 0, err
        (path,) = [m["path"] for m in map(LINE.match, stdout.splitlines())
                   if m and m["stage"] == "evaluate"]
        out[kind] = pd.read_parquet(f"{path}/metrics.parquet")
    return out


class _Doubled:
    """A wrong feedforward: twice the CAD model's compensated torque."""

    def __init__(self, cad):
        self.cad = cad

    def predict(self, X):
        q, qdd = X[:, :self.cad.dof], X[:, 2 * self.cad.dof:]
        return 2.0 * np.einsum("nij,nj->ni", self.cad.mass_matrix(q), qdd)


@pytest.fixture(scope="module")
def by_kind(cheap_chain, tmp_path_factory):
    root, _, _ = cheap_chain
    store = tmp_path_factory.mktemp("fixed_range") / "store"
    shutil.copytree(root, store)
    return _metrics_by_kind(store)


def test_the_fixed_range_is_the_same_for_every_model_kind(by_kind):
    ranges = {k: m.set_index(["reference", "joint"])["torque_range_fixed"]
              for k, m in by_kind.items()}
    first = ranges["pplm"]
    joints = first[first.index.get_level_values("joint") > 0]
    assert np.isfinite(joints).all() and (joints > 0).all()
    assert first[first.index.get_level_values("joint") == 0].isna().all()
    for kind in KINDS[1:]:
        pd.testing.assert_series_equal(ranges[kind], first, check_exact=True)
    # the models differ, so their errors do: the range alone is shared
    errors = {k: m.set_index(["reference", "joint"])["torque_nrmse_fixed"]
              for k, m in by_kind.items()}
    assert not np.allclose(errors["cad"], errors["oracle"])
    for kind, m in by_kind.items():
        j = m[m.joint > 0]
        # per joint: Eq. 15's RMS error over the fixed range; joint 0: the mean over joints
        np.testing.assert_allclose(j.torque_nrmse_fixed, j.torque_rmse_nm / j.torque_range_fixed,
                                   rtol=1e-12)
        mean = j.groupby("reference").torque_nrmse_fixed.mean()
        zero = m[m.joint == 0].set_index("reference").torque_nrmse_fixed
        np.testing.assert_allclose(zero.loc[mean.index], mean, rtol=1e-12)
        assert {"torque_nrmse", "tracking_nrmse", "c_fb_pct", "torque_rmse_nm",
                "fb_rms_nm", "partial_torque_nrmse_fixed"} <= set(m.columns), kind


def test_a_wrong_feedforward_keeps_the_fixed_range_but_not_its_own_run_range(by_kind):
    from catalyst_cli.core.metrics import value_range
    from catalyst_cli.stages.evaluate import metrics_from_series, track_references

    cfg = compose(CHEAP)
    series, runs = track_references(cfg, _Doubled(cad_model(cfg)))
    rows = pd.DataFrame(metrics_from_series(series, runs)).set_index(["reference", "joint"])
    shared = by_kind["cad"].set_index(["reference", "joint"])["torque_range_fixed"]
    pd.testing.assert_series_equal(rows["torque_range_fixed"], shared, check_exact=True)
    for name, s in series.items():
        own = value_range(s["tau"])
        fixed = runs[name]["torque_range_fixed"]
        # Eq. 15's denominator is the measured torque of this run: a doubled feedforward
        # widens it, the fixed range does not move
        assert np.max(np.abs(own / fixed - 1.0)) > 0.05, name
        eq15 = rows.loc[name]["torque_nrmse"].drop(0).to_numpy()
        fixed_nrmse = rows.loc[name]["torque_nrmse_fixed"].drop(0).to_numpy()
        np.testing.assert_allclose(eq15 * own, fixed_nrmse * fixed, rtol=1e-10)


# --- τ* against Pinocchio on the plant's parameters ----------------------------------------


def _pinocchio_plant(cfg):
    """The URDF in Pinocchio with the plant's changes of conf/plant applied by hand: each link's
    mass and inertia scaled, its COM shifted in its own frame, and the payload sphere added at
    the MJCF's ee site."""
    spec = plain(cfg.plant)
    model = pin.buildModelFromUrdf(str(resolve_path(cfg.robot.urdf)))
    dof = model.nv
    scale = np.broadcast_to(np.asarray(spec["mass_scale"], float), (dof,))
    offset = np.broadcast_to(np.asarray(spec["com_offset"], float), (dof, 3))
    for j in range(1, model.njoints):
        i = model.inertias[j]
        model.inertias[j] = pin.Inertia(scale[j - 1] * i.mass, i.lever + offset[j - 1],
                                        scale[j - 1] * i.inertia)
    if spec["payload_mass"] > 0:
        mj = mujoco.MjModel.from_xml_path(str(resolve_path(cfg.robot.mjcf)))
        site = mj.site("ee")
        rot = np.empty(9)
        mujoco.mju_quat2Mat(rot, site.quat)
        centre = site.pos + rot.reshape(3, 3) @ np.asarray(spec["payload_com"], float)
        m, r = spec["payload_mass"], spec["payload_radius"]
        body = int(site.bodyid[0])
        joint = int(mj.body_jntadr[body]) + 1  # Pinocchio's joint index (0 is the universe)
        model.inertias[joint] = model.inertias[joint] + pin.Inertia(
            m, centre, 0.4 * m * r**2 * np.eye(3))
    return model, spec


def _rnea(model, q, qd, qdd):
    data = model.createData()
    return np.array([pin.rnea(model, data, a, b, c) for a, b, c in zip(q, qd, qdd)])


def _reference(cfg):
    name, t, q, qd, qdd = references(plain(cfg.evaluate), centred_limits(cfg), cfg.seed)[1]
    return q + rest_pose(cfg), qd, qdd


@pytest.mark.parametrize("plant", ["default", "realistic"])
def test_reference_torque_matches_pinocchio_rnea_on_the_plant_parameters(plant):
    cfg = compose((f"plant={plant}", "evaluate=case2", "evaluate.t_fin=2.0"))
    q, qd, qdd = _reference(cfg)
    model, spec = _pinocchio_plant(cfg)
    dof = model.nv
    per = {k: np.broadcast_to(np.asarray(spec[k], float), (dof,))
           for k in ("armature", "damping", "frictionloss")}
    rigid = (_rnea(model, q, qd, qdd) + per["armature"] * qdd + per["damping"] * qd
             + per["frictionloss"] * np.sign(qd))
    p = make_plant(cfg)
    tau = plant_inverse_dynamics(p, q, qd, qdd)
    scale = np.abs(rigid).max()
    if p.spec.has_effects:
        # τ_motor is the fixed point τ − effects(q, q̇, τ) = the rest, solved in closed form there
        np.testing.assert_allclose(tau - p.spec.effect_torque(q, qd, tau), rigid,
                                   rtol=0, atol=1e-9 * scale)
        assert np.abs(tau - rigid).max() > 1e-3 * scale  # the effects are really on
    else:
        np.testing.assert_allclose(tau, rigid, rtol=0, atol=1e-9 * scale)
    # the compensated torque takes off the CAD bias, Pinocchio on the unchanged URDF
    cad = pin.buildModelFromUrdf(str(resolve_path(cfg.robot.urdf)))
    expected = tau - _rnea(cad, q, qd, np.zeros_like(qdd))
    np.testing.assert_allclose(compensated_inverse_dynamics(p, cad_model(cfg), q, qd, qdd),
                               expected, rtol=0, atol=1e-9 * scale)


def test_fixed_range_kept_per_worker_follows_every_input():
    """The range is kept per exact input: a repeat returns the same figure as a fresh
    computation, and a plant, CAD model or reference that differs gets its own."""
    from catalyst_cli.stages.evaluate import fixed_range

    cfg = compose(["plant=realistic"])
    nominal = cad_model(cfg)
    rng = np.random.default_rng(3)
    q, qd, qdd = (0.3 * rng.standard_normal((400, 3)) for _ in range(3))

    def fresh(plant):
        tau = compensated_inverse_dynamics(plant, nominal, q, qd, qdd)
        return tau.max(axis=0) - tau.min(axis=0)

    realistic = make_plant(cfg)
    first = fixed_range(realistic, nominal, q, qd, qdd)
    np.testing.assert_array_equal(first, fresh(realistic))
    np.testing.assert_array_equal(fixed_range(realistic, nominal, q, qd, qdd), first)
    heavier = make_plant(compose(["plant=realistic", "plant.payload_mass=1.0"]))
    np.testing.assert_array_equal(fixed_range(heavier, nominal, q, qd, qdd), fresh(heavier))
    assert not np.array_equal(fresh(heavier), first)
    moved = fixed_range(realistic, nominal, q + 0.1, qd, qdd)
    assert not np.array_equal(moved, first)

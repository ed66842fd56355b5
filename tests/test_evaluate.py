"""The evaluation loop of Sec. IV-C: feedforward from an exact model leaves nothing to feedback."""

import numpy as np
import pytest

from catalyst_cli.config import compose, resolve_path
from catalyst_cli.core.metrics import c_fb, nrmse
from catalyst_cli.core.trajectories import references
from catalyst_cli.sim import Plant, PlantSpec, RobotModel, run_feedforward_tracking
from catalyst_cli.configured import limits, plain


@pytest.fixture(scope="module")
def setup():
    cfg = compose(["plant=exact", "evaluate=case2", "evaluate.t_fin=3.0"])
    nominal = RobotModel.from_file(resolve_path(cfg.robot.urdf))
    plant = Plant(resolve_path(cfg.robot.mjcf), PlantSpec.from_dict(plain(cfg.plant)))
    _, t, q, qd, qdd = references(plain(cfg.evaluate), limits(cfg), 0)[1]
    return cfg, nominal, plant, q, qd, qdd


def _track(setup, tau_ff):
    cfg, nominal, plant, q, qd, qdd = setup
    return run_feedforward_tracking(plant, nominal, q, qd, qdd, tau_ff, kp=cfg.evaluate.kp,
                                    kd=cfg.evaluate.kd, dt=1e-3, rng=np.random.default_rng(0),
                                    range_margin=0.1)


def test_exact_feedforward_leaves_almost_no_feedback(setup):
    _, nominal, _, q, qd, qdd = setup
    tau_ff = np.einsum("nij,nj->ni", nominal.mass_matrix(q), qdd)  # M(q) qdd, the exact model
    out = _track(setup, tau_ff)
    share, _ = c_fb(out["tau_fb"], tau_ff)
    assert share < 1.0  # percent
    assert np.nanmax(nrmse(q, out["q"])) < 1e-3
    # the measured compensated torque is what the exact model predicts at the measured states
    pred = np.einsum("nij,nj->ni", nominal.mass_matrix(out["q"]), out["qdd"])
    assert np.nanmax(nrmse(out["tau"], pred)) < 0.01


def test_zero_model_leaves_everything_to_feedback(setup):
    q = setup[3]
    out = _track(setup, np.zeros_like(q))
    share, per_joint = c_fb(out["tau_fb"], np.zeros_like(q))
    assert share == pytest.approx(100.0) and np.allclose(per_joint, 100.0)
    assert np.nanmax(nrmse(q, out["q"])) > 1e-3  # feedback alone tracks visibly worse


class _Wild:
    """A model whose feedforward is far beyond anything the arm can follow."""

    def __init__(self, dof: int):
        self.dof = dof

    def predict(self, X):
        return np.full((len(X), self.dof), 5e3)


def test_a_diverging_feedforward_is_a_published_outcome(setup):
    from catalyst_cli.configured import effort_limits
    from catalyst_cli.stages.evaluate import metrics_from_series, track_references

    cfg = setup[0]
    series, runs = track_references(cfg, _Wild(len(cfg.robot.q_min)))
    assert list(series) == list(runs) and len(runs) == cfg.evaluate.n_references
    effort = np.array(list(effort_limits(str(resolve_path(cfg.robot.urdf))).values()))
    for name, run in runs.items():
        d = run["divergence"]
        assert d is not None and "feedforward peaks at 5e+03" in run["why"]
        assert d.message.startswith("simulation diverged at t =") and "\n" not in run["why"]
        s = series[name]
        # every signal is cut before the first bad state; the torque never passed the limit
        assert len(s["q"]) == d.samples == len(s["tau_pred"]) < len(s["q_ref"]) + 1
        assert np.all(run["clipped"])  # 5e3 N m is past every joint's 80 N m on every step
    rows = metrics_from_series(series, runs)
    assert {r["status"] for r in rows} == {"diverged"}
    assert all(np.isnan(r["torque_nrmse"]) for r in rows)
    assert all(np.isfinite(r["partial_tracking_nrmse"]) for r in rows)
    assert all(r["saturation"] == 1.0 for r in rows)
    assert effort.tolist() == [80.0, 80.0, 80.0]


class _NanAfter:
    """Zero feedforward that turns NaN on joint 2 from row ``k`` on: a model with no torque to
    give beyond there."""

    def __init__(self, k):
        self.k = k

    def predict(self, X):
        out = np.zeros((len(X), X.shape[1] // 3))
        out[self.k:, 1] = np.nan
        return out


@pytest.mark.parametrize("k", [0, 500])
def test_a_non_finite_feedforward_is_a_diverged_run_not_a_crash(setup, k):
    from catalyst_cli.stages.evaluate import metrics_from_series, track_references

    cfg = setup[0]
    series, runs = track_references(cfg, _NanAfter(k))
    for name, run in runs.items():
        d = run["divergence"]
        assert d is not None and d.joint == "joint2" and "NaN or inf" in run["why"]
        assert d.t == pytest.approx(k * 1e-3) and d.samples == k == len(series[name]["q"])
    rows = metrics_from_series(series, runs)
    assert {r["status"] for r in rows} == {"diverged"}
    assert all(np.isnan(r["torque_nrmse"]) for r in rows)
    # the run up to the bad sample is kept: with 500 samples its partial metrics are finite
    assert all(np.isfinite(r["partial_tracking_nrmse"]) == (k > 0) for r in rows)

"""Evaluation metrics: nRMSE (Eq. 15), feedback torque share C_FB (Eq. 16), metric rows."""

from __future__ import annotations

import numpy as np
import pytest

from catalyst_cli.core.metrics import (
    average_over_references,
    c_fb,
    metrics_rows,
    nrmse,
    reference_metrics,
)


def test_nrmse_hand_computation():
    y = np.array([[0.0, 10.0], [1.0, 10.0], [2.0, 14.0], [3.0, 10.0]])
    y_hat = np.array([[0.0, 11.0], [1.0, 9.0], [2.0, 14.0], [5.0, 10.0]])
    # column 0: rmse = sqrt(4 / 4) = 1, range 3; column 1: rmse = sqrt(2 / 4), range 4
    np.testing.assert_allclose(nrmse(y, y_hat), [1.0 / 3.0, np.sqrt(0.5) / 4.0], rtol=1e-14)


def test_nrmse_range_comes_from_y():
    y = np.array([0.0, 1.0, 0.0, 1.0])
    y_hat = 10.0 * y
    assert nrmse(y, y_hat)[0] == pytest.approx(np.sqrt(np.mean(81.0 * y**2)) / 1.0)
    assert nrmse(y_hat, y)[0] == pytest.approx(np.sqrt(np.mean(81.0 * y**2)) / 10.0)


def test_nrmse_constant_column_is_nan_and_vectorises():
    rng = np.random.default_rng(0)
    y = rng.normal(size=(50, 3))
    y[:, 1] = 2.0
    y_hat = y + rng.normal(scale=0.1, size=y.shape)
    out = nrmse(y, y_hat)
    assert np.isnan(out[1]) and np.all(np.isfinite(out[[0, 2]]))
    for j in (0, 2):
        assert out[j] == pytest.approx(nrmse(y[:, j], y_hat[:, j])[0], rel=1e-14)
    with pytest.raises(ValueError, match="same shape"):
        nrmse(y, y_hat[:, :2])


def test_c_fb_limits_and_hand_value():
    rng = np.random.default_rng(1)
    tau = rng.normal(size=(100, 3))
    total, per = c_fb(tau, np.zeros_like(tau))  # zero model: feedback does everything
    assert total == pytest.approx(100.0) and np.allclose(per, 100.0, rtol=1e-14)
    total, per = c_fb(np.zeros_like(tau), tau)  # zero feedback
    assert total == 0.0 and np.all(per == 0.0)
    fb = np.array([[3.0, 0.0], [0.0, 0.0]])
    ff = np.array([[4.0, 1.0], [0.0, 1.0]])
    total, per = c_fb(fb, ff)
    assert total == pytest.approx(100.0 * 9.0 / (9.0 + 18.0))
    np.testing.assert_allclose(per, [100.0 * 9.0 / 25.0, 0.0])
    total, per = c_fb(np.zeros((4, 2)), np.zeros((4, 2)))
    assert np.isnan(total) and np.all(np.isnan(per))


def _series(rng, n=200, dof=3, model_error=0.0, fb_scale=1.0):
    t = np.linspace(0, 1, n)[:, None]
    q_ref = np.sin(2 * np.pi * t * np.arange(1, dof + 1))
    q = q_ref + 0.01 * rng.normal(size=(n, dof))
    tau = 5.0 * np.cos(2 * np.pi * t * np.arange(1, dof + 1)) * np.arange(1, dof + 1)
    return {"q_ref": q_ref, "q": q, "tau": tau, "tau_pred": tau + model_error * rng.normal(size=(n, dof)),
            "tau_ff": tau, "tau_fb": fb_scale * rng.normal(size=(n, dof))}


def test_metrics_rows_combine_joints_by_mean():
    rng = np.random.default_rng(2)
    series = {"case1_ref1": _series(rng, model_error=0.3), "case1_ref2": _series(rng)}
    rows = metrics_rows(series)
    assert [(r["reference"], r["joint"]) for r in rows] == [
        (name, j) for name in series for j in range(4)]
    first = rows[:4]
    s = series["case1_ref1"]
    per_torque = nrmse(s["tau"], s["tau_pred"])
    per_track = nrmse(s["q_ref"], s["q"])
    np.testing.assert_allclose([r["torque_nrmse"] for r in first[1:]], per_torque)
    np.testing.assert_allclose([r["tracking_nrmse"] for r in first[1:]], per_track)
    assert first[0]["torque_nrmse"] == pytest.approx(per_torque.mean())
    assert first[0]["tracking_nrmse"] == pytest.approx(per_track.mean())
    assert first[0]["c_fb_pct"] == pytest.approx(c_fb(s["tau_fb"], s["tau_ff"])[0])
    # An exact model has zero torque error.
    assert all(r["torque_nrmse"] == 0.0 for r in rows[4:])
    assert set(rows[0]) == {"reference", "joint", "torque_nrmse", "tracking_nrmse", "c_fb_pct"}
    with pytest.raises(ValueError, match="lacks"):
        metrics_rows({"x": {"q": s["q"]}})


def test_average_over_references():
    rng = np.random.default_rng(3)
    rows = []
    for r in range(3):
        rows += reference_metrics(f"ref{r}", **_series(rng, model_error=0.1 * (r + 1)))
    avg = average_over_references(rows)
    assert [a["joint"] for a in avg] == [0, 1, 2, 3] and all(a["n_references"] == 3 for a in avg)
    for a in avg:
        for key in ("torque_nrmse", "tracking_nrmse", "c_fb_pct"):
            assert a[key] == pytest.approx(np.mean([r[key] for r in rows if r["joint"] == a["joint"]]))


def test_all_joints_mean_warns_when_it_drops_a_nan_joint():
    from catalyst_cli.core.metrics import DroppedJointWarning, reference_metrics

    t = np.linspace(0.0, 1.0, 101)
    q_ref = np.column_stack([np.sin(t), np.zeros_like(t)])   # joint 2 never moves: range 0
    q = q_ref + np.column_stack([0.01 * t, 0.02 * t])
    tau = np.column_stack([np.cos(t), 2.0 + t])
    tau_pred = tau + 0.1
    with pytest.warns(DroppedJointWarning, match=r"joints \[2\]"):
        rows = reference_metrics("r1", q_ref=q_ref, q=q, tau=tau, tau_pred=tau_pred, tau_ff=tau,
                                 tau_fb=0.1 * tau)
    all_joints, j1 = rows[0], rows[1]
    # tracking: joint 2 is NaN (constant reference), so the all-joints figure is joint 1's alone
    assert np.isnan(rows[2]["tracking_nrmse"])
    assert all_joints["tracking_nrmse"] == pytest.approx(j1["tracking_nrmse"], rel=1e-15)
    # hand value of joint 1: RMSE of 0.01 t over the range of sin t on [0, 1]
    assert j1["tracking_nrmse"] == pytest.approx(0.01 * np.sqrt(np.mean(t**2)) / np.sin(1.0),
                                                 rel=1e-12)

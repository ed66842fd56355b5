"""Baseline training trajectories (chirp, cubic) and the Case 1 / Case 2 test references."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.interpolate import CubicSpline
from scipy.signal import chirp as scipy_chirp
from scipy.signal.windows import tukey

from catalyst_cli.config import compose
from catalyst_cli.core import trajectories as tj
from catalyst_cli.core.trajectories._chirp import (
    METHODS,
    end_phase,
    instantaneous_frequency,
    snap_end_frequency,
    tukey_derivatives,
)
from catalyst_cli.core.trajectories._cubic import (
    knot_times,
    pull_in_overshoots,
    rest_to_rest_spline,
    stratified_waypoints,
)
from catalyst_cli.core.trajectories.fourier import rest_null_space

CONF = Path(__file__).resolve().parents[1] / "conf"
REST_TOL = 1e-9  # q, qd, qdd at the first and last sample: exact up to rounding


def limits(dof=3, qd=4.5, qdd=30.0, q_min=-1.5, q_max=1.5):
    return tj.JointLimits(np.full(dof, q_min), np.full(dof, q_max), np.full(dof, qd),
                          np.full(dof, qdd))


LIM3 = limits()
# A 7-joint arm with different limits per joint, one of them asymmetric.
LIM7 = tj.JointLimits(
    q_min=np.array([-1.5, -1.2, -1.5, -2.0, -1.0, -1.5, -0.8]),
    q_max=np.array([1.5, 1.5, 1.0, 2.0, 1.0, 1.5, 0.8]),
    qd_max=np.array([4.0, 4.5, 5.0, 4.0, 5.0, 6.0, 6.0]),
    qdd_max=np.array([20.0, 25.0, 30.0, 40.0, 30.0, 40.0, 40.0]),
)


def load(group, name):
    return yaml.safe_load((CONF / group / f"{name}.yaml").read_text())


def assert_valid(traj, lim, q_lo=None, q_hi=None):
    """Shapes, bounds and limits at every sample, and rest at both ends."""
    t, q, qd, qdd = traj
    n = t.shape[0]
    assert q.shape == qd.shape == qdd.shape == (n, lim.dof)
    q_lo = lim.q_min if q_lo is None else q_lo
    q_hi = lim.q_max if q_hi is None else q_hi
    assert np.all(q >= q_lo) and np.all(q <= q_hi)
    assert np.all(np.abs(qd) <= lim.qd_max)
    assert np.all(np.abs(qdd) <= lim.qdd_max)
    for a in (q, qd, qdd):
        np.testing.assert_allclose(a[[0, -1]], 0.0, atol=REST_TOL)


def coverage(q, lim):
    return (q.max(axis=0) - q.min(axis=0)) / (lim.q_max - lim.q_min)


# --- shared pieces ---------------------------------------------------------------------------


def test_time_grid_sizes_and_errors():
    t = tj.time_grid(180.0, 0.001)
    assert t.shape == (180_001,) and t[0] == 0.0 and t[-1] == pytest.approx(180.0, abs=1e-12)
    assert tj.time_grid(10.0, 0.001).shape == (10_001,)
    with pytest.raises(ValueError, match="whole number"):
        tj.time_grid(1.0005, 0.001)
    with pytest.raises(ValueError, match="dt"):
        tj.time_grid(1.0, 0.0)


def test_limits_validation():
    with pytest.raises(ValueError, match="rest at q = 0"):
        tj.as_limits({"q_min": [0.1], "q_max": [1.0], "qd_max": [1.0], "qdd_max": [1.0]})
    with pytest.raises(ValueError, match="shape"):
        tj.as_limits({"q_min": [-1, -1], "q_max": [1], "qd_max": [1], "qdd_max": [1]})
    assert tj.as_limits({"q_min": [-1], "q_max": [1], "qd_max": [2], "qdd_max": [3]}).dof == 1


# --- chirp -----------------------------------------------------------------------------------


@pytest.mark.parametrize("method", METHODS)
def test_chirp_limits_rest_and_coverage(method):
    traj = tj.chirp(180.0, 0.001, LIM3, np.random.default_rng(0), method=method)
    assert traj.t.shape == (180_001,)
    assert_valid(traj, LIM3)
    cov = coverage(traj.q, LIM3)
    # The default band keeps every rate limit slack, so the amplitude target (0.95) is reached.
    assert np.all(cov >= 0.9), cov
    np.testing.assert_allclose(cov, 0.95, atol=1e-6)


def test_chirp_derivatives_are_exact():
    traj = tj.chirp(40.0, 0.001, LIM3, np.random.default_rng(1), tukey_alpha=0.25)
    t, q, qd, qdd = traj
    dt, T = 0.001, t[-1]
    tt = t[1:-1]
    # qdd jumps where the taper meets the flat top (w'' does); compare everywhere else.
    smooth = (np.abs(tt - 0.125 * T) > 0.01) & (np.abs(tt - 0.875 * T) > 0.01)
    fd_qd = (q[2:] - q[:-2]) / (2 * dt)
    fd_qdd = (q[2:] - 2 * q[1:-1] + q[:-2]) / dt**2
    assert np.abs(fd_qd - qd[1:-1])[smooth].max() < 1e-4
    assert np.abs(fd_qdd - qdd[1:-1])[smooth].max() < 1e-4


def test_tukey_derivatives_match_scipy_window():
    n, alpha = 2001, 0.3
    t = np.linspace(0.0, 2.0, n)
    w = tukey(n, alpha)
    wd, wdd = tukey_derivatives(t, 2.0, alpha)
    dt = t[1] - t[0]
    # Away from the two points where the taper meets the flat top (w'' jumps there).
    keep = (np.abs(t - 0.3) > 2.5 * dt) & (np.abs(t - 1.7) > 2.5 * dt)
    keep[[0, -1]] = False
    np.testing.assert_allclose(np.gradient(w, dt)[keep], wd[keep], atol=1e-4 * np.abs(wd).max())
    np.testing.assert_allclose(np.gradient(wd, dt)[keep], wdd[keep], atol=1e-4 * np.abs(wdd).max())
    assert w[0] == 0.0 and w[-1] == 0.0 and wd[0] == 0.0 and wd[-1] == 0.0


@pytest.mark.parametrize("method", METHODS)
def test_end_phase_and_frequency_match_scipy(method):
    T, f0, f1 = 23.0, 0.2, 0.9
    t = np.linspace(0.0, T, 20_001)
    assert np.cos(end_phase(f0, f1, T, method)) == pytest.approx(
        scipy_chirp(np.array([T]), f0, T, f1, method=method)[0], abs=1e-9)
    # f = theta' / 2 pi: integrate f and compare with the chirp's phase through cos.
    f, fd = instantaneous_frequency(t, f0, f1, T, method)
    theta = 2 * np.pi * np.concatenate([[0], np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(t))])
    np.testing.assert_allclose(np.cos(theta), scipy_chirp(t, f0, T, f1, method=method), atol=1e-5)
    np.testing.assert_allclose(np.gradient(f, t)[1:-1], fd[1:-1], rtol=1e-3, atol=1e-8)
    f1s = snap_end_frequency(f0, f1, T, method)
    assert abs(f1s - f1) < 2.0 / T
    assert abs(np.sin(end_phase(f0, f1s, T, method))) < 1e-9


def test_chirp_joints_differ_and_seed_determinism():
    a = tj.chirp(180.0, 0.001, LIM3, np.random.default_rng(7))
    b = tj.chirp(180.0, 0.001, LIM3, np.random.default_rng(7))
    c = tj.chirp(180.0, 0.001, LIM3, np.random.default_rng(8))
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    assert np.abs(a.q - c.q).max() > 0.1
    # Stratified band offsets: the joints drift apart (max |corr| 0.29 over 20 seeds at 3 DoF).
    corr = np.corrcoef(a.q.T)
    assert np.all(np.abs(corr[np.triu_indices(3, 1)]) < 0.6)


def test_chirp_binding_velocity_limit_is_kept():
    lim = limits(qd=1.0)  # too slow for the full amplitude at 0.3 Hz
    traj = tj.chirp(60.0, 0.001, lim, np.random.default_rng(2))
    assert_valid(traj, lim)
    peak = np.abs(traj.qd).max(axis=0) / lim.qd_max
    np.testing.assert_allclose(peak, 1.0, atol=1e-6)  # the limit sets the amplitude ...
    assert np.all(coverage(traj.q, lim) < 0.9)  # ... so the range is only partly covered


def test_chirp_rejects_bad_parameters():
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="tukey_alpha"):
        tj.chirp(10.0, 0.001, LIM3, rng, tukey_alpha=0.0)
    with pytest.raises(ValueError, match="method"):
        tj.chirp(10.0, 0.001, LIM3, rng, method="cubic")
    with pytest.raises(ValueError, match="f0"):
        tj.chirp(10.0, 0.001, LIM3, rng, method="logarithmic", f0=0.0)


# --- cubic -----------------------------------------------------------------------------------


def test_cubic_limits_rest_and_coverage():
    for seed in range(3):
        traj = tj.cubic(180.0, 0.001, LIM3, np.random.default_rng(seed))
        assert traj.t.shape == (180_001,)
        assert_valid(traj, LIM3, 0.95 * LIM3.q_min, 0.95 * LIM3.q_max)
        assert np.all(coverage(traj.q, LIM3) >= 0.9)


def test_rest_to_rest_spline_interpolates_and_rests():
    rng = np.random.default_rng(3)
    wp = stratified_waypoints(rng, 12, np.array([-1.0, -2.0]), np.array([1.0, 0.5]))
    knots = knot_times(wp, 5.0, np.array([-1.0, -2.0]), np.array([1.0, 0.5]), 0.5)
    assert knots[0] == 0.0 and knots[-1] == 5.0 and np.all(np.diff(knots) > 0)
    s = rest_to_rest_spline(knots, wp)
    np.testing.assert_allclose(s(knots), wp, atol=1e-12)
    for d in (0, 1, 2):
        np.testing.assert_allclose(s(np.array([0.0, 5.0]), d), 0.0, atol=1e-12)
    # A plain clamped spline through the same points does not rest in qdd: the fix matters.
    assert np.abs(CubicSpline(knots, wp, bc_type="clamped")(0.0, 2)).max() > 1e-3


def test_stratified_waypoints_fill_every_stratum():
    lo, hi = np.array([-1.5, -0.5]), np.array([1.5, 1.0])
    wp = stratified_waypoints(np.random.default_rng(0), 52, lo, hi)
    assert wp.shape == (52, 2)
    np.testing.assert_array_equal(wp[[0, -1]], 0.0)
    strata = np.floor((wp[1:-1] - lo) / (hi - lo) * 50).astype(int)
    for j in range(2):
        np.testing.assert_array_equal(np.sort(strata[:, j]), np.arange(50))


def test_pull_in_overshoots_keeps_spline_inside():
    t = np.linspace(0.0, 20.0, 20_001)
    lo, hi = np.array([-1.0]), np.array([1.0])
    wp = stratified_waypoints(np.random.default_rng(5), 21, lo, hi)
    knots = knot_times(wp, 20.0, lo, hi, 0.0)
    raw = rest_to_rest_spline(knots, wp)(t)
    assert raw.max() > 1.0 or raw.min() < -1.0  # this draw does overshoot
    fixed = rest_to_rest_spline(knots, pull_in_overshoots(t, knots, wp, lo, hi))(t)
    assert fixed.max() <= 1.0 + 1e-12 and fixed.min() >= -1.0 - 1e-12
    assert fixed.max() - fixed.min() > 1.9


def test_cubic_too_short_horizon_raises():
    with pytest.raises(ValueError, match="min_scale"):
        tj.cubic(10.0, 0.001, limits(qd=1.0, qdd=5.0), np.random.default_rng(0), n_waypoints=100)


def test_cubic_determinism():
    a = tj.cubic(20.0, 0.001, LIM3, np.random.default_rng(4), n_waypoints=20)
    b = tj.cubic(20.0, 0.001, LIM3, np.random.default_rng(4), n_waypoints=20)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)


def test_families_are_general_in_dof():
    rng = np.random.default_rng(0)
    ch = tj.chirp(60.0, 0.001, LIM7, rng)
    assert_valid(ch, LIM7)
    half = 0.95 * np.minimum(-LIM7.q_min, LIM7.q_max)
    assert np.all(np.abs(ch.q).max(axis=0) <= half)
    cu = tj.cubic(120.0, 0.001, LIM7, rng, n_waypoints=60)
    assert_valid(cu, LIM7, 0.95 * LIM7.q_min, 0.95 * LIM7.q_max)
    assert np.all(coverage(cu.q, LIM7) >= 0.9)


# --- Fourier references ----------------------------------------------------------------------


@pytest.mark.parametrize("f_base", [0.1, 0.137])  # whole periods in 10 s, and not
def test_fourier_reference_rest_amplitude_and_derivatives(f_base):
    traj = tj.fourier_reference(10.0, 0.001, LIM3, np.random.default_rng(0), order=5,
                                base_frequency=f_base, amplitude=1.0)
    assert traj.t.shape == (10_001,)
    assert_valid(traj, LIM3, -1.0, 1.0)
    np.testing.assert_allclose(np.abs(traj.q).max(axis=0), 1.0, atol=1e-6)
    dt = 0.001
    fd = (traj.q[2:] - traj.q[:-2]) / (2 * dt)
    assert np.abs(fd - traj.qd[1:-1]).max() < 1e-4


def test_fourier_null_space_dimension():
    # Commensurate: the end conditions repeat the start ones (rank 3); otherwise rank 6.
    assert rest_null_space(10.0, 4, 0.1).shape == (9, 6)
    assert rest_null_space(10.0, 4, 0.137).shape == (9, 3)
    with pytest.raises(ValueError, match="no free"):
        tj.fourier_reference(10.0, 0.001, LIM3, np.random.default_rng(0), order=2,
                             base_frequency=0.137, amplitude=1.0)


def test_fourier_rate_limit_lowers_amplitude():
    lim = limits(qdd=5.0)
    traj = tj.fourier_reference(10.0, 0.001, lim, np.random.default_rng(0), order=5,
                                base_frequency=0.3, amplitude=1.0)
    assert_valid(traj, lim, -1.0, 1.0)
    assert np.all(np.abs(traj.q).max(axis=0) < 1.0)


# --- configs, references and seed spaces -----------------------------------------------------


def test_training_configs_build():
    for name in ("chirp", "cubic"):
        cfg = load("trajectory", name)
        assert cfg["name"] == name and cfg["family"] == name and cfg["uses_stage1"] is False
        assert cfg["t_fin"] == 180.0 and cfg["dt"] == 0.001
    traj = tj.training_trajectory({**load("trajectory", "chirp"), "t_fin": 30.0}, LIM3, seed=0)
    assert_valid(traj, LIM3)
    with pytest.raises(ValueError, match="unknown chirp parameters"):
        tj.training_trajectory({**load("trajectory", "chirp"), "f2": 1.0}, LIM3, seed=0)
    with pytest.raises(ValueError, match="family"):
        tj.training_trajectory({"family": "spline", "t_fin": 1.0, "dt": 0.001}, LIM3, seed=0)


@pytest.mark.parametrize("case, bound", [("case1", 0.5), ("case2", 1.0)])
def test_references_from_config(case, bound):
    cfg = load("evaluate", case)
    assert cfg["name"] == case and cfg["n_references"] == 3 and cfg["amplitude"] == bound
    refs = tj.references(cfg, LIM3, seed=0)
    assert [r[0] for r in refs] == [f"{case}_ref{i}" for i in (1, 2, 3)]
    for _, t, q, qd, qdd in refs:
        assert t.shape == (10_001,) and q.shape == (10_001, 3)
        assert_valid(tj.Trajectory(t, q, qd, qdd), LIM3, -bound, bound)
        # Each reference uses a good part of its band on every joint.
        assert np.all(q.max(axis=0) - q.min(axis=0) > 0.5 * bound)
    qs = [r[2] for r in refs]
    assert min(np.abs(a - b).max() for i, a in enumerate(qs) for b in qs[i + 1:]) > 0.1
    again = tj.references(cfg, LIM3, seed=0)
    for a, b in zip(refs, again):
        np.testing.assert_array_equal(a[2], b[2])
    other = tj.references(cfg, LIM3, seed=1)
    assert np.abs(other[0][2] - refs[0][2]).max() > 0.05


def test_case2_uses_distinct_base_frequencies():
    cfg = load("evaluate", "case2")
    freqs = cfg["base_frequencies"]
    assert len(freqs) == 3 and len(set(freqs)) == 3
    assert all(o in (4, 5) for o in cfg["orders"])
    with pytest.raises(ValueError, match="distinct"):
        tj.references({**cfg, "base_frequencies": [0.1, 0.1, 0.2]}, LIM3, seed=0)


def test_reference_seed_spaces_differ_from_training():
    tags = {load("trajectory", n)["tag"] for n in ("chirp", "cubic")}
    case_tags = {load("evaluate", n)["tag"] for n in ("case1", "case2")}
    assert len(tags) == 2 and len(case_tags) == 2 and not tags & case_tags
    for seed in range(5):
        streams = [tj.family_rng(seed, tag).integers(0, 2**62, 4) for tag in tags]
        streams += [tj.family_rng(seed, tag, r).integers(0, 2**62, 4)
                    for tag in case_tags for r in (1, 2, 3)]
        firsts = {tuple(s) for s in streams}
        assert len(firsts) == len(streams)
    # Same global seed: the Case 1 waypoints are not the training cubic's waypoints.
    lo, hi = -0.5 * np.ones(3), 0.5 * np.ones(3)
    train = stratified_waypoints(tj.family_rng(0, tj.FAMILY_TAGS["cubic"]), 8, lo, hi)
    for r in (1, 2, 3):
        ref = stratified_waypoints(tj.family_rng(0, tj.FAMILY_TAGS["case1"], r), 8, lo, hi)
        assert not np.allclose(ref[1:-1], train[1:-1])
    with pytest.raises(ValueError, match="training tags"):
        tj.references({**load("evaluate", "case1"), "tag": tj.FAMILY_TAGS["cubic"]}, LIM3, 0)
    with pytest.raises(ValueError, match="indices start at 1"):
        tj.family_rng(0, 201, 0)


def test_evaluate_configs_carry_gains():
    for case in ("case1", "case2"):
        cfg = load("evaluate", case)
        assert cfg["t_fin"] == 10.0 and cfg["dt"] == 0.001
        # The gains are the robot's (torque units depend on its inertia): the paper arm's 225 / 30.
        assert (cfg["kp"], cfg["kd"]) == ("${robot.eval_kp}", "${robot.eval_kd}")
        composed = compose((f"evaluate={case}",)).evaluate
        assert (composed.kp, composed.kd) == (225.0, 30.0)
    assert load("evaluate", "case1")["family"] == "cubic"
    assert load("evaluate", "case2")["family"] == "fourier"

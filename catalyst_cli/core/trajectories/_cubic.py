"""Cubic-spline trajectory through seeded waypoints (paper Sec. IV-A.4 and test Case 1, Sec. IV-C).

The spline is ``scipy.interpolate.CubicSpline`` with clamped ends (qd = 0). A clamped cubic has
qdd != 0 at its ends in general; the paper asks for rest (Alg. 2: q = qd = qdd = 0 at both ends),
so two auxiliary knots are added, at the midpoints of the first and last segments, and their values
are solved so that qdd(0) = qdd(T) = 0 (the "cubic spline with assigned initial and final
velocities and accelerations" construction). The result is still one C2 cubic spline through every
waypoint; qd and qdd are the spline's exact derivatives.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline

from catalyst_cli.core.trajectories._common import Trajectory, as_limits, fit_scale, time_grid


def stratified_waypoints(
    rng: np.random.Generator, n_waypoints: int, lo: np.ndarray, hi: np.ndarray
) -> np.ndarray:
    """Waypoints, shape (n_waypoints, dof): first and last 0, the rest a Latin hypercube.

    Each joint's n_waypoints - 2 interior values take one uniform draw from each of as many equal
    strata of [lo_j, hi_j], in a random order of their own; so every joint visits both ends of its
    range to within one stratum, whatever the seed.
    """
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    n_int = n_waypoints - 2
    dof = lo.shape[0]
    u = (rng.permuted(np.tile(np.arange(n_int), (dof, 1)), axis=1).T + rng.random((n_int, dof)))
    wp = np.zeros((n_waypoints, dof))
    wp[1:-1] = lo + (hi - lo) * u / n_int
    return wp


def knot_times(
    waypoints: np.ndarray, T: float, lo: np.ndarray, hi: np.ndarray, spacing_power: float
) -> np.ndarray:
    """Knot times, shape (n_waypoints,), from 0 to T, one horizon shared by all joints.

    Segment i lasts in proportion to (d_i + 0.1 * mean d)^spacing_power, where d_i is the largest
    step of any joint across the segment as a fraction of that joint's span hi - lo. Power 0 gives
    uniform knots; 0.5 evens out the acceleration of big and small steps (qdd ~ step / h^2).
    """
    d = (np.abs(np.diff(waypoints, axis=0)) / (hi - lo)).max(axis=1)
    h = (d + 0.1 * d.mean() + 1e-12) ** spacing_power
    knots = np.concatenate([[0.0], np.cumsum(h / h.sum() * T)])
    knots[-1] = T
    return knots


def rest_to_rest_spline(knots: np.ndarray, waypoints: np.ndarray) -> CubicSpline:
    """Clamped cubic spline through (knots, waypoints) with qdd = 0 at both ends.

    knots : (n,), increasing; waypoints : (n, dof). Two knots are inserted, at the middle of the
    first and last segments; the spline is linear in its values, so the two values that zero the
    end accelerations come from one 2 x 2 solve shared by all joints.
    """
    n, dof = waypoints.shape
    if n < 3:
        raise ValueError(f"a rest-to-rest spline needs at least 3 waypoints; got {n}")
    x = np.concatenate([knots[:1], [0.5 * (knots[0] + knots[1])], knots[1:-1],
                        [0.5 * (knots[-2] + knots[-1])], knots[-1:]])
    y = np.zeros((n + 2, dof + 2))
    y[[0, *range(2, n), n + 1], :dof] = waypoints
    y[1, dof] = 1.0  # unit response of the first auxiliary knot
    y[n, dof + 1] = 1.0  # unit response of the last auxiliary knot
    basis = CubicSpline(x, y, bc_type="clamped")
    acc = basis(x[[0, -1]], 2)  # (2, dof + 2): end accelerations of every column
    aux = np.linalg.solve(acc[:, dof:], -acc[:, :dof])  # (2, dof)
    y_final = y[:, :dof].copy()
    y_final[[1, n]] = aux
    return CubicSpline(x, y_final, bc_type="clamped")


def pull_in_overshoots(
    t: np.ndarray,
    knots: np.ndarray,
    waypoints: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    max_iter: int = 50,
) -> np.ndarray:
    """Waypoints, shape (n, dof), moved inward where the spline overshoots [lo, hi].

    A cubic through waypoints near a bound bulges past it between knots. Shrinking the whole joint
    to fit would cost range of motion everywhere, so each overshoot is removed locally instead:
    the larger (toward that bound) of the two waypoints around the peak is moved inward by the
    excess, and the spline is rebuilt, until no sample is out (or max_iter passes; the caller's
    uniform scaling then removes what is left).
    """
    wp = waypoints.copy()
    n = wp.shape[0]
    for _ in range(max_iter):
        q = rest_to_rest_spline(knots, wp)(t)
        moved = False
        for j in range(wp.shape[1]):
            for sign, bound in ((1.0, hi[j]), (-1.0, lo[j])):
                excess = sign * (q[:, j] - bound)
                out = excess > 0.0
                if not out.any():
                    continue
                edges = np.flatnonzero(np.diff(np.concatenate([[0], out.astype(np.int8), [0]])))
                for start, stop in zip(edges[::2], edges[1::2]):
                    peak = start + int(np.argmax(excess[start:stop]))
                    seg = int(np.clip(np.searchsorted(knots, t[peak]) - 1, 0, n - 2))
                    cand = [k for k in (seg, seg + 1) if 0 < k < n - 1]
                    if not cand:
                        continue
                    k = max(cand, key=lambda i: sign * wp[i, j])
                    wp[k, j] -= sign * excess[peak]
                    moved = True
        if not moved:
            break
    return wp


def cubic(
    t_fin: float,
    dt: float,
    limits,
    rng: np.random.Generator,
    *,
    n_waypoints: int = 100,
    amplitude_fraction: float = 0.95,
    amplitude: float | None = None,
    spacing_power: float = 0.5,
    min_scale: float = 0.5,
) -> Trajectory:
    """Rest-to-rest cubic spline through seeded waypoints covering the range of motion.

    Parameters
    ----------
    t_fin, dt : float
        Horizon and sampling (s); see `time_grid`.
    limits : JointLimits or anything `as_limits` takes
    rng : numpy Generator
        The waypoints.
    n_waypoints : int >= 3
        Waypoints including the two rest points q = 0 at t = 0 and t = t_fin.
    amplitude_fraction : float in (0, 1]
        The waypoints are drawn in amplitude_fraction * [q_min, q_max] ...
    amplitude : float or None
        ... intersected with [-amplitude, amplitude] when given (Case 1: 0.5 rad).
    spacing_power : float >= 0
        See knot_times.
    min_scale : float in (0, 1]
        Overshoots past the bounds are first removed locally (pull_in_overshoots). The horizon
        is fixed, so if a rate limit is broken (or an overshoot is left), each joint's waypoints
        are then shrunk toward 0 by one factor (exact: the spline is linear in its values); a
        factor below min_scale raises ValueError instead, since the trajectory would no longer
        cover its range (use fewer waypoints or a longer horizon).

    Returns
    -------
    trajectory : Trajectory
        t (N,), q, qd, qdd (N, dof); all samples lie within the drawing bounds and the rate
        limits.

    Raises
    ------
    ValueError
        On bad limits or time grid, a setting out of its range, fewer than 4 samples per
        waypoint, or a joint that would shrink below min_scale.
    """
    lim = as_limits(limits)
    t = time_grid(t_fin, dt)
    if int(n_waypoints) != n_waypoints or n_waypoints < 3:
        raise ValueError(f"n_waypoints ({n_waypoints}) must be an integer >= 3")
    if not 0.0 < amplitude_fraction <= 1.0:
        raise ValueError(f"amplitude_fraction ({amplitude_fraction}) must lie in (0, 1]")
    if amplitude is not None and not amplitude > 0.0:
        raise ValueError(f"amplitude ({amplitude}) must be positive")
    if spacing_power < 0.0:
        raise ValueError(f"spacing_power ({spacing_power}) must be >= 0")
    if not 0.0 < min_scale <= 1.0:
        raise ValueError(f"min_scale ({min_scale}) must lie in (0, 1]")
    n_waypoints = int(n_waypoints)
    if t.shape[0] < 4 * n_waypoints:
        raise ValueError(f"{n_waypoints} waypoints need at least {4 * n_waypoints} samples")

    lo, hi = amplitude_fraction * lim.q_min, amplitude_fraction * lim.q_max
    if amplitude is not None:
        lo, hi = np.maximum(lo, -amplitude), np.minimum(hi, amplitude)
    T = float(t[-1])
    wp = stratified_waypoints(rng, n_waypoints, lo, hi)
    knots = knot_times(wp, T, lo, hi, spacing_power)
    spline = rest_to_rest_spline(knots, pull_in_overshoots(t, knots, wp, lo, hi))
    q, qd, qdd = spline(t), spline(t, 1), spline(t, 2)

    scale, binding = fit_scale(q, qd, qdd, lo, hi, lim.qd_max, lim.qdd_max)
    scale = np.minimum(scale, 1.0)
    bad = np.flatnonzero(scale < min_scale)
    if bad.size:
        j = int(bad[0])
        raise ValueError(
            f"cubic trajectory: joint {j + 1} must shrink to {scale[j]:.3f} of its waypoints "
            f"(< min_scale {min_scale}) to meet its {binding[j]} limit over {t_fin} s; use fewer "
            f"waypoints than {n_waypoints} or a longer horizon"
        )
    return Trajectory(t, q * scale, qd * scale, qdd * scale)

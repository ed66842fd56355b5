"""Limits of the OPCET (Algorithm 2): the up-front test that the rate limits can reach the targets."""

from __future__ import annotations

import numpy as np
from scipy.optimize import linprog

from catalyst_cli.core.excitation._basis import HarmonicBasis
from catalyst_cli.core.trajectories._common import JointLimits


def _bump_reach(basis: HarmonicBasis, qd_max, qdd_max) -> np.ndarray | None:
    """Reach of the feasible bump q = A (1 - cos w t)^2 / 4 (harmonics k and 2k, q = qd = qdd = 0 at
    both ends, peak A at t = T_fin / 2k), scaled to the rate limits: a lower bound on the reach.
    None when the harmonic set lacks such a pair."""
    k = basis.harmonics
    pairs = [kk for kk in k if np.any(np.isclose(k, 2 * kk)) and np.isclose(kk, round(kk))]
    if not pairs:
        return None
    w = 2.0 * np.pi * min(pairs) / basis.t_fin
    # q = A/4 (1 - cos)^2: qd = A w/2 sin (1 - cos), qdd = A w^2/2 (cos - cos 2wt); peaks over a period.
    th = np.linspace(0.0, 2.0 * np.pi, 4097)
    qd_peak = 0.5 * w * np.abs(np.sin(th) * (1 - np.cos(th))).max()
    qdd_peak = 0.5 * w**2 * np.abs(np.cos(th) - np.cos(2 * th)).max()
    return np.minimum(qd_max / qd_peak, qdd_max / qdd_peak)


def _lp_reach(basis: HarmonicBasis, qd_max, qdd_max) -> np.ndarray:
    """Largest |q_i(T_fin / 2)| that the rate limits allow on a grid, per joint (LP)."""
    n_lp = int(min(max(64, 8 * basis.harmonics.max()), 1024))
    t = np.arange(n_lp) * basis.t_fin / n_lp
    D1, D2 = basis.design(t, 1), basis.design(t, 2)
    c = -basis.design(np.array([basis.t_fin / 2]), 0)[0]
    A = np.vstack([D1, -D1, D2, -D2])
    out = np.empty(len(qd_max))
    for i, (v, a) in enumerate(zip(qd_max, qdd_max)):
        b = np.concatenate([np.full(2 * n_lp, v), np.full(2 * n_lp, a)])
        res = linprog(c, A_ub=A, b_ub=b, bounds=(None, None), method="highs")
        out[i] = -res.fun if res.status == 0 else np.inf
    return out


def check_reach(basis, lim: JointLimits, target, settings) -> np.ndarray:
    """Check that the rate limits can carry every joint to its targets and min_reach of its range.

    The cheap feasible bump settles most cases; only when it falls short does an LP over the whole
    harmonic set decide.

    Parameters
    ----------
    basis : HarmonicBasis
    lim : JointLimits
    target : TargetMixture or None
        Its means (C, d) on its dep_joints must be reachable.
    settings : OpcetParams
        Reads min_reach_fraction.

    Returns
    -------
    reach : array, shape (dof,)
        The reach per joint (rad) that was established.

    Raises
    ------
    ValueError
        Naming the first joint the limits cannot carry far enough ("infeasible trajectory
        limits").
    """
    need_hi = settings.min_reach_fraction * lim.q_max
    need_lo = settings.min_reach_fraction * -lim.q_min
    if target is not None:
        need_hi[target.dep_joints] = np.maximum(need_hi[target.dep_joints], target.means.max(axis=0))
        need_lo[target.dep_joints] = np.maximum(need_lo[target.dep_joints], -target.means.min(axis=0))
    need = np.maximum(need_hi, need_lo)
    reach = _bump_reach(basis, lim.qd_max, lim.qdd_max)
    if reach is None or np.any(reach < need):
        reach = _lp_reach(basis, lim.qd_max, lim.qdd_max)
    bad = np.flatnonzero(reach < need)
    if bad.size:
        i = int(bad[0])
        raise ValueError(
            f"infeasible trajectory limits: with qd_max {lim.qd_max[i]:g} rad/s and qdd_max "
            f"{lim.qdd_max[i]:g} rad/s^2, joint {i + 1} can move only {reach[i]:.3g} rad from 0 with "
            f"harmonics up to {basis.harmonics.max():g} over {basis.t_fin:g} s, but {need[i]:.3g} rad "
            f"is needed (targets and min_reach_fraction of the range)")
    return reach

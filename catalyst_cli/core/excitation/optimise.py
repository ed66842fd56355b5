"""Stage 2: the Operating-Point-Centred Excitation Trajectory (OPCET), paper Sec. III-2, Algorithm 2.

``optimize_opcet`` minimises Eq. 8, ``l_m + w_r l_r + w_s l_s``, over the multi-sine parameters
phi (_basis) with SLSQP, subject to the hard limits of Algorithm 2:

- q = qd = qdd = 0 at t = 0 and t = T_fin: met exactly by optimising in their null space;
- |qd| <= qd_max and |qdd| <= qdd_max at every output sample: linear in phi, so linear inequality
  constraints of SLSQP. Imposing them at all 180,001 samples would make SLSQP's subproblem huge, so
  the rows sit at the peaks of the output signal that come near a limit, and after each SLSQP round
  the peaks that crept within half the margin of a limit join the set and SLSQP runs again (an
  exchange method for this semi-infinite programme); a quadratic guard on the loss-grid samples
  keeps the trajectory near the limits in between (_problem.GroupProblem).
- q_min <= q <= q_max too (``q_hard``, default on). The paper handles the range only through the
  soft l_r; we make it hard as well because a robot cannot leave its range, while l_r still pushes
  the extremes out to the bounds as the paper intends.

The losses are evaluated on ``n_grid`` uniform samples of the period (FFT, _basis.LossGrid).
The output is the full T_s grid; it is checked and, should a limit still be exceeded, repaired by
scaling phi down (which keeps the homogeneous end conditions); ``repair_scale`` records it.
The dependent joints form one problem, then every other joint its own (see ``_groups``). The variants
trajectory=spread (all lambdas of l_m zero, no targets) and trajectory=ill_centered (targets from
targets.ill_centered_setup) run this same code.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from catalyst_cli.core import seeds
from catalyst_cli.core.excitation._basis import HarmonicBasis, LossGrid
from catalyst_cli.core.excitation._limits import check_reach
from catalyst_cli.core.excitation.losses import TargetMixture, opcet_objective
from catalyst_cli.core.excitation._problem import FullGrid, GroupProblem, feasible_scale
from catalyst_cli.core.excitation._params import OpcetParams
from catalyst_cli.core.excitation._starts import sines_start, tour_start
from catalyst_cli.core.trajectories._common import JointLimits, as_limits, time_grid

__all__ = ["JointLimits", "OpcetParams", "OpcetResult", "optimize_opcet"]

@dataclass
class OpcetResult:
    """The optimised trajectory on the full output grid and how it was obtained.

    Attributes
    ----------
    t : array, shape (N,)
    q, qd, qdd : arrays, shape (N, dof)
    phi : array, shape (dof, 2 n_s + 1)
        Rows [a_i, b_i, q0_i].
    omegas : array, shape (n_s,)
        rad/s.
    losses, start_losses : dict
        Each term of Eq. 8 on the full grid, at the end and at the start that won (l_mu, l_l2,
        l_nll are nan without targets).
    margins : dict
        Smallest distance to each limit over the output, in units of the limit (qd, qdd: 1 -
        max|qd_i|/qd_max_i; q: the distance to the nearer bound over the half-range), per joint
        too, and the end-condition residual ``end`` (max |q|, |qd|, |qdd| at t = 0 and T_fin).
    n_iter, n_starts : int
        SLSQP iterations over all starts and rounds; starts run.
    wall_s, cpu_s : float
        Elapsed and process CPU time.
    repair_scale : float
        The factor the final check scaled phi by (1.0: none needed).
    start_objectives : list of float
        Final objective of every start.
    n_constraints, exchange_rounds : int
        Constraint rows of the winning starts; the most exchange rounds a winner needed.
    reach : array, shape (dof,)
        What `check_reach` established (rad).
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    phi: np.ndarray
    omegas: np.ndarray
    losses: dict
    margins: dict
    n_iter: int
    n_starts: int
    wall_s: float
    cpu_s: float
    repair_scale: float
    start_objectives: list
    n_constraints: int
    exchange_rounds: int
    reach: np.ndarray
    start_losses: dict




def _start(problem: GroupProblem, rng: np.random.Generator,
           jitter: np.random.Generator | None = None) -> np.ndarray:
    """Feasible start: a tour of the targets (``start: tour``, groups with targets) or random-phase
    sines with amplitudes 1/k, scaled to start_fill of the nearest limit on the full grid, then
    (when ``jitter`` is given) perturbed by start_jitter relative noise from its own stream, so
    that the draws of the start itself do not change."""
    basis, target, s = problem.basis, problem.target, problem.settings
    if target is not None and s.start == "tour":
        Z = tour_start(basis, target.means, problem.loss_grid.t, rng, s.tour_transit)
    else:
        centre = None if target is None else target.weights @ target.means
        Z = sines_start(basis, problem.dof, rng, centre)
    Z = Z * min(1.0, s.start_fill * feasible_scale(problem.grid, basis, Z, problem.lim))
    if jitter is not None:
        Z = Z * (1.0 + s.start_jitter * jitter.standard_normal(Z.shape))
    problem.add_rows(Z, band=0.5)
    return Z


def _solve_start(problem: GroupProblem, Z0: np.ndarray):
    """SLSQP with constraint exchange from Z0; returns (Z, objective, n_iter, rounds, Z0).

    SLSQP starts its BFGS matrix from the identity in the variables it is given. It is given
    y = x / c with c = hessian_init^(-1/2), so in x its BFGS matrix starts from hessian_init * I:
    SLSQP's own start is hessian_init = 1. Not in the paper (it names no optimiser); see
    conf/trajectory/catalyst.yaml for why the OPCETs use 0.01.
    """
    s = problem.settings
    c = 1.0 / np.sqrt(s.hessian_init)

    def fun(y):
        f, g = problem.fun(c * y)
        return f, c * g

    y, n_iter = Z0.ravel() / c, 0
    rounds = 0
    while True:
        res = minimize(fun, y, jac=True, method="SLSQP", constraints=problem.constraint(c),
                       options={"maxiter": s.max_iter, "ftol": s.ftol})
        y, n_iter = res.x, n_iter + int(res.nit)
        if rounds >= s.max_exchange or problem.add_rows((c * y).reshape(problem.dof, -1)) == 0:
            break
        rounds += 1
    x = c * y
    Z = x.reshape(problem.dof, problem.n_z)
    return Z, float(problem.fun(x)[0]), n_iter, rounds, Z0


def optimize_opcet(settings: OpcetParams, limits, targets=None, seed=0) -> OpcetResult:
    """Optimise one OPCET (Algorithm 2) and return it on the full output grid.

    Parameters
    ----------
    settings : OpcetParams
        The trajectory config group (its schema subclasses this).
    limits : JointLimits or (q_min, q_max, qd_max, qdd_max)
        Each (dof,); see `as_limits`.
    targets : (weights (C,), means (C, d), covariances (C, d, d), dep_joints (d,)) or None
        dep_joints 0-based. From Stage 1 this is the q-marginal of psi_opt. Needed whenever a
        lambda of l_m is non-zero.
    seed : int or numpy Generator
        The starts draw from SeedSequence children of it.

    Returns
    -------
    result : OpcetResult

    Raises
    ------
    TypeError
        If settings is not an OpcetParams.
    ValueError
        On bad limits, l_m weighted without targets, dependent joints out of range or repeated,
        a target mean outside the joint range, or limits that cannot reach the targets.
    """
    t0, c0 = time.perf_counter(), time.process_time()
    if not isinstance(settings, OpcetParams):
        raise TypeError(f"settings must be OpcetParams, got {type(settings).__name__}")
    lim = as_limits(limits)
    basis = HarmonicBasis(settings.t_fin, settings.harmonic_k)
    t_out = time_grid(settings.t_fin, settings.dt)
    target = None
    if settings.weights.uses_targets:
        if targets is None:
            raise ValueError("the settings weigh l_m but no target means were given")
        target = TargetMixture.build(*targets)
        dep = target.dep_joints
        if np.any(dep < 0) or np.any(dep >= len(lim.q_min)) or len(set(dep.tolist())) != len(dep):
            raise ValueError(f"dependent joints {dep.tolist()} must be distinct 0-based joint indices")
        if np.any(target.means < lim.q_min[dep]) or np.any(target.means > lim.q_max[dep]):
            raise ValueError("a target mean lies outside the joint range [q_min, q_max]")
    reach = check_reach(basis, lim, target, settings)

    grid = FullGrid(basis, t_out)
    if isinstance(seed, np.random.Generator):
        seq = np.random.SeedSequence(int(seed.integers(2**63 - 1)))
    else:
        seq = np.random.SeedSequence([int(seed), int(settings.seed_offset)])
    jitter = None
    if settings.start_jitter > 0:
        entropy = seq.entropy if isinstance(seq.entropy, (list, tuple)) else [seq.entropy]
        jitter = np.random.default_rng(np.random.SeedSequence(
            [*entropy, seeds.JITTER, int(settings.jitter_draw)]))
    dof = len(lim.q_min)
    Z, Z0 = np.zeros((dof, basis.n_z)), np.zeros((dof, basis.n_z))
    info = {"n_iter": 0, "objectives": [], "rows": 0, "rounds": 0}
    repair, fixed = 1.0, None
    loss_grid = LossGrid(basis, settings.n_grid)
    groups = _groups(dof, target)
    for (joints, tgt), g_seq in zip(groups, seq.spawn(len(groups))):
        lim_g = JointLimits(*(a[joints] for a in lim))
        Z_g, Z0[joints] = _optimise_group(settings, basis, grid, lim_g, tgt, g_seq, info, fixed,
                                          jitter)
        # Repair: scale down (the end conditions stay homogeneous) until every output sample keeps
        # half the margin; after a converged exchange this is a no-op.
        s_g = feasible_scale(grid, basis, Z_g, lim_g, settings.q_hard, 0.5 * settings.limit_margin)
        if s_g < 1.0:
            Z_g = Z_g * s_g
        repair = min(repair, s_g)
        Z[joints] = Z_g
        _, QD, QDD = loss_grid.evaluate(Z_g)
        fixed = (QD, QDD) if fixed is None else (np.hstack([fixed[0], QD]), np.hstack([fixed[1], QDD]))
    phi = basis.phi(Z)
    q, qd, qdd = grid.evaluate(phi)
    # The reported terms are Eq. 8 over the whole arm on the full output grid.
    _, losses, _ = opcet_objective(q, qd, qdd, settings.weights, lim.q_min, lim.q_max, target)
    _, start_losses, _ = opcet_objective(*grid.evaluate(basis.phi(Z0)), settings.weights,
                                         lim.q_min, lim.q_max, target)
    return OpcetResult(
        t=t_out, q=q, qd=qd, qdd=qdd, phi=phi, omegas=basis.omegas, losses=losses,
        margins=_margins(q, qd, qdd, lim), n_iter=info["n_iter"], n_starts=len(info["objectives"]),
        wall_s=time.perf_counter() - t0, cpu_s=time.process_time() - c0,
        repair_scale=float(min(repair, 1.0)), start_objectives=info["objectives"],
        n_constraints=info["rows"], exchange_rounds=info["rounds"], reach=reach,
        start_losses=start_losses)


def _groups(dof: int, target: TargetMixture | None):
    """The blocks solved one after the other: (joint indices, target with local indices or None).

    The paper optimises the joint that M does not depend on with l_r and l_s alone (Sec. IV-B).
    We solve the dependent joints first (l_m + l_r + l_s), then every other joint on its own
    (l_r + l_s). l_vol (Eq. 12) of each block takes cov(Z_va) over the block's joints and all the
    joints solved before it (held fixed), so the off-diagonal blocks of the arm's cov(Z_va) are
    still optimised, while each SLSQP problem stays small: one problem over all joints is many times
    slower once many rate limits are active, which is where the joints without targets end up.
    Without targets (spread) every joint is its own block.
    """
    if target is None:
        return [(np.array([j]), None) for j in range(dof)]
    dep = target.dep_joints
    local = TargetMixture(target.weights, target.means, target.covariances, np.arange(len(dep)),
                          target.prec_chol, target.precisions, target.mu_prec)
    rest = np.setdiff1d(np.arange(dof), dep)
    return [(dep, local)] + [(np.array([j]), None) for j in rest]


def _optimise_group(settings, basis, grid, lim: JointLimits, target, seq, info, fixed,
                    jitter=None):
    """Best of n_starts SLSQP runs for one block; returns (Z, Z at its start), each (n_joints, n_z),
    and updates info."""
    best = None
    n_starts = settings.n_starts if target is not None else settings.n_starts_free
    for child in seq.spawn(n_starts):
        problem = GroupProblem(basis, settings, lim, target, grid, fixed)
        Z, obj, it, rounds, Z0 = _solve_start(problem, _start(problem, np.random.default_rng(child),
                                                           jitter))
        info["objectives"].append(obj)
        info["n_iter"] += it
        if best is None or obj < best[1]:
            best = (Z, obj, problem.n_rows(), rounds, Z0)
    info["rows"] += best[2]
    info["rounds"] = max(info["rounds"], best[3])
    return best[0], best[4]


def _margins(q, qd, qdd, lim: JointLimits) -> dict:
    """Smallest relative distance to each limit over the samples, and the end-condition residual."""
    half = 0.5 * (lim.q_max - lim.q_min)
    q_m = np.minimum(lim.q_max - q.max(axis=0), q.min(axis=0) - lim.q_min) / half
    ends = np.concatenate([a[[0, -1]].ravel() for a in (q, qd, qdd)])
    return {"qd": float(np.min(1 - np.abs(qd).max(axis=0) / lim.qd_max)),
            "qdd": float(np.min(1 - np.abs(qdd).max(axis=0) / lim.qdd_max)),
            "q": float(np.min(q_m)), "end": float(np.abs(ends).max()),
            "qd_per_joint": (1 - np.abs(qd).max(axis=0) / lim.qd_max).tolist(),
            "qdd_per_joint": (1 - np.abs(qdd).max(axis=0) / lim.qdd_max).tolist(),
            "q_per_joint": q_m.tolist()}

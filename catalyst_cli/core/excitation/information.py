"""A Swevers-type optimal excitation (Swevers et al. 1997; beyond the paper).

The OPCET's finite Fourier series, its rest-to-rest null space (HarmonicBasis) and its limit
handling (GroupProblem's constraint exchange and guard, feasible starts and repair) with another
objective: −log det of the information matrix A = W_bᵀ W_b / n of the base regressor on the loss
grid. log det is optimised rather than the condition number because it is smooth (the condition
number is a ratio of extreme singular values, non-differentiable where they cross) and it
rewards excitation of every base parameter at once (D-optimality: it shrinks the volume of the
estimates' confidence ellipsoid). The condition number of the column-scaled W_b is reported.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from catalyst_cli.core.excitation._basis import HarmonicBasis, LossGrid
from catalyst_cli.core.excitation._limits import check_reach
from catalyst_cli.core.excitation._problem import FullGrid, GroupProblem, feasible_scale
from catalyst_cli.core.excitation._params import OpcetParams
from catalyst_cli.core.excitation.optimise import _solve_start, _start
from catalyst_cli.core.trajectories._common import JointLimits, as_limits, time_grid

_FD_STEP = 1e-6  # relative to each limit: central differences of the regressor in the states


class InformationResult(NamedTuple):
    """The optimised trajectory on the output grid, with log det and condition number of its
    base regressor on the loss grid, at the optimum and at the start."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    logdet: float
    logdet_start: float
    condition: float
    condition_start: float
    repair_scale: float
    n_iter: int


def information(W: np.ndarray) -> tuple[float, float]:
    """log det(W_bᵀ W_b / n) and the condition number of W_b with unit-norm columns."""
    flat = W.reshape(-1, W.shape[-1])
    sign, logdet = np.linalg.slogdet(flat.T @ flat / W.shape[0])
    scaled = flat / np.linalg.norm(flat, axis=0)
    s = np.linalg.svd(scaled, compute_uv=False)
    return (float(logdet) if sign > 0 else -np.inf), float(s[0] / s[-1])


class InformationProblem(GroupProblem):
    """GroupProblem with −log det(A) as its loss; ``regressor(q, qd, qdd)`` -> (n, dof, r)."""

    def __init__(self, basis, settings, lim: JointLimits, grid: FullGrid, regressor: Callable):
        super().__init__(basis, settings, lim, None, grid)
        self.regressor = regressor

    def loss(self, S):
        W = self.regressor(*S)
        n = W.shape[0]
        flat = W.reshape(-1, W.shape[-1])
        sign, logdet = np.linalg.slogdet(flat.T @ flat / n)
        if sign <= 0 or not np.isfinite(logdet):
            return 1e10, [np.zeros_like(s) for s in S]
        P = W @ np.linalg.inv(flat.T @ flat / n)  # (n, dof, r): W_i A⁻¹
        G = []
        for o in range(3):
            g = np.zeros_like(S[o])
            for j in range(self.dof):
                h = _FD_STEP * self.scale[o, j]
                up, down = [s.copy() for s in S], [s.copy() for s in S]
                up[o][:, j] += h
                down[o][:, j] -= h
                dW = (self.regressor(*up) - self.regressor(*down)) / (2 * h)
                g[:, j] = (2.0 / n) * np.einsum("nir,nir->n", P, dW)
                if o == 1:  # sign(q̇) jumps inside ±h: its derivative there is an artefact
                    g[np.abs(S[1][:, j]) <= h, j] = 0.0
            G.append(-g)
        return -float(logdet), G


def optimize_information(settings: OpcetParams, limits, regressor: Callable,
                         seed: int = 0) -> InformationResult:
    """The finite Fourier series of ``settings`` (harmonics, limits, rest-to-rest ends) that
    maximises log det of the base regressor's information matrix, from settings.n_starts seeded
    random-phase starts; the best wins. Returns it on the full output grid."""
    lim = as_limits(limits)
    basis = HarmonicBasis(settings.t_fin, settings.harmonic_k)
    check_reach(basis, lim, None, settings)
    grid = FullGrid(basis, time_grid(settings.t_fin, settings.dt))
    seq = np.random.SeedSequence([int(seed), int(settings.seed_offset)])
    best, n_iter = None, 0
    for child in seq.spawn(settings.n_starts):
        problem = InformationProblem(basis, settings, lim, grid, regressor)
        Z0 = _start(problem, np.random.default_rng(child))
        Z, obj, it, _, _ = _solve_start(problem, Z0)
        n_iter += it
        if best is None or obj < best[1]:
            best = (Z, obj, Z0)
    Z, _, Z0 = best
    scale = feasible_scale(grid, basis, Z, lim, settings.q_hard, 0.5 * settings.limit_margin)
    if scale < 1.0:  # repair as the OPCET does; a no-op after a converged exchange
        Z = Z * scale
    loss_grid = LossGrid(basis, settings.n_grid)
    logdet, cond = information(regressor(*loss_grid.evaluate(Z)))
    logdet0, cond0 = information(regressor(*loss_grid.evaluate(Z0)))
    q, qd, qdd = grid.evaluate(basis.phi(Z))
    return InformationResult(grid.t, q, qd, qdd, logdet, logdet0, cond, cond0,
                             float(min(scale, 1.0)), n_iter)

"""One OPCET optimisation problem: objective with guard, constraint rows and their exchange."""

from __future__ import annotations

import numpy as np

from catalyst_cli.core.excitation._basis import HarmonicBasis, LossGrid
from catalyst_cli.core.trajectories._common import JointLimits, limit_factors
from catalyst_cli.core.excitation.losses import opcet_objective
from catalyst_cli.core.excitation._params import OpcetParams


class FullGrid:
    """The output grid with its sines and cosines cached: evaluates q, qd, qdd (N, dof) fast."""

    def __init__(self, basis: HarmonicBasis, t: np.ndarray):
        self.t, self.basis = t, basis
        wt = np.multiply.outer(t, basis.omegas)
        self.S, self.C = np.sin(wt), np.cos(wt)

    def evaluate(self, phi):
        w = self.basis.omegas
        n_s = len(w)
        a, b, q0 = phi[:, :n_s], phi[:, n_s:2 * n_s], phi[:, -1]
        q = self.S @ a.T + self.C @ b.T + q0
        qd = self.C @ (a * w).T - self.S @ (b * w).T
        qdd = -(self.S @ (a * w**2).T + self.C @ (b * w**2).T)
        return q, qd, qdd


def bounds(lim: JointLimits, q_hard: bool, shrink: float):
    """Per (order, joint) lower/upper bounds, shape (3, dof), tightened by `shrink` of the half-width."""
    half_q = 0.5 * (lim.q_max - lim.q_min)
    hi = np.vstack([lim.q_max - shrink * half_q, lim.qd_max * (1 - shrink), lim.qdd_max * (1 - shrink)])
    lo = np.vstack([lim.q_min + shrink * half_q, -hi[1], -hi[2]])
    if not q_hard:
        hi[0], lo[0] = np.inf, -np.inf
    return lo, hi


def peaks(f, level_lo, level_hi):
    """Local maxima of f (N,) above level_hi and local minima below level_lo: two index arrays."""
    mid = f[1:-1]
    top = np.flatnonzero((mid >= f[:-2]) & (mid >= f[2:]) & (mid > level_hi)) + 1
    bot = np.flatnonzero((mid <= f[:-2]) & (mid <= f[2:]) & (mid < level_lo)) + 1
    return top, bot


class GroupProblem:
    """Objective and constraint set of one OPCET group in the stacked coordinates x = Z.ravel().

    The linear constraints (one row per output sample, joint, derivative order and side) sit at
    the peaks of the output signal near a limit: they start at the start's peaks above half a
    limit (plus n_con uniform samples if asked) and grow by exchange (``add_rows``). Between the
    rows a guard keeps the trajectory in check: ``guard / n_grid`` times the summed squared
    relative excess over the tightened limits at the loss-grid samples. It is zero wherever those
    samples respect the limits, so at a feasible optimum it adds nothing to Eq. 8; it only stops
    SLSQP from pushing the trajectory through the limits between rows.
    """

    def __init__(self, basis, settings: OpcetParams, lim: JointLimits, target, grid: FullGrid,
                 fixed_va=None):
        self.basis, self.settings, self.lim, self.target, self.grid = basis, settings, lim, target, grid
        self.fixed_va = fixed_va     # (FQD, FQDD) on the loss grid of joints solved before, or None
        self.dof, self.n_z = len(lim.q_min), basis.n_z
        self.loss_grid = LossGrid(basis, settings.n_grid)
        self.weights = settings.weights
        self.orders = (0, 1, 2) if settings.q_hard else (1, 2)
        self.lo, self.hi = bounds(lim, settings.q_hard, settings.limit_margin)
        # Exchange: a round is needed when a sample comes within half the margin of a limit; it
        # adds every peak within add_band of a limit, so peaks about to become active join too.
        self.lo_chk, self.hi_chk = bounds(lim, settings.q_hard, 0.5 * settings.limit_margin)
        self.lo_add, self.hi_add = bounds(lim, settings.q_hard, settings.add_band)
        self.scale = np.vstack([0.5 * (lim.q_max - lim.q_min), lim.qd_max, lim.qdd_max])
        t_con = (np.arange(settings.n_con) + 0.5) * basis.t_fin / max(settings.n_con, 1)
        self.rows = {(o, j, side): set(t_con[:settings.n_con].tolist())
                     for o in self.orders for j in range(self.dof) for side in (1, -1)}
        self.n_eval = 0

    def fun(self, x):
        Z = x.reshape(self.dof, self.n_z)
        S = self.loss_grid.evaluate(Z)
        total, G = self.loss(S)
        rho = self.settings.guard / len(S[0])
        for o in self.orders:
            over = (np.maximum(S[o] - self.hi[o], 0.0) - np.maximum(self.lo[o] - S[o], 0.0)) / self.scale[o]
            total += rho * float(np.sum(over**2))
            G[o] = G[o] + (2.0 * rho) * over / self.scale[o]
        grad = self.loss_grid.gradient(*G)
        self.n_eval += 1
        if not np.isfinite(total):
            return 1e10, np.zeros_like(x)
        return total, grad.ravel()

    def loss(self, S):
        """The objective on the loss grid S = (Q, QD, QDD) and its gradients (Eq. 8 here; the
        information objective of trajectory=fourier_optimal overrides it)."""
        total, _, G = opcet_objective(*S, self.weights, self.lim.q_min, self.lim.q_max, self.target,
                                      self.fixed_va)
        return total, list(G)

    def n_rows(self) -> int:
        return sum(len(v) for v in self.rows.values())

    def constraint(self, scale: float = 1.0):
        """SLSQP 'ineq' dict for the current rows in y = x / scale: G x <= h written as
        h - (scale G) y >= 0."""
        blocks, h = [], []
        for (o, j, side), ts in self.rows.items():
            if not ts:
                continue
            R = np.zeros((len(ts), self.dof * self.n_z))
            R[:, j * self.n_z:(j + 1) * self.n_z] = (side * scale) * self.basis.design(
                np.array(sorted(ts)), o)
            blocks.append(R)
            h.append(np.full(len(ts), self.hi[o, j] if side > 0 else -self.lo[o, j]))
        if not blocks:
            return []
        G, h = np.vstack(blocks), np.concatenate(h)
        return [{"type": "ineq", "fun": lambda x: h - G @ x, "jac": lambda x: -G}]

    def add_rows(self, Z, band: float | None = None) -> int:
        """Add the peaks of Z within add_band of a limit, if some sample is within half the margin
        of one; with ``band`` given, add the peaks within that band unconditionally. At most
        max_rows rows in all, the peaks nearest their limit first. Returns how many were added."""
        out = self.grid.evaluate(self.basis.phi(Z))
        if band is not None:
            lo_add, hi_add = bounds(self.lim, self.settings.q_hard, band)
        else:
            lo_add, hi_add = self.lo_add, self.hi_add
        if band is None and all(
                np.all(out[o][:, j] <= self.hi_chk[o, j]) and np.all(out[o][:, j] >= self.lo_chk[o, j])
                for o in self.orders for j in range(self.dof)):
            return 0
        cand = []                       # (closeness to the limit, key, time)
        for o in self.orders:
            for j in range(self.dof):
                f = out[o][:, j]
                top, bot = peaks(f, lo_add[o, j], hi_add[o, j])
                for side, idx, lim in ((1, top, self.hi[o, j]), (-1, bot, self.lo[o, j])):
                    rows = self.rows[(o, j, side)]
                    for i in idx:
                        if self.grid.t[i] not in rows:
                            cand.append((f[i] / lim if lim != 0 else 0.0, (o, j, side), self.grid.t[i]))
        room = self.settings.max_rows - self.n_rows()
        cand.sort(key=lambda c: -c[0])
        for _, key, t in cand[:max(room, 0)]:
            self.rows[key].add(t)
        return min(len(cand), max(room, 0))


def feasible_scale(grid: FullGrid, basis, Z, lim: JointLimits, q_hard: bool = True,
                   margin: float = 0.0) -> float:
    """Largest s such that s * Z keeps every output sample within (1 - margin) of each limit
    (the range: within margin of its half-width from either bound)."""
    q, qd, qdd = grid.evaluate(basis.phi(Z))
    lo, hi = bounds(lim, q_hard, margin)
    return float(np.min(limit_factors(q, qd, qdd, lo[0], hi[0], hi[1], hi[2])))

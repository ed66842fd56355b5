"""EM in one pass over the data per iteration, from second-moment features (float64).

The same algorithm as `_em_fast` (scikit-learn's k-means start, E and M steps, stopping rule and
choice among ``n_init`` starts), with the steps written in the expanded quadratic form:

* With the features ``phi(x) = [x_i x_j (i <= j), x, 1]`` (m = d(d+1)/2 + d + 1 of them, computed
  once per fit), ``log pi_k + log N(x | mu_k, Sigma_k)`` is linear in ``phi(x)``:
  ``-1/2 x'L x + (L mu)'x + c_k`` with ``L = Sigma_k^-1``. The E step for a block of rows is one
  GEMM ``(C, m) @ (m, rows)`` (scikit-learn's is ``C * d`` outputs per row, ours ``C``).
* The M step needs only ``sum_i r_ki phi(x_i)``: n_k, the first and the second moments. That is a
  second GEMM ``resp_block (C, rows) @ phi_block' (rows, m)`` on the block the E step just made,
  while it is still in cache, so responsibilities are never stored for the whole data set and one
  iteration reads the data once. ``Sigma_k = S2_k / n_k - mu_k mu_k'`` (+ reg_covar).

The iterates are the same as scikit-learn's up to rounding, but the rounding differs: the
expanded forms cancel (``x'L x - 2 mu'L x + mu'L mu``; ``E[x x'] - mu mu'``), which costs about
``eps * |x|^2 * ||L||`` in a log-density and ``eps * |x|^2 / lambda_min`` relative in a
covariance. On z-scored data (|x| of a few units) and reg_covar >= 1e-6 that is below 1e-8, which
is why this engine is float64 and is tested against the exact engine on its own tolerance
(final log-likelihood, iteration count), not on ``_em_fast``'s 1e-10. Row blocks have fixed
boundaries and their partial sums are added in a fixed order, so the result does not depend on
the number of worker threads.
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from catalyst_cli.core.mixture._em_fast import (_EPS10, _LANES, Callback, EMState, RunResult,
                                                fit_restarts, precision_cholesky)

_BLOCK_ROWS = 2048  # features of a block (m x rows float64, 1.5 MB at d = 12) stay in L2
_LOG_2PI = math.log(2.0 * math.pi)
_FLOOR = -700.0  # log-responsibilities below this (relative to the row's largest) become 0
_EXP_FLOOR = math.exp(_FLOOR)


class _Moments:
    """The features phi(X)' (m, n), the row blocks and lanes, and the per-lane buffers.

    Rows of the features, in order: the d(d+1)/2 products x_i x_j (i <= j, row-major upper
    triangle), the d coordinates, 1. Blocks of ``block`` rows are grouped into at most _LANES
    fixed lanes, each summed in order, as in `_em_fast`.
    """

    def __init__(self, X: np.ndarray, n_components: int, n_workers: int, block: int | None):
        n, d = X.shape
        C = n_components
        self.n, self.d, self.C = n, d, C
        self.iu = np.triu_indices(d)
        self.n_quad = len(self.iu[0])
        self.m = self.n_quad + d + 1
        FT = np.empty((self.m, n))  # rows are features: a block is a (m, rows) slice
        np.multiply(X.T[self.iu[0]], X.T[self.iu[1]], out=FT[:self.n_quad])
        FT[self.n_quad:self.n_quad + d] = X.T
        FT[-1] = 1.0
        self.X, self.FT = X, FT
        block = block or _BLOCK_ROWS
        blocks = [(a, min(a + block, n)) for a in range(0, n, block)]
        n_lanes = min(_LANES, len(blocks))
        cut = np.linspace(0, len(blocks), n_lanes + 1).round().astype(int)
        self.lanes = [blocks[cut[i]:cut[i + 1]] for i in range(n_lanes)]
        self.n_workers = max(1, min(n_workers, n_lanes))
        self.L = [np.empty((C, block)) for _ in range(self.n_workers)]
        self.partial = np.empty((n_lanes, C, self.m))
        self.loglik = np.empty(n_lanes)
        self.pool = ThreadPoolExecutor(self.n_workers) if self.n_workers > 1 else None

    def close(self):
        if self.pool is not None:
            self.pool.shutdown()

    def map_blocks(self, fn):
        """fn(worker, lane, a, b) for every block; worker w takes lanes w, w + n_workers, ..."""
        W = self.n_workers

        def work(w):
            for lane in range(w, len(self.lanes), W):
                for a, b in self.lanes[lane]:
                    fn(w, lane, a, b)

        if self.pool is None:
            work(0)
            return
        for f in [self.pool.submit(work, w) for w in range(W)]:
            f.result()


def _coefficients(state: EMState, mo: _Moments) -> np.ndarray:
    """A (C, m) with ``A @ phi(x) = log pi_k + log N(x | mu_k, Sigma_k)``."""
    P = state.prec_chol
    C, d, _ = P.shape
    prec = P @ P.transpose(0, 2, 1)
    i, j = mo.iu
    A = np.empty((C, mo.m))
    A[:, :mo.n_quad] = np.where(i == j, -0.5, -1.0) * prec[:, i, j]  # x_i x_j, i <= j
    A[:, mo.n_quad:-1] = np.einsum("kij,kj->ki", prec, state.means)
    white = np.einsum("ki,kij->kj", state.means, P)  # P' mu: mu'L mu = |P' mu|^2
    log_det = np.log(np.diagonal(P, axis1=1, axis2=2)).sum(axis=1)
    A[:, -1] = (log_det - 0.5 * d * _LOG_2PI + np.log(state.weights)
                - 0.5 * np.einsum("kj,kj->k", white, white))
    return A


def _parameters(S: np.ndarray, mo: _Moments, reg_covar: float,
                normalise_weights: bool = True) -> EMState:
    """scikit-learn's M step from the moment sums S (C, m) = sum_i r_ki phi(x_i)."""
    C, d = mo.C, mo.d
    nk = S[:, -1] + _EPS10
    means = S[:, mo.n_quad:-1] / nk[:, None]
    second = np.empty((C, d, d))
    i, j = mo.iu
    second[:, i, j] = S[:, :mo.n_quad]
    second[:, j, i] = S[:, :mo.n_quad]
    # sum_i r (x - mu)(x - mu)' = S2 - s1 mu' - mu s1' + (sum r) mu mu', with s1 = nk mu
    s1 = S[:, mo.n_quad:-1]
    cov = second - np.einsum("ki,kj->kij", s1, means) - np.einsum("ki,kj->kij", means, s1)
    cov += S[:, -1, None, None] * np.einsum("ki,kj->kij", means, means)
    cov /= nk[:, None, None]
    cov.reshape(C, d * d)[:, :: d + 1] += reg_covar
    weights = nk / nk.sum() if normalise_weights else nk / mo.n
    return EMState(weights, means, cov, precision_cholesky(cov))


def iteration(mo: _Moments, state: EMState, reg_covar: float):
    """One EM iteration in one pass: returns (mean log-likelihood under `state`, new state)."""
    A = _coefficients(state, mo)
    FT = mo.FT

    def block(w, lane, a, b):
        m = b - a
        Fb = FT[:, a:b]
        L = mo.L[w][:, :m]
        np.matmul(A, Fb, out=L)  # log pi_k N(x | k), (C, rows)
        top = L.max(axis=0)
        L -= top
        # exp of anything below _FLOOR is below 1e-304 of the largest term of its row: those
        # are set to exactly 0 (scikit-learn gets 0 or a subnormal there), which keeps exp off
        # its slow underflow path and lets the M step skip components absent from the block.
        np.maximum(L, _FLOOR, out=L)
        np.exp(L, out=L)
        L -= _EXP_FLOOR
        total = L.sum(axis=0)
        mo.loglik[lane] += np.log(total).sum() + top.sum()
        np.reciprocal(total, out=total)
        L *= total
        active = np.flatnonzero(L.max(axis=1) > 0.0)
        if active.size == len(L):
            mo.partial[lane] += L @ Fb.T
        else:
            mo.partial[lane, active] += L[active] @ Fb.T

    mo.partial.fill(0.0)
    mo.loglik.fill(0.0)
    mo.map_blocks(block)
    S = mo.partial.sum(axis=0)
    return float(mo.loglik.sum() / mo.n), _parameters(S, mo, reg_covar)


def _initial_state(mo: _Moments, labels: np.ndarray, reg_covar: float) -> EMState:
    """The M step on k-means' one-hot responsibilities (scikit-learn: weights nk / n)."""
    onehot = np.zeros((mo.C, mo.n))
    onehot[labels, np.arange(mo.n)] = 1.0
    S = onehot @ mo.FT.T
    return _parameters(S, mo, reg_covar, normalise_weights=False)


def fit(X: np.ndarray, n_components: int, *, reg_covar: float, max_iter: int, tol: float,
        n_init: int, random_state: int | None, means_init: np.ndarray | None,
        n_workers: int = 1, callback: Callback | None = None,
        block: int | None = None, labels_init: np.ndarray | None = None,
        state_init: EMState | None = None) -> RunResult:
    """`_em_fast.fit` (scikit-learn's ``GaussianMixture.fit``) with the one-pass iteration.

    Arguments and result as `_em_fast.fit`; ``block`` is the rows per fused block.
    """
    mo = _Moments(X, n_components, n_workers, block)
    try:
        return fit_restarts(X, n_components, lambda labels: _initial_state(mo, labels, reg_covar),
                            lambda state: iteration(mo, state, reg_covar), max_iter=max_iter,
                            tol=tol, n_init=n_init, random_state=random_state,
                            means_init=means_init, callback=callback, labels_init=labels_init,
                            state_init=state_init)
    finally:
        mo.close()

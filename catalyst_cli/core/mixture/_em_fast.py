"""Lean EM for full-covariance Gaussian mixtures with scikit-learn's iterates.

scikit-learn's ``GaussianMixture`` spends most of an iteration on element-wise work over
(n, d) temporaries allocated per component. This module runs the same algorithm -- same k-means
initialisation, same E and M steps, same stopping rule, same choice among ``n_init`` starts --
but on the transposed layout ``resp (C, n)``, one row block at a time, with buffers reused
across iterations:

* E step: the whitened residuals of every component for a block of rows come from one GEMM,
  ``Y = W @ [X, 1]^T`` with ``W[(k, j), :] = [P_k[:, j], -(mu_k @ P_k)[j]]`` (``P_k`` the
  Cholesky factor of the precision, scikit-learn's ``precisions_cholesky_``); squared in place
  and summed over j they give the Mahalanobis terms. Log-sum-exp then runs over the C rows.
* M step: ``nk`` and the means come from the whole ``resp``; the covariances from a second pass,
  where ``D = sqrt(resp_k) * (x - mu_k)`` is formed per block and ``D_k @ D_k^T`` is a SYRK.
  A component whose responsibilities are exactly zero on most rows (typical of trajectory data,
  where each component covers a stretch of the path) is summed over its other rows only, which
  leaves the sum unchanged.

The k-means start, the EM loop and the choice among starts (`fit_restarts`, `run_em`) are
shared with `_em_onepass`, which brings its own step.

The arithmetic differs from scikit-learn's only in the order of summation, so the iterates agree
to rounding. Row blocks have fixed boundaries and their partial sums are added in a fixed order,
so the result does not depend on the number of worker threads (BLAS runs single-threaded inside
the steps; the parallelism is the worker threads, which also share the element-wise work).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from catalyst_cli.core.mixture._gaussian import precision_cholesky  # the one copy

_BLOCK_ELEMENTS = 1 << 17  # rows per block x C*d: the residual buffer (1 MiB) stays in L2 cache
_LANES = 8  # fixed groups of blocks, each summed in order: results independent of thread count
_LOG_2PI = math.log(2.0 * math.pi)
_SPARSE_FRACTION = 0.25  # a component with at most this share of rows is summed over them alone
_EPS10 = 10 * np.finfo(np.float64).eps  # scikit-learn adds this to nk so that no weight is zero

@dataclass
class EMState:
    """Parameters of one EM start. weights (C,), means (C, d), covariances (C, d, d),
    prec_chol (C, d, d) with ``inv(covariances[k]) = prec_chol[k] @ prec_chol[k].T``."""

    weights: np.ndarray
    means: np.ndarray
    covariances: np.ndarray
    prec_chol: np.ndarray


# callback(init, n_iter, lower_bound, state) after each M step; `state` holds the new parameters
# and lower_bound is the mean log-likelihood of the parameters before that M step, as in sklearn.
Callback = Callable[[int, int, float, EMState], None]


class _Workspace:
    """Data in the layouts the steps need, and the buffers reused across iterations.

    X (n, d); XaT (d+1, n) = [X, 1]^T; resp (C, n); log_norm (n,); per worker a residual buffer
    Y (C*d, block), a (C, block) buffer G and a (C, d, d) buffer S; per lane a partial sum.
    """

    def __init__(self, X: np.ndarray, n_components: int, n_workers: int,
                 block: int | None = None):
        n, d = X.shape
        C = n_components
        self.n, self.d, self.C = n, d, C
        block = block or max(64, _BLOCK_ELEMENTS // (C * d))
        self.X = X
        self.XaT = np.empty((d + 1, n))
        self.XaT[:d] = X.T
        self.XaT[d] = 1.0
        self.resp = np.empty((C, n))
        self.log_norm = np.empty(n)
        blocks = [(a, min(a + block, n)) for a in range(0, n, block)]
        cut = np.linspace(0, len(blocks), min(_LANES, len(blocks)) + 1).round().astype(int)
        self.lanes = [blocks[cut[i]:cut[i + 1]] for i in range(len(cut) - 1)]
        self.n_workers = max(1, min(n_workers, len(self.lanes)))
        self.Y = [np.empty((C * d, block)) for _ in range(self.n_workers)]
        self.G = [np.empty((C, block)) for _ in range(self.n_workers)]
        self.S = [np.empty((C, d, d)) for _ in range(self.n_workers)]
        self.partial = np.empty((len(self.lanes), C, d, d))
        self.pool = ThreadPoolExecutor(self.n_workers) if self.n_workers > 1 else None

    def close(self):
        if self.pool is not None:
            self.pool.shutdown()

    def _run(self, tasks):
        if self.pool is None or len(tasks) < 2:
            for task in tasks:
                task()
            return
        for f in [self.pool.submit(task) for task in tasks]:
            f.result()

    def map_items(self, items, fn):
        """Call fn(item) for every item, on the workers."""
        self._run([lambda item=item: fn(item) for item in items])

    def map_blocks(self, fn):
        """Call fn(worker, lane, a, b) for every row block [a, b).

        Worker w takes lanes w, w + n_workers, ... and the blocks of a lane in order, so what
        a lane accumulates does not depend on the number of workers.
        """
        W = self.n_workers

        def work(w):
            for lane in range(w, len(self.lanes), W):
                for a, b in self.lanes[lane]:
                    fn(w, lane, a, b)

        self._run([lambda w=w: work(w) for w in range(W)])


def e_step(ws: _Workspace, state: EMState) -> float:
    """Fill ws.resp (C, n) with the responsibilities; return the mean log-likelihood."""
    C, d = ws.C, ws.d
    P = state.prec_chol
    # Rows (k, j) of W: sqrt(1/2) [P_k[:, j], -(mu_k @ P_k)[j]], so that the squares of
    # W @ [x, 1] summed over j are half the Mahalanobis distance of x to component k.
    W = np.empty((C, d, d + 1))
    W[:, :, :d] = P.transpose(0, 2, 1)
    W[:, :, d] = -np.einsum("ki,kij->kj", state.means, P)
    W *= math.sqrt(0.5)
    W = W.reshape(C * d, d + 1)
    log_det = np.log(np.diagonal(P, axis1=1, axis2=2)).sum(axis=1)
    const = (log_det - 0.5 * d * _LOG_2PI + np.log(state.weights))[:, None]

    def block(w, lane, a, b):
        m = b - a
        Y = ws.Y[w][:, :m]
        np.matmul(W, ws.XaT[:, a:b], out=Y)
        Y3 = Y.reshape(C, d, m)
        L = ws.resp[:, a:b]
        np.einsum("kjm,kjm->km", Y3, Y3, out=L)
        np.subtract(const, L, out=L)  # log pi_k + log N(x | mu_k, Sigma_k)
        top = L.max(axis=0)
        L -= top
        np.exp(L, out=L)
        total = L.sum(axis=0)
        L /= total
        np.log(total, out=total)
        np.add(total, top, out=ws.log_norm[a:b])

    with np.errstate(under="ignore"):
        ws.map_blocks(block)
    return float(ws.log_norm.mean())


def m_step(ws: _Workspace, reg_covar: float, normalise_weights: bool = True) -> EMState:
    """Maximisation from ws.resp (C, n): scikit-learn's ``_estimate_gaussian_parameters``.

    With ``normalise_weights=False`` the weights are nk / n, as scikit-learn's initialisation
    leaves them.
    """
    C, d = ws.C, ws.d
    nk = ws.resp.sum(axis=1) + _EPS10
    means = (ws.resp @ ws.X) / nk[:, None]
    cov = np.empty((C, d, d))
    # Rows whose responsibility is exactly zero add exactly zero to a component's scatter, so a
    # component that holds few rows (on trajectory data most do) is summed over those rows
    # alone; the others go through the blocked pass over all rows.
    counts = np.count_nonzero(ws.resp, axis=1)
    few = counts <= _SPARSE_FRACTION * ws.n
    ws.map_items([int(k) for k in np.flatnonzero(few)],
                 lambda k: _scatter_of_support(ws, k, means[k], out=cov[k]))
    many = np.flatnonzero(~few)
    if many.size:
        cov[many] = _scatter_blocked(ws, many, means[many])
    cov /= nk[:, None, None]
    cov.reshape(C, d * d)[:, :: d + 1] += reg_covar
    weights = nk / nk.sum() if normalise_weights else nk / ws.n
    return EMState(weights, means, cov, precision_cholesky(cov))


def _scatter_of_support(ws: _Workspace, k: int, mean: np.ndarray, out: np.ndarray) -> None:
    """sum_i resp[k, i] (x_i - mean)(x_i - mean)^T over the rows with resp[k, i] > 0."""
    rows = np.flatnonzero(ws.resp[k])
    D = ws.X[rows]
    D -= mean
    D *= np.sqrt(ws.resp[k, rows])[:, None]
    np.matmul(D.T, D, out=out)  # SYRK


def _scatter_blocked(ws: _Workspace, ks: np.ndarray, means: np.ndarray) -> np.ndarray:
    """Scatter matrices (len(ks), d, d) of components ks, one row block at a time."""
    Ck, d = len(ks), ws.d
    all_k = Ck == ws.C
    A = np.empty((Ck, d, d + 1))  # rows [e_j, -mu_kj]: one GEMM gives x - mu_k, exactly
    A[:, :, :d] = np.eye(d)
    A[:, :, d] = -means
    A = A.reshape(Ck * d, d + 1)

    def block(w, lane, a, b):
        m = b - a
        D = ws.Y[w][: Ck * d, :m]
        np.matmul(A, ws.XaT[:, a:b], out=D)
        s = ws.G[w][:Ck, :m]
        if all_k:
            np.sqrt(ws.resp[:, a:b], out=s)
        else:
            np.take(ws.resp[:, a:b], ks, axis=0, out=s)
            np.sqrt(s, out=s)
        D3 = D.reshape(Ck, d, m)
        D3 *= s[:, None, :]
        S = ws.S[w][:Ck]
        np.matmul(D3, D3.transpose(0, 2, 1), out=S)  # one SYRK per component
        ws.partial[lane, :Ck] += S

    ws.partial[:, :Ck] = 0.0
    ws.map_blocks(block)
    return ws.partial[:, :Ck].sum(axis=0)


def kmeans_labels(X: np.ndarray, n_components: int,
                  random_state: np.random.RandomState) -> np.ndarray:
    """The labels of scikit-learn's ``init_params="kmeans"`` start (one KMeans run)."""
    from sklearn.cluster import KMeans

    return KMeans(n_clusters=n_components, n_init=1, random_state=random_state).fit(X).labels_


@dataclass
class RunResult:
    state: EMState
    lower_bound: float
    n_iter: int
    converged: bool


# step(state) -> (mean log-likelihood under `state`, the parameters after one E and M step)
Step = Callable[[EMState], tuple[float, EMState]]


def run_em(state: EMState, step: Step, *, max_iter: int, tol: float, init: int = 0,
           callback: Callback | None = None) -> RunResult:
    """scikit-learn's EM loop for one start (``BaseMixture.fit_predict``, inner loop)."""
    lower_bound = -np.inf
    for n_iter in range(1, max_iter + 1):
        prev = lower_bound
        lower_bound, state = step(state)
        if callback is not None:
            callback(init, n_iter, lower_bound, state)
        if abs(lower_bound - prev) < tol:
            return RunResult(state, lower_bound, n_iter, True)
    return RunResult(state, lower_bound, max_iter, False)


def fit_restarts(X: np.ndarray, n_components: int, initial_state: Callable[[np.ndarray], EMState],
                 step: Step, *, max_iter: int, tol: float, n_init: int,
                 random_state: int | None, means_init: np.ndarray | None,
                 callback: Callback | None = None,
                 labels_init: np.ndarray | None = None,
                 state_init: EMState | None = None) -> RunResult:
    """scikit-learn's choice among ``n_init`` starts, for either engine's step.

    Every start draws its k-means labels from one ``RandomState(random_state)``, as scikit-learn
    does, and ``initial_state(labels)`` turns them into parameters (the M step on one-hot
    responsibilities); ``means_init`` replaces only the means. The start with the highest final
    lower bound wins. With max_iter == 0 the last start's initial parameters are returned with
    lower bound -inf, as scikit-learn does. ``labels_init`` (n,) in 0..C-1, when given, stands in
    for the k-means labels (one start; the caller makes sure n_init is 1). ``state_init``, when
    given, is the start itself (scikit-learn's weights_init, means_init and precisions_init): one
    start, no k-means.
    """
    from sklearn.utils import check_random_state
    from threadpoolctl import threadpool_limits

    if state_init is not None and n_init != 1:
        raise ValueError(f"state_init fixes the start, so n_init must be 1 (got {n_init})")
    rs = check_random_state(random_state)
    best: RunResult | None = None
    for init in range(n_init):
        labels = (kmeans_labels(X, n_components, rs)  # with the caller's thread settings
                  if labels_init is None and state_init is None else labels_init)
        # BLAS runs single-threaded in the EM steps: the row-block workers are the
        # parallelism, and they also share out the element-wise work.
        with threadpool_limits(limits=1, user_api="blas"):
            state = initial_state(labels) if state_init is None else state_init
            if means_init is not None:
                state = EMState(state.weights, np.array(means_init, dtype=float),
                                state.covariances, state.prec_chol)
            if max_iter == 0:
                best = RunResult(state, -np.inf, 0, False)
                continue
            res = run_em(state, step, max_iter=max_iter, tol=tol, init=init, callback=callback)
        if best is None or res.lower_bound > best.lower_bound or best.lower_bound == -np.inf:
            best = res
    return best


def fit(X: np.ndarray, n_components: int, *, reg_covar: float, max_iter: int, tol: float,
        n_init: int, random_state: int | None, means_init: np.ndarray | None,
        n_workers: int = 1, callback: Callback | None = None,
        block: int | None = None, labels_init: np.ndarray | None = None,
        state_init: EMState | None = None) -> RunResult:
    """scikit-learn's ``GaussianMixture(covariance_type="full").fit`` (no warm start).

    X : (n, d) float64, C-contiguous, already checked. Starts and their choice as in
    `fit_restarts`. ``n_workers`` threads share the row blocks (of ``block`` rows; None picks a
    size that fits the cache); the result does not depend on ``n_workers``.
    """
    ws = _Workspace(X, n_components, n_workers, block)

    def initial_state(labels):
        ws.resp.fill(0.0)
        ws.resp[labels, np.arange(ws.n)] = 1.0
        return m_step(ws, reg_covar, normalise_weights=False)

    def step(state):
        lower_bound = e_step(ws, state)
        return lower_bound, m_step(ws, reg_covar)

    try:
        return fit_restarts(X, n_components, initial_state, step, max_iter=max_iter, tol=tol,
                            n_init=n_init, random_state=random_state, means_init=means_init,
                            callback=callback, labels_init=labels_init, state_init=state_init)
    finally:
        ws.close()

"""EM for full-covariance Gaussian mixtures.

`fit_gaussian_mixture` is the one entry point the rest of the package uses. ``engine="sklearn"``
runs scikit-learn's ``GaussianMixture``; ``engine="fast"`` runs `_em_fast`, the same algorithm
(same k-means initialisation, iterates, stopping rule and choice among starts) several times
faster; ``engine="onepass"`` runs `_em_onepass`, the same algorithm again with both steps of an
iteration fused into one pass over second-moment features (float64; the same iterates up to a
rounding of about 1e-9 instead of 1e-13, see that module).
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass

import numpy as np

ENGINES = ("sklearn", "fast", "onepass")
_OWN_ENGINES = {"fast": "_em_fast", "onepass": "_em_onepass"}


@dataclass(frozen=True)
class MixtureFit:
    """A fitted mixture.

    Attributes
    ----------
    weights : array, shape (C,)
    means : array, shape (C, d)
    covariances : array, shape (C, d, d)
    lower_bound : float
        Mean log-likelihood per sample of the best start, as scikit-learn reports it.
    n_iter : int
    converged : bool
    n_iter_start : int
        EM iterations of the coarse fit the start came from (0: none, ``coarse_stride`` 1).
    """

    weights: np.ndarray
    means: np.ndarray
    covariances: np.ndarray
    lower_bound: float  # mean log-likelihood per sample of the best init, as sklearn reports it
    n_iter: int
    converged: bool
    n_iter_start: int = 0


def fit_gaussian_mixture(
    Z: np.ndarray,
    n_components: int,
    *,
    reg_covar: float = 1e-6,
    max_iter: int = 100,
    tol: float = 1e-3,
    n_init: int = 1,
    random_state: int | np.random.Generator | None = None,
    means_init: np.ndarray | None = None,
    labels_init: np.ndarray | None = None,
    engine: str = "sklearn",
    coarse_stride: int = 1,
) -> MixtureFit:
    """Fit a full-covariance GMM by EM from a k-means start (paper Eq. 1).

    Every engine gives scikit-learn's ``GaussianMixture(covariance_type="full")`` result for the
    same arguments. ``engine="fast"`` and ``"onepass"`` use as many threads as the BLAS thread
    limit in force allows (threadpoolctl), and emit no ConvergenceWarning (scikit-learn does
    when a fit did not converge; ours only report it).

    Parameters
    ----------
    Z : array, shape (n_samples, d)
        Taken as float64 by every engine.
    n_components : int
    reg_covar : float
        Added to every covariance's diagonal.
    max_iter : int
    tol : float
        Convergence: the change of the lower bound falls below it.
    n_init : int
        k-means starts; the one with the best final lower bound wins.
    random_state : int, numpy Generator or None
        Seeds the k-means starts (a Generator gives one integer seed).
    means_init : array, shape (n_components, d), or None
        scikit-learn's semantics: only the initial means are replaced; weights and covariances
        still come from k-means.
    labels_init : array of int, shape (n_samples,), or None
        Stands in for the k-means labels: the start is the M step on these one-hot
        responsibilities (then ``means_init``, if given, replaces its means), so there is one
        start and n_init must be 1. scikit-learn has no such argument; its engine gets the same
        start as weights_init, means_init and precisions_init.
    engine : {"sklearn", "fast", "onepass"}
    coarse_stride : int
        1: the start is k-means' (or ``labels_init``). s > 1: the start is the fitted mixture of
        every s-th row of Z, itself fitted with these arguments from its own k-means start(s);
        EM then runs on every row of Z from those parameters, with the same tol and max_iter.
        Not in the paper: the fit is still EM on all of Z, converged by the
        same rule, and the subsample only places its start (docs/performance.md measures it).
        With n_init > 1 every restart runs both fits (restart 0's k-means from random_state,
        restart r's from the r-th draw of ``RandomState(random_state)``) and the highest final
        lower bound on all of Z wins.

    Returns
    -------
    fit : MixtureFit
        ``lower_bound`` is the mean log-likelihood before the last M step of the winning start,
        ``n_iter`` its iteration count, ``converged`` whether it met ``tol`` within ``max_iter``.

    Raises
    ------
    ValueError
        On an unknown engine, a Z that is not 2-D, finite and at least max(2, n_components)
        rows long, a negative reg_covar, max_iter or tol, n_init < 1, a means_init of the
        wrong shape, or labels_init that are not n_samples labels in range, leave a component
        empty, or come with n_init > 1; a coarse_stride below 1, combined with labels_init, or
        leaving fewer than max(2, n_components) rows.
    """
    if engine not in ENGINES:
        raise ValueError(f"unknown EM engine {engine!r}; expected one of {ENGINES}")
    Z = np.asarray(Z, dtype=float)
    if Z.ndim != 2:
        raise ValueError(f"Z must be 2-D (n_samples, d), got shape {Z.shape}")
    if not isinstance(n_components, (int, np.integer)) or n_components < 1:
        raise ValueError(f"n_components ({n_components}) must be a positive integer")
    if Z.shape[0] < max(2, n_components):
        raise ValueError(f"n_samples ({Z.shape[0]}) must be at least 2 and at least "
                         f"n_components ({n_components})")
    if not np.all(np.isfinite(Z)):
        raise ValueError("Z contains NaN or infinite values")
    if reg_covar < 0:
        raise ValueError(f"reg_covar ({reg_covar}) must be non-negative")
    if max_iter < 0:
        raise ValueError(f"max_iter ({max_iter}) must be non-negative")
    if tol < 0:
        raise ValueError(f"tol ({tol}) must be non-negative")
    if n_init < 1:
        raise ValueError(f"n_init ({n_init}) must be at least 1")
    if means_init is not None:
        means_init = np.asarray(means_init, dtype=float)
        if means_init.shape != (n_components, Z.shape[1]):
            raise ValueError(f"means_init has shape {means_init.shape}, expected "
                             f"{(n_components, Z.shape[1])}")
    if labels_init is not None:
        labels_init = _check_labels(labels_init, Z.shape[0], n_components, n_init)
    seed = _int_seed(random_state)
    if not isinstance(coarse_stride, (int, np.integer)) or coarse_stride < 1:
        raise ValueError(f"coarse_stride ({coarse_stride!r}) must be a positive integer")
    if coarse_stride > 1:
        if labels_init is not None:
            raise ValueError("labels_init fixes the start, so coarse_stride must be 1")
        n_coarse = -(-Z.shape[0] // coarse_stride)  # the rows of Z[::coarse_stride]
        if n_coarse < max(2, n_components):
            raise ValueError(f"coarse_stride ({coarse_stride}) leaves {n_coarse} of {Z.shape[0]} "
                             f"rows, fewer than n_components ({n_components}); lower it")
        from catalyst_cli.core.mixture._em_fast import EMState
        from catalyst_cli.core.mixture._gaussian import precision_cholesky

        best = None
        for state in _restart_states(seed, n_init):
            coarse = _engine_fit(Z[::coarse_stride], n_components, engine, reg_covar=reg_covar,
                                 max_iter=max_iter, tol=tol, n_init=1, seed=state,
                                 means_init=means_init)
            start = EMState(coarse.weights, coarse.means, coarse.covariances,
                            precision_cholesky(coarse.covariances))
            # seed 0: the start is given, so nothing is drawn (and the global generator is spared)
            fit = dataclasses.replace(_engine_fit(Z, n_components, engine, reg_covar=reg_covar,
                                                  max_iter=max_iter, tol=tol, n_init=1, seed=0,
                                                  means_init=None, state_init=start),
                                      n_iter_start=coarse.n_iter)
            if best is None or fit.lower_bound > best.lower_bound:
                best = fit
        return best
    return _engine_fit(Z, n_components, engine, reg_covar=reg_covar, max_iter=max_iter, tol=tol,
                       n_init=n_init, seed=seed, means_init=means_init, labels_init=labels_init)


def _restart_states(seed: int | None, n_init: int) -> list:
    """The k-means random states of the coarse start's restarts (see `fit_gaussian_mixture`)."""
    if n_init == 1:
        return [seed]
    draws = np.random.RandomState(seed).randint(2**31 - 1, size=n_init - 1)
    return [seed, *(int(s) for s in draws)]


def _engine_fit(Z: np.ndarray, n_components: int, engine: str, *, reg_covar: float,
                max_iter: int, tol: float, n_init: int, seed: int | None,
                means_init: np.ndarray | None, labels_init: np.ndarray | None = None,
                state_init=None) -> MixtureFit:
    """One engine's EM on checked arguments: from k-means, from ``labels_init`` or from the
    parameters ``state_init`` (an EMState; scikit-learn's weights_init, means_init and
    precisions_init)."""
    if engine in _OWN_ENGINES:
        # Static imports, not importlib: the code hash of a key follows import statements, and
        # an engine loaded by name would leave the default EM out of every train key.
        from catalyst_cli.core.mixture import _em_fast, _em_onepass

        module = {"_em_fast": _em_fast, "_em_onepass": _em_onepass}[_OWN_ENGINES[engine]]
        res = module.fit(np.ascontiguousarray(Z), int(n_components), reg_covar=reg_covar,
                          max_iter=max_iter, tol=tol, n_init=n_init, random_state=seed,
                          means_init=means_init, n_workers=blas_thread_limit(),
                          labels_init=labels_init, state_init=state_init)
        s = res.state
        return MixtureFit(s.weights, s.means, s.covariances, float(res.lower_bound),
                          int(res.n_iter), bool(res.converged))

    from sklearn.mixture import GaussianMixture

    start = {}
    if labels_init is not None:
        # the start the own engines take (their initial M step on one-hot responsibilities)
        from catalyst_cli.core.mixture._em_fast import fit as fast_fit

        state_init = fast_fit(np.ascontiguousarray(Z), int(n_components), reg_covar=reg_covar,
                              max_iter=0, tol=tol, n_init=1, random_state=None, means_init=None,
                              labels_init=labels_init).state
    if state_init is not None:
        precisions = state_init.prec_chol @ state_init.prec_chol.transpose(0, 2, 1)
        start = {"weights_init": state_init.weights, "precisions_init": 0.5 * (
            precisions + precisions.transpose(0, 2, 1)),
            "init_params": "random_from_data"}  # its draw is then discarded
        means_init = state_init.means if means_init is None else means_init
    gm = GaussianMixture(
        n_components=n_components,
        covariance_type="full",
        reg_covar=reg_covar,
        max_iter=max_iter,
        tol=tol,
        n_init=n_init,
        random_state=seed,
        means_init=means_init,
        **start,
    ).fit(Z)
    return MixtureFit(gm.weights_, gm.means_, gm.covariances_, float(gm.lower_bound_),
                      int(gm.n_iter_), bool(gm.converged_))


def _check_labels(labels, n: int, n_components: int, n_init: int) -> np.ndarray:
    labels = np.asarray(labels)
    if labels.shape != (n,) or not np.issubdtype(labels.dtype, np.integer):
        raise ValueError(f"labels_init must be {n} integer labels, got {labels.dtype} of shape "
                         f"{labels.shape}")
    counts = np.bincount(labels, minlength=n_components) if labels.min() >= 0 else None
    if counts is None or labels.max() >= n_components:
        raise ValueError(f"labels_init must lie in 0..{n_components - 1}")
    if np.any(counts == 0):
        raise ValueError(f"labels_init leaves component(s) {np.flatnonzero(counts == 0).tolist()} "
                         "without a sample")
    if n_init != 1:
        raise ValueError(f"labels_init fixes the start, so n_init must be 1 (got {n_init})")
    return labels.astype(np.intp)


def blas_thread_limit() -> int:
    """The smallest thread count among the loaded BLAS libraries (at most the CPU count)."""
    from threadpoolctl import threadpool_info

    counts = [int(lib["num_threads"]) for lib in threadpool_info() if lib["user_api"] == "blas"]
    return max(1, min(counts + [os.cpu_count() or 1]))


def _int_seed(random_state) -> int | None:
    if isinstance(random_state, np.random.Generator):
        return int(random_state.integers(2**31 - 1))
    return random_state

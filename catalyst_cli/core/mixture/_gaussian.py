"""Gaussian-mixture densities in log space, shared by the PPLM, Stage 1 and Stage 2.

Conventions follow scikit-learn: ``prec_chol[k]`` is the upper-triangular-transposed Cholesky factor
of the precision, so that ``(x - mu) @ prec_chol[k]`` is whitened.
"""

from __future__ import annotations

import numpy as np
from scipy import linalg
from scipy.special import logsumexp

LOG_2PI = np.log(2.0 * np.pi)


def precision_cholesky(covariances: np.ndarray) -> np.ndarray:
    """Cholesky factors of the precisions.

    covariances : array, shape (C, d, d), symmetric positive definite.
    Returns prec_chol, shape (C, d, d), with ``inv(Sigma_k) = prec_chol[k] @ prec_chol[k].T``.
    Raises ValueError naming the first component that is not positive definite.
    """
    covariances = np.asarray(covariances, dtype=float)
    out = np.empty_like(covariances)
    eye = np.eye(covariances.shape[-1])
    for k, cov in enumerate(covariances):
        try:
            chol = linalg.cholesky(cov, lower=True)
        except linalg.LinAlgError as exc:
            raise ValueError(f"covariance of component {k} is not positive definite") from exc
        out[k] = linalg.solve_triangular(chol, eye, lower=True).T
    return out


def log_gaussian(X: np.ndarray, means: np.ndarray, prec_chol: np.ndarray) -> np.ndarray:
    """log N(x_i | mu_k, Sigma_k) for every sample and component.

    X : (n, d); means : (C, d); prec_chol : (C, d, d). Returns (n, C).
    """
    X = np.asarray(X, dtype=float)
    n, d = X.shape
    C = means.shape[0]
    log_det = np.log(np.diagonal(prec_chol, axis1=1, axis2=2)).sum(axis=1)  # = -0.5 log|Sigma|
    # One GEMM for all components: (n, d) @ (d, C*d), then subtract the whitened means.
    W = prec_chol.transpose(1, 0, 2).reshape(d, C * d)
    Y = (X @ W).reshape(n, C, d)
    Y -= np.einsum("kd,kde->ke", means, prec_chol)[None]
    maha = np.einsum("nkd,nkd->nk", Y, Y)
    return -0.5 * (d * LOG_2PI + maha) + log_det[None, :]


def log_gates(X: np.ndarray, weights: np.ndarray, means: np.ndarray, prec_chol: np.ndarray):
    """Log gating weights log h_k(x) (paper Eq. 3) and the mixture log-density, via log-sum-exp.

    Returns (log_h, log_p): log_h (n, C), rows summing to one in probability; log_p (n,).
    """
    log_joint = log_gaussian(X, means, prec_chol) + np.log(weights)[None, :]
    log_p = logsumexp(log_joint, axis=1)
    return log_joint - log_p[:, None], log_p

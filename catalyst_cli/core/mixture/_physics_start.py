"""A physics-informed EM start for the PPLM (beyond the paper: ``train.init=stage1``).

The paper starts EM from k-means on the training data (MATLAB's fitgmdist default), which knows
nothing of Stage 1. Here every training state goes to the Stage 1 component whose gate
(Eq. 3 over the q-block of psi_opt) is largest at its configuration; the start is the M step on
that partition, with the q-block of each initial mean set to the Stage 1 centre itself. The
remaining blocks (the joints M does not depend on, qd, qdd, tau) come from the data near each
centre.
"""

from __future__ import annotations

import numpy as np

from catalyst_cli.core.mixture._gaussian import log_gates, log_gaussian, precision_cholesky


def stage1_start(Z: np.ndarray, q_columns, weights: np.ndarray, means: np.ndarray,
                 covariances: np.ndarray, *, min_count: int) -> tuple[np.ndarray, np.ndarray]:
    """Initial labels and means for EM on Z from Stage 1's q-marginal.

    Parameters
    ----------
    Z : ndarray, shape (n, d)
        The data EM is run on, in physical units.
    q_columns : sequence of int, length dq
        The columns of Z that hold the joints of Stage 1's centres (its q_joints).
    weights, means, covariances : ndarray, shapes (C,), (C, dq), (C, dq, dq)
        psi_opt's q-marginal: gate weights, centres and q-covariances.
    min_count : int >= 1
        A component that its gate gives fewer states than this takes the ``min_count`` states
        nearest to its centre (Mahalanobis distance under its own covariance) instead, so no
        start component is empty or singular.

    Returns
    -------
    labels : ndarray of int, shape (n,)
        The component of each row.
    means_init : ndarray, shape (C, d)
        Each label group's mean, with the q_columns block replaced by the Stage 1 centre.

    Raises
    ------
    ValueError
        On inconsistent shapes, or fewer rows than ``min_count`` times C.
    """
    Z = np.asarray(Z, dtype=float)
    q_columns = np.asarray(q_columns, dtype=int)
    weights, means = np.asarray(weights, dtype=float), np.asarray(means, dtype=float)
    covariances = np.asarray(covariances, dtype=float)
    C, dq = means.shape
    if Z.ndim != 2 or q_columns.shape != (dq,) or weights.shape != (C,) \
            or covariances.shape != (C, dq, dq):
        raise ValueError(f"inconsistent shapes: Z {Z.shape}, q_columns {q_columns.shape}, "
                         f"weights {weights.shape}, means {means.shape}, covariances "
                         f"{covariances.shape}")
    if not 1 <= min_count or Z.shape[0] < min_count * C:
        raise ValueError(f"{Z.shape[0]} rows cannot give {C} components {min_count} rows each")
    q = Z[:, q_columns]
    prec_chol = precision_cholesky(covariances)
    log_h, _ = log_gates(q, weights, means, prec_chol)
    labels = np.argmax(log_h, axis=1)
    counts = np.bincount(labels, minlength=C)
    for k in np.flatnonzero(counts < min_count):
        # squared Mahalanobis distance to centre k, from its log-density up to a constant
        near = np.argsort(-log_gaussian(q, means[k:k + 1], prec_chol[k:k + 1])[:, 0],
                          kind="stable")[:min_count]
        labels[near] = k
    counts = np.bincount(labels, minlength=C)
    if np.any(counts == 0):  # a later fix-up took every row of an earlier one
        raise ValueError(f"component(s) {np.flatnonzero(counts == 0).tolist()} lost their rows "
                         "to a neighbour's; lower min_count")
    sums = np.zeros((C, Z.shape[1]))
    np.add.at(sums, labels, Z)
    means_init = sums / counts[:, None]
    means_init[:, q_columns] = means
    return labels, means_init

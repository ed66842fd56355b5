"""Support diagnostics: where test states lie against the training states.

The measure is a standardised nearest-neighbour distance. Each state is put in fixed units (the
caller passes one scale per coordinate, e.g. the robot's limits, the same for every dataset), and
a test state's distance to its nearest training state is divided by a threshold taken from the
training set itself: the `quantile` of the distances from training states to the nearest state in
the *other* contiguous blocks of the same training trajectory (leave-one-block-out). A ratio above
1 means the test state is farther from the training data than the training data is from itself
elsewhere in its own trajectory: out of support.

Why not the mixture's log-density: in 9-D it mostly measures how thin the training manifold is
(a smooth trajectory is a 1-D curve, so its density is huge on the curve and tiny a little off it),
and it ranks the datasets the wrong way round. Why leave-one-block-out: at 1 kHz a
training state's nearest neighbour is the next sample, 1 ms away, which says nothing about
coverage; a state must be matched from another part of the trajectory.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["SupportReference", "support_reference", "support_ratio", "slow_fraction"]


class SupportReference:
    """A training set's nearest-neighbour tree and its own leave-one-block-out threshold.

    Attributes
    ----------
    scale : (d,) coordinate scales the states are divided by.
    threshold : float, the `quantile` of the training set's own leave-one-block-out distances.
    own : (m,) those distances (a subsample of the training rows), in scaled units.
    """

    def __init__(self, tree: cKDTree, scale: np.ndarray, threshold: float, own: np.ndarray):
        self.tree, self.scale, self.threshold, self.own = tree, scale, threshold, own

    def distance(self, X: np.ndarray) -> np.ndarray:
        """Distance of each state to its nearest training state, in scaled units.

        Parameters
        ----------
        X : array, shape (n, d)

        Returns
        -------
        distance : array, shape (n,)
        """
        return self.tree.query(np.asarray(X, dtype=float) / self.scale, k=1)[0]

    def ratio(self, X: np.ndarray) -> np.ndarray:
        """Standardised distance: `distance` / `threshold` (> 1: out of support).

        Parameters
        ----------
        X : array, shape (n, d)

        Returns
        -------
        ratio : array, shape (n,)
        """
        return self.distance(X) / self.threshold


def support_reference(train: np.ndarray, scale, *, n_blocks: int = 10, stride: int = 10,
                      quantile: float = 0.99) -> SupportReference:
    """Build the reference of a training set.

    Parameters
    ----------
    train : (n, d) training states in time order (contiguous blocks are split in that order).
    scale : (d,) positive coordinate scales (fixed units shared by every dataset compared).
    n_blocks : int >= 2, contiguous blocks for the leave-one-block-out distances.
    stride : int >= 1, every stride-th training row enters the own-distance sample.
    quantile : float in (0, 1], the threshold's quantile of the own distances.

    Returns
    -------
    SupportReference

    Raises
    ------
    ValueError
        If train and scale disagree, a scale is not positive, or n_blocks, stride or quantile is
        out of range.
    """
    train = np.asarray(train, dtype=float)
    scale = np.asarray(scale, dtype=float)
    if train.ndim != 2 or train.shape[1] != scale.size or not np.all(scale > 0):
        raise ValueError(f"train (n, d) and positive scale (d,) needed, got {train.shape} and "
                         f"{scale.shape}")
    if not 2 <= n_blocks <= train.shape[0] or stride < 1 or not 0 < quantile <= 1:
        raise ValueError(f"need 2 <= n_blocks <= n, stride >= 1, 0 < quantile <= 1 (got "
                         f"{n_blocks}, {stride}, {quantile})")
    Z = train / scale
    edges = np.linspace(0, Z.shape[0], n_blocks + 1).astype(int)
    own = []
    for a, b in zip(edges[:-1], edges[1:]):
        rest = cKDTree(np.vstack([Z[:a], Z[b:]]))
        own.append(rest.query(Z[a:b:stride], k=1)[0])
    own = np.concatenate(own)
    threshold = float(np.quantile(own, quantile))
    # A training set that revisits its states exactly (a periodic trajectory repeated) has
    # threshold 0; the smallest positive own distance then stands in, so the ratio stays finite.
    if threshold <= 0:
        positive = own[own > 0]
        threshold = float(positive.min()) if positive.size else float(np.finfo(float).tiny)
    return SupportReference(cKDTree(Z), scale, threshold, own)


def support_ratio(train: np.ndarray, test: np.ndarray, scale, **kwargs) -> np.ndarray:
    """Standardised nearest-neighbour distance of each test state.

    Parameters
    ----------
    train : array, shape (n, d)
    test : array, shape (n_test, d)
    scale : array, shape (d,)
    **kwargs
        n_blocks, stride, quantile of `support_reference`.

    Returns
    -------
    ratio : array, shape (n_test,)
        > 1: out of the training set's support.

    Raises
    ------
    ValueError
        As `support_reference`.
    """
    return support_reference(train, scale, **kwargs).ratio(test)


def slow_fraction(qd: np.ndarray, qdd: np.ndarray, qd_below: float = 0.3,
                  qdd_below: float = 2.0) -> np.ndarray:
    """Per joint, the fraction of states with |qd| < qd_below and |qdd| < qdd_below.

    The slow, low-acceleration region the support diagnostics measure.

    Parameters
    ----------
    qd, qdd : arrays, shape (n, dof)
    qd_below, qdd_below : float
        Thresholds in rad/s and rad/s^2.

    Returns
    -------
    fraction : array, shape (dof,)
    """
    slow = (np.abs(np.asarray(qd)) < qd_below) & (np.abs(np.asarray(qdd)) < qdd_below)
    return slow.mean(axis=0)

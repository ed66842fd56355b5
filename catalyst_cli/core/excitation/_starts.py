"""Starting points of the OPCET optimiser (before scaling into the limits).

- ``sines_start``: random phases, amplitude 1/k for harmonic k (the default start).
- ``tour_start``: for the dependent joints, the harmonic least-squares fit of a path that rests at
  q = 0, visits every target mean once along a short closed tour, dwells the same time at each and
  returns to q = 0. Eq. 8 is very non-convex; starting from a trajectory that already spends equal
  time at every operating point keeps the local optimiser from abandoning some of them.
"""

from __future__ import annotations

import numpy as np

from catalyst_cli.core.excitation._basis import HarmonicBasis


def sines_start(basis: HarmonicBasis, n_joints: int, rng: np.random.Generator,
                centre: np.ndarray | None = None) -> np.ndarray:
    """Null-space coordinates Z (n_joints, n_z) of random-phase sines with amplitudes 1/k."""
    k = basis.harmonics
    theta = rng.uniform(0.0, 2.0 * np.pi, size=(n_joints, len(k)))
    phi = np.hstack([np.sin(theta) / k, np.cos(theta) / k, np.zeros((n_joints, 1))])
    if centre is not None:
        phi[:, -1] = centre
    return basis.project(phi)


def tour_order(points: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A short closed tour through the origin and points (C, d): nearest neighbour from a random
    first point, then 2-opt. Returns the visiting order of the points, shape (C,)."""
    C = len(points)
    P = np.vstack([np.zeros(points.shape[1]), points])          # node 0: the rest point q = 0
    D = np.sqrt(((P[:, None] - P[None]) ** 2).sum(axis=-1))
    first = int(rng.integers(C)) + 1
    tour, left = [0, first], set(range(1, C + 1)) - {first}
    while left:
        nxt = min(left, key=lambda j: D[tour[-1], j])
        tour.append(nxt)
        left.remove(nxt)
    tour = np.array(tour + [0])
    improved = True
    while improved:
        improved = False
        for i in range(1, C):
            a, b = tour[i - 1], tour[i]
            c, e = tour[i + 1:-1], tour[i + 2:]
            gain = D[a, b] + D[c, e] - D[a, c] - D[b, e]
            if gain.size and gain.max() > 1e-12:
                j = i + 1 + int(np.argmax(gain))
                tour[i:j + 1] = tour[i:j + 1][::-1]
                improved = True
    return tour[1:-1] - 1


def tour_path(t: np.ndarray, t_fin: float, means: np.ndarray, order: np.ndarray,
              transit_fraction: float) -> np.ndarray:
    """The dwell-and-move path q(t), shape (n, d): rest at 0, each target in `order` for the same
    time, smooth (cosine) moves taking transit_fraction of the horizon in total, back to 0."""
    way = np.vstack([np.zeros(means.shape[1]), means[order], np.zeros(means.shape[1])])
    n_moves = len(way) - 1
    move = transit_fraction * t_fin / n_moves
    dwell = (1.0 - transit_fraction) * t_fin / (n_moves + 1)
    q = np.repeat(way[:1], len(t), axis=0)
    start = dwell
    for i in range(n_moves):
        s = np.clip((t - start) / move, 0.0, 1.0)
        q += np.outer(0.5 - 0.5 * np.cos(np.pi * s), way[i + 1] - way[i])
        start += move + dwell
    return q


def tour_start(basis: HarmonicBasis, means: np.ndarray, t: np.ndarray, rng: np.random.Generator,
               transit_fraction: float = 0.3) -> np.ndarray:
    """Null-space coordinates Z (d, n_z) of the least-squares fit of tour_path on the samples t."""
    order = tour_order(means, rng)
    path = tour_path(t, basis.t_fin, means, order, transit_fraction)
    D0 = basis.design(t, 0)
    Z, *_ = np.linalg.lstsq(D0, path, rcond=None)
    return Z.T

"""The multi-sine trajectory family of the OPCET (paper Algorithm 2, step 2) and its end conditions.

Each joint follows ``q_i(t) = sum_j a_ij sin(w_j t) + b_ij cos(w_j t) + q0_i`` with design
frequencies ``w_j = 2 pi k_j / T_fin`` (harmonic indices ``k_j``), so integer ``k_j`` make the
trajectory periodic over the horizon. Per joint the parameters are ``phi_i = [a_i, b_i, q0_i]``,
shape (2 n_s + 1,). Velocity and acceleration are analytic.

The end conditions ``q = qd = qdd = 0`` at ``t = 0`` and ``t = T_fin`` are linear in ``phi_i``, so the
optimiser works in their null space: ``phi_i = T @ z_i`` with ``T = diag(c) @ N``, where ``N`` spans
the null space of the (column-scaled) end-condition matrix. Every ``z`` meets them exactly (to
rounding). All joints share the frequencies, hence one ``T`` and one design matrix for every joint.
"""

from __future__ import annotations

import numpy as np
from scipy import linalg

from catalyst_cli.core.trajectories._common import design_matrix



def harmonic_indices(n_sinu: int, first: int = 1, step: int = 1,
                     explicit: list | tuple | np.ndarray | None = None) -> np.ndarray:
    """The harmonic indices k_j, shape (n_s,): ``explicit`` if given, else first + step * arange(n_sinu)."""
    if explicit is not None and len(explicit) > 0:
        k = np.asarray(explicit, dtype=float)
    else:
        if n_sinu < 1:
            raise ValueError(f"n_sinu ({n_sinu}) must be at least 1")
        if first <= 0 or step <= 0:
            raise ValueError(f"harmonic_first ({first}) and harmonic_step ({step}) must be positive")
        k = first + step * np.arange(n_sinu, dtype=float)
    if np.any(k <= 0) or not np.all(np.isfinite(k)):
        raise ValueError(f"harmonic indices must be positive and finite, got {k.tolist()}")
    if len(np.unique(k)) != len(k):
        raise ValueError(f"harmonic indices must be distinct, got {k.tolist()}")
    return np.sort(k)


class HarmonicBasis:
    """Harmonic basis with the end conditions built in.

    Parameters
    ----------
    t_fin : float
        Horizon T_fin in s.
    harmonics : array, shape (n_s,)
        Harmonic indices k_j (w_j = 2 pi k_j / t_fin).

    Attributes
    ----------
    omegas : array, shape (n_s,)
        Design frequencies in rad/s.
    T : array, shape (2 n_s + 1, n_z)
        Map from null-space coordinates z_i to phi_i.
    n_z : int
        Free coordinates per joint.

    Raises
    ------
    ValueError
        If t_fin is not positive, or the harmonics leave no freedom once q, qd, qdd vanish at
        both ends.
    """

    def __init__(self, t_fin: float, harmonics: np.ndarray):
        if not t_fin > 0:
            raise ValueError(f"t_fin ({t_fin}) must be positive")
        self.t_fin = float(t_fin)
        self.harmonics = np.asarray(harmonics, dtype=float)
        self.omegas = 2.0 * np.pi * self.harmonics / self.t_fin
        n_s = len(self.omegas)
        # Column scaling 1/k: a unit step in z moves every harmonic's velocity amplitude about
        # equally, which conditions the problem far better than raw amplitudes.
        self.col_scale = np.concatenate([1.0 / self.harmonics, 1.0 / self.harmonics, [1.0]])
        ends = np.array([0.0, self.t_fin])
        E = np.vstack([design_matrix(ends, self.omegas, o) for o in (0, 1, 2)]) * self.col_scale
        E /= np.linalg.norm(E, axis=1, keepdims=True)
        # With integer harmonics the t = T_fin rows repeat the t = 0 rows up to rounding; the
        # tolerance treats those as dependent instead of discarding a genuine direction.
        N = linalg.null_space(E, rcond=1e-9)
        if N.shape[1] == 0:
            raise ValueError(f"{n_s} sinusoid(s) leave no freedom once q, qd, qdd vanish at both ends; "
                           "use more harmonics")
        self.T = self.col_scale[:, None] * N
        self.n_z = N.shape[1]

    def design(self, t: np.ndarray, order: int) -> np.ndarray:
        """Rows mapping z_i to the order-th derivative of q_i at times t.

        Parameters
        ----------
        t : array, shape (n,)
        order : {0, 1, 2}

        Returns
        -------
        D : array, shape (n, n_z)
        """
        return design_matrix(t, self.omegas, order) @ self.T

    def phi(self, Z: np.ndarray) -> np.ndarray:
        """Multi-sine parameters from null-space coordinates.

        Parameters
        ----------
        Z : array, shape (dof, n_z)

        Returns
        -------
        phi : array, shape (dof, 2 n_s + 1)
            Rows [a_i, b_i, q0_i].
        """
        return Z @ self.T.T

    def project(self, phi: np.ndarray) -> np.ndarray:
        """Null-space coordinates of the phi nearest in the column-scaled norm.

        Parameters
        ----------
        phi : array, shape (dof, 2 n_s + 1)

        Returns
        -------
        Z : array, shape (dof, n_z)
        """
        N = self.T / self.col_scale[:, None]
        return (phi / self.col_scale) @ N

    def evaluate(self, phi: np.ndarray, t: np.ndarray, chunk: int = 50_000):
        """q, qd, qdd at times t; chunked to bound memory.

        Parameters
        ----------
        phi : array, shape (dof, 2 n_s + 1)
        t : array, shape (n,)
        chunk : int
            Samples per chunk.

        Returns
        -------
        q, qd, qdd : arrays, shape (n, dof) each
        """
        phi = np.atleast_2d(phi)
        n = len(t)
        out = [np.empty((n, phi.shape[0])) for _ in range(3)]
        for lo in range(0, n, chunk):
            tt = t[lo:lo + chunk]
            for o in range(3):
                out[o][lo:lo + chunk] = design_matrix(tt, self.omegas, o) @ phi.T
        return tuple(out)


class LossGrid:
    """q, qd, qdd of every joint on the uniform periodic grid t_m = m T_fin / n, and the chain rule
    back to z. With integer harmonics below n / 2 both run as real FFTs (O(n log n) per joint
    instead of O(n n_s)); otherwise through the dense design matrices.

    evaluate(Z (dof, n_z)) -> (Q, QD, QDD) each (n, dof);
    gradient(GQ, GQD, GQDD each (n, dof)) -> dL/dZ (dof, n_z).
    """

    def __init__(self, basis: HarmonicBasis, n: int):
        self.basis, self.n = basis, int(n)
        self.t = np.arange(self.n) * basis.t_fin / self.n
        k = basis.harmonics
        self.fft = bool(np.all(k == np.round(k)) and k.max() < self.n / 2)
        if self.fft:
            self.k = k.astype(int)
            w = basis.omegas
            self.mult = [np.ones_like(w), 1j * w, -(w**2)]        # (i w)^order
        else:
            self.D = [basis.design(self.t, o) for o in range(3)]

    def evaluate(self, Z):
        if not self.fft:
            return tuple(D @ Z.T for D in self.D)
        phi = self.basis.phi(Z)
        n_s = len(self.k)
        a, b, q0 = phi[:, :n_s], phi[:, n_s:2 * n_s], phi[:, -1]
        base = 0.5 * self.n * (b - 1j * a)                           # (dof, n_s)
        out = []
        for o, m in enumerate(self.mult):
            X = np.zeros((phi.shape[0], self.n // 2 + 1), dtype=complex)
            X[:, self.k] = base * m
            if o == 0:
                X[:, 0] = self.n * q0
            out.append(np.fft.irfft(X, n=self.n, axis=1).T)
        return tuple(out)

    def gradient(self, GQ, GQD, GQDD):
        if not self.fft:
            return GQ.T @ self.D[0] + GQD.T @ self.D[1] + GQDD.T @ self.D[2]
        # sum_m G[m] e^{-i w_j t_m} = C - i S, with C = sum G cos, S = sum G sin.
        w = self.basis.omegas
        Fq, Fd, Fdd = (np.fft.rfft(G, axis=0)[self.k].T for G in (GQ, GQD, GQDD))
        c = [F.real for F in (Fq, Fd, Fdd)]
        s = [-F.imag for F in (Fq, Fd, Fdd)]
        g_a = s[0] + w * c[1] - w**2 * s[2]
        g_b = c[0] - w * s[1] - w**2 * c[2]
        g_phi = np.hstack([g_a, g_b, GQ.sum(axis=0)[:, None]])
        return g_phi @ self.basis.T

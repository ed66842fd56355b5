"""The LS-parametric feedforward model: base inertial parameters plus joint friction/armature."""

from __future__ import annotations

import os
from collections.abc import Callable

import numpy as np

from catalyst_cli.core.identification._base import BaseMap, joint_columns

class ParametricModel:
    """τ_c(q, q̇, q̈) = W_b(q, q̇, q̈) β − (Ĉ(q, q̇) q̇ + ĝ(q)): the same quantity as the PPLM.

    W_b holds the base columns of [Y_inertial | armature | viscous | Coulomb]; the CAD bias is
    subtracted so that the output is the compensated torque of Eq. 6 that evaluate's feedforward
    slot expects (the plant controller adds Ĉq̇ + ĝ back).

    Parameters
    ----------
    arrays : dict
        beta, independent, dependent, K, rank_tol (the base map), theta_cad, rel_std, condition,
        viscous, coulomb, armature (NaN where folded into a base parameter), names, robot_xml.
    regressor : callable
        (q, qd, qdd) -> (n, dof, p), the robot's inertial regressor.
    bias : callable
        (q, qd) -> (n, dof), the CAD model's Ĉq̇ + ĝ.
    """

    def __init__(self, arrays: dict, regressor: Callable, bias: Callable):
        self.arrays = arrays
        self.regressor, self.bias = regressor, bias
        self.beta_ = np.asarray(arrays["beta"], dtype=float)
        self.base_map_ = BaseMap(np.asarray(arrays["independent"]), np.asarray(arrays["dependent"]),
                                 np.asarray(arrays["K"]), float(arrays["rank_tol"]))
        self.n_inputs = 3 * int(np.asarray(arrays["viscous"]).size)

    def regressor_matrix(self, q, qd, qdd) -> np.ndarray:
        """The full regressor [Y_inertial | joint columns] at n states.

        Parameters
        ----------
        q, qd, qdd : arrays, shape (n, dof)

        Returns
        -------
        W : array, shape (n, dof, p + 3 dof)
        """
        return np.concatenate([self.regressor(q, qd, qdd), joint_columns(qd, qdd)], axis=2)

    def predict(self, X) -> np.ndarray:
        """Compensated torque (Eq. 6) at the given states.

        Parameters
        ----------
        X : array, shape (n, 3 dof)
            [q, q̇, q̈].

        Returns
        -------
        tau : array, shape (n, dof)

        Raises
        ------
        ValueError
            If X has the wrong shape.
        """
        X = np.asarray(X, dtype=float)
        if X.ndim != 2 or X.shape[1] != self.n_inputs:
            raise ValueError(f"X must have shape (n, {self.n_inputs}); got {X.shape}")
        q, qd, qdd = np.split(X, 3, axis=1)
        W = self.regressor_matrix(q, qd, qdd)[:, :, self.base_map_.independent]
        return W @ self.beta_ - self.bias(q, qd)

    def save(self, path) -> None:
        """Write model.npz: every array above, the names and the robot's MJCF.

        Parameters
        ----------
        path : str or path-like

        Returns
        -------
        None
        """
        np.savez(os.fspath(path), **{k: np.asarray(v) for k, v in self.arrays.items()})

    @staticmethod
    def read_arrays(path) -> dict:
        """The arrays of a model.npz.

        Parameters
        ----------
        path : str or path-like

        Returns
        -------
        arrays : dict of str to array
        """
        with np.load(os.fspath(path), allow_pickle=False) as f:
            return {k: f[k] for k in f.files}

"""A prior plus a GMR fitted to what the prior leaves: the PPLM of train.target=residual (the CAD
model's M̂(q)q̈) and train.model=ls_pplm (the LS model's compensated torque).

The GMR of such a model learns r = τ − prior(q, q̇, q̈); its prediction is prior + r̂, the same
compensated torque every kind predicts (models/__init__.py). So the loop and `Feedforward` add
Ĉq̇ + ĝ at their own state as for any kind, and nothing is added twice.
"""

from __future__ import annotations

import numpy as np

from catalyst_cli.models.metadata import metadata_of

# What the GMR of a residual model learns, and what the whole model returns (model.npz `output`).
CAD_OUTPUT = ("Eq. 6 compensated torque tau_applied - C^(q, qd) qd - g^(q) = M_cad(q) qdd + r per "
              "joint; the GMR learns r = tau - M_cad(q) qdd (its raw output is r, not tau); add "
              "the CAD Coriolis/centrifugal and gravity terms (catalyst_cli.Feedforward) for the "
              "torque to apply")
LS_OUTPUT = ("Eq. 6 compensated torque tau_applied - C^(q, qd) qd - g^(q) = tau_ls + r per joint; "
             "tau_ls is the LS model's compensated torque (arrays ls_*), the GMR learns "
             "r = tau - tau_ls (its raw output is r, not tau); add the CAD Coriolis/centrifugal "
             "and gravity terms (catalyst_cli.Feedforward) for the torque to apply")
GMR_ARRAYS = ("weights", "means", "covariances", "n_inputs")

class CadInertia:
    """predict([q, q̇, q̈]) = M̂(q)q̈ of the CAD model (the residual target's prior)."""

    def __init__(self, cad):
        self.cad, self.dof = cad, cad.dof

    def predict(self, X) -> np.ndarray:
        X = np.asarray(X, dtype=float)
        q, qdd = X[:, :self.dof], X[:, 2 * self.dof:]
        return np.einsum("nij,nj->ni", self.cad.mass_matrix(q), qdd)


class PriorPlusGMR:
    """prior(X) + GMR(X): the compensated torque of a model whose GMR learnt the prior's residual.

    Parameters
    ----------
    prior : object with ``predict(X)`` -> (n, dof)
    gmr : PPLM
        Fitted to τ − prior on the training data.
    kind, target : str
        As model.npz records them.
    metadata : dict
        robot, joint_names, units (`Feedforward` checks them).
    """

    def __init__(self, prior, gmr, kind: str, target: str, metadata: dict | None = None):
        self.prior, self.gmr, self.kind, self.target = prior, gmr, kind, target
        self.metadata_ = dict(metadata or {})
        self.n_inputs_, self.n_outputs_ = gmr.n_inputs_, gmr.n_outputs_
        self.weights_ = gmr.weights_  # its component count, as a PPLM's

    def predict(self, X, return_std=False):
        """prior(X) + r̂(X); with return_std, also the GMR's predictive std (the prior has none)."""
        X = np.asarray(X, dtype=float)
        if return_std:
            r, std = self.gmr.predict(X, return_std=True)
            return self.prior.predict(X) + r, std
        return self.prior.predict(X) + self.gmr.predict(X)

    def predict_one(self, x) -> np.ndarray:
        """One state (the control-loop path of `Feedforward`)."""
        r = self.gmr.predict_one(x)  # checks shape and finiteness
        return self.prior.predict(np.asarray(x, dtype=float)[None])[0] + r


def gmr_of(arrays: dict, source: str):
    """The GMR stored in a model.npz's arrays (any target: `PPLM.load` reads only the paper's,
    whose raw output is the compensated torque). ValueError naming ``source`` if invalid."""
    from catalyst_cli.core.mixture.gmr import PPLM

    missing = [k for k in GMR_ARRAYS if k not in arrays]
    if missing:
        raise ValueError(f"{source}: no GMR arrays {', '.join(missing)}")
    try:
        gmr = PPLM.from_arrays(*(arrays[k] for k in GMR_ARRAYS))
    except ValueError as exc:
        raise ValueError(f"{source}: {str(exc).removeprefix('PPLM.from_arrays: ')}") from None
    gmr.metadata_ = metadata_of(arrays)
    return gmr


def read_arrays(path) -> dict:
    """Every array of a model.npz (no pickle); ValueError naming the file if unreadable."""
    try:
        with np.load(path, allow_pickle=False) as f:
            return {k: f[k] for k in f.files}
    except Exception as exc:  # missing, not a zip, truncated, pickled objects ...
        raise ValueError(f"cannot read model file {path}: {exc}") from exc

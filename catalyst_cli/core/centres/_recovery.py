"""Can EM find psi_opt's centres? (CATALYST+ switch 1)

Stage 2 judges a trajectory by a fresh EM fit to its q samples (Fig. 3(c)). That can recover the
Stage 1 centres only if psi_opt's own q-marginal is a set of clusters EM separates: the check is
EM on draws from that marginal (`marginal_recovery`), beside the geometry that decides it
(`gate_geometry`: gate widths against the spacing of the centres).
"""

from __future__ import annotations

import numpy as np

from catalyst_cli.core.centres._objective import nearest_centre_distance
from catalyst_cli.core.excitation.targets import density_alignment

# Draws and EM restarts of the check: those of the Stage 2 alignment (conf/trajectory), so that
# the two figures are measured alike.
RECOVERY_SAMPLES = 20000
RECOVERY_N_INIT = 5


def _q_block(fit):
    dq = fit.n_q
    return fit.weights, fit.means[:, :dq], fit.covariances[:, :dq, :dq]


def gate_geometry(fit) -> dict:
    """Widths of psi's q-gates against the spacing of its centres, in q's units.

    Parameters
    ----------
    fit : Stage1Fit

    Returns
    -------
    geometry : dict
        centre_spacing_median: the median over centres of the distance to the nearest other centre;
        gate_std_min, gate_std_max: the smallest and largest standard deviation of any q-gate
        (square roots of the eigenvalues of Sigma_k^qq); gate_ratio_median, gate_ratio_max: the
        median and largest over centres of (largest standard deviation) / (nearest-centre
        distance). All None for C = 1 (no spacing).
    """
    _, mu, cov = _q_block(fit)
    if len(mu) < 2:
        return {k: None for k in ("centre_spacing_median", "gate_std_min", "gate_std_max",
                                  "gate_ratio_median", "gate_ratio_max")}
    std = np.sqrt(np.linalg.eigvalsh(cov))
    nearest = nearest_centre_distance(mu)
    ratio = std.max(axis=1) / nearest
    return {"centre_spacing_median": float(np.median(nearest)),
            "gate_std_min": float(std.min()), "gate_std_max": float(std.max()),
            "gate_ratio_median": float(np.median(ratio)), "gate_ratio_max": float(ratio.max())}


def marginal_recovery(fit, q_min, q_max, seed: int = 0, *, n_samples: int = RECOVERY_SAMPLES,
                      n_init: int = RECOVERY_N_INIT) -> dict:
    """EM on draws from psi's q-marginal inside the box, matched to psi's centres.

    Parameters
    ----------
    fit : Stage1Fit
    q_min, q_max : array, shape (n_q,)
        The box the configurations were sampled in (draws outside it are rejected).
    seed : int
        Seeds the draws and EM (as Stage 2's ``align_rmse_density``).
    n_samples, n_init : int
        Draws, and EM restarts of the fresh fit.

    Returns
    -------
    recovery : dict
        align_rmse: sqrt of the mean squared distance over Hungarian-matched pairs of a fresh
        EM's means and psi's centres (q's units); align_rmse_target_init: the same for EM
        started at the centres.

    Raises
    ------
    ValueError
        If the marginal puts (almost) no mass inside the box.
    """
    w, mu, cov = _q_block(fit)
    return density_alignment(w, mu, cov, q_min, q_max, seed=seed, n_samples=n_samples,
                             n_init=n_init)

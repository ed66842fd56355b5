"""Targets for the OPCET family and the Stage 2 alignment check (paper Fig. 3(c)).

- ``ill_centered_targets``: the ill-centred baseline (Sec. IV-A-2) omits Stage 1; its targets are
  drawn at random, concentrated in one region of the range of motion.
- ``align_rmse``: how close the means of a GMM fitted to the generated trajectory lie to mu_opt.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment

from catalyst_cli.core import seeds
from catalyst_cli.core.mixture.em import fit_gaussian_mixture



def ill_centered_targets(q_min, q_max, n: int, rng: np.random.Generator, *,
                         centre_box: float = 0.5, spread: float = 0.2, sigma: float = 0.1):
    """Seeded target mixture concentrated around one random centre (ill-centred baseline).

    q_min, q_max : (d,) range of the joints that carry targets.
    A centre c is drawn uniformly in the central sub-box ``mid +- centre_box * half_range``; the n
    means are ``c + spread * N(0, I)`` clipped into the range, with equal weights and isotropic
    covariances ``sigma^2 I``. The trajectory still spans the range through l_r and l_s, but its
    data bunch where no physics asked for them (the paper's "poorly placed" centres).
    Returns (weights (n,), means (n, d), covariances (n, d, d)).
    """
    q_min = np.atleast_1d(np.asarray(q_min, dtype=float))
    q_max = np.atleast_1d(np.asarray(q_max, dtype=float))
    if q_min.shape != q_max.shape or np.any(q_min >= q_max):
        raise ValueError(f"q_min ({q_min.tolist()}) must lie below q_max ({q_max.tolist()})")
    if n < 1:
        raise ValueError(f"n ({n}) must be at least 1")
    if not 0 <= centre_box <= 1 or spread < 0 or sigma <= 0:
        raise ValueError(f"need 0 <= centre_box <= 1, spread >= 0, sigma > 0; got {centre_box}, "
                         f"{spread}, {sigma}")
    d = q_min.shape[0]
    mid, half = 0.5 * (q_min + q_max), 0.5 * (q_max - q_min)
    centre = mid + centre_box * half * rng.uniform(-1.0, 1.0, size=d)
    means = np.clip(centre + spread * rng.standard_normal((n, d)), q_min, q_max)
    covs = np.broadcast_to(sigma**2 * np.eye(d), (n, d, d)).copy()
    return np.full(n, 1.0 / n), means, covs


def ill_centered_setup(settings, q_min, q_max, rng: np.random.Generator, dep_joints=None):
    """The target tuple for optimize_opcet under trajectory=ill_centered.

    The targets sit on settings.ill_joints (1-based) if given, else on dep_joints (0-based: the
    joints M depends on, a property of the robot model), else on every joint, so that the variant
    differs from the OPCET only in where its targets are. Returns (weights (n,), means (n, d),
    covariances (n, d, d), dep_joints (d,) 0-based).
    """
    q_min, q_max = np.asarray(q_min, dtype=float), np.asarray(q_max, dtype=float)
    if settings.ill_joints:
        joints = np.asarray(settings.ill_joints, dtype=int) - 1
    elif dep_joints is not None:
        joints = np.asarray(dep_joints, dtype=int)
    else:
        joints = np.arange(len(q_min))
    if np.any(joints >= len(q_min)) or np.any(joints < 0):
        raise ValueError(f"target joints {(joints + 1).tolist()} (1-based) must lie within the "
                         f"{len(q_min)} joints")
    w, mu, cov = ill_centered_targets(q_min[joints], q_max[joints], settings.ill_n_targets, rng,
                                      centre_box=settings.ill_centre_box, spread=settings.ill_spread,
                                      sigma=settings.ill_sigma)
    return w, mu, cov, joints


def _matched_rmse(fitted: np.ndarray, target: np.ndarray) -> float:
    """sqrt(mean over Hungarian-matched pairs of the squared Euclidean distance), in rad."""
    cost = ((fitted[:, None, :] - target[None, :, :]) ** 2).sum(axis=-1)
    rows, cols = linear_sum_assignment(cost)
    return float(np.sqrt(cost[rows, cols].mean()))


def align_rmse(q_dep: np.ndarray, target_means: np.ndarray, seed=0, *, n_init: int = 5,
               max_samples: int = 20000, max_iter: int = 500, tol: float = 1e-4,
               reg_covar: float = 1e-6) -> dict:
    """Fig. 3(c) check: fit a C-component GMM to the trajectory and match its means to mu_opt.

    q_dep : (N, d) dependent-joint positions of the generated trajectory.
    target_means : (C, d) the Stage 1 means mu_opt.
    The fit uses every ceil(N / max_samples)-th sample (an even subsample: the trajectory is smooth,
    so this keeps its distribution while bounding the EM cost). Two fits: a fresh EM (k-means
    initialisation, n_init restarts, seeded: the honest measure) and one initialised at mu_opt.
    RMSE = sqrt(mean over the C Hungarian-matched pairs of the squared Euclidean distance), rad.
    Returns dict with align_rmse, align_rmse_target_init, means_fresh (C, d), means_target_init (C, d),
    n_samples.
    """
    q_dep = np.asarray(q_dep, dtype=float)
    target_means = np.atleast_2d(np.asarray(target_means, dtype=float))
    if q_dep.ndim != 2 or q_dep.shape[1] != target_means.shape[1]:
        raise ValueError(f"q_dep {q_dep.shape} and target_means {target_means.shape} disagree in d")
    C = target_means.shape[0]
    if q_dep.shape[0] < C:
        raise ValueError(f"{q_dep.shape[0]} samples cannot fit {C} components")
    if n_init < 1 or max_samples < C:
        raise ValueError(f"n_init ({n_init}) must be >= 1 and max_samples ({max_samples}) >= C ({C})")
    step = int(np.ceil(q_dep.shape[0] / max_samples))
    X = q_dep[::step]
    # engine="fast": scikit-learn's iterates (to ~1e-13), about 4x faster on these (n, 2) fits
    fresh = fit_gaussian_mixture(X, C, reg_covar=reg_covar, max_iter=max_iter, tol=tol,
                                 n_init=n_init, random_state=seed, engine="fast")
    guided = fit_gaussian_mixture(X, C, reg_covar=reg_covar, max_iter=max_iter, tol=tol,
                                  n_init=1, random_state=seed, means_init=target_means,
                                  engine="fast")
    return {"align_rmse": _matched_rmse(fresh.means, target_means),
            "align_rmse_target_init": _matched_rmse(guided.means, target_means),
            "means_fresh": fresh.means, "means_target_init": guided.means,
            "n_samples": int(X.shape[0])}


def mixture_samples(weights, means, covariances, lo, hi, n: int,
                    rng: np.random.Generator) -> np.ndarray:
    """n draws from the mixture truncated to the box [lo, hi] (rejection), shape (n, d).

    Training data distributed exactly like the targets' mixture, inside the range of motion:
    ``density_alignment`` measures the Fig. 3(c) RMSE on it.
    """
    w = np.asarray(weights, dtype=float)
    means, covariances = np.asarray(means, dtype=float), np.asarray(covariances, dtype=float)
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    chol = np.linalg.cholesky(covariances)
    out, have = [], 0
    for _ in range(1000):
        k = rng.choice(len(w), size=2 * n, p=w / w.sum())
        x = means[k] + np.einsum("nij,nj->ni", chol[k], rng.standard_normal((2 * n, len(lo))))
        x = x[np.all((x >= lo) & (x <= hi), axis=1)]
        out.append(x)
        have += len(x)
        if have >= n:
            return np.concatenate(out)[:n]
    raise ValueError("the mixture puts (almost) no mass inside [lo, hi]")


def density_alignment(weights, means, covariances, lo, hi, seed=0, *, n_samples: int = 20000,
                      n_init: int = 5) -> dict:
    """``align_rmse`` of ``n_samples`` draws of the target mixture itself, inside the box.

    A density-matched reference for the Fig. 3(c) RMSE: what data distributed like the targets'
    mixture scores. It is not a strict lower bound (a trajectory that lingers tightly at the means
    can score below it), but when it is already far from zero, EM does not recover the targets'
    means from their own density (broad, overlapping components) and a trajectory that merely
    covers the mixture cannot do much better.
    Returns dict with align_rmse and align_rmse_target_init, as ``align_rmse``.
    """
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), seeds.DENSITY]))
    X = mixture_samples(weights, means, covariances, lo, hi, n_samples, rng)
    al = align_rmse(X, means, seed=seed, n_init=n_init, max_samples=n_samples)
    return {k: al[k] for k in ("align_rmse", "align_rmse_target_init")}

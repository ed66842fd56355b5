"""Stage 1 fit for one number of components C (paper Algorithm 1, steps 1-2, and AIC(C)).

Step 1 initialises psi by EM on [q, vec_u M]; step 2 minimises Eq. 7 over psi (see
`_objective`); then psi is rebuilt into a valid joint GMM and AIC(C) is computed with two
readings of the likelihood L.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass

import numpy as np

from catalyst_cli.core.centres import _objective as obj
from catalyst_cli.core.mixture.em import fit_gaussian_mixture
from catalyst_cli.core.mixture._condition import conditional_mean
from catalyst_cli.core.mixture._gaussian import LOG_2PI, log_gates, precision_cholesky
from catalyst_cli.core.centres._minimise import Problem, minimise_lbfgs, minimise_lm

MINIMISERS = {"lm": minimise_lm, "lbfgs": minimise_lbfgs}
# Gate standard deviations, in z-scored units: at least this fraction of the sample spacing, at
# most this many standard deviations of q.
GATE_STD_MIN = 0.5
GATE_STD_MAX = 100.0
# Ridge on the local models, relative to n, in the standardised coordinates. It only keeps the
# closed-form solve defined when a component's gate vanishes; far below any fit residual.
RIDGE = 1e-12


@dataclass(frozen=True)
class Stage1Fit:
    """The Stage 1 result for one C, in physical units.

    Attributes
    ----------
    C, n_q : int
        Components, and configuration coordinates among the d = n_q + m columns.
    weights, means, covariances : arrays, shapes (C,), (C, d), (C, d, d)
        A joint GMM over [q, vec_u M].
    e_em, e : float
        Eq. 7 for the EM mixture alone and after the minimisation (M's units squared, summed
        over samples and kept entries).
    rmse : float
        sqrt(e / (N m)).
    loglik_joint, loglik_regression, n_params, aic_joint, aic_regression
        The two likelihoods of the AIC (`CRITERIA`), the parameter count and both AICs.
    fit_s, cpu_s : float
        Wall and CPU seconds of the fit.
    n_iter, em_n_iter : int
        Minimiser iterations; EM iterations of the best start.
    """

    C: int
    n_q: int
    weights: np.ndarray
    means: np.ndarray
    covariances: np.ndarray
    e_em: float
    e: float
    rmse: float
    loglik_joint: float
    loglik_regression: float
    n_params: int
    aic_joint: float
    aic_regression: float
    fit_s: float
    cpu_s: float
    n_iter: int
    em_n_iter: int

    def as_row(self) -> dict:
        """The scalar fields, one row of the AIC table."""
        return {k: v for k, v in asdict(self).items() if np.ndim(v) == 0}


def n_params(C: int, d: int) -> int:
    """Free parameters of a C-component full-covariance GMM in d dimensions.

    Parameters
    ----------
    C, d : int

    Returns
    -------
    k : int
        (C - 1) weights + C d means + C d (d + 1) / 2 covariance entries.
    """
    # Departure: AIC counts every block of Sigma_k, Sigma^yy included, although Eq. 7 never fits
    # it (it is rebuilt from the residuals); the count of the joint GMM the paper names.
    return (C - 1) + C * d + C * d * (d + 1) // 2


def loglik_regression(e: float, n: int, m: int) -> float:
    """Gaussian log-likelihood of the Eq. 7 residuals, one pooled variance at its ML value e/(n m).

    Pooled rather than per entry: Eq. 7 weights every entry of vec_u M equally, which is the ML
    estimator exactly when all entries share one noise variance; per-entry variances would make the
    likelihood's maximiser a differently weighted cost from the one Stage 1 minimises.
    """
    var = max(e / (n * m), np.finfo(float).tiny)
    return -0.5 * n * m * (LOG_2PI + np.log(var) + 1.0)


def _seed_int(seed) -> int:
    if isinstance(seed, np.random.SeedSequence):
        return int(seed.generate_state(1)[0] & 0x7FFFFFFF)
    if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool) and seed >= 0:
        return int(seed)
    raise ValueError(f"seed ({seed!r}) must be a non-negative int or a numpy SeedSequence")


def _check(q, Y, C, n_init, l_tol, max_iter, reg_covar):
    q = np.asarray(q, dtype=float)
    Y = np.asarray(Y, dtype=float)
    if q.ndim != 2 or Y.ndim != 2 or q.shape[0] != Y.shape[0]:
        raise ValueError(f"q {q.shape} and Y {Y.shape} must be 2-D with the same number of rows")
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(Y))):
        raise ValueError("q and Y must be finite")
    if not isinstance(C, (int, np.integer)) or C < 1:
        raise ValueError(f"C ({C}) must be a positive int")
    if q.shape[0] <= C:
        raise ValueError(f"n_samples ({q.shape[0]}) must exceed C ({C})")
    if n_init < 1:
        raise ValueError(f"n_init ({n_init}) must be at least 1")
    if not l_tol > 0:
        raise ValueError(f"l_tol ({l_tol}) must be positive")
    if max_iter < 0:
        raise ValueError(f"max_iter ({max_iter}) must be non-negative")
    if not reg_covar > 0:
        raise ValueError(f"reg_covar ({reg_covar}) must be positive")
    sq = q.std(axis=0)
    if np.any(sq == 0):
        raise ValueError(f"q column(s) {np.flatnonzero(sq == 0).tolist()} are constant")
    # Below this relative range a column is round-off: z-scoring it would fit noise, and its
    # covariance would be singular in every component.
    flat = np.ptp(Y, axis=0) <= 1e-12 * np.max(np.abs(Y))
    if np.any(flat):
        raise ValueError(f"Y column(s) {np.flatnonzero(flat).tolist()} are constant; "
                         "drop them first (drop_constant_entries)")
    return q, Y, int(C)


def fit_one(q, Y, C, *, seed, n_init: int = 3, l_tol: float = 1e-4, max_iter: int = 300,
            reg_covar: float = 1e-6, em_max_iter: int = 200, em_engine: str = "fast",
            bound_means: bool = True, method: str = "lm",
            gate_ratio: float | None = None) -> Stage1Fit:
    """Fit psi for one C (Algorithm 1, steps 1-2) and compute AIC(C).

    Parameters
    ----------
    q : array, shape (N, n_q)
        Configurations.
    Y : array, shape (N, m)
        Non-constant entries of vec_u M^CAD(q).
    C : int
        Components, fewer than N.
    seed : int or numpy SeedSequence
        EM initialisation.
    n_init : int
        EM starts.
    l_tol : float
        Stop when the relative improvement of e falls below it.
    max_iter : int
        Cap on the minimiser's iterations (0: the EM mixture alone).
    reg_covar : float
        EM diagonal loading and the floor on the residual covariances, in standardised units.
    em_max_iter, em_engine
        Passed to `fit_gaussian_mixture` (every engine gives the same iterates).
    bound_means : bool
        Keep mu_k^q inside the box spanned by q.
    method : {"lm", "lbfgs"}
        The minimiser (see `_minimise`).
    gate_ratio : float or None
        None: the paper's Eq. 7 minimisation. kappa > 0: every gate's standard
        deviations (z-scored q) stay below kappa times the distance from its centre to the nearest
        other centre, the centres at least GATE_STD_MIN-widths / kappa apart, and the weights
        equal (`_minimise`),
        so that the q-marginal of psi is a set of clusters EM can recover.

    Returns
    -------
    fit : Stage1Fit

    Raises
    ------
    ValueError
        On mismatched or non-finite q and Y, a constant column, C >= N, a setting out of
        range, or an unknown method.
    """
    t0, c0 = time.perf_counter(), time.process_time()
    q, Y, C = _check(q, Y, C, n_init, l_tol, max_iter, reg_covar)
    if method not in MINIMISERS:
        raise ValueError(f"method ({method!r}) must be one of {sorted(MINIMISERS)}")
    if gate_ratio is not None and not (np.isfinite(gate_ratio) and gate_ratio > 0):
        raise ValueError(f"gate_ratio ({gate_ratio}) must be a positive number or None")
    n, dq = q.shape
    m = Y.shape[1]
    # Internal coordinates: q z-scored per column (GMR is affine-equivariant in its input, so this
    # changes nothing but conditioning); Y centred and divided by ONE pooled scale, so that Eq. 7
    # in these units is the physical Eq. 7 times a constant. Per-entry scaling would reweight it.
    q_mean, q_std = q.mean(axis=0), q.std(axis=0)
    y_mean, y_std = Y.mean(axis=0), Y.std(axis=0)
    y_scale = float(np.sqrt(np.mean(y_std ** 2)))
    u = (q - q_mean) / q_std
    V = (Y - y_mean) / y_scale

    # Step 1: EM on [q, Y] with every column z-scored (the clustering should not depend on units).
    em = fit_gaussian_mixture(np.hstack([u, (Y - y_mean) / y_std]), C, reg_covar=reg_covar,
                              max_iter=em_max_iter, n_init=n_init, random_state=_seed_int(seed),
                              engine=em_engine)
    c = np.concatenate([np.ones(dq), y_std / y_scale])
    em_means = em.means * c
    em_cov = em.covariances * np.outer(c, c)[None]

    phys_scale = np.concatenate([q_std, np.full(m, y_scale)])
    phys_shift = np.concatenate([q_mean, y_mean])

    def to_physical(means, cov):
        return means * phys_scale + phys_shift, cov * np.outer(phys_scale, phys_scale)[None]

    e_em = float(np.sum((conditional_mean(em.weights, *to_physical(em_means, em_cov), q, dq) - Y) ** 2))

    # Step 2: minimise Eq. 7 over psi: the gates by LM (or L-BFGS), the local models in closed form.
    theta0 = obj.pack(np.log(em.weights), em_means[:, :dq],
                      precision_cholesky(em_cov[:, :dq, :dq]))
    lo, hi = u.min(axis=0), u.max(axis=0)
    # A gate narrower than half the sample spacing would isolate single samples (fitting points,
    # not M(q)); one far wider than the range is constant. Outside these widths Eq. 7 is
    # minimised by degenerate components (a 1e-20 weight, a gate 1e4 times sharper in one
    # direction than in the other) that make Sigma_k^qq numerically singular.
    spacing = float(np.prod(hi - lo) / n) ** (1.0 / dq)
    pb = Problem(u=u, V=V, C=C, ridge=RIDGE * n, feat=obj.quad_features(u),
                 # The means are the operating points Stage 2 must visit: keep them in the box.
                 lo=lo if bound_means else None, hi=hi if bound_means else None,
                 std_min=GATE_STD_MIN * spacing, std_max=GATE_STD_MAX, gate_ratio=gate_ratio)
    theta, n_iter = pb.project(theta0), 0
    if max_iter > 0:
        theta, n_iter, _ = MINIMISERS[method](pb, theta, l_tol, max_iter)
    W = pb.cost(theta)[2]
    weights, means_uv, cov_uv = obj.rebuild_mixture(theta, u, V, W, C, reg_covar)
    means, cov = to_physical(means_uv, cov_uv)
    e = float(np.sum((conditional_mean(weights, means, cov, q, dq) - Y) ** 2))

    # Joint log-likelihood, evaluated in the internal coordinates (better conditioned) and moved to
    # physical units with the Jacobian of the affine map.
    _, log_p = log_gates(np.hstack([u, V]), weights, means_uv, precision_cholesky(cov_uv))
    ll_joint = float(log_p.sum() - n * np.log(phys_scale).sum())
    ll_reg = loglik_regression(e, n, m)
    k = n_params(C, dq + m)
    return Stage1Fit(
        C=C, n_q=dq, weights=weights, means=means, covariances=cov, e_em=e_em, e=e,
        rmse=float(np.sqrt(e / (n * m))), loglik_joint=ll_joint, loglik_regression=ll_reg,
        n_params=k, aic_joint=2 * k - 2 * ll_joint, aic_regression=2 * k - 2 * ll_reg,
        fit_s=time.perf_counter() - t0, cpu_s=time.process_time() - c0, n_iter=n_iter,
        em_n_iter=em.n_iter)

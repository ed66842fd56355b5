"""The OPCET loss terms (paper Eqs. 9-14 and the l_r of Algorithm 2) with analytic gradients.

Every function takes sampled trajectories (arrays of shape (n, dof) or (n, d)) and returns the
value and its gradient with respect to those samples. The trajectory is linear in the parameters
(q = B phi), so the optimiser chains these sample gradients through the design matrices.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from catalyst_cli.core.mixture._gaussian import LOG_2PI, precision_cholesky


@dataclass(frozen=True)
class TargetMixture:
    """The fixed q-marginal of psi_opt over the dependent joints (Stage 1) or synthetic targets.

    weights (C,), means (C, d), covariances (C, d, d); dep_joints (d,) 0-based joint indices;
    prec_chol (C, d, d) precomputed once (see mixture._gaussian.precision_cholesky).
    """

    weights: np.ndarray
    means: np.ndarray
    covariances: np.ndarray
    dep_joints: np.ndarray
    prec_chol: np.ndarray
    precisions: np.ndarray   # (C, d, d) Sigma_k^-1
    mu_prec: np.ndarray      # (C, d) Sigma_k^-1 mu_k

    @classmethod
    def build(cls, weights, means, covariances, dep_joints) -> "TargetMixture":
        weights = np.asarray(weights, dtype=float)
        means = np.atleast_2d(np.asarray(means, dtype=float))
        covariances = np.asarray(covariances, dtype=float)
        dep = np.asarray(dep_joints, dtype=int).ravel()
        C, d = means.shape
        if weights.shape != (C,) or covariances.shape != (C, d, d) or dep.shape != (d,):
            raise ValueError(f"target shapes disagree: weights {weights.shape}, means {means.shape}, "
                             f"covariances {covariances.shape}, dep_joints {dep.shape}")
        if np.any(weights <= 0):
            raise ValueError(f"target weights must be positive, got min {weights.min()}")
        weights = weights / weights.sum()
        L = precision_cholesky(covariances)
        P = L @ L.transpose(0, 2, 1)
        return cls(weights, means, covariances, dep, L, P, np.einsum("kde,ke->kd", P, means))


def gmm_losses(Q: np.ndarray, target: TargetMixture, eps: float):
    """l_mu (Eq. 9), l_l2 (Eq. 10) and l_nll (Eq. 11) and their gradients.

    Q : (n, d) dependent-joint positions. Gates h_k(q_i; psi_opt) come from the fixed mixture.
    Returns dict name -> (value, grad (n, d)) for "l_mu", "l_l2", "l_nll".

    Every (n, C) quantity is held as (C, n) and every contraction over k or i is a GEMM: the
    log-densities are linear in the features [q_a q_b (a <= b), q, 1] (the expanded quadratic
    form: its rounding grows with |Sigma^-1| |q|^2, about 1e-10 in log-density at 1e-3 rad
    spreads and |q| ~ 2 rad, tested against SciPy there), and the
    precision-weighted residuals sum_k h_k Sigma_k^-1 (q - mu_k) come from h' [Sigma_k^-1, mu'] in
    two GEMMs, so no (n, C, d) array is formed.
    """
    n, d = Q.shape
    w, mu, P = target.weights, target.means, target.precisions
    C = len(w)
    ia, ib = np.triu_indices(d)
    QT = Q.T
    FT = np.vstack([QT[ia] * QT[ib], QT, np.ones((1, n))])        # (m, n) features
    log_det = np.log(np.diagonal(target.prec_chol, axis1=1, axis2=2)).sum(axis=1)
    A = np.hstack([np.where(ia == ib, -0.5, -1.0) * P[:, ia, ib], target.mu_prec,
                   (np.log(w) + log_det - 0.5 * d * LOG_2PI
                    - 0.5 * np.einsum("kd,kd->k", mu, target.mu_prec))[:, None]])
    h = A @ FT                                                    # log pi_k N(q_i | k), (C, n)
    top = h.max(axis=0)
    h -= top
    np.exp(h, out=h)                                              # gates h_k (Eq. 3)
    s = h.sum(axis=0)
    h /= s
    log_p = top + np.log(s)                                       # log sum_k pi_k N(q_i; mu_k, S_k)

    # sum_k a_ki Sigma_k^-1 (q_i - mu_k), for a = h or c below: (n, d)
    P_flat = np.hstack([P.reshape(C, d * d), target.mu_prec])     # (C, d^2 + d)

    def weighted_pd(a):
        M = a.T @ P_flat
        return np.einsum("nab,nb->na", M[:, :d * d].reshape(n, d, d), Q) - M[:, d * d:]

    # Eq. 9: gate-weighted means; the gates depend on q too, so both paths enter the gradient
    # (d h_k / d q = h_k (g_k - sum_l h_l g_l) with g_k = -Sigma_k^-1 (q - mu_k)).
    Nk = h.sum(axis=1) + eps
    mu_hat = (h @ Q) / Nk[:, None]
    r = mu_hat - mu
    l_mu = float(np.sum(r**2) / C)
    u = 2.0 * r / C
    v = u / Nk[:, None]
    c = v @ QT
    c -= np.sum(mu_hat * v, axis=1)[:, None]
    c *= h                                                        # (C, n)
    g_mu = h.T @ v
    hPD = weighted_pd(h)
    g_mu += -weighted_pd(c) + c.sum(axis=0)[:, None] * hPD

    # Eq. 10: "the set of optimal means" read as the mixture mean sum_k pi_k mu_k, the mean that a
    # trajectory distributed like psi_opt would have.
    diff = Q.mean(axis=0) - w @ mu
    l_l2 = float(diff @ diff)
    g_l2 = np.broadcast_to(2.0 * diff / n, (n, d)).copy()

    l_nll = float(-log_p.mean())
    g_nll = hPD / n
    return {"l_mu": (l_mu, g_mu), "l_l2": (l_l2, g_l2), "l_nll": (l_nll, g_nll)}


def range_loss(Q: np.ndarray, q_min: np.ndarray, q_max: np.ndarray):
    """l_r of Algorithm 2, summed over joints: (max q_i - q_max_i)^2 + (min q_i - q_min_i)^2.

    Q : (n, dof). The max/min are the exact sample extremes; the gradient is the one at the arg-max
    (arg-min) sample (Danskin), i.e. a subgradient where the extreme is attained twice.
    Returns (value, grad (n, dof)).
    """
    n, dof = Q.shape
    cols = np.arange(dof)
    i_hi, i_lo = Q.argmax(axis=0), Q.argmin(axis=0)
    e_hi = Q[i_hi, cols] - q_max
    e_lo = Q[i_lo, cols] - q_min
    g = np.zeros_like(Q)
    g[i_hi, cols] += 2.0 * e_hi
    g[i_lo, cols] += 2.0 * e_lo
    return float(np.sum(e_hi**2) + np.sum(e_lo**2)), g


def volume_loss(QD: np.ndarray, QDD: np.ndarray, eps: float, fixed=None):
    """l_vol (Eq. 12): -log det(cov(Z_va) + eps I) with Z_va = [qd, qdd] over all joints jointly.

    QD, QDD : (n, dof). ``fixed`` : optional (FQD, FQDD), each (n, m), velocities and accelerations
    of joints held fixed; they enter cov(Z_va) (then 2 (dof + m) square) but get no gradient.
    cov is the population covariance (divisor n).
    Returns (value, grad_qd (n, dof), grad_qdd (n, dof)).
    """
    n, dof = QD.shape
    Z = np.hstack([QD, QDD] if fixed is None else [QD, QDD, fixed[0], fixed[1]])
    Zc = Z - Z.mean(axis=0)
    M = Zc.T @ Zc / n + eps * np.eye(Z.shape[1])
    sign, logdet = np.linalg.slogdet(M)
    if sign <= 0:
        return np.inf, np.zeros_like(QD), np.zeros_like(QDD)
    gZ = -(2.0 / n) * Zc @ np.linalg.inv(M)
    return float(-logdet), gZ[:, :dof], gZ[:, dof:2 * dof]


def isotropy_loss(QD: np.ndarray, QDD: np.ndarray, eps_iso: float):
    """l_iso (Eq. 13) per joint, summed: ((v1 - v2) / (v1 + v2 + eps_iso))^2, v1 = var(qd_i), v2 = var(qdd_i).

    Returns (value, grad_qd (n, dof), grad_qdd (n, dof)).
    """
    # Departure: Eq. 13 is taken per joint (var of qd_i against var of qdd_i); cross-joint terms
    # of the covariances are dropped. l_iso is unit-dependent: var(qd) = var(qdd) only at
    # w = 1 rad/s, so it works against the high harmonics added for l_s (kept: paper's form).
    n = QD.shape[0]
    A, B = QD - QD.mean(axis=0), QDD - QDD.mean(axis=0)
    v1, v2 = np.mean(A**2, axis=0), np.mean(B**2, axis=0)
    S = v1 + v2 + eps_iso
    r = (v1 - v2) / S
    dv1 = 2.0 * r * (2.0 * v2 + eps_iso) / S**2
    dv2 = -2.0 * r * (2.0 * v1 + eps_iso) / S**2
    return float(np.sum(r**2)), (2.0 / n) * A * dv1, (2.0 / n) * B * dv2


def _corr2(X, Y, n, tiny):
    """rho^2 of each column pair and its gradients; X, Y centred, (n, dof)."""
    vx, vy = np.mean(X**2, axis=0) + tiny, np.mean(Y**2, axis=0) + tiny
    cxy = np.mean(X * Y, axis=0)
    f = cxy**2 / (vx * vy)
    k = (2.0 / n) * cxy / (vx * vy)
    return f, k * (Y - (cxy / vx) * X), k * (X - (cxy / vy) * Y)


def decorrelation_loss(Q: np.ndarray, QD: np.ndarray, QDD: np.ndarray, tiny: float = 1e-12):
    """l_decol (Eq. 14) per joint, summed: rho(q_i, qd_i)^2 + rho(q_i, qdd_i)^2.

    The correlations of the z-scored samples are the Pearson correlations; ``tiny`` (rad^2 units)
    keeps a motionless joint finite. Returns (value, grad_q, grad_qd, grad_qdd), each (n, dof).
    """
    # Departure: Eq. 14 per joint (q_i against its own qd_i, qdd_i); cross-joint correlations
    # are dropped, since the joints are solved in blocks and l_vol already spreads them.
    n = Q.shape[0]
    X, A, B = Q - Q.mean(axis=0), QD - QD.mean(axis=0), QDD - QDD.mean(axis=0)
    f1, gq1, gqd = _corr2(X, A, n, tiny)
    f2, gq2, gqdd = _corr2(X, B, n, tiny)
    return float(np.sum(f1) + np.sum(f2)), gq1 + gq2, gqd, gqdd


@dataclass(frozen=True)
class LossWeights:
    """The weights and regularisers of Eq. 8 and Algorithm 2 (values: the trajectory config)."""

    lambda_mu: float
    lambda_l2: float
    lambda_nll: float
    lambda_iso: float
    lambda_decol: float
    w_r: float
    w_s: float
    eps: float        # varepsilon of Eqs. 9 and 12
    eps_iso: float    # epsilon of Eq. 13

    def __post_init__(self):
        for key in ("lambda_mu", "lambda_l2", "lambda_nll", "lambda_iso", "lambda_decol", "w_r",
                    "w_s"):
            val = getattr(self, key)
            if not (np.isfinite(val) and val >= 0):
                raise ValueError(f"{key} must be finite and non-negative, got {val!r}")
        for key in ("eps", "eps_iso"):
            val = getattr(self, key)
            if not val > 0:
                raise ValueError(f"{key} must be positive, got {val!r}")

    @property
    def uses_targets(self) -> bool:
        return self.lambda_mu != 0 or self.lambda_l2 != 0 or self.lambda_nll != 0


TERM_NAMES = ("l_mu", "l_l2", "l_nll", "l_r", "l_vol", "l_iso", "l_decol")


def opcet_objective(Q, QD, QDD, weights: LossWeights, q_min, q_max,
                    target: TargetMixture | None, fixed_va=None):
    """Eq. 8: l_m + w_r l_r + w_s l_s, on samples Q, QD, QDD, each (n, dof).

    l_m acts on the dependent joints only; every joint takes part in l_r and l_s (Sec. IV-B: the
    joint M does not depend on is optimised with l_r and l_s alone). Without a target, or with all
    three lambdas zero, l_m is absent and its terms are reported as nan. ``fixed_va`` (FQD, FQDD)
    adds joints held fixed to cov(Z_va) of l_vol (see volume_loss).
    Returns (total, terms: dict name -> value, (grad_q, grad_qd, grad_qdd) each (n, dof)).
    """
    Gq, Gqd, Gqdd = np.zeros_like(Q), np.zeros_like(QD), np.zeros_like(QDD)
    terms = dict.fromkeys(TERM_NAMES, float("nan"))
    total = 0.0
    if target is not None and weights.uses_targets:
        dep = target.dep_joints
        lm = gmm_losses(Q[:, dep], target, weights.eps)
        for name, lam in (("l_mu", weights.lambda_mu), ("l_l2", weights.lambda_l2),
                          ("l_nll", weights.lambda_nll)):
            val, g = lm[name]
            terms[name] = val
            if lam != 0:
                total += lam * val
                Gq[:, dep] += lam * g
    val, g = range_loss(Q, q_min, q_max)
    terms["l_r"] = val
    total += weights.w_r * val
    Gq += weights.w_r * g

    ws = weights.w_s
    val, gd, gdd = volume_loss(QD, QDD, weights.eps, fixed_va)
    terms["l_vol"] = val
    total += ws * val
    Gqd += ws * gd
    Gqdd += ws * gdd
    val, gd, gdd = isotropy_loss(QD, QDD, weights.eps_iso)
    terms["l_iso"] = val
    total += ws * weights.lambda_iso * val
    Gqd += ws * weights.lambda_iso * gd
    Gqdd += ws * weights.lambda_iso * gdd
    val, gq, gd, gdd = decorrelation_loss(Q, QD, QDD)
    terms["l_decol"] = val
    total += ws * weights.lambda_decol * val
    Gq += ws * weights.lambda_decol * gq
    Gqd += ws * weights.lambda_decol * gd
    Gqdd += ws * weights.lambda_decol * gdd
    terms["total"] = float(total)
    return float(total), terms, (Gq, Gqd, Gqdd)

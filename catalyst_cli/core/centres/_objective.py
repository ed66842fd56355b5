"""The Stage 1 cost (paper Eq. 7) as a function of the GMR gate parameters, with its derivatives.

The GMR prediction (Eqs. 2-4) is ``y_hat(q) = sum_k h_k(q) (A_k q + B_k)``. It is linear in the
local models (A_k, B_k) once the gates are fixed, so for given gate parameters the local models
have a closed-form least-squares solution. `reduced_cost` returns Eq. 7 with the local models at
that solution (variable projection, Golub & Pereyra 1973): by the envelope theorem its gradient
with respect to the gate parameters is the partial gradient at fixed local models, so every step
of the gate minimiser is followed by the closed-form solve. `gauss_newton_system` adds Kaufman's
variable-projection Gauss-Newton matrix for Levenberg-Marquardt.

Gate parameters theta, packed into one vector:
  alpha (C,)                  softmax logits, pi = softmax(alpha)
  mu    (C, dq)               input means mu_k^q
  P     (C, dq(dq+1)/2)       upper triangle of the precision factor, (Sigma_k^qq)^-1 = P P^T,
                              diagonal stored as its log so that it stays positive.
All arrays here are in the internal (standardised) coordinates of `_fit.fit_one`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import linalg
from scipy.special import logsumexp, softmax

from catalyst_cli.core.mixture._gaussian import precision_cholesky, quadratic_gate_coefficients


@dataclass(frozen=True)
class GateParams:
    """Unpacked gate parameters. alpha (C,), mu (C, dq), prec_chol (C, dq, dq) upper triangular."""

    alpha: np.ndarray
    mu: np.ndarray
    prec_chol: np.ndarray


def pack(alpha: np.ndarray, mu: np.ndarray, prec_chol: np.ndarray) -> np.ndarray:
    """Gate parameters -> theta. prec_chol must be upper triangular with a positive diagonal."""
    dq = mu.shape[1]
    iu = np.triu_indices(dq)
    tri = prec_chol[:, iu[0], iu[1]].copy()
    diag = iu[0] == iu[1]
    tri[:, diag] = np.log(tri[:, diag])
    return np.concatenate([alpha, mu.ravel(), tri.ravel()])


def unpack(theta: np.ndarray, C: int, dq: int) -> GateParams:
    iu = np.triu_indices(dq)
    diag = iu[0] == iu[1]
    alpha = theta[:C]
    mu = theta[C:C + C * dq].reshape(C, dq)
    tri = theta[C + C * dq:].reshape(C, -1).copy()
    tri[:, diag] = np.exp(tri[:, diag])
    P = np.zeros((C, dq, dq))
    P[:, iu[0], iu[1]] = tri
    return GateParams(alpha, mu, P)


def gate_precision_sv(theta: np.ndarray, C: int, dq: int) -> np.ndarray:
    """Singular values of the precision factors P_k, shape (C, dq): the gate standard deviations
    (square roots of the eigenvalues of Sigma_k^qq) are their reciprocals."""
    return np.linalg.svd(unpack(theta, C, dq).prec_chol, compute_uv=False)


def clip_gate_widths(theta: np.ndarray, C: int, dq: int, std_min: float, std_max):
    """theta with the eigenvalues of every Sigma_k^qq clipped to [std_min^2, std_max^2].

    std_max is one float, or one per component, shape (C,).
    """
    gp = unpack(theta, C, dq)
    lam, vec = np.linalg.eigh(gp.prec_chol @ np.transpose(gp.prec_chol, (0, 2, 1)))
    if np.ndim(std_max) > 0:
        std_max = np.reshape(std_max, (C, 1))
    if np.all((lam >= std_max ** -2) & (lam <= std_min ** -2)):
        return np.array(theta, dtype=float)
    var = 1.0 / np.clip(lam, std_max ** -2, std_min ** -2)
    cov = np.einsum("kij,kj,klj->kil", vec, var, vec)
    return pack(gp.alpha, gp.mu, precision_cholesky(0.5 * (cov + np.transpose(cov, (0, 2, 1)))))


def nearest_centre_distance(mu: np.ndarray) -> np.ndarray:
    """Distance from each centre mu_k (C, dq) to its nearest other centre, shape (C,); inf if C = 1."""
    dist = _distances(mu)
    np.fill_diagonal(dist, np.inf)
    return dist.min(axis=1)


def separate_centres(mu: np.ndarray, d_min: float, lo=None, hi=None,
                     max_sweeps: int = 100) -> np.ndarray:
    """Centres (C, dq) pushed apart until no two lie closer than d_min (and back into [lo, hi]).

    Each sweep moves both centres of every pair that is too close apart along the line through
    them, by half the shortfall each (one pair after another); a few sweeps settle it unless the
    box is too small for C centres that far apart, when the last sweep's centres are returned.
    """
    mu = np.array(mu, dtype=float)
    for _ in range(max_sweeps):
        close = np.argwhere(np.triu(_distances(mu) < d_min * (1 - 1e-12), 1))
        if len(close) == 0:
            break
        for a, b in close:
            gap = mu[a] - mu[b]
            dist = float(np.sqrt(gap @ gap))
            if dist >= d_min:
                continue
            direction = gap / dist if dist > 0 else np.eye(mu.shape[1])[0]
            shift = 0.5 * (d_min - dist) * direction
            mu[a] += shift
            mu[b] -= shift
        if lo is not None:
            mu = np.clip(mu, lo, hi)
    return mu


def _distances(mu):
    return np.sqrt(((mu[:, None, :] - mu[None, :, :]) ** 2).sum(axis=-1))


def quad_features(u: np.ndarray) -> np.ndarray:
    """Features [1, u, u_a u_b (a <= b)] of the gate log-densities, shape (n, 1 + dq + dq(dq+1)/2).

    log(pi_k N(u | mu_k, Sigma_k)) is a quadratic in u, so the gate logits of all components are
    one matrix product of these features with `quad_coefficients`.
    """
    iu = np.triu_indices(u.shape[1])
    return np.hstack([np.ones((u.shape[0], 1)), u, u[:, iu[0]] * u[:, iu[1]]])


def quad_coefficients(gp: GateParams) -> np.ndarray:
    """Coefficients (nf, C): quad_features(u) @ coef = alpha_k + log|P_k| - 0.5 |(u - mu_k) P_k|^2.

    The constant -dq/2 log(2 pi) is left out: it cancels in the softmax.
    """
    Lam = gp.prec_chol @ np.transpose(gp.prec_chol, (0, 2, 1))  # precision P P^T
    log_det = np.log(np.diagonal(gp.prec_chol, axis1=1, axis2=2)).sum(axis=1)
    return quadratic_gate_coefficients(gp.alpha, Lam, gp.mu, log_det).T


def gates(feat: np.ndarray, gp: GateParams) -> np.ndarray:
    """Gates h_k(u) (Eq. 3), H (n, C), by softmax over the log-space logits."""
    return softmax(feat @ quad_coefficients(gp), axis=1)


def design(u: np.ndarray, H: np.ndarray) -> np.ndarray:
    """Design matrix of the local linear models, Phi (n, C(1+dq)): columns h_k, h_k u."""
    X1 = np.hstack([np.ones((u.shape[0], 1)), u])
    return (H[:, :, None] * X1[:, None, :]).reshape(u.shape[0], -1)


def gram_solver(Phi: np.ndarray, ridge: float):
    """x -> (Phi^T Phi + ridge I)^-1 x, by Cholesky (least squares if numerically singular)."""
    G = Phi.T @ Phi
    G[np.diag_indices_from(G)] += ridge
    try:
        cf = linalg.cho_factor(G, check_finite=False)
    except linalg.LinAlgError:
        return lambda B: linalg.lstsq(G, B, check_finite=False)[0]
    return lambda B: linalg.cho_solve(cf, B, check_finite=False)


def solve_local_models(Phi: np.ndarray, V: np.ndarray, ridge: float, solve=None) -> np.ndarray:
    """argmin_W ||V - Phi W||^2 + ridge ||W||^2, W (p, m).

    Normal equations with one step of iterative refinement: several times faster than QR at these
    sizes; the refinement step guards the digits that squaring the condition number of Phi costs
    (noise-free CAD data drive the residual down to ~1e-9 of the data's variance).
    """
    solve = gram_solver(Phi, ridge) if solve is None else solve
    W = solve(Phi.T @ V)
    return W + solve(Phi.T @ (V - Phi @ W) - ridge * W)


def local_predictions(u: np.ndarray, W: np.ndarray, C: int) -> np.ndarray:
    """F (n, C, m): A_k u + B_k for every sample and component, W (C(1+dq), m)."""
    n, dq = u.shape
    X1 = np.hstack([np.ones((n, 1)), u])
    Wt = W.reshape(C, 1 + dq, -1).transpose(1, 0, 2).reshape(1 + dq, -1)
    return (X1 @ Wt).reshape(n, C, -1)


def logit_gradient(u, V, W, H, Phi):
    """e (Eq. 7) and de/ds (n, C), s the gate logits, with the local models W fixed.

    de/ds_ik = 2 h_ik r_i^T (f_ik - y_hat_i), the softmax Jacobian applied to the residual r.
    """
    n, dq = u.shape
    C = H.shape[1]
    y_hat = Phi @ W
    r = y_hat - V
    X1 = np.hstack([np.ones((n, 1)), u])
    Fr = np.einsum("nkj,nj->nk", (r @ W.T).reshape(n, C, 1 + dq), X1)  # f_ik . r_i
    g = 2.0 * H * (Fr - np.einsum("nm,nm->n", y_hat, r)[:, None])
    return float(np.einsum("nm,nm->", r, r)), g


def theta_gradient(feat_g: np.ndarray, gp: GateParams) -> np.ndarray:
    """Chain rule from the quadratic-logit moments to theta.

    feat_g = quad_features(u).T @ de/ds, shape (nf, C): per component G_c = sum g, G_b = sum g u,
    and the sums of g u_a u_b.
    """
    C, dq = gp.mu.shape
    P, mu = gp.prec_chol, gp.mu
    iu = np.triu_indices(dq)
    G_c = feat_g[0]
    G_b = feat_g[1:1 + dq].T
    G_L = np.zeros((C, dq, dq))  # de/dLambda for s = c + b.u - 0.5 u^T Lambda u
    G_L[:, iu[0], iu[1]] = -0.5 * feat_g[1 + dq:].T
    G_L[:, iu[1], iu[0]] = -0.5 * feat_g[1 + dq:].T
    idx = np.arange(dq)
    Lam = P @ np.transpose(P, (0, 2, 1))
    grad_alpha = G_c
    grad_mu = np.einsum("kde,ke->kd", Lam, G_b - G_c[:, None] * mu)
    # b = Lambda mu and c = ... - 0.5 mu^T Lambda mu also depend on Lambda.
    G_tot = G_L + 0.5 * (np.einsum("kd,ke->kde", G_b, mu) + np.einsum("kd,ke->kde", mu, G_b)) \
        - 0.5 * G_c[:, None, None] * np.einsum("kd,ke->kde", mu, mu)
    grad_P = 2.0 * G_tot @ P  # Lambda = P P^T, G_tot symmetric
    diag_P = np.diagonal(P, axis1=1, axis2=2)
    grad_P[:, idx, idx] += G_c[:, None] / diag_P  # log|P| in c
    grad_tri = grad_P[:, iu[0], iu[1]]
    grad_tri[:, iu[0] == iu[1]] *= diag_P  # P_jj = exp(rho_j)
    return np.concatenate([grad_alpha, grad_mu.ravel(), grad_tri.ravel()])


def cost_at(theta, u, V, W, C, feat=None):
    """Eq. 7 and its gradient w.r.t. theta with the local models W (C(1+dq), m) held fixed."""
    feat = quad_features(u) if feat is None else feat
    gp = unpack(theta, C, u.shape[1])
    H = gates(feat, gp)
    e, g = logit_gradient(u, V, W, H, design(u, H))
    return e, theta_gradient(feat.T @ g, gp)


def reduced_cost(theta, u, V, C, ridge, feat=None):
    """Variable-projection cost: Eq. 7 (+ ridge ||W||^2) with W at its least-squares optimum.

    Returns (value, grad, W). The gradient is exact because dF/dW = 0 at the optimum.
    """
    feat = quad_features(u) if feat is None else feat
    gp = unpack(theta, C, u.shape[1])
    H = gates(feat, gp)
    Phi = design(u, H)
    W = solve_local_models(Phi, V, ridge)
    e, g = logit_gradient(u, V, W, H, Phi)
    return e + ridge * float(np.sum(W * W)), theta_gradient(feat.T @ g, gp), W


def rebuild_mixture(theta, u, V, W, C, floor):
    """A valid joint GMM over [u, v] whose GMR mean is exactly the optimised predictor.

    Sigma^qq = (P P^T)^-1, Sigma^yq = A Sigma^qq, mu^y = A mu^q + B, and
    Sigma^yy = A Sigma^qq A^T + R_k, with R_k the gate-weighted covariance of the local-model
    residuals plus floor * I. The Schur complement of Sigma^qq is R_k, so Sigma_k is positive
    definite whenever R_k is.
    Returns weights (C,), means (C, d), covariances (C, d, d), d = dq + m.
    """
    dq = u.shape[1]
    m = V.shape[1]
    gp = unpack(theta, C, dq)
    H = gates(quad_features(u), gp)
    F = local_predictions(u, W, C)
    Wk = W.reshape(C, 1 + dq, m)
    A = np.transpose(Wk[:, 1:, :], (0, 2, 1))  # (C, m, dq)
    B = Wk[:, 0, :]
    eye = np.eye(dq)
    P_inv = np.stack([linalg.solve_triangular(P, eye, lower=False) for P in gp.prec_chol])
    S_qq = np.einsum("kji,kjl->kil", P_inv, P_inv)  # P^-T P^-1
    S_qq = 0.5 * (S_qq + np.transpose(S_qq, (0, 2, 1)))
    S_yq = np.einsum("kmd,kde->kme", A, S_qq)
    R = V[:, None, :] - F  # (n, C, m)
    Nk = H.sum(axis=0)
    R_cov = np.einsum("nk,nki,nkj->kij", H, R, R)
    R_cov /= np.maximum(Nk, np.finfo(float).tiny)[:, None, None]
    S_yy = np.einsum("kmd,ked->kme", S_yq, A) + R_cov + floor * np.eye(m)[None]
    S_yy = 0.5 * (S_yy + np.transpose(S_yy, (0, 2, 1)))
    cov = np.empty((C, dq + m, dq + m))
    cov[:, :dq, :dq] = S_qq
    cov[:, dq:, :dq] = S_yq
    cov[:, :dq, dq:] = np.transpose(S_yq, (0, 2, 1))
    cov[:, dq:, dq:] = S_yy
    means = np.hstack([gp.mu, np.einsum("kmd,kd->km", A, gp.mu) + B])
    # Floor the weights so that a component the optimiser has switched off keeps a finite log pi.
    weights = np.maximum(np.exp(gp.alpha - logsumexp(gp.alpha)), 1e-300)
    return weights / weights.sum(), means, cov


def _coef_jacobian(gp: GateParams) -> np.ndarray:
    """T (C, nf, n_theta_k): d quad_coefficients[:, k] / d theta_k, theta_k in the order
    (alpha_k, mu_k, tri_k). Built from `theta_gradient`, which applies T^T, on unit vectors."""
    C, dq = gp.mu.shape
    nf = 1 + dq + dq * (dq + 1) // 2
    T = np.empty((C, nf, nf))
    for f in range(nf):
        unit = np.zeros((nf, C))
        unit[f] = 1.0
        g = theta_gradient(unit, gp)
        T[:, f, 0] = g[:C]
        T[:, f, 1:1 + dq] = g[C:C + C * dq].reshape(C, dq)
        T[:, f, 1 + dq:] = g[C + C * dq:].reshape(C, -1)
    return T


def _packed_order(C: int, dq: int) -> np.ndarray:
    """Index into packed theta for each (component k, local parameter q), shape (C * n_theta_k,)."""
    ntri = dq * (dq + 1) // 2
    k = np.arange(C)[:, None]
    cols = np.hstack([k, C + k * dq + np.arange(dq)[None],
                      C + C * dq + k * ntri + np.arange(ntri)[None]])
    return cols.ravel()


def gauss_newton_system(theta, u, V, C, ridge, feat):
    """Everything one Levenberg-Marquardt step on the variable-projection cost needs.

    Returns (F, grad, JtJ, W): F and grad as `reduced_cost`; JtJ (len(theta), len(theta)) is
    J^T J for Kaufman's variable-projection Jacobian J = (I - Phi Phi^+) d(Phi W)/d theta, so that
    2 J^T J approximates the Hessian of F (exactly, at a zero residual).
    """
    n, dq = u.shape
    m = V.shape[1]
    gp = unpack(theta, C, dq)
    H = gates(feat, gp)
    Phi = design(u, H)
    solve = gram_solver(Phi, ridge)
    W = solve_local_models(Phi, V, ridge, solve)
    y_hat = Phi @ W
    r = y_hat - V
    E = H[:, :, None] * (local_predictions(u, W, C) - y_hat[:, None, :])  # dy_hat_i / ds_ik
    T = _coef_jacobian(gp)
    nq = T.shape[2]
    ds = (feat @ T.transpose(1, 0, 2).reshape(feat.shape[1], -1)).reshape(n, C, nq)
    # Jacobian of y_hat at fixed W, columns in per-component order (k, local parameter).
    Et = np.ascontiguousarray(E.transpose(0, 2, 1))  # (n, m, C)
    P = C * nq
    J0 = np.multiply(Et[:, :, :, None], ds[:, None, :, :]).reshape(n, m, P)
    J0f = J0.reshape(n * m, P)
    grad_c = 2.0 * (J0f.T @ r.ravel())
    # J^T J = J0^T J0 - sum_j B_j^T G^-1 B_j with B_j = Phi^T J0[:, j, :]: the projection onto the
    # complement of range(Phi) without forming it.
    B = Phi.T @ J0.reshape(n, m * P)  # (p, m P)
    p = B.shape[0]
    JtJ_c = J0f.T @ J0f - B.reshape(p * m, P).T @ solve(B).reshape(p * m, P)
    po = _packed_order(C, dq)
    grad = np.empty(P)
    grad[po] = grad_c
    JtJ = np.empty((P, P))
    JtJ[po[:, None], po[None, :]] = JtJ_c
    F = float(np.einsum("nm,nm->", r, r)) + ridge * float(np.sum(W * W))
    return F, grad, 0.5 * (JtJ + JtJ.T), W

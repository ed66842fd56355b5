"""Physically consistent least squares: standard parameters whose base map fits the data and
whose every link has a positive-semidefinite pseudo-inertia (Wensing, Kim and Slotine, RA-L
2017), with joint armature and friction ≥ 0; and the feasibility check of a plain LS estimate.

θ holds 10 standard parameters per link in Pinocchio's order [m, m c (3), I about the link frame
origin as Ixx, Ixy, Iyy, Ixz, Iyz, Izz], then armature, viscous and Coulomb per joint. cvxpy
(with Clarabel) loads inside the functions that solve: importing this module costs nothing.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from catalyst_cli.core.identification._base import BaseMap

_SOLVER = "CLARABEL"
# symmetric 3x3 index of each inertia entry in Pinocchio's order Ixx, Ixy, Iyy, Ixz, Iyz, Izz
_I_INDEX = ((0, 0), (0, 1), (1, 1), (0, 2), (1, 2), (2, 2))


def pseudo_inertia(theta10) -> np.ndarray:
    """A link's 4x4 pseudo-inertia [[½tr(I)·1 − I, h], [hᵀ, m]] from its 10 parameters.

    Parameters
    ----------
    theta10 : array (10,)
        [m, h_x, h_y, h_z, Ixx, Ixy, Iyy, Ixz, Iyz, Izz] (h = m c; I about the frame origin).

    Returns
    -------
    J : array (4, 4)
        Positive semidefinite exactly when the parameters are some body's of non-negative mass.
    """
    theta10 = np.asarray(theta10, dtype=float)
    m, h = theta10[0], theta10[1:4]
    inertia = np.zeros((3, 3))
    for value, (a, b) in zip(theta10[4:], _I_INDEX):
        inertia[a, b] = inertia[b, a] = value
    J = np.empty((4, 4))
    J[:3, :3] = 0.5 * np.trace(inertia) * np.eye(3) - inertia
    J[:3, 3] = J[3, :3] = h
    J[3, 3] = m
    return J


def _pseudo_inertia_map() -> np.ndarray:
    """B (16, 10): vec(J) = B θ_link, row-major vec; J is linear in the link's parameters."""
    return np.stack([pseudo_inertia(e).reshape(-1) for e in np.eye(10)], axis=1)


def base_matrix(bm: BaseMap, p: int) -> np.ndarray:
    """P (rank, p): β = P θ for the base map ``bm``."""
    P = np.zeros((bm.rank, p))
    P[np.arange(bm.rank), bm.independent] = 1.0
    P[:, bm.dependent] = bm.K
    return P


def parameter_scales(theta_cad: np.ndarray, n_links: int, dof: int) -> np.ndarray:
    """A characteristic size of every parameter, from the CAD link it belongs to: m, m ℓ and
    m ℓ² with ℓ² = tr(I)/(2m) (the link's radius of gyration about its frame origin); armature
    m ℓ² of its joint's link; 1 for viscous and Coulomb friction (N·m s/rad, N·m)."""
    scales = np.ones(10 * n_links + 3 * dof)
    inertial = []
    for i in range(n_links):
        t = theta_cad[10 * i: 10 * i + 10]
        m = max(float(t[0]), 1e-6)
        ell2 = max(float(t[4] + t[6] + t[9]) / (2 * m), 1e-6)
        scales[10 * i: 10 * i + 10] = [m] + [m * np.sqrt(ell2)] * 3 + [m * ell2] * 6
        inertial.append(m * ell2)
    if n_links == dof:
        scales[10 * n_links: 10 * n_links + dof] = inertial
    return scales


def min_eigenvalues(theta: np.ndarray, n_links: int) -> np.ndarray:
    """The smallest eigenvalue of each link's pseudo-inertia (numpy).

    Parameters
    ----------
    theta : array (10 n_links + ...,)
        Standard parameters, the links first.
    n_links : int

    Returns
    -------
    eig : array (n_links,)
    """
    return np.array([np.linalg.eigvalsh(pseudo_inertia(theta[10 * i: 10 * i + 10]))[0]
                     for i in range(n_links)])


def _infeasible_links(theta, theta_cad, n_links) -> int:
    tol = [1e-9 * np.trace(pseudo_inertia(theta_cad[10 * i: 10 * i + 10]))
           for i in range(n_links)]
    return int(np.sum(min_eigenvalues(theta, n_links) < -np.asarray(tol)))


class Feasibility(NamedTuple):
    """Whether some standard vector with base parameters β is physically consistent.

    Attributes
    ----------
    feasible : bool
        The SDP {θ : P θ = β, every pseudo-inertia ⪰ 0, armature and friction ≥ 0} is non-empty.
    status : str
        The solver's status for that problem.
    n_links_infeasible_closest : int
        Links whose pseudo-inertia is not PSD in the CAD-closest θ with P θ = β (the least
        change from CAD in :func:`parameter_scales` units).
    n_negative_joint_terms_closest : int
        Armature, viscous or Coulomb terms below zero in that θ.
    """

    feasible: bool
    status: str
    n_links_infeasible_closest: int
    n_negative_joint_terms_closest: int


def cad_closest(bm: BaseMap, beta, theta_cad, n_links: int, dof: int) -> np.ndarray:
    """The θ with base parameters β nearest CAD: θ_cad + D (P D)⁺ (β − P θ_cad)."""
    P = base_matrix(bm, theta_cad.size)
    D = parameter_scales(theta_cad, n_links, dof)
    step = np.linalg.lstsq(P * D, np.asarray(beta, float) - P @ theta_cad, rcond=None)[0]
    return theta_cad + D * step


def feasibility(bm: BaseMap, beta, theta_cad, n_links: int, dof: int) -> Feasibility:
    """The consistency of a base estimate β (an SDP feasibility problem, Clarabel).

    Parameters
    ----------
    bm : BaseMap
    beta : array (rank,)
    theta_cad : array (10 n_links + 3 dof,)
        The CAD parameters (zeros for the joint terms): the scales and the closest point start
        from them.
    n_links, dof : int

    Returns
    -------
    check : Feasibility
    """
    import cvxpy as cp

    theta_cad = np.asarray(theta_cad, dtype=float)
    beta = np.asarray(beta, dtype=float)
    P = base_matrix(bm, theta_cad.size)
    D = parameter_scales(theta_cad, n_links, dof)
    delta = cp.Variable(theta_cad.size)
    theta = theta_cad + cp.multiply(D, delta)
    row = np.maximum(np.abs(P) @ D, 1e-12)  # each base equation in its parameters' units
    cons = [cp.multiply(1 / row, P @ theta - beta) == 0, theta[10 * n_links:] >= 0]
    cons += _psd_constraints(cp, theta, n_links)
    problem = cp.Problem(cp.Minimize(0), cons)
    try:
        problem.solve(solver=_SOLVER)
        status = str(problem.status)
    except cp.error.SolverError as exc:  # a numerical failure is reported, not raised
        status = f"solver_error: {exc}"
    closest = cad_closest(bm, beta, theta_cad, n_links, dof)
    joint = closest[10 * n_links:]
    negative = int(np.sum(joint < -1e-9 * np.maximum(D[10 * n_links:], 1e-12)))
    return Feasibility(status in ("optimal", "optimal_inaccurate"), status,
                       _infeasible_links(closest, theta_cad, n_links), negative)


def _psd_constraints(cp, theta, n_links, log_det=False):
    """Every link's pseudo-inertia ⪰ 0 through a symmetric PSD variable equal to it."""
    B = _pseudo_inertia_map()
    cons, Js = [], []
    for i in range(n_links):
        J = cp.Variable((4, 4), PSD=True)
        cons.append(cp.reshape(J, (16,), order="C") == B @ theta[10 * i: 10 * i + 10])
        Js.append(J)
    return (cons, Js) if log_det else cons


class ConsistentFit(NamedTuple):
    """A physically consistent LS fit.

    Attributes
    ----------
    theta : array (10 n_links + 3 dof,)
        The standard parameters.
    beta : array (rank,)
        Their base parameters, P θ.
    status : str
    divergence : float
        Σ over links of the log-det divergence of J from the CAD J.
    """

    theta: np.ndarray
    beta: np.ndarray
    status: str
    divergence: float


def fit_consistent(Wb: np.ndarray, y: np.ndarray, bm: BaseMap, theta_cad, n_links: int,
                   dof: int, weight: float) -> ConsistentFit:
    """Least squares of y on W_b P θ over consistent θ, plus ``weight`` times a pull to CAD.

    The objective is |W_b P θ − y|² / |y|² + weight · R(θ): the data term relative to the
    torque's energy, and R the sum over links of the entropic (log-det, Bregman) divergence of
    Lee, Wensing and Park (TRO 2020), −log det J + log det J_cad + tr(J_cad⁻¹ J) − 4, plus for
    ½ Σ ((φ_k − φ_cad,k) / s_k)² over the joint terms (s_k from :func:`parameter_scales`), the
    divergence's own second-order form for them. Every link's
    J is positive definite (log det's domain) and joint terms are ≥ 0.

    Parameters
    ----------
    Wb : array (n_rows, rank)
        The base regressor (rows = samples × joints).
    y : array (n_rows,)
    bm : BaseMap
    theta_cad : array (p,)
    n_links, dof : int
    weight : float > 0

    Returns
    -------
    fit : ConsistentFit

    Raises
    ------
    ValueError
        If the solver finds no solution.
    """
    import cvxpy as cp

    theta_cad = np.asarray(theta_cad, dtype=float)
    Wb, y = np.asarray(Wb, dtype=float), np.asarray(y, dtype=float).reshape(-1)
    P = base_matrix(bm, theta_cad.size)
    D = parameter_scales(theta_cad, n_links, dof)
    # The data term through a QR of the scaled base regressor: r x r, whatever the rows.
    col = np.maximum(np.linalg.norm(Wb, axis=0), 1e-300)
    Q, R = np.linalg.qr(Wb / col)
    yy = max(float(y @ y), 1e-300)
    z = Q.T @ y
    A = (R * col) @ P * D  # d(W_b P θ)/dδ in the QR basis
    delta = cp.Variable(theta_cad.size)
    theta = theta_cad + cp.multiply(D, delta)
    data = cp.sum_squares(A @ delta - (z - (R * col) @ P @ theta_cad)) / yy
    cons, Js = _psd_constraints(cp, theta, n_links, log_det=True)
    cons.append(theta[10 * n_links:] >= 0)
    reg = 0
    for i, J in enumerate(Js):  # the divergence less its constant log det J_cad − 4
        J_cad = pseudo_inertia(theta_cad[10 * i: 10 * i + 10])
        reg = reg - cp.log_det(J) + cp.trace(np.linalg.inv(J_cad) @ J)
    # The log-det divergence is about half the squared relative change of J; the joint terms
    # get the same measure in their scales' units (their CAD value is 0).
    ridge = 0.5 * cp.sum_squares(delta[10 * n_links:])
    problem = cp.Problem(cp.Minimize(data + weight * (reg + ridge)), cons)
    try:
        problem.solve(solver=_SOLVER)
    except cp.error.SolverError as exc:  # train names it in one line, as any bad fit
        raise ValueError(f"the consistent LS fit failed in the solver ({exc})") from exc
    if problem.status not in ("optimal", "optimal_inaccurate") or delta.value is None:
        raise ValueError(f"the consistent LS fit found no solution (solver status "
                         f"{problem.status})")
    theta_hat = theta_cad + D * delta.value
    divergence = float(sum(_divergence(theta_hat[10 * i: 10 * i + 10],
                                       theta_cad[10 * i: 10 * i + 10]) for i in range(n_links)))
    return ConsistentFit(theta_hat, P @ theta_hat, str(problem.status), divergence)


def _divergence(theta10, cad10) -> float:
    """The log-det divergence of one link's J from its CAD J (inf if J is not PD)."""
    J, J_cad = pseudo_inertia(theta10), pseudo_inertia(cad10)
    sign, logdet = np.linalg.slogdet(J)
    if sign <= 0:
        return float("inf")
    return float(-logdet + np.linalg.slogdet(J_cad)[1] + np.trace(np.linalg.solve(J_cad, J))
                 - 4.0)

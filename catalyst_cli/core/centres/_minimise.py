"""Minimisers of the Stage 1 cost (Eq. 7) over the gate parameters theta.

Both work on the variable-projection cost of `_objective` (the local models always at their
closed-form least-squares optimum) and both stop when the relative improvement of e falls below
l_tol (Algorithm 1's "while Delta e > l_tol"), or after max_iter iterations.

- ``lm``: Levenberg-Marquardt with Kaufman's variable-projection Jacobian. CAD data are
  noise-free, so Eq. 7 is a (near) zero-residual least-squares problem, where Gauss-Newton steps
  converge far faster than a quasi-Newton method that sees only the gradient.
- ``lbfgs``: L-BFGS-B on the same cost with the analytic gradient.

Both keep theta feasible: means inside the box [lo, hi], and every gate's standard deviations
(eigenvalues of Sigma_k^qq) inside [std_min, std_max]; with a gate_ratio kappa also
below kappa times the distance from the gate's centre to the nearest other centre, no two
centres closer than std_min / kappa, and every mixture weight held at 1 / C.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from scipy import linalg
from scipy.optimize import minimize

from catalyst_cli.core.centres import _objective as obj

# L-BFGS: relative improvement measured over this many iterations (a quasi-Newton step can stall
# briefly and then make progress again, so one iteration is too short a window).
LBFGS_WINDOW = 10
# LM: stop after this many consecutive accepted steps that each improve e by less than l_tol, so
# that one short step taken under heavy damping does not end the search.
LM_PATIENCE = 2
# L-BFGS: weight of the squared distance to the feasible set, in units of the start's cost.
LBFGS_PENALTY = 1.0
# Relative slack of the gate-width bounds in Problem.feasible (round-off of the projection).
FEASIBLE_RTOL = 1e-9


@dataclass(frozen=True)
class Problem:
    """Data and constraints of one fit, in the internal coordinates.

    u (n, dq), V (n, m), feat = quad_features(u); lo, hi (dq,) bounds on the means or None;
    std_min, std_max bound the gate standard deviations; gate_ratio (None: off) caps those of
    gate k further at gate_ratio times its centre's distance to the nearest other centre, keeps
    the centres at least std_min / gate_ratio apart, and holds the weights at 1 / C.
    """

    u: np.ndarray
    V: np.ndarray
    C: int
    ridge: float
    feat: np.ndarray
    lo: np.ndarray | None
    hi: np.ndarray | None
    std_min: float
    std_max: float
    gate_ratio: float | None = None

    @property
    def dq(self) -> int:
        return self.u.shape[1]

    def cost(self, theta):
        return obj.reduced_cost(theta, self.u, self.V, self.C, self.ridge, self.feat)

    def system(self, theta):
        return obj.gauss_newton_system(theta, self.u, self.V, self.C, self.ridge, self.feat)

    def width_caps(self, theta):
        """The upper bound on every gate's standard deviations: std_max, or per component (C,)
        min(std_max, max(std_min, gate_ratio * nearest-centre distance)) with a gate_ratio."""
        if self.gate_ratio is None:
            return self.std_max
        mu = theta[_mean_slice(self.C, self.dq)].reshape(self.C, self.dq)
        # Nearest rather than median spacing: EM separates two clusters by the gap between
        # them, so a pair of close centres must have narrow gates even where others are sparse.
        cap = self.gate_ratio * obj.nearest_centre_distance(mu)
        return np.minimum(self.std_max, np.maximum(self.std_min, cap))

    @property
    def min_separation(self) -> float | None:
        # Without it the cap bottoms out at std_min: two centres 2 std_min apart, both gates
        # std_min wide, are one cluster to EM (seen at C = 39), however small kappa is.
        return None if self.gate_ratio is None else self.std_min / self.gate_ratio

    @property
    def equal_weights(self) -> bool:
        # EM splits data among its components by mass, so every centre it is to find needs a
        # like share of psi's q-marginal. Left free, Eq. 7 sets weights of 1e-4 beside 0.95 (narrow
        # gates with skewed weights partition as sharply); bounded within 2x of 1/C, EM still
        # lost centres at C = 39 (docs/catalyst_plus.md).
        return self.gate_ratio is not None

    def feasible(self, theta) -> bool:
        """Whether theta meets every constraint (with a gate_ratio also equal weights and the
        centres' separation); the gate widths lie in [std_min, cap] up to FEASIBLE_RTOL: a width
        that ``project`` clipped to a bound comes back from the SVD a few ulps past it, and
        L-BFGS started there would see an infinite cost and stop after 0 iterations."""
        if not self._finite(theta):
            return False
        std = 1.0 / obj.gate_precision_sv(theta, self.C, self.dq)
        cap = np.reshape(self.width_caps(theta), (-1, 1))
        if self.equal_weights and np.any(theta[:self.C] != theta[0]):
            return False
        if self.min_separation is not None and np.any(obj.nearest_centre_distance(
                theta[_mean_slice(self.C, self.dq)].reshape(self.C, self.dq))
                < self.min_separation * (1 - FEASIBLE_RTOL)):
            return False
        return bool(np.all(std >= self.std_min * (1 - FEASIBLE_RTOL))
                    and np.all(std <= cap * (1 + FEASIBLE_RTOL)))

    def _finite(self, theta) -> bool:
        # exp of the log-diagonal of P must not overflow: |log| < 300 is ~1e130 either way.
        return bool(np.all(np.isfinite(theta))
                    and np.all(np.abs(theta[self.C + self.C * self.dq:]) < 300.0))

    def project(self, theta):
        """Nearest feasible point: means clipped to the box, then gate widths clipped to the range
        (with a gate_ratio, the range that the clipped means allow, and the weights equal).

        Returns None when theta is too far out to be projected (overflowing gate widths).
        """
        if not self._finite(theta):
            return None
        theta = np.array(theta, dtype=float)
        if self.equal_weights:
            theta[:self.C] = theta[0]  # alpha_0 is the softmax gauge the minimisers hold
        if self.lo is not None:
            s = _mean_slice(self.C, self.dq)
            theta[s] = np.clip(theta[s], np.tile(self.lo, self.C), np.tile(self.hi, self.C))
        if self.min_separation is not None:
            s = _mean_slice(self.C, self.dq)
            theta[s] = obj.separate_centres(theta[s].reshape(self.C, self.dq),
                                            self.min_separation, self.lo, self.hi).ravel()
        return obj.clip_gate_widths(theta, self.C, self.dq, self.std_min, self.width_caps(theta))


def _mean_slice(C: int, dq: int) -> slice:
    return slice(C, C + C * dq)


def _free_parameters(pb: Problem, theta, grad):
    """Mask of the parameters the next step moves: all but the first logit and the means held at
    a bound by a gradient pointing outwards (projected Newton)."""
    free = np.ones(theta.size, dtype=bool)
    free[0] = False  # gauge: the softmax is unchanged by a common shift of the logits
    if pb.equal_weights:
        free[:pb.C] = False
    if pb.lo is not None:
        s = _mean_slice(pb.C, pb.dq)
        mu, g = theta[s], grad[s]
        lo_t, hi_t = np.tile(pb.lo, pb.C), np.tile(pb.hi, pb.C)
        tol = 1e-12 * (hi_t - lo_t)
        free[s] = ~(((mu <= lo_t + tol) & (g > 0)) | ((mu >= hi_t - tol) & (g < 0)))
    return free


def minimise_lm(pb: Problem, theta0, l_tol: float, max_iter: int):
    """Projected Levenberg-Marquardt (Marquardt scaling, Nielsen's damping update).

    Each trial point is projected onto the feasible set; it is accepted if it lowers the cost.
    Returns (theta, n_iter, history of accepted cost values); n_iter counts linear solves,
    accepted or rejected.
    """
    theta = pb.project(np.array(theta0, dtype=float))
    F, grad, JtJ, _ = pb.system(theta)
    history = [F]
    damping, nu, small = 1e-3, 2.0, 0
    n_iter = 0
    while n_iter < max_iter:
        n_iter += 1
        d = np.maximum(np.diag(JtJ), 1e-12 * max(np.max(np.diag(JtJ)), np.finfo(float).tiny))
        free = _free_parameters(pb, theta, grad)
        step = np.zeros_like(theta)
        try:
            with warnings.catch_warnings():
                # An ill-conditioned system only yields a poor trial step, which is rejected.
                warnings.simplefilter("ignore", linalg.LinAlgWarning)
                step[free] = -linalg.solve((JtJ + damping * np.diag(d))[np.ix_(free, free)],
                                           0.5 * grad[free], assume_a="pos", check_finite=False)
        except linalg.LinAlgError:
            damping, nu = damping * nu, 2 * nu
            continue
        # Project the trial point: a gate width on its bound would otherwise block every step
        # that the gradient points across it, however small.
        trial = pb.project(theta + step)
        step = trial - theta if trial is not None else step
        predicted = -(grad @ step + step @ JtJ @ step)  # reduction of the Gauss-Newton model
        F_new = pb.cost(trial)[0] if trial is not None else np.inf
        if predicted > 0 and F_new < F:
            rho = (F - F_new) / predicted
            # Departure: Algorithm 1 stops on Delta e <= l_tol; we take Delta e relative to e, so
            # one l_tol serves any scale of M(q) (its entries span orders of magnitude).
            small = small + 1 if F - F_new <= l_tol * F else 0
            theta = trial
            F, grad, JtJ, _ = pb.system(theta)
            history.append(F)
            damping *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
            nu = 2.0
            if small >= LM_PATIENCE:
                break
        else:
            damping, nu = damping * nu, 2 * nu
            if damping > 1e16:  # no feasible step lowers e: a (local) minimum
                break
    return theta, n_iter, history


def minimise_lbfgs(pb: Problem, theta0, l_tol: float, max_iter: int):
    """L-BFGS-B with the analytic gradient. Returns (theta, n_iter, history of cost values).

    Infeasible gate widths are scored at their projection plus a quadratic penalty on the
    distance to it, so the line search sees a continuous cost there. (An infinite cost, as
    before, stopped the search after one step whenever the start sat on a width bound, as EM's
    gates do with six dependent joints.) Only feasible points are returned.
    """
    theta0 = pb.project(np.array(theta0, dtype=float))
    f0 = pb.cost(theta0)[0]
    history = [f0]
    best = [f0, theta0]

    def fun(theta):
        inside = theta if pb.feasible(theta) else pb.project(theta.copy())
        if inside is None:
            return np.inf, np.zeros_like(theta)
        f, g, _ = pb.cost(inside)
        if f < best[0]:
            best[:] = [f, inside.copy()]
        # O(1) values, so that the line search tolerances mean something.
        gap = theta - inside
        return f / f0 + LBFGS_PENALTY * gap @ gap, g / f0 + 2 * LBFGS_PENALTY * gap

    def callback(intermediate_result):
        history.append(float(intermediate_result.fun) * f0)
        if len(history) > LBFGS_WINDOW:
            before = history[-1 - LBFGS_WINDOW]
            if before - history[-1] <= l_tol * before:
                raise StopIteration

    bounds = None
    if pb.lo is not None:
        C, dq = pb.C, pb.dq
        bounds = ([(None, None)] * C + [(pb.lo[j], pb.hi[j]) for _ in range(C) for j in range(dq)]
                  + [(None, None)] * (C * dq * (dq + 1) // 2))
    res = minimize(fun, theta0, jac=True, method="L-BFGS-B", bounds=bounds, callback=callback,
                   options={"maxiter": max_iter, "maxfun": 4 * max_iter, "ftol": 0.0,
                            "gtol": 1e-14})
    return best[1], int(res.nit), history

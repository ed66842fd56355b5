"""Precomputed Gaussian mixture regression: the fused prediction kernel behind `PPLM`.

`GMRKernel.build` turns a joint mixture over ``[x, y]`` (paper Eq. 1) into per-component constants,
once; `GMRKernel.predict` then evaluates the conditional mean (Eqs. 2-4) and, on request, the
conditional covariance for a batch of inputs without rebuilding anything.

Why not `_gaussian.log_gates` for prediction: it forms the whitened residuals of every sample
against every component, an (n, C, d) array, and reduces it; that array dominates the cost. Here the
Mahalanobis distance is expanded as a quadratic form,

    -0.5 (u - nu_k)^T Lam_k (u - nu_k) = gate_coef_k . [1, u, u_i u_j (i <= j)],

so the log gates of all components are ONE matrix product of an (n, K) feature matrix with a
(K, C) coefficient matrix, K = 1 + d + d(d+1)/2. The weighted local models sum_k h_k (A_k x + B_k)
are a second product, contracting the gates with all components' [B_k, A_k] at once, followed by a
d-term contraction with [1, x]. Rows are processed in cache-sized blocks. The shared helper is still
used for the Cholesky factors.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from catalyst_cli.core.mixture._gaussian import precision_cholesky, quadratic_gate_coefficients

# Rows per block of the batch kernel: the feature block (K x rows) stays in cache, and the
# Python overhead per block (about d + 10 numpy calls) is amortised.
_BLOCK_BUDGET = 1 << 18  # float64 entries of the feature block
_MIN_BLOCK, _MAX_BLOCK = 256, 4096
# A weight of exactly zero has log -inf; a large finite stand-in keeps inf out of the GEMM
# (a BLAS kernel may multiply padding zeros by it and produce NaN) and still gives a zero gate.
_LOG_ZERO = -1e300

_controller = None


def _blas_controller():
    """One cached threadpoolctl controller (building one costs tens of ms)."""
    global _controller
    if _controller is None:
        from threadpoolctl import ThreadpoolController

        _controller = ThreadpoolController()
    return _controller


@dataclass(frozen=True, eq=False)
class GMRKernel:
    """Per-component constants of a GMR model, in the conditioning frame u = (x - shift) * inv_scale.

    shift, inv_scale : (dx,)   affine frame; the moment-matched mean and 1/std of the x-marginal.
    gate_coef : (C, K)         log pi_k + log N(x | mu_k^x, Sigma_k^xx) as a linear function of the
                               features [1, u, u_i u_j (i <= j)] (constant -0.5 dx log 2 pi dropped;
                               it cancels in the gates). K = 1 + dx + dx (dx + 1) / 2.
    local : (dy * C, 1 + dx)   row j*C + k holds [B~_kj, A~_kj] of the local model in the u frame.
    mix : (dy * (1 + dx) + 1, C)  `local` regrouped: row j*(1+dx)+i holds [B~, A~]_{kji} over k;
                               the last row is ones (it sums the gates in the same product).
    A, B : (C, dy, dx), (C, dy)  local linear models of Eq. 4 in physical units.
    cond_cov : (C, dy, dy)     Sigma_k^yy - A_k Sigma_k^xy, covariance of y given x in component k.
    """

    shift: np.ndarray
    inv_scale: np.ndarray
    gate_coef: np.ndarray
    local: np.ndarray
    mix: np.ndarray
    A: np.ndarray
    B: np.ndarray
    cond_cov: np.ndarray
    iu: np.ndarray
    ju: np.ndarray
    block: int

    @property
    def n_inputs(self) -> int:
        return self.shift.shape[0]

    @property
    def n_outputs(self) -> int:
        return self.B.shape[1]

    @property
    def n_components(self) -> int:
        return self.B.shape[0]

    @classmethod
    def build(cls, weights, means, covariances, n_inputs: int) -> GMRKernel:
        """Precompute A_k, B_k (Eq. 4), the gate coefficients (Eq. 3) and conditional covariances.

        weights (C,), means (C, D), covariances (C, D, D) over [x, y] with x the first n_inputs
        columns. Assumes validated arrays with positive definite input blocks.
        """
        w = np.asarray(weights, dtype=float)
        mu = np.asarray(means, dtype=float)
        cov = np.asarray(covariances, dtype=float)
        dx = int(n_inputs)
        C, D = mu.shape
        dy = D - dx
        mx, my = mu[:, :dx], mu[:, dx:]
        Sxx, Syx, Syy = cov[:, :dx, :dx], cov[:, dx:, :dx], cov[:, dx:, dx:]

        # The quadratic-form expansion subtracts terms of size |u|^2 |Lam|; evaluating it in
        # the frame centred and scaled by the mixture's own x-marginal keeps those terms small,
        # so the cancellation costs few digits. The frame depends only on the parameters, so a
        # saved and reloaded model predicts bit for bit the same.
        shift = w @ mx
        var = w @ (np.diagonal(Sxx, axis1=1, axis2=2) + (mx - shift) ** 2)
        scale = np.sqrt(var)
        scale[~(scale > 0)] = 1.0
        inv_scale = 1.0 / scale

        Sxx_u = Sxx * inv_scale[None, :, None] * inv_scale[None, None, :]
        Syx_u = Syx * inv_scale[None, None, :]
        nu = (mx - shift) * inv_scale  # component means in the u frame, (C, dx)
        prec_chol = precision_cholesky(Sxx_u)  # Lam_k = P_k P_k^T
        Lam = prec_chol @ prec_chol.transpose(0, 2, 1)
        Lam = 0.5 * (Lam + Lam.transpose(0, 2, 1))
        half_logdet = np.log(np.diagonal(prec_chol, axis1=1, axis2=2)).sum(axis=1)

        A_u = Syx_u @ Lam  # (C, dy, dx): Sigma^yx (Sigma^xx)^-1 in the u frame
        B_u = my - np.einsum("kjd,kd->kj", A_u, nu)  # y~_k = A_u u + B_u
        A = A_u * inv_scale[None, None, :]
        B = B_u - A @ shift

        iu, ju = np.triu_indices(dx)
        log_w = np.full(C, _LOG_ZERO)
        np.log(w, out=log_w, where=w > 0)
        gate_coef = quadratic_gate_coefficients(log_w, Lam, nu, half_logdet)
        K = gate_coef.shape[1]

        local = np.empty((dy, C, 1 + dx))
        local[:, :, 0] = B_u.T
        local[:, :, 1:] = A_u.transpose(1, 0, 2)

        mix = np.ones((dy * (1 + dx) + 1, C))
        mix[:-1] = local.transpose(0, 2, 1).reshape(dy * (1 + dx), C)

        cond_cov = Syy - A_u @ Syx_u.transpose(0, 2, 1)
        cond_cov = 0.5 * (cond_cov + cond_cov.transpose(0, 2, 1))

        block = int(np.clip(_BLOCK_BUDGET // K, _MIN_BLOCK, _MAX_BLOCK))
        return cls(
            shift=shift, inv_scale=inv_scale, gate_coef=np.ascontiguousarray(gate_coef),
            local=np.ascontiguousarray(local.reshape(dy * C, 1 + dx)), mix=mix, A=A, B=B,
            cond_cov=cond_cov,
            iu=iu, ju=ju, block=block,
        )

    # ------------------------------------------------------------------ batch
    def predict(self, X: np.ndarray, return_cov: bool = False, return_gates: bool = False):
        """Conditional mean of y given each row of X (Eqs. 2-4).

        X : (n, dx) finite float64 (not checked here). Returns mean (n, dy), then cov (n, dy, dy)
        if return_cov (law of total covariance over the components), then gates (n, C) if
        return_gates.
        """
        n = X.shape[0]
        if n > self.block:
            # The products here are small (K x block); BLAS threads only add hand-off cost, so
            # they are held at one, as scikit-learn's KMeans does for its small products.
            with _blas_controller().limit(limits=1, user_api="blas"):
                return self._predict_blocks(X, return_cov, return_gates)
        return self._predict_blocks(X, return_cov, return_gates)

    def _predict_blocks(self, X, return_cov, return_gates):
        n, dx = X.shape
        C, dy, K = self.n_components, self.n_outputs, self.gate_coef.shape[1]
        mean = np.empty((n, dy))
        cov = np.empty((n, dy, dy)) if return_cov else None
        gates = np.empty((n, C)) if return_gates else None
        rows = min(self.block, max(n, 1))
        buf = np.empty((K, rows))
        shift, inv_scale = self.shift[:, None], self.inv_scale[:, None]
        for a in range(0, n, rows):
            b = min(n, a + rows)
            feat = buf[:, : b - a]
            feat[0] = 1.0
            u = feat[1 : 1 + dx]
            np.subtract(X[a:b].T, shift, out=u)
            u *= inv_scale
            o = 1 + dx
            for i in range(dx):  # features u_i u_j, j >= i, row by row (contiguous writes)
                np.multiply(u[i:], u[i], out=feat[o : o + dx - i])
                o += dx - i
            g = self.gate_coef @ feat  # (C, m): log pi_k N_k(x) up to a shared constant
            g -= g.max(axis=0)  # log-sum-exp shift: the largest term becomes exp(0) = 1
            np.exp(g, out=g)
            if not (return_cov or return_gates):
                # sum_k g_k (A~_k u + B~_k) = sum_i feat_i (sum_k g_k [B~_k, A~_k]_i): contract
                # over the components first (one GEMM, whose last row is sum_k g_k), then over
                # [1, u]; this never forms the (dy, C, m) array of local predictions.
                r = self.mix @ g
                lin = r[:-1].reshape(dy, 1 + dx, b - a)
                lin *= feat[: 1 + dx]
                m = lin.sum(axis=1)
                m /= r[-1]
                mean[a:b] = m.T
                continue
            g /= g.sum(axis=0)
            if return_gates:
                gates[a:b] = g.T
            y_k = (self.local @ feat[: 1 + dx]).reshape(dy, C, b - a)  # A_k x + B_k
            m = np.einsum("jkm,km->jm", y_k, g)
            mean[a:b] = m.T
            if return_cov:
                resid = y_k - m[:, None, :]
                spread = np.einsum("ikm,jkm->mij", resid * g, resid)
                spread += (g.T @ self.cond_cov.reshape(C, dy * dy)).reshape(-1, dy, dy)
                cov[a:b] = spread
        out = [mean]
        if return_cov:
            out.append(cov)
        if return_gates:
            out.append(gates)
        return out[0] if len(out) == 1 else tuple(out)

    # ----------------------------------------------------------------- single
    def predict_one(self, x: np.ndarray) -> np.ndarray:
        """Conditional mean for one input x, shape (dx,) finite float64 -> (dy,). Same maths as
        `predict` with the fewest numpy calls (the control-loop path)."""
        dx = self.shift.shape[0]
        feat = np.empty(self.gate_coef.shape[1])
        feat[0] = 1.0
        u = feat[1 : 1 + dx]
        np.subtract(x, self.shift, out=u)
        u *= self.inv_scale
        np.multiply(u[self.iu], u[self.ju], out=feat[1 + dx :])
        g = self.gate_coef @ feat
        g -= g.max()
        np.exp(g, out=g)
        y = self.local @ feat[: 1 + dx]
        y = y.reshape(self.B.shape[1], -1) @ g
        y /= g.sum()
        return y

"""PPLM: the paper's probabilistic local model, a GMM over [x, y] read out by GMR (Sec. II-B).

Fit (Eq. 1): EM on the joint samples ``[x, y]``. Predict (Eqs. 2-4): the conditional mean

    y^(x) = sum_k h_k(x) (A_k x + B_k),   A_k = S_k^yx (S_k^xx)^-1,   B_k = mu_k^y - A_k mu_k^x,
    h_k(x) = pi_k N(x | mu_k^x, S_k^xx) / sum_i pi_i N(x | mu_i^x, S_i^xx),

with the gates computed in log space (log-sum-exp). For the controller::

    model = PPLM.load("model.npz")
    tau = model.predict(X)          # X (n, dx) -> (n, dy)
    tau = model.predict_one(x)      # x (dx,)   -> (dy,), the low-latency path
"""

from __future__ import annotations

import numbers

import numpy as np
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.utils.validation import check_consistent_length, check_is_fitted, validate_data

from catalyst_cli.core.mixture.em import fit_gaussian_mixture
from catalyst_cli.core.mixture._gaussian import log_gates, precision_cholesky
from catalyst_cli.core.mixture._gmr_io import (
    FlooredCovarianceWarning,
    check_finite,
    floor_input_blocks,
    model_arrays,
    read_model,
    validate_arrays,
    write_model,
)
from catalyst_cli.core.mixture._gmr_kernel import GMRKernel

__all__ = ["PPLM", "FlooredCovarianceWarning"]

_LOGLIK_BLOCK = 8192  # rows per block when scoring the training data (bounds an (n, C, D) temp)


class PPLM(RegressorMixin, BaseEstimator):
    """Gaussian mixture regression of y on x (paper Sec. II-B, Eqs. 1-4), scikit-learn style.

    The defaults are scikit-learn's ``GaussianMixture`` defaults (n_init=1, max_iter=100,
    tol=1e-3, reg_covar=1e-6, its EM engine), so that the estimator alone behaves like
    scikit-learn's. The pipeline's values live in one place, conf/train/default.yaml, and the train
    stage passes every one of them explicitly (``models.pplm.pplm_from_config``).

    Parameters
    ----------
    n_components : int, the number of components C (the paper's C* = 27 for the 3-DoF arm).
    reg_covar : float >= 0, added to the diagonal of every covariance in EM. With
        ``standardize=True`` it is added in the z-scored space, i.e. ``reg_covar * std_i**2`` in the
        physical units of column i of [x, y].
    n_init : int >= 1, EM restarts; the one with the best log-likelihood wins.
    max_iter, tol : EM iteration cap and convergence tolerance (on the mean log-likelihood).
    random_state : int, numpy Generator or None; seeds the k-means initialisation.
    em : str, EM engine passed to `fit_gaussian_mixture` (``"sklearn"``, or a faster engine with
        the same iterates).
    standardize : bool, z-score [x, y] for EM; the fitted parameters are mapped back exactly.
    coarse_stride : int >= 1, `fit_gaussian_mixture`'s: s > 1 starts EM on every row from a fit on
        every s-th row (1, the default: the k-means start).
    eig_floor : float in [0, 0.5), floor on the eigenvalues of each component's input-block
        correlation matrix (0 disables); see `floored_components_`.

    Attributes
    ----------
    In physical units, over [x, y]: weights_ (C,), means_ (C, D), covariances_ (C, D, D); n_inputs_ = dx, n_outputs_ = dy;
    A_ (C, dy, dx), B_ (C, dy): the local linear models of Eq. 4; loglik_: mean log-likelihood
    per training sample of the fitted mixture (physical units); n_iter_, converged_: of the EM
    run that won (n_iter_start_: of the coarse fit its start came from, 0 without one);
    floored_components_: components whose input block was floored.
    ``loglik_``, ``n_iter_`` and ``converged_`` exist only after `fit`, not after `load`;
    ``metadata_`` (robot, joint_names, units, output: whatever the file carries, {} for older
    files) only after `load` and `from_arrays`.
    """

    # Choice: n_init=1 is the default of both scikit-learn's GaussianMixture and MATLAB's
    # fitgmdist (the paper's toolchain; it names no restarts), and one scikit-learn EM run of
    # C=27 on the paper's 180,001 x 12 data takes minutes. Raise it for robustness to bad starts.
    def __init__(self, n_components=27, *, reg_covar=1e-6, n_init=1, max_iter=100, tol=1e-3,
                 random_state=None, em="sklearn", standardize=True, eig_floor=1e-10,
                 coarse_stride=1):
        self.n_components = n_components
        self.reg_covar = reg_covar
        self.n_init = n_init
        self.max_iter = max_iter
        self.tol = tol
        self.random_state = random_state
        self.em = em
        self.standardize = standardize
        self.eig_floor = eig_floor
        self.coarse_stride = coarse_stride

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.target_tags.multi_output = True
        tags.target_tags.single_output = True
        return tags

    def __sklearn_is_fitted__(self):
        return "_kernel" in self.__dict__

    # ----------------------------------------------------------------- fit
    def fit(self, X, y, *, labels_init=None, means_init=None):
        """Fit the joint mixture by EM on Z = [X, y] (Eq. 1).

        Parameters
        ----------
        X : array, shape (n_samples, dx)
            Inputs (for the PPLM: q, qd, qdd).
        y : array, shape (n_samples, dy) or (n_samples,)
            Outputs (the Eq. 6 torque).
        labels_init : array of int, shape (n_samples,), or None
            Replaces the k-means labels of the start (`fit_gaussian_mixture`; `stage1_start`
            makes them from Stage 1); there is then one start, so n_init must be 1.
        means_init : array, shape (n_components, dx + dy), or None
            The start's means, in physical units.

        Returns
        -------
        self : PPLM
            Fitted; see the class's attributes.

        Raises
        ------
        ValueError
            On a parameter out of range, non-finite values (naming the column), inconsistent
            lengths, or fewer samples than max(2, n_components).
        TypeError
            If ``standardize`` is not a bool.
        """
        self._check_params()
        # Validated separately so that non-finite values in y also get the message naming the
        # column (check_finite) instead of scikit-learn's generic one.
        X, y = validate_data(self, X, y, validate_separately=(
            {"dtype": np.float64, "ensure_all_finite": False},
            {"dtype": np.float64, "ensure_all_finite": False, "ensure_2d": False}))
        check_consistent_length(X, y)
        if y.ndim not in (1, 2):
            raise ValueError(f"y must have shape (n,) or (n, dy), got {y.shape}")
        check_finite(X, "X", getattr(self, "feature_names_in_", None))
        Y = y.reshape(-1, 1) if y.ndim == 1 else y
        check_finite(Y, "y")
        n, dx = X.shape
        if n < max(2, self.n_components):
            raise ValueError(f"Expected n_samples >= max(2, n_components) but got "
                           f"n_components = {self.n_components}, n_samples = {n}")
        Z = np.hstack([X, Y])
        if self.standardize:
            # Choice (the paper does not say whether it scaled): EM is affine-equivariant except
            # for its k-means initialisation and reg_covar, so z-scoring makes both independent
            # of the units (rad next to rad/s^2 and N m). Undone exactly below.
            shift, scale = Z.mean(axis=0), Z.std(axis=0)
            # A column constant up to rounding is left unscaled, as StandardScaler does.
            scale[scale < 10 * np.finfo(float).eps * np.maximum(np.abs(shift), 1.0)] = 1.0
        else:
            shift, scale = np.zeros(Z.shape[1]), np.ones(Z.shape[1])
        mix = fit_gaussian_mixture(
            (Z - shift) / scale, self.n_components, reg_covar=self.reg_covar,
            max_iter=self.max_iter, tol=self.tol, n_init=self.n_init,
            random_state=self.random_state, engine=self.em, labels_init=labels_init,
            coarse_stride=self.coarse_stride,
            means_init=None if means_init is None else (np.asarray(means_init, dtype=float)
                                                        - shift) / scale)
        means = mix.means * scale + shift
        cov = mix.covariances * scale[None, :, None] * scale[None, None, :]
        cov = 0.5 * (cov + cov.transpose(0, 2, 1))
        self._install(np.asarray(mix.weights, dtype=float), means, cov, dx, "PPLM.fit")
        self._y_1d = y.ndim == 1
        self.loglik_ = self._mean_loglik(Z)
        self.n_iter_ = int(mix.n_iter)
        self.n_iter_start_ = int(mix.n_iter_start)
        self.converged_ = bool(mix.converged)
        return self

    def _check_params(self):
        for name, low in (("n_components", 1), ("n_init", 1), ("max_iter", 1),
                          ("coarse_stride", 1)):
            v = getattr(self, name)
            if not isinstance(v, numbers.Integral) or isinstance(v, bool) or v < low:
                raise ValueError(f"{name} ({v!r}) must be an integer >= {low}")
        for name in ("reg_covar", "tol"):
            v = getattr(self, name)
            if not isinstance(v, numbers.Real) or not v >= 0:
                raise ValueError(f"{name} ({v!r}) must be a real number >= 0")
        if not isinstance(self.standardize, (bool, np.bool_)):
            raise TypeError(f"standardize ({self.standardize!r}) must be True or False")
        if not isinstance(self.eig_floor, numbers.Real) or not 0 <= self.eig_floor < 0.5:
            raise ValueError(f"eig_floor ({self.eig_floor!r}) must be a real number in [0, 0.5)")

    def _install(self, weights, means, cov, n_inputs, source):
        """Floor, set the fitted attributes and precompute the kernel (once per fit or load)."""
        cov, floored = floor_input_blocks(cov, n_inputs, self.eig_floor, source)
        kernel = GMRKernel.build(weights, means, cov, n_inputs)
        self.weights_, self.means_, self.covariances_ = weights, means, cov
        self.n_inputs_ = int(n_inputs)
        self.n_outputs_ = means.shape[1] - self.n_inputs_
        self.A_, self.B_ = kernel.A, kernel.B
        self.floored_components_ = floored
        self._kernel = kernel

    def _mean_loglik(self, Z):
        prec_chol = precision_cholesky(self.covariances_)
        total = 0.0
        for a in range(0, Z.shape[0], _LOGLIK_BLOCK):
            _, log_p = log_gates(Z[a : a + _LOGLIK_BLOCK], self.weights_, self.means_, prec_chol)
            total += log_p.sum()
        return float(total / Z.shape[0])

    # ------------------------------------------------------------- predict
    def _checked(self, X):
        """The fitted kernel and X as a finite float64 (n, dx) array; cheap for plain ndarrays."""
        kernel = self.__dict__.get("_kernel")
        if kernel is None:
            check_is_fitted(self)  # raises NotFittedError
        if not (type(X) is np.ndarray and X.dtype == np.float64 and X.ndim == 2
                and X.shape[0] > 0 and X.shape[1] == kernel.n_inputs
                and "feature_names_in_" not in self.__dict__):
            X = validate_data(self, X, reset=False, dtype=np.float64, ensure_all_finite=False)
        check_finite(X, "X", getattr(self, "feature_names_in_", None))
        return kernel, X

    def predict(self, X, return_cov=False, return_std=False):
        """Conditional mean E[y | x] (Eqs. 2-4), and with return_cov its covariance.

        Parameters
        ----------
        X : array, shape (n, dx)
        return_cov : bool
            Also return cov (n, dy, dy) = sum_k h_k (S_k^{y|x} + (y~_k - y_hat)(y~_k - y_hat)^T)
            (law of total covariance; S_k^{y|x} = S_k^yy - A_k S_k^xy).
        return_std : bool
            Also return the predictive standard deviation (n, dy), see `predict_std`.

        Returns
        -------
        y_hat : array, shape (n, dy), or (n,) if fitted on a 1-D y
        cov or std : array
            Only with return_cov or return_std.

        Raises
        ------
        NotFittedError
            Before `fit`, `load` or `from_arrays`.
        ValueError
            If both return_cov and return_std are asked, or X has the wrong width or non-finite
            values.
        """
        if return_std:  # as scikit-learn's GaussianProcessRegressor: one of the two at most
            if return_cov:
                raise ValueError("at most one of return_std and return_cov can be requested")
            return self.predict_std(X)
        kernel, X = self._checked(X)
        if return_cov:
            mean, cov = kernel.predict(X, return_cov=True)
            return (mean[:, 0] if self.__dict__.get("_y_1d") else mean), cov
        mean = kernel.predict_one(X[0])[None, :] if X.shape[0] == 1 else kernel.predict(X)
        return mean[:, 0] if self.__dict__.get("_y_1d") else mean

    def predict_std(self, X):
        """Conditional mean and predictive standard deviation of each output.

        std_j(x) = sqrt(sum_k h_k(x) (S_k^{y|x}_jj + (y~_kj(x) - y_hat_j(x))^2)), the law of total
        variance over the components: within-component variance plus the spread of the local
        models' predictions between components.

        Parameters
        ----------
        X : array, shape (n, dx)

        Returns
        -------
        y_hat, std : arrays, shape (n, dy) each, or (n,) if fitted on a 1-D y

        Raises
        ------
        NotFittedError, ValueError
            As `predict`.
        """
        # The paper gives no formula for GMR's predictive uncertainty; this is the conditional
        # mixture's exact variance (the diagonal of the return_cov covariance).
        mean, cov = self.predict(X, return_cov=True)
        std = np.sqrt(np.clip(np.diagonal(cov, axis1=-2, axis2=-1), 0.0, None))
        return mean, (std[:, 0] if self.__dict__.get("_y_1d") else std)

    def predict_one(self, x):
        """Conditional mean for one input: the control-loop path.

        Skips scikit-learn's input validation; checks only shape and finiteness.

        Parameters
        ----------
        x : array, shape (dx,)

        Returns
        -------
        y_hat : array, shape (dy,)

        Raises
        ------
        NotFittedError
            Before `fit`, `load` or `from_arrays`.
        ValueError
            If x has the wrong shape or non-finite values.
        """
        kernel = self.__dict__.get("_kernel")
        if kernel is None:
            check_is_fitted(self)
        x = np.asarray(x, dtype=np.float64)
        if x.shape != (kernel.n_inputs,):
            raise ValueError(f"x must have shape ({kernel.n_inputs},), got {x.shape}")
        if not np.isfinite(x.sum()):
            check_finite(x[None, :], "x")
        return kernel.predict_one(x)

    def gates(self, X):
        """Gating weights h_k(x) of Eq. 3.

        Parameters
        ----------
        X : array, shape (n, dx)

        Returns
        -------
        h : array, shape (n, C)
            Rows sum to 1.
        """
        kernel, X = self._checked(X)
        return kernel.predict(X, return_gates=True)[1]

    # ------------------------------------------------------------------ io
    def to_arrays(self, metadata=None) -> dict:
        """The arrays of model.npz.

        Parameters
        ----------
        metadata : mapping or None
            robot, joint_names, units, output (see `_gmr_io`), stored beside the arrays.

        Returns
        -------
        arrays : dict
            weights (C,), means (C, D), covariances (C, D, D), n_inputs (physical units) and the
            metadata given.
        """
        check_is_fitted(self)
        return model_arrays(self.weights_, self.means_, self.covariances_, self.n_inputs_,
                            metadata)

    def save(self, path, metadata=None):
        """Write model.npz at `path` (a plain write; the artifact store writes `to_arrays`).

        Parameters
        ----------
        path : str or path-like
        metadata : mapping or None
            As `to_arrays`.

        Returns
        -------
        None
        """
        write_model(path, self.to_arrays(metadata))

    @classmethod
    def load(cls, path, **params):
        """A fitted PPLM from a model.npz.

        Parameters
        ----------
        path : str or path-like
        **params
            Constructor parameters other than n_components (e.g. eig_floor).

        Returns
        -------
        model : PPLM
            With ``metadata_`` from the file.

        Raises
        ------
        ValueError
            Naming the file, if it is unreadable or its arrays are invalid.
        """
        arrays, metadata, source = read_model(path)
        model = cls._from_checked(arrays, source, params)
        model.metadata_ = metadata
        return model

    @classmethod
    def from_arrays(cls, weights, means, covariances, n_inputs, **params):
        """A fitted PPLM from mixture arrays over [x, y] (physical units).

        Parameters
        ----------
        weights : array, shape (C,)
        means : array, shape (C, D)
        covariances : array, shape (C, D, D)
        n_inputs : int
            dx; the outputs are the other D - dx columns.
        **params
            Constructor parameters other than n_components.

        Returns
        -------
        model : PPLM

        Raises
        ------
        ValueError
            If the arrays are invalid (as `load`).
        """
        arrays = {"weights": weights, "means": means, "covariances": covariances,
                  "n_inputs": n_inputs}
        return cls._from_checked(arrays, "PPLM.from_arrays", params)

    @classmethod
    def _from_checked(cls, arrays, source, params):
        w, mu, cov, dx = validate_arrays(arrays["weights"], arrays["means"],
                                         arrays["covariances"], arrays["n_inputs"], source)
        model = cls(n_components=w.size, **params)
        model._check_params()
        model._install(w, mu, cov, dx, source)
        model.n_features_in_ = dx
        model.metadata_ = {}
        return model

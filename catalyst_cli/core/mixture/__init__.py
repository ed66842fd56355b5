"""Gaussian mixtures: densities, the EM engines and Gaussian mixture regression (the PPLM).

The PPLM of Sec. II-B (Eqs. 1-4) is `PPLM`; `fit_gaussian_mixture` runs EM with either engine
(scikit-learn's, or the blocked float64 engine with the same iterates).
"""

from catalyst_cli.core.mixture._condition import conditional_mean
from catalyst_cli.core.mixture._gaussian import log_gates, log_gaussian, precision_cholesky
from catalyst_cli.core.mixture._gmr_io import FlooredCovarianceWarning
from catalyst_cli.core.mixture._physics_start import stage1_start
from catalyst_cli.core.mixture.em import ENGINES, MixtureFit, fit_gaussian_mixture
from catalyst_cli.core.mixture.gmr import PPLM

__all__ = ["ENGINES", "FlooredCovarianceWarning", "MixtureFit", "PPLM", "conditional_mean",
           "fit_gaussian_mixture", "log_gates", "log_gaussian", "precision_cholesky",
           "stage1_start"]

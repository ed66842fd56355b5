"""Gaussian mixtures: densities, the EM engines and Gaussian mixture regression (the PPLM).

The PPLM of Sec. II-B (Eqs. 1-4) is `PPLM`; `fit_gaussian_mixture` runs EM with either engine
(scikit-learn's, or the blocked float64 engines with the same iterates).

The names load lazily: importing ``core.mixture.em`` alone (Stage 2's alignment check) then
does not load the regression modules, and their edits do not enter Stage 2's key.
"""

__all__ = ["ENGINES", "FlooredCovarianceWarning", "MixtureFit", "PPLM", "conditional_mean",
           "fit_gaussian_mixture", "log_gates", "log_gaussian", "precision_cholesky",
           "stage1_start"]


def __getattr__(name):
    if name == "conditional_mean":
        from catalyst_cli.core.mixture._condition import conditional_mean

        return conditional_mean
    if name in ("log_gates", "log_gaussian", "precision_cholesky"):
        from catalyst_cli.core.mixture import _gaussian

        return getattr(_gaussian, name)
    if name == "FlooredCovarianceWarning":
        from catalyst_cli.core.mixture._gmr_io import FlooredCovarianceWarning

        return FlooredCovarianceWarning
    if name == "stage1_start":
        from catalyst_cli.core.mixture._physics_start import stage1_start

        return stage1_start
    if name in ("ENGINES", "MixtureFit", "fit_gaussian_mixture"):
        from catalyst_cli.core.mixture import em

        return getattr(em, name)
    if name == "PPLM":
        from catalyst_cli.core.mixture.gmr import PPLM

        return PPLM
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))

"""Paired comparisons over seeds: Student t intervals, a bootstrap check, verdicts, variance
components.

Pure numerics (numpy, scipy). A paired difference is formed per seed on the same seed's
references (baseline minus dataset), so the seed-to-seed variation that both rows share cancels.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy import stats as _st


__all__ = [
    "LOWER",
    "HIGHER",
    "NOT_SEPARATED",
    "VERDICTS",
    "bootstrap_paired",
    "t_interval",
    "variance_components",
    "rank_verdict",
    "verdict",
]

LOWER = "CATALYST lower"
HIGHER = "CATALYST higher"
NOT_SEPARATED = "not separated at 95%"
VERDICTS = (LOWER, HIGHER, NOT_SEPARATED)
"""The verdict of a paired interval of (baseline - dataset), the baseline being CATALYST."""


def _finite_1d(values, name: str) -> np.ndarray:
    v = np.asarray(values, dtype=float)
    if v.ndim != 1:
        raise ValueError(f"{name} must be one-dimensional, got shape {v.shape}")
    return v


def t_interval(values: Sequence[float], level: float = 0.95) -> tuple[float, float, float]:
    """Mean of ``values`` and its two-sided Student t interval (n - 1 degrees of freedom).

    For a paired comparison, pass the per-seed differences (baseline minus dataset).

    Parameters
    ----------
    values : (n,) one value per seed.
    level : coverage of the interval, in (0, 1).

    Returns
    -------
    (mean, low, high). With one difference there is no spread to estimate: the interval is
    (nan, nan). A NaN difference (a failed run) makes every value NaN.

    Raises
    ------
    ValueError
        If values is empty or not 1-D, or level is outside (0, 1).
    """
    d = _finite_1d(values, "values")
    if not 0 < level < 1:
        raise ValueError(f"level ({level}) must be in (0, 1)")
    if d.size == 0:
        raise ValueError("values is empty")
    mean = float(np.mean(d))
    if d.size < 2 or not np.isfinite(d).all():
        return mean, float("nan"), float("nan")
    half = float(_st.t.ppf(0.5 + level / 2, d.size - 1) * np.std(d, ddof=1) / np.sqrt(d.size))
    return mean, mean - half, mean + half


def bootstrap_paired(differences: np.ndarray, rng: np.random.Generator, *, n_boot: int = 2000,
                     level: float = 0.95) -> tuple[float, float]:
    """Percentile bootstrap interval of the mean difference, resampling seeds x references.

    Parameters
    ----------
    differences : (n_seeds, n_references) baseline minus dataset per seed and reference.
    rng : the Generator every draw comes from (seeded by the caller).
    n_boot : bootstrap replicates.
    level : coverage, in (0, 1).

    Each replicate draws n_seeds seeds with replacement, then, within each drawn seed,
    n_references references with replacement (a two-stage cluster bootstrap), and takes the mean.

    Returns
    -------
    (low, high); (nan, nan) with one seed or a NaN difference.

    Raises
    ------
    ValueError
        If differences is not a non-empty 2-D array, rng is not a Generator, n_boot < 1, or
        level is outside (0, 1).
    """
    d = np.asarray(differences, dtype=float)
    if d.ndim != 2 or d.size == 0:
        raise ValueError(f"differences must be (n_seeds, n_references), got shape {d.shape}")
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng must be a numpy Generator, got {type(rng).__name__}")
    if n_boot < 1 or not 0 < level < 1:
        raise ValueError(f"n_boot ({n_boot}) must be >= 1 and level ({level}) in (0, 1)")
    n_s, n_r = d.shape
    if n_s < 2 or not np.isfinite(d).all():
        return float("nan"), float("nan")
    seeds = rng.integers(0, n_s, size=(n_boot, n_s))
    refs = rng.integers(0, n_r, size=(n_boot, n_s, n_r))
    means = d[seeds[:, :, None], refs].mean(axis=(1, 2))
    a = (1 - level) / 2
    low, high = np.quantile(means, [a, 1 - a])
    return float(low), float(high)


def verdict(low: float, high: float, baseline: str = "CATALYST") -> str:
    """The verdict on an interval of (baseline - dataset).

    Parameters
    ----------
    low, high : float
        The interval.
    baseline : str
        The name the verdict starts with.

    Returns
    -------
    verdict : str
        "<baseline> lower" when the interval lies below 0, "<baseline> higher" above 0, else
        "not separated at 95%" (also for a NaN interval).
    """
    if np.isfinite(high) and high < 0:
        return f"{baseline} lower"
    if np.isfinite(low) and low > 0:
        return f"{baseline} higher"
    return NOT_SEPARATED


def rank_verdict(differences: Sequence[float], baseline: str = "CATALYST",
                 level: float = 0.95) -> tuple[float, str]:
    """A paired rank test over every seed, where a seed may be worst by failure.

    The Wilcoxon signed-rank test of the per-seed differences (baseline - dataset; lower is
    better). +inf marks a seed where only the baseline failed (diverged or was never trained):
    it ranks as the largest difference against the baseline; -inf one where only the dataset
    failed; NaN (both failed) is a tie and is dropped with the zero differences. Exact p-values
    (SciPy) where there are no ties.

    Parameters
    ----------
    differences : sequence of float
        One per seed: baseline minus dataset, ±inf for a one-sided failure, NaN for both.
    baseline : str
        The name the verdict gives the baseline.
    level : float
        Confidence level: the verdict separates when p < 1 - level.

    Returns
    -------
    (p, verdict) : the two-sided p-value (NaN with no non-zero difference) and "<baseline>
    lower" / "<baseline> higher" when p < 1 - level (by the sign of the signed-rank sum), else
    "not separated at 95%".

    Raises
    ------
    ValueError
        If differences is not 1-D.
    """
    d = np.asarray(differences, dtype=float)
    if d.ndim != 1:
        raise ValueError(f"differences must be 1-D, got shape {d.shape}")
    d = d[~np.isnan(d) & (d != 0)]
    if d.size == 0:
        return float("nan"), NOT_SEPARATED
    finite = np.abs(d[np.isfinite(d)])
    worst = 2.0 * (finite.max() if finite.size else 1.0) + 1.0
    d = np.where(np.isinf(d), np.sign(d) * worst, d)
    p = float(_st.wilcoxon(d, zero_method="wilcox").pvalue)
    ranks = _st.rankdata(np.abs(d))
    signed = float(np.sum(np.sign(d) * ranks))
    if p < 1 - level and signed < 0:
        return p, f"{baseline} lower"
    if p < 1 - level and signed > 0:
        return p, f"{baseline} higher"
    return p, NOT_SEPARATED


def variance_components(values: np.ndarray) -> dict[str, float]:
    """One-way random-effects variance components of a (n_seeds, n_fits) array.

    Rows are seeds, columns independent EM fits of the same seed's data. ANOVA (method of
    moments) estimates: ``within`` = the mean within-seed sample variance (between EM fits),
    ``between`` = max(0, var(seed means) - within / n_fits) (between seeds, beyond what the fit
    noise explains). With one fit per seed ``within`` is NaN and ``between`` the variance of the
    seed values (it then also holds the fit noise).

    Parameters
    ----------
    values : array, shape (n_seeds, n_fits)

    Returns
    -------
    components : dict
        between_seeds, within_seed (variances in squared units of ``values``), n_seeds, n_fits.

    Raises
    ------
    ValueError
        If values is not a non-empty 2-D array.
    """
    v = np.asarray(values, dtype=float)
    if v.ndim != 2 or v.shape[0] < 1 or v.shape[1] < 1:
        raise ValueError(f"values must be (n_seeds, n_fits), got shape {v.shape}")
    n_s, k = v.shape
    within = float(np.mean(np.var(v, axis=1, ddof=1))) if k > 1 else float("nan")
    seed_var = float(np.var(v.mean(axis=1), ddof=1)) if n_s > 1 else float("nan")
    if k > 1 and np.isfinite(seed_var):
        between = max(0.0, seed_var - within / k)
    else:
        between = seed_var
    return {"between_seeds": between, "within_seed": within, "n_seeds": n_s, "n_fits": k}


def paired_t(differences: Sequence[float]) -> tuple[float, float, float, float]:
    """The paired t summary of per-seed differences.

    Parameters
    ----------
    differences : sequence of float

    Returns
    -------
    mean, low, high, p : float
        The mean, its 95 % t interval and the two-sided t test's p against 0; all NaN for
        fewer than two differences, p NaN where they do not vary (no test).
    """
    d = np.asarray(differences, dtype=float)
    if len(d) < 2:
        return (np.nan,) * 4
    mean, lo, hi = t_interval(d)
    p = float(_st.ttest_1samp(d, 0.0).pvalue) if np.ptp(d) > 0 else np.nan
    return mean, lo, hi, p


def holm(p_values) -> np.ndarray:
    """Holm's step-down adjusted p-values (Holm 1979).

    Parameters
    ----------
    p_values : sequence of float

    Returns
    -------
    adjusted : ndarray
        In the input's order: sorted ascending, p_(i) (m - i + 1), made monotone, capped at 1.
    """
    p = np.asarray(p_values, dtype=float)
    order = np.argsort(p)
    m = len(p)
    adjusted = np.maximum.accumulate(p[order] * (m - np.arange(m)))
    out = np.empty(m)
    out[order] = np.minimum(adjusted, 1.0)
    return out

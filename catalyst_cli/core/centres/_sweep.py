"""Stage 1: search for the optimal local-model means (paper Algorithm 1, Sec. III-1, Eq. 7).

Pure numerics: the caller samples q (`sample_configurations`), computes M^CAD(q), and passes the
arrays in. Pipeline:

    q = sample_configurations(q_min, q_max, n, seed)
    Y, names = upper_triangle(M, joints)                 # vec_u M
    kept, dropped = drop_constant_entries(Y, names)      # never fit an identically constant entry
    results = sweep(q, Y[:, kept], c_min, c_max, seed=seed, n_jobs=2)
    c_star, on_boundary = select_c_star(results, criterion="regression")
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import numpy as np
from joblib import Parallel, delayed
from scipy.stats import qmc
from threadpoolctl import threadpool_limits

from catalyst_cli.core.centres._fit import Stage1Fit, fit_one, n_params

__all__ = [
    "CRITERIA",
    "Stage1Fit",
    "drop_constant_entries",
    "fit_one",
    "n_params",
    "sample_configurations",
    "select_c_star",
    "sweep",
    "upper_triangle",
]

CRITERIA = ("joint", "regression")


def sample_configurations(q_min, q_max, n: int, seed, method: str = "sobol") -> np.ndarray:
    """Configurations spread over the RoM box (Algorithm 1, precompute step 1).

    Sobol' is balanced only for n a power of two; other n take the first n points of the sequence.

    Parameters
    ----------
    q_min, q_max : array, shape (dq,)
        The box, q_min < q_max.
    n : int
        Number of configurations.
    seed : int or numpy Generator
    method : {"sobol", "lhs"}
        Scrambled Sobol' or Latin hypercube.

    Returns
    -------
    q : array, shape (n, dq)

    Raises
    ------
    ValueError
        On bounds of unequal shape or not increasing, n < 1, or an unknown method.
    """
    q_min = np.atleast_1d(np.asarray(q_min, dtype=float))
    q_max = np.atleast_1d(np.asarray(q_max, dtype=float))
    if q_min.shape != q_max.shape or q_min.ndim != 1:
        raise ValueError(f"q_min {q_min.shape} and q_max {q_max.shape} must be 1-D of equal length")
    if np.any(~(q_min < q_max)):
        raise ValueError(f"q_min ({q_min.tolist()}) must be below q_max ({q_max.tolist()})")
    if not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n ({n}) must be a positive int")
    d = q_min.size
    if method == "sobol":
        sampler = qmc.Sobol(d, scramble=True, rng=seed)
        if n & (n - 1) == 0:
            unit = sampler.random_base2(int(np.log2(n)))
        else:
            with warnings.catch_warnings():
                warnings.filterwarnings("ignore", message=".*balance properties.*")
                unit = sampler.random(n)
    elif method == "lhs":
        unit = qmc.LatinHypercube(d, rng=seed).random(n)
    else:
        raise ValueError(f"method ({method!r}) must be 'sobol' or 'lhs'")
    return qmc.scale(unit, q_min, q_max)


def upper_triangle(M, joints: Sequence[int] | None = None):
    """vec_u M: the entries i <= j of each inertia matrix (Sec. III-1).

    Parameters
    ----------
    M : array, shape (n, dof, dof)
    joints : sequence of int, optional
        1-based joint numbers labelling M's rows (default 1..dof).

    Returns
    -------
    Y : array, shape (n, dof(dof+1)/2)
        Row-major upper triangle.
    names : list of str
        ["M11", "M12", ...]; with a joint number above 9 they take an underscore ("M1_10") so
        that they stay unambiguous.

    Raises
    ------
    ValueError
        If M is not a stack of square matrices or joints does not name its rows.
    """
    M = np.asarray(M, dtype=float)
    if M.ndim != 3 or M.shape[1] != M.shape[2]:
        raise ValueError(f"M must have shape (n, dof, dof), got {M.shape}")
    dof = M.shape[1]
    joints = list(range(1, dof + 1)) if joints is None else [int(j) for j in joints]
    if len(joints) != dof:
        raise ValueError(f"joints ({joints}) must name the {dof} rows of M")
    iu = np.triu_indices(dof)
    sep = "_" if max(joints) > 9 else ""
    names = [f"M{joints[i]}{sep}{joints[j]}" for i, j in zip(*iu)]
    return M[:, iu[0], iu[1]], names


def drop_constant_entries(Y, names: Sequence[str], rtol: float = 1e-9, atol: float = 0.0):
    """Find the entries of vec_u M that do not vary over the sampled range.

    An entry is constant when its range max - min <= atol + rtol * max|Y| (the scale of the whole
    matrix, so that an entry that is zero up to round-off counts as constant). Such an entry would
    give every component a singular covariance, so it is never fitted.

    Parameters
    ----------
    Y : array, shape (n, m)
    names : sequence of str, length m
    rtol, atol : float
        Non-negative tolerances of the test above.

    Returns
    -------
    kept : int array
        Indices of the varying entries.
    dropped : list of str
        Names of the constant ones.

    Raises
    ------
    ValueError
        If Y does not match names, or a tolerance is negative.
    """
    Y = np.asarray(Y, dtype=float)
    if Y.ndim != 2 or Y.shape[1] != len(names):
        raise ValueError(f"Y {Y.shape} must be (n, {len(names)}) to match names")
    if rtol < 0 or atol < 0:
        raise ValueError(f"rtol ({rtol}) and atol ({atol}) must be non-negative")
    spread = np.ptp(Y, axis=0)
    constant = spread <= atol + rtol * float(np.max(np.abs(Y), initial=0.0))
    return np.flatnonzero(~constant), [nm for nm, c in zip(names, constant) if c]


def _fit_single_thread(q, Y, C, seed, fit_kwargs):
    # One BLAS thread in every task, also when n_jobs=1, so that results do not depend on n_jobs.
    with threadpool_limits(limits=1):
        return fit_one(q, Y, C, seed=seed, **fit_kwargs)


def sweep(q, Y, c_min: int, c_max: int, *, seed: int, n_jobs: int = 1, cs=None,
          **fit_kwargs) -> list[Stage1Fit]:
    """Algorithm 1's loop: `fit_one` for every C in [c_min, c_max] (or the subset cs), in parallel.

    Each C gets its own child of SeedSequence(seed), indexed by C - c_min, so results depend
    neither on n_jobs nor on which other C are fitted: a fit in a subset is the full sweep's fit.

    Parameters
    ----------
    q : array, shape (N, n_q)
    Y : array, shape (N, m)
    c_min, c_max : int
        The range of C, 1 <= c_min <= c_max.
    seed : int
    n_jobs : int
        joblib workers (non-zero; -1: all CPUs).
    cs : sequence of int, optional
        Fit only these C, each within [c_min, c_max] (default: all of them).
    **fit_kwargs
        Passed to `fit_one` (n_init, l_tol, max_iter, reg_covar, ...).

    Returns
    -------
    fits : list of Stage1Fit
        Ordered by C.

    Raises
    ------
    ValueError
        On a bad C range, a C of cs outside it, a bad n_jobs, or whatever `fit_one` refuses.
    """
    for name, val in (("c_min", c_min), ("c_max", c_max)):
        if not isinstance(val, (int, np.integer)) or isinstance(val, bool) or val < 1:
            raise ValueError(f"{name} ({val}) must be a positive int")
    if c_min > c_max:
        raise ValueError(f"c_min ({c_min}) must not exceed c_max ({c_max})")
    if not isinstance(n_jobs, (int, np.integer)) or n_jobs == 0:
        raise ValueError(f"n_jobs ({n_jobs}) must be a non-zero int")
    Cs = list(range(int(c_min), int(c_max) + 1))
    seeds = dict(zip(Cs, np.random.SeedSequence(seed).spawn(len(Cs))))
    if cs is not None:
        bad = [C for C in cs if C not in seeds]
        if bad:
            raise ValueError(f"cs ({list(cs)}) must lie within [{c_min}, {c_max}]: {bad} do not")
        Cs = sorted({int(C) for C in cs})
    q = np.asarray(q, dtype=float)
    Y = np.asarray(Y, dtype=float)
    # Largest C first: they take longest, so the workers finish closer together.
    order = Cs[::-1]
    fits = Parallel(n_jobs=n_jobs)(
        delayed(_fit_single_thread)(q, Y, C, seeds[C], fit_kwargs) for C in order)
    return sorted(fits, key=lambda f: f.C)


def select_c_star(results: Sequence[Stage1Fit], criterion: str = "regression",
                  pinned: int | None = None):
    """C* = argmin AIC(C) over the sweep (ties to the smaller C), or the pinned C.

    Parameters
    ----------
    results : sequence of Stage1Fit
    criterion : {"joint", "regression"}
        Which AIC (`CRITERIA`).
    pinned : int or None
        A C to return instead; it must be among the results.

    Returns
    -------
    c_star : int
    on_boundary : bool
        True when the minimum sits at the smallest or largest C swept (the true minimum may lie
        outside the range; a single C is never bracketed); False for a pinned C.

    Raises
    ------
    ValueError
        On an unknown criterion, no results, or a pinned C not among them.
    """
    if criterion not in CRITERIA:
        raise ValueError(f"criterion ({criterion!r}) must be one of {CRITERIA}")
    if len(results) == 0:
        raise ValueError("results is empty")
    Cs = np.array([r.C for r in results])
    if pinned is not None:
        if pinned not in Cs:
            raise ValueError(f"pinned C ({pinned}) is not among the fitted C ({Cs.tolist()})")
        return int(pinned), False
    aic = np.array([getattr(r, f"aic_{criterion}") for r in results])
    order = np.lexsort((Cs, aic))
    c_star = int(Cs[order[0]])
    on_boundary = len(Cs) == 1 or c_star in (Cs.min(), Cs.max())
    return c_star, bool(on_boundary)

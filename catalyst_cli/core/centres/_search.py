"""A cheaper search for C* than Algorithm 1's full sweep: a coarse grid, then local refinement.

The full sweep fits every C in [c_min, c_max]. On a 7-DoF arm one fit at C = 40 costs minutes
(an LM iteration grows about as C^2), so the sweep costs hours. `search` fits a coarse grid of C
first, then every C within `refine` of the best AIC found so far, and repeats until the best C's
neighbourhood has been fitted. Each C keeps the seed it has in the full sweep, so every fit it
makes is the full sweep's fit at that C; what is given up is AIC on the C it skips: a minimum
between grid points that the grid's own AIC does not point to is missed.
"""

from __future__ import annotations

from collections.abc import Sequence

from catalyst_cli.core.centres._fit import Stage1Fit
from catalyst_cli.core.centres._sweep import select_c_star, sweep

__all__ = ["check_grid", "search"]


def check_grid(c_grid: Sequence[int], refine: int, c_min: int, c_max: int) -> list[int]:
    """Check a coarse grid and refinement width against the range of C.

    Parameters
    ----------
    c_grid : sequence of int
        The coarse C values.
    refine : int
        The refinement half-width.
    c_min, c_max : int
        The range of C.

    Returns
    -------
    grid : list of int
        The grid as Python ints.

    Raises
    ------
    ValueError
        If refine is not a non-negative int, or the grid is empty or holds a value that is not an
        int within [c_min, c_max].
    """
    if not isinstance(refine, int) or isinstance(refine, bool) or refine < 0:
        raise ValueError(f"refine ({refine}) must be a non-negative int")
    grid = list(c_grid)
    if len(grid) == 0 or any(not hasattr(C, "__index__") or isinstance(C, bool)
                             or not c_min <= C <= c_max for C in grid):
        raise ValueError(f"c_grid ({grid}) must be a non-empty list of ints within "
                         f"[{c_min}, {c_max}]")
    return [int(C) for C in grid]


def search(q, Y, c_min: int, c_max: int, *, seed: int, c_grid: Sequence[int], refine: int,
           criterion: str = "regression", n_jobs: int = 1, **fit_kwargs) -> list[Stage1Fit]:
    """Fit the C of a coarse grid, then refine around the AIC minimum until it is bracketed.

    Round 0 fits every C of ``c_grid``. Each further round fits the not yet fitted C within
    ``refine`` of the current argmin AIC (clipped to [c_min, c_max]); the search stops when none
    is left. With a grid of every C, or ``refine`` at least the grid's spacing and an AIC curve
    without a second local minimum, the argmin equals the full sweep's.

    Parameters
    ----------
    q : array, shape (N, n_q)
    Y : array, shape (N, m)
    c_min, c_max : int
        The range of C the full sweep would cover; it fixes each C's seed (see `sweep`).
    seed : int
    c_grid : sequence of int
        The coarse C values, each within [c_min, c_max].
    refine : int
        Half-width of the neighbourhood fitted around the best C (0: the grid alone).
    criterion : {"joint", "regression"}
        Which AIC the refinement follows (`select_c_star`).
    n_jobs : int
        joblib workers per round.
    **fit_kwargs
        Passed to `fit_one`.

    Returns
    -------
    fits : list of Stage1Fit
        Every fitted C, ordered by C; each equal to the full sweep's fit at that C.

    Raises
    ------
    ValueError
        On a grid outside [c_min, c_max], a negative refine, or whatever `sweep` refuses.
    """
    grid = check_grid(c_grid, refine, c_min, c_max)
    fits = {f.C: f for f in sweep(q, Y, c_min, c_max, seed=seed, n_jobs=n_jobs, cs=grid,
                                  **fit_kwargs)}
    while True:
        best, _ = select_c_star(list(fits.values()), criterion)
        near = range(max(c_min, best - refine), min(c_max, best + refine) + 1)
        todo = [C for C in near if C not in fits]
        if not todo:
            return sorted(fits.values(), key=lambda f: f.C)
        fits.update((f.C, f) for f in sweep(q, Y, c_min, c_max, seed=seed, n_jobs=n_jobs, cs=todo,
                                            **fit_kwargs))

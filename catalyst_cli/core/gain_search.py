"""The largest feedback scale at which a tracking error still reaches a target: g_paper.

The regime study's gain axis scales the evaluation's Kp by g and Kd by sqrt(g). The paper gives no
gains; its Table II reads tracking nRMSEs of order 0.14, two orders above what this project's
stiff gains give. g_paper is the largest g whose tracking error with the CAD-only feedforward
still reaches that order (a diverged run counts as reaching). Softer feedback tracks worse (a
PD on a fixed error source), so the error falls as g rises and a bisection in log g finds the
boundary; the answer is then checked at the value reported, since a loop that saturates or
diverges need not be monotone.
"""

from __future__ import annotations

import math
from typing import Callable


def largest_scale_reaching(error: Callable[[float], float], target: float, *, low: float,
                           high: float, rel_tol: float = 0.01,
                           digits: int = 2) -> tuple[float, list[tuple[float, float]]]:
    """The largest g in [low, high] with ``error(g) >= target``, rounded down.

    Parameters
    ----------
    error : callable
        g -> the error at feedback scale g: a number, or NaN for a loop that diverged, which
        counts as reaching the target (it tracks worse than any number).
    target : float
        The error to reach.
    low, high : float
        The bracket, 0 < low < high: ``error(low)`` must reach the target and ``error(high)``
        must not.
    rel_tol : float
        The bisection stops when high / low <= 1 + rel_tol.
    digits : int
        Significant digits of the answer, rounded down (towards the side that reaches).

    Returns
    -------
    g : float
        The answer: rounded down to ``digits`` significant digits and checked, ``error(g) >=
        target`` (else the unrounded bracket end is returned).
    trace : list of (g, error)
        Every evaluation, in order.

    Raises
    ------
    ValueError
        When the bracket does not hold the boundary.
    """
    if not (0 < low < high) or not rel_tol > 0 or digits < 1:
        raise ValueError(f"need 0 < low ({low}) < high ({high}), rel_tol > 0 and digits >= 1")
    trace: list[tuple[float, float]] = []

    def reaches(g: float) -> bool:
        e = float(error(g))
        trace.append((g, e))
        return not e < target  # NaN reaches

    if not reaches(low):
        raise ValueError(f"the error at g = {low:g} ({trace[-1][1]:.4g}) is below {target:g}: "
                         "lower the bracket")
    if reaches(high):
        raise ValueError(f"the error at g = {high:g} ({trace[-1][1]:.4g}) reaches {target:g}: "
                         "raise the bracket")
    while high / low > 1 + rel_tol:
        mid = math.sqrt(low * high)
        low, high = (mid, high) if reaches(mid) else (low, mid)
    scale = 10.0 ** (math.floor(math.log10(low)) - digits + 1)
    rounded = math.floor(low / scale) * scale
    rounded = float(f"{rounded:.{digits}g}")
    if rounded > 0 and rounded != low and reaches(rounded):
        return rounded, trace
    return low, trace

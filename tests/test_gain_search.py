"""core.gain_search against hand cases: an error a / g, whose boundary is g* = a / target in closed
form, a step, and brackets that do not hold the boundary."""

from __future__ import annotations

import math

import pytest

from catalyst_cli.core.gain_search import largest_scale_reaching


def test_inverse_error_boundary_in_closed_form():
    a, target = 9.0e-4, 0.14
    g, trace = largest_scale_reaching(lambda g: a / g, target, low=1e-4, high=1.0)
    exact = a / target  # 0.0064286...
    assert a / g >= target  # it reaches
    # the bisection's lower end is within rel_tol = 1 % below g*, then rounded down to 2 digits
    assert exact * (1 - 0.01) - 1e-4 <= g <= exact
    assert g == float(f"{g:.2g}")
    assert all(0 < x <= 1.0 for x, _ in trace)
    assert len(trace) < 20  # a bisection in log g, not a scan


def test_step_and_nan_count_as_reaching():
    # NaN (a diverged loop) tracks worse than any number: it reaches the target
    g, _ = largest_scale_reaching(lambda g: math.nan if g < 0.3 else 0.0, 0.14, low=0.01,
                                  high=1.0, rel_tol=1e-3, digits=3)
    assert 0.299 <= g < 0.3


def test_bracket_must_hold_the_boundary():
    with pytest.raises(ValueError, match="lower the bracket"):
        largest_scale_reaching(lambda g: 0.0, 0.14, low=0.01, high=1.0)
    with pytest.raises(ValueError, match="raise the bracket"):
        largest_scale_reaching(lambda g: 1.0, 0.14, low=0.01, high=1.0)
    with pytest.raises(ValueError):
        largest_scale_reaching(lambda g: 1.0 / g, 0.14, low=1.0, high=0.1)


def test_rounded_answer_is_checked():
    # not monotone: reaches at the bisection's end but not at its rounded-down value, so the
    # unrounded end is returned
    error = lambda g: 9.0e-4 / g  # noqa: E731
    bad, trace = largest_scale_reaching(error, 0.14, low=1e-4, high=1.0)  # the rounded answer
    end = max(x for x, e in trace if e >= 0.14 and x != bad)  # the bisection's end
    assert bad < end
    g, trace = largest_scale_reaching(lambda g: 0.0 if g == bad else error(g), 0.14,
                                      low=1e-4, high=1.0)
    assert (bad, 0.0) in trace  # the rounded value was tried and refused
    assert g == end

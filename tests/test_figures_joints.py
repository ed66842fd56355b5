"""Every figure of REPORT.md, for arms of 2, 3, 4 and 7 joints: no label, tick label, title or
legend falls outside the canvas, and an axis that counts (Fig. 5's C) ticks at integers only.

The figures are built by the report's own functions from inputs of the stages' shapes for each
robot (tests/figure_layout.py); the default suite checks the 2-joint arm (about 2 s), the slow
one every arm at both the paper's and the tiny run's C range (the 7-joint arm's Fig. 3(a) has
27 3-D panels and takes about 5 s to draw)."""

from __future__ import annotations

import numpy as np
import pytest
from figure_layout import ROBOTS, TINY_C, drawn_ticks, layout_problems, report_figures

FIGURES = {"fig3a", "fig3b", "fig3c", "fig5", "fig6", "error_case1"}


def _check(dof: int, c_range) -> None:
    figures = report_figures(ROBOTS[dof], c_range=c_range)
    assert {name for name, _, _ in figures} == FIGURES
    for name, fig, _ in figures:
        assert layout_problems(fig) == [], (dof, name)
        if name == "fig5":  # C counts mixture components: no tick between two counts
            for ax in fig.axes:
                ticks = drawn_ticks(ax.xaxis)
                assert len(ticks) >= 2 and np.all(ticks == np.round(ticks)), (dof, ticks)
                labels = [t.get_text() for t in ax.xaxis.get_ticklabels() if t.get_text()]
                assert all(label.lstrip("−-").isdigit() for label in labels), labels


def test_a_two_joint_arm_at_the_tiny_c_range():
    # the 2-joint arm's Fig. 3(a) is line plots: its x labels sat below the canvas; C = 2..4
    # ticked at 2.25, 2.5, ...
    _check(2, TINY_C)


@pytest.mark.slow
@pytest.mark.parametrize("dof", sorted(ROBOTS))
@pytest.mark.parametrize("c_range", [None, TINY_C], ids=["paper_c", "tiny_c"])
def test_every_arm_at_both_c_ranges(dof, c_range):
    _check(dof, c_range)

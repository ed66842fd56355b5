"""REPORT.md's build times: summed and on the wall clock, against a hand case."""

from __future__ import annotations

from catalyst_cli.report.render import build_times


def test_build_times_sum_and_span_by_stage_and_for_the_run():
    # train: builds of 5 s ending 10:00:10 and 4 s ending 10:00:12 overlap (start 10:00:05 and
    # 10:00:08): summed 9 s, span 10:00:05 .. 10:00:12 = 7 s. evaluate: one of 2 s ending
    # 10:00:20. The run: 10:00:05 .. 10:00:20 = 15 s, 11 s summed.
    rows = [{"stage": "train", "wall_s": 5.0, "created": "2026-01-01T10:00:10+00:00"},
            {"stage": "train", "wall_s": 4.0, "created": "2026-01-01T10:00:12+00:00"},
            {"stage": "evaluate", "wall_s": 2.0, "created": "2026-01-01T10:00:20+00:00"}]
    lines = build_times(rows).splitlines()
    assert lines[2:] == ["| train | 2 | 9.0 | 7 |", "| evaluate | 1 | 2.0 | 2 |",
                         "| **all** | 3 | 11.0 | 15 |"]

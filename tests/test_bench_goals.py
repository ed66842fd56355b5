"""`make bench`'s goal table: the cold rows come from the files a timed run writes."""

from __future__ import annotations

import json

from bench import goals


def test_cold_rows_read_each_file_and_name_each_missing_one(tmp_path, monkeypatch):
    monkeypatch.setattr(goals, "BENCH_DIR", tmp_path)
    row = {"name": "cold_reproduction_3_seeds", "value": 1000.0, "unit": "s",
           "reference": None, "ratio": None, "note": "timed by hand"}
    (tmp_path / "cold_reproduction.json").write_text(json.dumps({"rows": [row]}))
    rows = goals.cold_rows()
    assert [r["name"] for r in rows] == ["cold_reproduction_3_seeds", "cold_extended",
                                         "cold_regimes"]
    assert rows[0]["value"] == 1000.0 and "read from cold_reproduction.json" in rows[0]["note"]
    assert rows[1]["value"] is None and "cold_extended.json" in rows[1]["note"]
    assert set(goals.GOALS) >= {"cold_reproduction_3_seeds", "cold_extended", "warm_rerun",
                                "plan_10_seeds", "em_iteration_onepass", "opcet_real_targets_cpu"}

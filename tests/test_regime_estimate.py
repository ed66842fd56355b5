"""bench.regime_estimate: a command's cold cost from another store's measured build times."""

from __future__ import annotations

import json
from collections import Counter

import pytest

from bench import regime_estimate as est


def _feats(stage, **kw):
    return {**dict.fromkeys(est.FEATURES), "stage": stage, "robot": "yaw_pitch_pitch", **kw}


def test_a_match_is_the_median_and_a_length_is_scaled_in_proportion_from_the_nearest():
    costs = [(_feats("stage2", trajectory="catalyst"), 180.0, w) for w in (50.0, 60.0, 90.0)]
    costs += [(_feats("stage2", trajectory="catalyst"), 30.0, 12.0),
              (_feats("evaluate", model="pplm@paper", case="case1"), None, 2.0)]
    assert est.estimate(_feats("stage2", trajectory="catalyst"), 180.0, costs) == (60.0, "exact")
    # 90 s is nearer 30 s (60 s away) than 180 s (90 s away)
    s, how = est.estimate(_feats("stage2", trajectory="catalyst"), 90.0, costs)
    assert s == pytest.approx(12.0 * 90 / 30) and how == "exact, scaled from T = 30 s"
    # evaluate does not scale with the data's length
    assert est.estimate(_feats("evaluate", model="pplm@paper", case="case1"), 10.0, costs)[0] == 2.0


def test_an_unmeasured_arm_is_matched_last_and_said_so():
    costs = [(_feats("collect", plant="rigid x1", sensing="gaussian"), 180.0, 8.0)]
    s, how = est.estimate(_feats("collect", robot="panda", plant="rigid x1", sensing="gaussian"), 180.0,
                          costs)
    assert s == 8.0 and "robot" in how
    with pytest.raises(ValueError, match="no train artifact"):
        est.estimate(_feats("train"), 180.0, costs)


def test_a_store_estimates_its_own_command_node_for_node(tiny_reference):
    """The tiny store against its own command: one planned node per artifact it holds, each
    matched without relaxing, each stage's estimate within its measured builds' range, and one
    worker's makespan the build-seconds."""
    root = tiny_reference.root
    r = est.run(root, ("experiment=tiny",), workers=[1, 2])
    metas = [m for m in root.glob("*/*/meta.json")
             if m.parent.parent.name != "report" and not m.parent.name.startswith(".")]
    held = Counter(m.parent.parent.name for m in metas)
    assert {s: v["builds"] for s, v in r["by_stage"].items()} == dict(held)
    assert r["nodes"] == len(metas) and set(r["matched"]) == {"exact"}
    walls = {}
    for m in metas:
        walls.setdefault(m.parent.parent.name, []).append(json.loads(m.read_text())["wall_s"])
    for stage, v in r["by_stage"].items():
        n = len(walls[stage])
        assert n * min(walls[stage]) - 0.1 <= v["build_seconds"] <= n * max(walls[stage]) + 0.1
    assert r["makespan_s"]["1"] == pytest.approx(r["build_seconds"], abs=0.5)
    assert r["floor_s"]["2"] <= r["makespan_s"]["2"] <= r["build_seconds"] + 0.5


@pytest.mark.slow  # plans 128 evaluate jobs and their upstream: about 17 s
def test_the_factorial_counts_every_build_by_the_sharing_rule(tiny_reference):
    """A small factorial at tiny sizes: its builds by stage against the sharing rule written
    out by hand (1 arm, S sensings, T lengths, D designs, L learners, P plants, G gains, K cases,
    N seeds; CAD only once, the oracle per plant). The plants: mismatch {0, 1, 3, 10} x payload
    {0, 0.05, 0.25, 0.5, 1}, but at mismatch 0 the payload is scaled away: 1 + 3 x 5."""
    ov = ("experiment=tiny", "report=regimes", "seeds=[0,1]",
          "regimes.datasets=[catalyst,chirp]", "regimes.paper_datasets=[]",
          "regimes.models=[pplm,ls]", "regimes.axes.budget.levels=[4.0,8.0]",
          "regimes.axes.budget.paper=4.0")
    r = est.factorial(tiny_reference.root, ov, ["yaw_pitch_pitch"], workers=[1, 16])
    # sensing: Gaussian, and the encoder at its own 20 Hz and the side axis's 10 and 40 Hz
    S, T, D, L, P, G, K, N = 4, 2, 2, 2, 1 + 3 * 5, 4, 2, 2
    assert {s: v["builds"] for s, v in r["by_stage"].items()} == {
        "stage1": 1, "stage2": N * D * T, "collect": N * D * T * S * P,
        "train": N * D * T * S * P * L + 1 + P,
        "evaluate": K * N * P * G * S * (D * T * L + 2)}
    assert r["builds"] == sum(v["builds"] for v in r["by_stage"].values()) + 1
    assert r["builds_from_another_arm"] == 0
    assert r["makespan_at_least_s"]["1"] == pytest.approx(r["build_seconds"], abs=0.5)
    assert r["makespan_at_least_s"]["16"] <= r["makespan_at_most_s"]["16"]
    assert r["makespan_at_most_s"]["16"] < r["build_seconds"]

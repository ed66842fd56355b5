"""Every config group composes; bad input is one clear error; keys follow what stages read."""

from pathlib import Path

import pytest

from catalyst_cli.config import CONF_DIR, compose, expand_sweep, with_overrides
from catalyst_cli.errors import BadInput
from catalyst_cli.pipeline.base import Job
from catalyst_cli.pipeline.runner import Runner
from catalyst_cli.store import Store

# `sizes` is not chosen on its own: experiment=<x> pulls in sizes/<x>_<trajectory>.yaml.
GROUPS = sorted(p.name for p in CONF_DIR.iterdir() if p.is_dir() and p.name != "sizes")


@pytest.mark.parametrize("group,option", [(g, p.stem) for g in GROUPS
                                          for p in sorted((CONF_DIR / g).glob("*.yaml"))])
def test_every_group_option_composes(group, option):
    cfg = compose([f"{group}={option}"])
    if group != "experiment":
        assert group in cfg


@pytest.mark.parametrize("trajectory", ["catalyst", "spread", "ill_centered", "chirp", "cubic"])
def test_tiny_experiment_shrinks_every_trajectory(trajectory):
    tiny = compose(["experiment=tiny", f"trajectory={trajectory}"])
    paper = compose([f"trajectory={trajectory}"])
    assert tiny.trajectory.t_fin < paper.trajectory.t_fin
    if tiny.trajectory.family == "opcet":
        assert tiny.trajectory.n_sinu < paper.trajectory.n_sinu


def test_groups_cover_the_interface():
    names = {g: {p.stem for p in (CONF_DIR / g).glob("*.yaml")} for g in GROUPS}
    assert {"catalyst", "spread", "ill_centered", "chirp", "cubic"} <= names["trajectory"]
    assert {"case1", "case2"} <= names["evaluate"]
    assert {"paper", "tiny"} <= names["experiment"]
    assert {"default", "exact"} <= names["plant"]


@pytest.mark.parametrize("overrides,fragment", [
    (["stage1.nope=1"], "stage1.nope"),
    (["+stage1.nope=1"], "stage1.nope"),
    (["trajectory=nope"], "trajectory"),
    (["stage1.c_max=abc"], "stage1.c_max"),
    (["stage1.c_min=0"], "stage1.c_min"),
    (["stage1.c_min=30", "stage1.c_max=10"], "c_min"),
    (["seed=-1"], "seed"),
    (["n_jobs=0"], "n_jobs"),
    (["train.em=magic"], "train.em"),
    (["robot.q_min=[2.0,2.0,2.0]"], "robot.q_min"),
    (["robot.qd_max=[1.0]"], "robot.qd_max"),
    (["stage1.c_max=1,2"], "sweep"),
    (["a=b=c=="], ""),
])
def test_bad_override_is_one_clear_error(overrides, fragment):
    with pytest.raises(BadInput) as info:
        compose(overrides)
    message = str(info.value)
    assert "\n" not in message and fragment.lower() in message.lower()


def test_sweep_expansion_uses_hydra_grammar():
    points = expand_sweep(["trajectory.w_s=0,0.2,2.0", "seed=1"])
    assert points == [["trajectory.w_s=0", "seed=1"], ["trajectory.w_s=0.2", "seed=1"],
                      ["trajectory.w_s=2.0", "seed=1"]]
    assert len(expand_sweep(["seed=0,1", "trajectory=cubic,chirp"])) == 4


def test_with_overrides_replaces_the_same_key():
    assert with_overrides(("seed=1", "trajectory=cubic"), "seed=2") == ("trajectory=cubic",
                                                                       "seed=2")


def _keys(*overrides):
    runner = Runner(Store(Path("/nonexistent")))
    return {s: runner.key(Job(s, overrides)) for s in ("stage1", "stage2", "collect", "train",
                                                        "evaluate")}


def test_unrelated_change_leaves_upstream_keys_alone():
    base = _keys("experiment=tiny")
    assert _keys("experiment=tiny", "table.decimals=2") == base
    changed = _keys("experiment=tiny", "evaluate=case2")
    assert {s for s in base if base[s] != changed[s]} == {"evaluate"}


def test_stage1_change_changes_every_downstream_key():
    base = _keys("experiment=tiny")
    changed = _keys("experiment=tiny", f"stage1.c_max={compose(['experiment=tiny']).stage1.c_max + 1}")
    assert all(base[s] != changed[s] for s in base)


def test_seed_does_not_touch_stage1():
    base, other = _keys("experiment=tiny"), _keys("experiment=tiny", "seed=7")
    assert base["stage1"] == other["stage1"]
    assert all(base[s] != other[s] for s in ("stage2", "collect", "train", "evaluate"))

"""The command line as INTERFACE.md fixes it, through `catalyst_cli.cli.main(argv)` in this
process (the CLI's own code path without a process start), on a tiny cheap chain.
"""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import pytest
import yaml

from reliability_tools import (CHEAP, LINE, STAGES, TINY, artifact_dirs, error_lines, in_process,
                               key_of, store_state, temporaries)

from catalyst_cli.stages.registry import STAGES as SPECS
from catalyst_cli.store import artifact_key


@pytest.fixture(scope="module")
def chain(cheap_chain):
    """Every stage command run once (built), then again (cached), in order, on one store."""
    return cheap_chain


def _line(out: str) -> re.Match:
    match = LINE.match(out.strip().splitlines()[-1])
    assert match, out
    return match


@pytest.mark.parametrize("stage", STAGES)
def test_stage_command_prints_built_then_cached(chain, stage):
    root, first, second = chain
    code, out, err = first[stage]
    assert code == 0 and error_lines(err) == [], err
    line = _line(out)
    assert line["stage"] == stage and line["state"] == "built"
    assert line["key"] == key_of(stage, *CHEAP)
    assert Path(line["path"]) == root / stage / line["key"]
    assert store_state(root)[(stage, line["key"])] == "ok"
    code, out2, err2 = second[stage]
    again = _line(out2)
    assert code == 0 and again["state"] == "cached"
    assert (again["key"], again["path"]) == (line["key"], line["path"])
    # times are recorded, not asserted (a busy machine makes any bound flaky)
    print(f"{stage}: built {line['seconds']} s, cached {again['seconds']} s")


def test_table_command_prints_its_tables_before_the_last_line(chain):
    root, first, _ = chain
    out = first["table"][1]
    tables = (Path(_line(out)["path"]) / "tables.md").read_text().rstrip()
    assert out.rstrip().splitlines()[:-1] == tables.splitlines()


@pytest.mark.parametrize("stage", STAGES)
def test_config_last_line_is_the_key_the_stage_builds(chain, stage, tmp_path):
    root, first, _ = chain
    built = _line(first[stage][1])
    code, out, err = in_process(["config", stage, *CHEAP], tmp_path / "empty")
    assert code == 0 and err == ""
    *body, last = out.rstrip().splitlines()
    assert re.fullmatch(r"key: [0-9a-f]{16}", last) and last == f"key: {built['key']}"
    shown = yaml.safe_load("\n".join(body)) or {}
    meta = json.loads((Path(built["path"]) / "meta.json").read_text())
    assert shown.pop("inputs", {}) == meta["inputs"]
    assert shown == json.loads(json.dumps(meta["config"]))
    assert not (tmp_path / "empty").exists()  # `config` writes nothing


def test_ls_lists_every_artifact(chain):
    root = chain[0]
    code, out, err = in_process(["ls"], root)
    assert code == 0 and err == ""
    header, *rows = [line.split() for line in out.strip().splitlines()]
    assert header == ["stage", "key", "created", "dataset", "summary"]
    assert sorted((r[0], r[1]) for r in rows) == artifact_dirs(root)
    code, out, _ = in_process(["ls", "--json"], root)
    listed = json.loads(out)
    assert sorted((r["stage"], r["key"]) for r in listed) == artifact_dirs(root)
    for r in listed:
        meta = json.loads((root / r["stage"] / r["key"] / "meta.json").read_text())
        assert r["created"] == meta["created"] and set(r) == {"stage", "key", "created",
                                                              "summary"}
    code, out, _ = in_process(["ls", "stage1", "--json"], root)
    assert [r["key"] for r in json.loads(out)] == [key_of("stage1", *CHEAP)]
    code, out, err = in_process(["ls", "nope"], root)
    assert code == 2 and len(error_lines(err)) == 1 and "nope" in err


@pytest.mark.parametrize("stage", STAGES)
def test_show_json_is_exactly_meta_json(chain, stage):
    root = chain[0]
    key = key_of(stage, *CHEAP)
    meta = json.loads((root / stage / key / "meta.json").read_text())
    code, out, err = in_process(["show", key, "--json"], root)
    assert code == 0 and err == "" and json.loads(out) == meta
    code, out, _ = in_process(["show", key], root)
    assert code == 0 and yaml.safe_load(out) == meta


def test_show_unknown_key_is_one_error(chain):
    code, out, err = in_process(["show", "0123456789abcdef"], chain[0])
    assert code == 2 and out == "" and error_lines(err) == err.strip().splitlines()
    assert "0123456789abcdef" in err


def _fake_artifact(root: Path, stage: str, source: str, *, key=None, inputs=None) -> str:
    """Copy artifact ``source`` of ``stage`` to a new key, with meta.json made to match."""
    meta = json.loads((root / stage / source / "meta.json").read_text())
    if inputs is not None:
        meta["inputs"] = inputs
    key = key or artifact_key(stage, SPECS[stage].version, meta["config"], meta["inputs"],
                              code=meta["code"], libs=meta["libs"])
    meta["key"] = key
    shutil.copytree(root / stage / source, root / stage / key)
    (root / stage / key / "meta.json").write_text(json.dumps(meta))
    return key


def test_gc_dry_run_lists_and_gc_removes_only_what_no_config_reaches(chain, tmp_path):
    root = tmp_path / "out"
    shutil.copytree(chain[0], root)
    keys = {s: key_of(s, *CHEAP) for s in STAGES}
    good = set(artifact_dirs(root))
    (root / "stage2" / f".tmp-{keys['stage2']}-1-deadbeef").mkdir()
    (root / "train" / f".trash-{keys['train']}-cafebabe").mkdir()
    (root / ".report-0badc0de").mkdir()
    stale = _fake_artifact(root, "collect", keys["collect"], key="f" * 16)
    orphan = _fake_artifact(root, "train", keys["train"], inputs={"collect": "e" * 16})
    damaged = _fake_artifact(root, "evaluate", keys["evaluate"], key="d" * 16)
    (root / "evaluate" / damaged / "series.parquet").write_bytes(b"oops")
    expected = {f".tmp-{keys['stage2']}-1-deadbeef": "temporary leftover",
                f".trash-{keys['train']}-cafebabe": "temporary leftover",
                ".report-0badc0de": "temporary leftover",
                stale: "stale", orphan: "orphan", damaged: "fails its sha256 checksum"}
    code, out, err = in_process(["gc", "--dry-run"], root)
    assert code == 0 and err == ""
    lines = out.strip().splitlines()
    assert len(lines) == len(expected)
    for name, why in expected.items():
        assert any(line.startswith("would remove ") and f"/{name} (" in line and why in line
                   for line in lines), (name, lines)
    assert len(set(artifact_dirs(root)) - good) == 3 and len(temporaries(root)) == 3
    code, out, err = in_process(["gc"], root)
    assert code == 0 and len(out.strip().splitlines()) == len(expected)
    assert all(line.startswith("removed ") for line in out.strip().splitlines())
    assert set(artifact_dirs(root)) == good and temporaries(root) == []
    assert set(store_state(root).values()) == {"ok"}
    code, out, _ = in_process(["gc", "--dry-run"], root)
    assert code == 0 and out == "nothing to remove\n"


def test_multirun_prints_a_summary_and_runs_every_point(tmp_path):
    root = tmp_path / "out"
    code, out, err = in_process(["stage2", "-m", TINY, "trajectory=chirp,cubic"], root)
    assert code == 0 and error_lines(err) == [], err
    lines = out.strip().splitlines()
    assert lines[0].split()[:4] == ["overrides", "key", "state", "seconds"]
    keys = [key_of("stage2", TINY, f"trajectory={t}") for t in ("chirp", "cubic")]
    for point, key, row in zip(("chirp", "cubic"), keys, lines[1:3]):
        assert row.startswith(f"{TINY} trajectory={point}") and f" {key} " in row
        assert " built " in row and (" chirp" if point == "chirp" else " cubic") in row
    last = [LINE.match(line) for line in lines[-2:]]
    assert [(m["stage"], m["key"], m["state"]) for m in last] == [
        ("stage2", k, "built") for k in keys]
    assert store_state(root) == {("stage2", k): "ok" for k in sorted(keys)}
    code, out, _ = in_process(["stage2", "-m", TINY, "trajectory=chirp,cubic"], root)
    assert code == 0 and [LINE.match(x)["state"] for x in out.strip().splitlines()[-2:]] == [
        "cached", "cached"]


def test_force_rebuilds_only_the_named_stage(chain, tmp_path):
    root = tmp_path / "out"
    shutil.copytree(chain[0], root)
    stamp = {k: (root / k[0] / k[1] / "meta.json").stat().st_mtime_ns for k in artifact_dirs(root)}
    before = json.loads((root / "collect" / key_of("collect", *CHEAP) / "meta.json").read_text())
    code, out, err = in_process(["collect", *CHEAP, "--force"], root)
    line = _line(out)
    assert code == 0 and line["state"] == "built" and line["key"] == before["key"]
    after = {k: (root / k[0] / k[1] / "meta.json").stat().st_mtime_ns for k in artifact_dirs(root)}
    changed = {k for k in stamp if after[k] != stamp[k]}
    assert changed == {("collect", before["key"])}
    meta = json.loads((Path(line["path"]) / "meta.json").read_text())
    assert meta["files"] == before["files"]  # the rebuild gives the same bytes
    code, out, _ = in_process(["collect", *CHEAP], root)
    assert _line(out)["state"] == "cached"


@pytest.mark.parametrize("argv,fragment", [
    (["stage1", TINY, "stage1.nope=1"], "stage1.nope"),
    (["stage1", TINY, "stage1.c_max=abc"], "stage1.c_max"),
    (["stage2", TINY, "trajectory=nope"], "trajectory=nope: no such trajectory config"),
    (["stage1", TINY, "a=b=c=="], "mismatched input"),
    (["collect", TINY, "--bogus"], "--bogus"),
    (["config", "nope", TINY], "unknown stage 'nope'"),
    (["frobnicate"], "frobnicate"),
    ([], "no command given"),
], ids=["unknown-key", "wrong-type", "unknown-group", "syntax", "unknown-option",
        "unknown-stage", "unknown-command", "no-command"])
def test_bad_input_exits_2_with_one_error_line(argv, fragment, tmp_path):
    code, out, err = in_process(argv, tmp_path / "out")
    assert code == 2
    assert error_lines(err) == err.strip().splitlines() and len(error_lines(err)) == 1, err
    assert fragment in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_debug_shows_the_traceback(tmp_path):
    code, out, err = in_process(["stage1", TINY, "stage1.c_min=0", "--debug"], tmp_path / "out")
    assert code == 2 and "Traceback (most recent call last)" in err
    assert err.strip().splitlines()[-1].startswith("error: invalid config stage1.c_min=0")


def test_a_build_that_fails_exits_non_zero_and_publishes_nothing(chain, tmp_path):
    root = tmp_path / "out"
    shutil.copytree(chain[0], root)
    # A valid config whose build fails: 100000 components on the tiny dataset's 4001 rows (a
    # dataset that cannot carry the model: exit 2; test_launcher sees the same as a failed task).
    code, out, err = in_process(["train", *CHEAP, "train.n_components=100000"], root)
    assert code == 2 and error_lines(err) == err.strip().splitlines()
    assert "cannot carry 100000 components" in err and "Traceback" not in err and out == ""
    assert set(artifact_dirs(root)) == set(artifact_dirs(chain[0])) and temporaries(root) == []


def test_a_diverging_collection_is_a_published_result_not_a_failure(chain, tmp_path):
    root = tmp_path / "out"
    shutil.copytree(chain[0], root)
    weak = ["collect.kp=0.01", "collect.kd=0.01", "plant.payload_mass=50"]  # it cannot track
    code, out, err = in_process(["collect", *CHEAP, *weak], root)
    assert code == 0 and "Traceback" not in err, err
    assert "diverged" in err and "collect trajectory=cubic, seed 0" in err  # which run it was
    folder = Path(out.strip().splitlines()[-1].split()[-1])
    summary = json.loads((folder / "meta.json").read_text())["summary"]
    assert summary["status"] == "diverged" and summary["diverged_at_s"] > 0
    assert summary["diverged_joint"] in ("joint1", "joint2", "joint3")


def test_help_exits_0(tmp_path):
    code, out, err = in_process(["--help"], tmp_path)
    assert code == 0 and "reproduce" in out and err == ""


def test_version_prints_the_version_commit_and_libraries(tmp_path):
    import catalyst_cli
    from catalyst_cli.pipeline.base import git_state

    code, out, err = in_process(["--version"], tmp_path)
    assert code == 0, err
    first, libs = out.strip().splitlines()
    assert first.startswith(f"catalyst {catalyst_cli.__version__}, commit ")
    assert (git_state()["commit"] or "unknown") in first
    assert "numpy " in libs and "mujoco " in libs and "scikit-learn " in libs
    assert artifact_dirs(tmp_path) == []


def test_the_python_api_lists_its_lazy_names():
    import catalyst_cli

    assert {"PPLM", "Feedforward", "ParametricModel"} <= set(dir(catalyst_cli))

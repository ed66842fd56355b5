"""`catalyst ls`, `show`, `status` and `gc` on real stores: the tiny reproduction (the paper's
datasets side by side) and the cheap chain (one dataset, every stage), through cli.main."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import pytest

from reliability_tools import (CHEAP, artifact_dirs, copy_store, damage, error_lines, in_process,
                               key_of, rewrite_checksum, sha256, store_state)

from catalyst_cli.stages.registry import STAGES as SPECS

HEADER = ["stage", "key", "created", "dataset", "summary"]
WEAK_COLLECT = ("collect.kp=0.01", "collect.kd=0.01", "plant.payload_mass=50")  # it diverges


@pytest.fixture(scope="module")
def chain(cheap_chain):
    """The cheap chain's store (read only: tests copy it before writing)."""
    return cheap_chain[0]


@pytest.fixture(scope="module")
def keys():
    return {stage: key_of(stage, *CHEAP) for stage in SPECS
            if stage not in ("models", "regimes")}


def _run(root: Path, *args: str, code: int = 0) -> tuple[str, str]:
    got, out, err = in_process(list(args), root)
    assert got == code, (args, got, out, err)
    return out, err


def _meta(root: Path, stage: str, key: str) -> dict:
    return json.loads((root / stage / key / "meta.json").read_text())


def _input(meta: dict, stage: str) -> str:
    [key] = [k for name, k in meta["inputs"].items() if name.split(":")[0] == stage]
    return key


# -- ls ------------------------------------------------------------------------------------------
def test_ls_has_a_header_and_each_row_names_its_dataset(tiny_reference):
    root = tiny_reference.root
    header, *lines = _run(root, "ls")[0].splitlines()
    assert header.split() == HEADER
    rows = {(r[0], r[1]): r for r in (line.split() for line in lines)}
    assert sorted(rows) == artifact_dirs(root)
    dataset = {name: row[3] for name, row in rows.items()}
    for (stage, key), label in dataset.items():
        meta = _meta(root, stage, key)
        if stage == "stage2":  # the trajectory's name, and w_s where it has one
            trajectory = meta["config"]["trajectory"]
            assert label.split("(")[0] == trajectory["name"]
            assert ("(w_s=" in label) == (trajectory.get("w_s") is not None)
        elif stage == "collect":
            assert label == dataset[("stage2", _input(meta, "stage2"))]
        elif stage in ("train", "diagnose"):
            assert label == dataset[("collect", _input(meta, "collect"))]
        elif stage == "evaluate":
            assert label == dataset[("train", _input(meta, "train"))]
        else:
            assert label == "-"
    collected = {label.split("(")[0] for (stage, _), label in dataset.items() if stage == "collect"}
    assert {"catalyst", "chirp", "cubic"} <= collected  # told apart, as they were not before
    assert not [t for line in lines for t in line.split() if re.fullmatch(r"\w+=", t)]


def test_ls_omits_empty_summary_fields(chain, keys):
    summary = _meta(chain, "stage1", keys["stage1"])["summary"]
    empty = [f for f in SPECS["stage1"].summary_fields if summary.get(f) is None]
    assert empty  # gate_ratio: one C fitted, no gate to compare
    [line] = _run(chain, "ls", "stage1")[0].splitlines()[1:]
    assert not any(f"{f}=" in line for f in empty)
    assert f"c_star={summary['c_star']}" in line.split()


def test_ls_names_imported_data_as_train_takes_it(chain, keys, tmp_path):
    root = copy_store(chain, tmp_path / "store", [("collect", keys["collect"])])
    logged = tmp_path / "log.parquet"
    shutil.copy(chain / "collect" / keys["collect"] / "dataset.parquet", logged)
    out, _ = _run(root, "import-dataset", str(logged), "--quiet")
    ident = out.split()[1].rstrip(":")
    [row] = [line.split() for line in _run(root, "ls", "collect")[0].splitlines()[1:]]
    assert row[3] == f"dataset={ident}" and f"dataset={ident}" in out  # the hint's words


def _old_fmt(value) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    return "" if value is None else str(value)


@pytest.mark.parametrize("stage", [None, "stage1", "evaluate"])
def test_ls_json_is_unchanged(chain, stage):
    """--json is what it was before the header and the dataset column: the same rows, keys and
    summary strings (empty fields included), byte for byte."""
    rows = []
    for st, key in artifact_dirs(chain):
        if stage is not None and st != stage:
            continue
        meta = _meta(chain, st, key)
        summary = " ".join(f"{f}={_old_fmt(meta['summary'][f])}"
                           for f in SPECS[st].summary_fields if f in meta["summary"])
        rows.append({"stage": st, "key": key, "created": meta["created"], "summary": summary})
    out, err = _run(chain, "ls", *([stage] if stage else []), "--json")
    assert err == "" and out == json.dumps(rows, indent=2) + "\n"


# -- show ----------------------------------------------------------------------------------------
def test_show_takes_a_unique_key_prefix(chain, keys, tmp_path):
    key = keys["train"]
    assert sum(k.startswith(key[:4]) for _, k in artifact_dirs(chain)) == 1
    full, _ = _run(chain, "show", key, "--json")
    for n in (4, 9, 15):
        assert _run(chain, "show", key[:n], "--json")[0] == full
    out, err = _run(chain, "show", key[:3], code=2)
    assert out == "" and error_lines(err) == err.strip().splitlines()
    assert err.strip() == f"error: key prefix '{key[:3]}' is too short: give at least 4 hex " \
                          f"digits of the key"
    # a second artifact whose key shares the first 4 digits: the prefix is ambiguous
    root = copy_store(chain, tmp_path / "store")
    twin = key[:4] + ("1" if key[4] == "0" else "0") * 12
    shutil.copytree(root / "train" / key, root / "evaluate" / twin)
    out, err = _run(root, "show", key[:4], code=2)
    assert out == "" and len(err.strip().splitlines()) == 1
    assert f"matches 2 artifacts: evaluate/{twin}, train/{key}" in err
    assert _run(root, "show", key[:5], "--json")[0] == full  # one digit more tells them apart


# -- status --------------------------------------------------------------------------------------
def _status(root: Path, *args: str) -> tuple[list[list[str]], str]:
    *lines, counts = _run(root, "status", *args)[0].splitlines()
    return [line.split() for line in lines], counts


def _keyed_paths(root: Path, stage: str, key: str) -> set[str]:
    """The dotted config paths in an artifact's meta.json and in its inputs', recursively."""
    meta = _meta(root, stage, key)

    def flat(section, prefix=""):
        if isinstance(section, dict) and section:
            for k, v in section.items():
                yield from flat(v, f"{prefix}{k}.")
        else:
            yield prefix[:-1]

    found = set(flat(meta["config"]))
    for name, k in meta["inputs"].items():
        found |= _keyed_paths(root, name.split(":")[0], k)
    return found


def test_status_shows_each_row_only_the_overrides_its_key_reads(chain, tmp_path):
    root = copy_store(chain, tmp_path / "store")
    rows, counts = _status(root, "table", *CHEAP)
    assert counts == f"{len(rows)} cached"
    added = {r[0]: r[3:] for r in rows}
    assert added["stage1"] == []  # before: evaluate=case1 seed=0
    for stage in ("stage2", "collect", "train"):
        assert not [o for o in added[stage] if o.startswith("evaluate=")], (stage, added[stage])
    assert "evaluate=case1" in added["evaluate"] and "seed=0" in added["evaluate"]
    for stage, key, _, *overrides in rows:
        paths = _keyed_paths(root, stage, key)
        for o in overrides:
            name = o.split("=")[0]
            assert name in paths or any(p.startswith(f"{name}.") for p in paths), (stage, o)


def test_status_marks_the_evaluate_whose_build_failed_last_time(chain, keys, tmp_path):
    skip = [(s, keys[s]) for s in ("evaluate", "diagnose", "table")]
    root = copy_store(chain, tmp_path / "store", skip)
    model = root / "train" / keys["train"] / "model.npz"
    good = model.read_bytes()
    model.write_bytes(b"not a model")  # checksum agrees: the train artifact reads as valid
    rewrite_checksum(model.parent, "model.npz")
    _, err = _run(root, "evaluate", *CHEAP, "--quiet", code=2)
    assert "cannot read model file" in err
    rows, counts = _status(root, "evaluate", *CHEAP)
    line = " ".join(rows[-1])
    assert rows[-1][:3] == ["evaluate", keys["evaluate"], "build"]
    assert "[failed last time: train: cannot read model file" in line
    assert counts == "4 cached, 1 build, 1 failed last time"
    assert not any("failed" in " ".join(r) for r in rows[:-1])
    model.write_bytes(good)
    rewrite_checksum(model.parent, "model.npz")
    _run(root, "evaluate", *CHEAP, "--quiet")  # built now: the note is gone
    rows, counts = _status(root, "evaluate", *CHEAP)
    assert counts == "5 cached" and not any("failed" in " ".join(r) for r in rows)
    assert artifact_dirs(root) == sorted(set(artifact_dirs(chain)) - {skip[1], skip[2]})


def test_status_marks_a_published_evaluate_whose_runs_failed(chain, keys, tmp_path):
    root = copy_store(chain, tmp_path / "store")
    _, err = _run(root, "evaluate", *CHEAP, *WEAK_COLLECT, "--quiet")
    assert "diverged" in err  # the collection diverged: its model and evaluation are not_collected
    rows, counts = _status(root, "evaluate", *CHEAP, *WEAK_COLLECT)
    marks = {r[0]: " ".join(r[3:]) for r in rows}
    assert marks["evaluate"] == "[failed last time: status not_collected]"
    assert marks["collect"] == "[failed last time: status diverged]"
    assert marks["stage1"] == marks["stage2"] == ""
    assert counts == "5 cached, 3 failed last time"


# -- gc ------------------------------------------------------------------------------------------
def test_gc_on_a_clean_store_says_nothing_to_remove(chain, tmp_path):
    root = copy_store(chain, tmp_path / "store")
    for args in (["gc", "--dry-run"], ["gc"]):
        assert _run(root, *args) == ("nothing to remove\n", "")
    assert artifact_dirs(root) == artifact_dirs(chain)


def test_gc_removes_only_a_damaged_payload_and_it_rebuilds_bit_identically(chain, keys,
                                                                            tmp_path):
    root = copy_store(chain, tmp_path / "store")
    folder = root / "collect" / keys["collect"]
    original = sha256(folder / "dataset.parquet")
    damage(folder / "dataset.parquet", "overwrite")
    metas = {(s, k): (root / s / k / "meta.json").read_bytes() for s, k in artifact_dirs(root)}
    out, _ = _run(root, "gc", "--dry-run")
    assert out.splitlines() == [f"would remove {folder} (artifact collect/{keys['collect']}: "
                                f"dataset.parquet fails its sha256 checksum)"]
    out, _ = _run(root, "gc")  # real gc agrees with the dry run
    assert out.splitlines() == [f"removed {folder} (artifact collect/{keys['collect']}: "
                                f"dataset.parquet fails its sha256 checksum)"]
    kept = set(artifact_dirs(chain)) - {("collect", keys["collect"])}
    assert set(artifact_dirs(root)) == kept
    assert _run(root, "gc", "--dry-run")[0] == "nothing to remove\n"  # its dependants stay
    _run(root, "collect", *CHEAP, "--quiet")
    assert sha256(folder / "dataset.parquet") == original
    assert artifact_dirs(root) == artifact_dirs(chain)
    assert set(store_state(root).values()) == {"ok"}
    for stage, key in kept:  # not rebuilt: the same meta.json, byte for byte
        assert (root / stage / key / "meta.json").read_bytes() == metas[(stage, key)]
    assert _run(root, "table", *CHEAP, "--quiet")[0].splitlines()[-1].split()[2] == "cached"
    assert _run(root, "gc", "--dry-run")[0] == "nothing to remove\n"


def test_gc_dry_run_lists_what_a_stale_artifact_takes_with_it_and_gc_agrees(chain, keys,
                                                                             tmp_path):
    """A stale artifact's key follows from no config any more, so what was built on it goes
    with it: the dry run lists the whole cascade at once, and gc removes just that."""
    root = copy_store(chain, tmp_path / "store")
    meta_path = root / "collect" / keys["collect"] / "meta.json"
    meta = json.loads(meta_path.read_text())
    meta["config"]["collect"]["kp"] = meta["config"]["collect"]["kp"] * 2  # key no longer follows
    meta_path.write_text(json.dumps(meta))
    going = {"collect", "train", "evaluate", "diagnose", "table"}  # collect and all downstream
    out, _ = _run(root, "gc", "--dry-run")
    listed = {line.split()[2].rsplit("/", 2)[-2] for line in out.splitlines()}
    assert listed == going and len(out.splitlines()) == len(going), out
    assert "stale" in out and out.count("orphan: an input is gone") == len(going) - 1
    removed, _ = _run(root, "gc")
    assert removed.replace("removed ", "would remove ") == out  # gc agrees with its dry run
    assert {s for s, _ in artifact_dirs(root)} == {"stage1", "stage2"}
    assert _run(root, "gc", "--dry-run")[0] == "nothing to remove\n"

"""The artifact store: keys, atomic publication, checksums, locking across real processes."""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pandas as pd
import pytest

from catalyst_cli.store import CorruptArtifact, Store, artifact_key, canonical_json
from catalyst_cli.store.files import read_npz, read_parquet, write_npz, write_parquet


def _meta(summary=None):
    return {"inputs": {}, "config": {}, "created": "now", "wall_s": 0.0, "versions": {},
            "git": None, "seed": 0, "summary": summary or {}}


def _make(value):
    def make(tmp):
        write_npz(tmp / "x.npz", x=np.arange(value))
        return _meta({"value": value})
    return make


def test_key_ignores_dict_order_and_int_float_spelling():
    a = artifact_key("s", 1, {"a": 1, "b": {"c": 2.0, "d": [1, 2]}}, {"up": "k"})
    b = artifact_key("s", 1, {"b": {"d": [1, 2], "c": 2}, "a": 1.0}, {"up": "k"})
    assert a == b and len(a) == 16 and int(a, 16) >= 0


def test_key_changes_with_each_part():
    base = artifact_key("s", 1, {"a": 1}, {"up": "k"})
    assert base != artifact_key("t", 1, {"a": 1}, {"up": "k"})
    assert base != artifact_key("s", 2, {"a": 1}, {"up": "k"})
    assert base != artifact_key("s", 1, {"a": 2}, {"up": "k"})
    assert base != artifact_key("s", 1, {"a": 1}, {"up": "j"})


def test_key_is_stable_across_processes():
    code = ("from catalyst_cli.store import artifact_key;"
            "print(artifact_key('s', 1, {'b': [1, 2.5], 'a': {'z': None, 'y': 'x'}}, {}))")
    outs = {subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           env={**os.environ, "PYTHONHASHSEED": str(i)}).stdout for i in range(3)}
    assert outs == {artifact_key("s", 1, {"a": {"y": "x", "z": None}, "b": [1, 2.5]}, {}) + "\n"}


def test_canonical_json_rejects_nan():
    with pytest.raises(ValueError):
        canonical_json({"a": float("nan")})


def test_parquet_and_npz_round_trip(tmp_path):
    frame = pd.DataFrame({"t": np.linspace(0, 1, 11), "q1": np.random.default_rng(0).normal(size=11)})
    write_parquet(frame, tmp_path / "a.parquet")
    pd.testing.assert_frame_equal(read_parquet(tmp_path / "a.parquet", ["t", "q1"]), frame)
    arrays = {"w": np.array([0.25, 0.75]), "names": np.array(["M11", "M23"])}
    write_npz(tmp_path / "a.npz", **arrays)
    back = read_npz(tmp_path / "a.npz", ["w", "names"])
    assert all(np.array_equal(back[k], v) for k, v in arrays.items())


def test_parquet_reader_names_missing_columns_and_nans(tmp_path):
    write_parquet(pd.DataFrame({"t": [0.0, np.nan]}), tmp_path / "a.parquet")
    with pytest.raises(CorruptArtifact, match="missing columns q1"):
        read_parquet(tmp_path / "a.parquet", ["t", "q1"])
    with pytest.raises(CorruptArtifact, match="non-finite values in columns t"):
        read_parquet(tmp_path / "a.parquet", ["t"])


def test_build_then_cache_hit(tmp_path):
    store = Store(tmp_path)
    first = store.build("s", "k" * 16, _make(3))
    assert not first.cached and (first.path / "meta.json").is_file()
    meta = json.loads((first.path / "meta.json").read_text())
    assert set(meta["files"]) == {"x.npz"} and meta["summary"] == {"value": 3}
    again = Store(tmp_path).build("s", "k" * 16, _make(99))
    assert again.cached and again.meta["summary"] == {"value": 3}


@pytest.mark.parametrize("damage", ["truncate", "overwrite", "delete_payload", "delete_meta",
                                    "garble_meta"])
def test_damaged_artifact_is_reported_and_rebuilt(tmp_path, damage):
    store = Store(tmp_path)
    path = store.build("s", "a" * 16, _make(5)).path
    payload, meta = path / "x.npz", path / "meta.json"
    if damage == "truncate":
        payload.write_bytes(payload.read_bytes()[:20])
    elif damage == "overwrite":
        payload.write_bytes(b"\0" * payload.stat().st_size)
    elif damage == "delete_payload":
        payload.unlink()
    elif damage == "delete_meta":
        meta.unlink()
    else:
        meta.write_text("{not json")
    fresh = Store(tmp_path)
    assert fresh.status("s", "a" * 16) not in ("ok", "missing")
    warnings = []
    rebuilt = fresh.build("s", "a" * 16, _make(5), on_corrupt=warnings.append)
    assert not rebuilt.cached and len(warnings) == 1 and f"s/{'a' * 16}" in warnings[0]
    assert Store(tmp_path).status("s", "a" * 16) == "ok"
    assert np.array_equal(read_npz(rebuilt.path / "x.npz")["x"], np.arange(5))


def test_failed_build_leaves_nothing(tmp_path):
    store = Store(tmp_path)

    def boom(tmp):
        (tmp / "half.npz").write_bytes(b"half")
        raise RuntimeError("midway")

    with pytest.raises(RuntimeError):
        store.build("s", "b" * 16, boom)
    assert list((tmp_path / "s").glob("b*")) == [] and not list((tmp_path / "s").glob(".tmp-*"))


_WORKER = textwrap.dedent("""
    import sys, time, numpy as np
    from catalyst_cli.store import Store
    from catalyst_cli.store.files import write_npz
    root, log, delay = sys.argv[1], sys.argv[2], float(sys.argv[3])
    def make(tmp):
        with open(log, "a") as fh:
            fh.write("built\\n")
        write_npz(tmp / "x.npz", x=np.arange(4))
        time.sleep(delay)
        return {"inputs": {}, "config": {}, "created": "now", "wall_s": 0.0, "versions": {},
                "git": None, "seed": 0, "summary": {}}
    built = Store(root).build("s", "c" * 16, make)
    print("cached" if built.cached else "built")
""")


def test_two_processes_build_a_key_once(tmp_path):
    log = tmp_path / "log"
    procs = [subprocess.Popen([sys.executable, "-c", _WORKER, str(tmp_path / "out"), str(log),
                               "1.0"], stdout=subprocess.PIPE, text=True) for _ in range(2)]
    outs = sorted(p.communicate(timeout=60)[0].strip() for p in procs)
    assert outs == ["built", "cached"]
    assert log.read_text().count("built") == 1


def test_killed_build_leaves_no_artifact_and_gc_finds_the_leftover(tmp_path):
    log = tmp_path / "log"
    proc = subprocess.Popen([sys.executable, "-c", _WORKER, str(tmp_path / "out"), str(log),
                             "30"])
    deadline = time.time() + 30
    while not log.exists() and time.time() < deadline:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)
    store = Store(tmp_path / "out")
    assert store.status("s", "c" * 16) == "missing"
    leftovers = store.leftovers()
    assert len(leftovers) == 1 and leftovers[0].name.startswith(".tmp-")
    rebuilt = store.build("s", "c" * 16, _make(4))
    assert not rebuilt.cached and store.status("s", "c" * 16) == "ok"


def test_key_covers_code_and_libraries_and_omits_them_for_the_config_key():
    config_key = artifact_key("s", 1, {"a": 1}, {"up": "k"})
    full = artifact_key("s", 1, {"a": 1}, {"up": "k"}, code="c" * 16, libs={"numpy": "2.1"})
    assert full != config_key
    assert full != artifact_key("s", 1, {"a": 1}, {"up": "k"}, code="d" * 16,
                                libs={"numpy": "2.1"})
    assert full != artifact_key("s", 1, {"a": 1}, {"up": "k"}, code="c" * 16,
                                libs={"numpy": "2.2"})


def _many_files(n):
    def make(tmp):
        for i in range(n):
            (tmp / f"f{i:04d}.txt").write_text(str(i))
        return _meta({"n": n})
    return make


def test_force_swaps_the_new_copy_in_so_a_reader_never_finds_none(tmp_path):
    import threading

    store = Store(tmp_path)
    final = store.build("s", "e" * 16, _many_files(400)).path
    misses, stop = [], threading.Event()

    def read():
        while not stop.is_set():
            if not (final / "meta.json").is_file():
                misses.append(time.perf_counter())

    reader = threading.Thread(target=read)
    reader.start()
    try:
        for n in (401, 402, 403):  # discarding 400 files takes long enough to be seen
            store.build("s", "e" * 16, _many_files(n), force=True)
    finally:
        stop.set()
        reader.join()
    assert misses == []
    assert Store(tmp_path).verify("s", "e" * 16)["summary"] == {"n": 403}
    assert not list((tmp_path / "s").glob(".t*"))  # the old copies are gone


def test_lock_timeout_is_a_runtime_failure_naming_the_lock_and_its_holder(tmp_path):
    from catalyst_cli.store.artifacts import LockTimeout

    log = tmp_path / "log"
    proc = subprocess.Popen([sys.executable, "-c", _WORKER, str(tmp_path / "out"), str(log),
                             "30"])
    try:
        deadline = time.time() + 30
        while not log.exists() and time.time() < deadline:
            time.sleep(0.05)
        with pytest.raises(LockTimeout) as info:
            Store(tmp_path / "out", lock_timeout=0.2).build("s", "c" * 16, _make(4))
    finally:
        proc.kill()
        proc.wait(timeout=10)
    assert info.value.exit_code == 1 and not isinstance(info.value, ValueError)
    message = str(info.value)
    assert f"{'c' * 16}.lock" in message and f"process {proc.pid}" in message


def test_reports_get_a_folder_each_and_latest_follows_the_newest(tmp_path):
    store = Store(tmp_path)
    a = store.build("table", "a" * 16, _make(2)).path
    b = store.build("table", "b" * 16, _make(3)).path
    reports = tmp_path / "report"
    reports.mkdir()
    (reports / "meta.json").write_text(json.dumps({"key": "0" * 16}))  # an older flat copy
    (reports / "REPORT.md").write_text("old")
    first = store.publish_report(a, "paper-arm-" + "a" * 16)
    assert (reports / f"previous-{'0' * 16}" / "REPORT.md").read_text() == "old"
    second = store.publish_report(b, "tiny-arm-" + "b" * 16)
    assert (reports / "latest").is_symlink() and (reports / "latest").resolve() == second
    assert json.loads((first / "meta.json").read_text())["key"] == "a" * 16  # kept
    again = store.publish_report(a, "paper-arm-" + "a" * 16)
    assert (reports / "latest").resolve() == again == first
    assert [m["key"] for m in store.metas()] == ["a" * 16, "b" * 16]  # report/ holds no artifacts
    assert not store.leftovers()


def test_catalogue_round_trips_and_checks_the_schema(tmp_path):
    from catalyst_cli.store import catalog

    frame = pd.DataFrame({"dataset": ["cubic"], "torque_error": [0.25], "tracking_error": [0.1],
                          "fb_torque_pct": [12.5]})
    path = catalog.save(tmp_path, "table.table_csv", frame, n=2)
    assert path.name == "table2.csv"
    pd.testing.assert_frame_equal(catalog.load(tmp_path, "table.table_csv", n=2), frame)
    frame.drop(columns="tracking_error").to_csv(tmp_path / "table1.csv", index=False)
    with pytest.raises(CorruptArtifact, match="missing columns tracking_error"):
        catalog.load(tmp_path, "table.table_csv", n=1)


def test_every_catalogue_file_is_documented_once_in_docs_interface():
    from pathlib import Path

    from catalyst_cli.store.catalog import CATALOG

    text = (Path(__file__).resolve().parents[1] / "docs" / "interface.md").read_text()
    rows = [line for line in text.splitlines() if line.startswith("| ")]
    for ds in CATALOG.values():
        hits = [r for r in rows if f"`{ds.file}`" in r and r.split("|")[1].strip() == ds.stage]
        assert len(hits) == 1, (ds.stage, ds.file)


def _direct_writes(source: str) -> set[str]:
    """The calls in ``source`` that write a file without the store's writers (store/files.py)."""
    import ast

    methods = {"to_csv", "write_text", "write_bytes", "to_parquet",
               "savez", "savez_compressed", "savefig", "imsave", "tofile"}
    modules = {("np", "save"), ("np", "savetxt"), ("numpy", "save"), ("json", "dump"),
               ("pickle", "dump"), ("shutil", "copy"), ("shutil", "copyfile")}
    found = set()
    for node in ast.walk(ast.parse(source)):
        if not isinstance(node, ast.Call):
            continue
        f = node.func
        if isinstance(f, ast.Attribute):
            if f.attr in methods:
                found.add(f.attr)
            if isinstance(f.value, ast.Name) and (f.value.id, f.attr) in modules:
                found.add(f"{f.value.id}.{f.attr}")
        elif isinstance(f, ast.Name) and f.id == "open":
            mode = node.args[1] if len(node.args) > 1 else next(
                (k.value for k in node.keywords if k.arg == "mode"), None)
            if isinstance(mode, ast.Constant) and set(str(mode.value)) & set("wax+"):
                found.add("open")
    return found


def test_the_writer_check_sees_each_kind_of_write():
    source = ("fig.savefig(p)\nnp.save(p, a)\njson.dump(d, fh)\nopen(p, 'w')\n"
              "frame.to_parquet(p)\nopen(p)\ncatalog.save(out, 'x', a)\n")
    assert _direct_writes(source) == {"savefig", "np.save", "json.dump", "open", "to_parquet"}


def test_stages_models_and_report_write_payloads_only_through_the_store():
    from pathlib import Path

    package = Path(__file__).resolve().parents[1] / "catalyst_cli"
    for folder in ("stages", "report", "models", "pipeline"):
        for path in (package / folder).glob("*.py"):
            assert not _direct_writes(path.read_text()), (path.name, _direct_writes(path.read_text()))

"""`catalyst export` and `catalyst import-dataset`, on real Parquet and real artifacts.

Oracles: the Stage 2 artifact's own trajectory.parquet read with pandas (export), and collect's
dataset.parquet, whose tau and tau_applied the simulated run recorded in its control loop
(import: the torque it reconstructs from the other one with the CAD model must agree).
"""

from __future__ import annotations

import shutil

import numpy as np
import pandas as pd
import pytest

from reliability_tools import CHEAP, in_process

DOF = 3


def _artifact(root, stage, name):
    (path,) = root.glob(f"{stage}/*/{name}")
    return path


@pytest.fixture(scope="module")
def logged(cheap_chain, tmp_path_factory):
    """collect's dataset.parquet from the cheap chain, copied out: what a hardware log holds."""
    root, first, _ = cheap_chain
    assert first["collect"][0] == 0, first["collect"][2]
    folder = tmp_path_factory.mktemp("logged")
    shutil.copy(_artifact(root, "collect", "dataset.parquet"), folder / "dataset.parquet")
    shutil.copy(_artifact(root, "stage2", "trajectory.parquet"), folder / "trajectory.parquet")
    return folder


def _columns(name):
    return [f"{name}{j}" for j in range(1, DOF + 1)]


@pytest.mark.parametrize("fmt", ["csv", "parquet"])
def test_export_writes_the_trajectory_with_units(fmt, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    store = tmp_path / "store"
    code, out, err = in_process(["export", *CHEAP[:2], "--format", fmt, "--quiet"], store)
    assert code == 0, err
    path = tmp_path / out.strip().splitlines()[-1].split(" -> ")[1]
    assert path.name.startswith("trajectory-cubic-") and path.suffix == f".{fmt}"
    got = pd.read_csv(path) if fmt == "csv" else pd.read_parquet(path)
    units = {"q": "rad", "qd": "rad/s", "qdd": "rad/s^2"}
    assert list(got.columns) == ["t [s]"] + [f"{c} [{u}]" for n, u in units.items()
                                             for c in _columns(n)]
    truth = pd.read_parquet(_artifact(store, "stage2", "trajectory.parquet"))
    assert np.array_equal(got.to_numpy(), truth.to_numpy())  # CSV floats round-trip exactly
    dt = np.diff(got["t [s]"].to_numpy())
    np.testing.assert_allclose(dt, 1e-3, rtol=1e-9)  # the trajectory's own 1 kHz
    assert "4001 rows at 1000 Hz" in out
    # a second export reuses the artifact and writes to --out
    code, out, err = in_process(["export", *CHEAP[:2], "--format", fmt, "--out",
                                 str(tmp_path / f"x.{fmt}")], store)
    assert code == 0 and "cached" in out and (tmp_path / f"x.{fmt}").is_file()


@pytest.mark.parametrize("args, message", [
    (["--format", "xls"], "--format 'xls'"),
    (["--out", "/nonexistent-folder/x.csv"], "does not exist"),
    (["trajectory=cubci"], "cubci"),
])
def test_export_bad_input(args, message, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = in_process(["export", CHEAP[0], "trajectory=cubic", *args], tmp_path / "s")
    assert code == 2 and err.startswith("error:") and message in err, err
    assert len(err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == [] or not any(tmp_path.glob("s/stage2/*/meta.json"))
    assert not list(tmp_path.glob("*.csv")) and not list(tmp_path.glob("*.parquet"))


@pytest.mark.parametrize("given", ["tau", "tau_applied"])
def test_import_then_train_on_it(given, logged, tmp_path):
    truth = pd.read_parquet(logged / "dataset.parquet")
    other = "tau_applied" if given == "tau" else "tau"
    log = truth.drop(columns=_columns(other)).assign(current1=0.5)  # an extra column is ignored
    path = tmp_path / "log.parquet"
    log.to_parquet(path)
    store = tmp_path / "store"
    code, out, err = in_process(["import-dataset", str(path), "--quiet"], store)
    assert code == 0, err
    lines = out.strip().splitlines()
    ident = lines[0].split()[1].rstrip(":")
    assert lines[1] == f"train on it with: catalyst train dataset={ident}"
    key = lines[-1].split()[1]
    stored = pd.read_parquet(store / "collect" / key / "dataset.parquet")
    assert list(stored.columns) == list(truth.columns)  # dataset.parquet's own schema
    assert np.array_equal(stored[log.columns.drop("current1")], log.drop(columns="current1"))
    # the missing torque, rebuilt with the CAD bias, is what the control loop recorded
    np.testing.assert_allclose(stored[_columns(other)], truth[_columns(other)], rtol=0,
                               atol=1e-9)
    code, out2, _ = in_process(["import-dataset", str(path), "--quiet"], store)
    assert code == 0 and out2.strip().splitlines()[-1].split()[2] == "cached"
    code, out, err = in_process(["train", *CHEAP, f"dataset={ident}", "--quiet"], store)
    assert code == 0, err
    train_key = out.strip().splitlines()[-1].split()[1]
    code, show, _ = in_process(["show", train_key, "--json"], store)
    assert f'"collect": "{key}"' in show
    assert len(list(store.glob("collect/*/meta.json"))) == 1  # no simulated collect was run


def _damage(kind, frame):
    f = frame.copy()
    if kind == "missing column":
        return f.drop(columns="qdd2"), "missing columns qdd2"
    if kind == "no torque":
        return f.drop(columns=_columns("tau") + _columns("tau_applied")), "missing columns tau1"
    if kind == "text column":
        return f.assign(q1=f.q1.astype(str)), "must be numeric"
    if kind == "NaN":
        f.loc[7, "tau3"] = np.nan
        return f, "column tau3 holds NaN or infinity (first at row 7)"
    if kind == "time reversed":
        return f.assign(t=f.t.to_numpy()[::-1]), "column t must increase"
    if kind == "time uneven":
        t = f.t.to_numpy().copy()
        t[100:] += 0.0004
        return f.assign(t=t), "not evenly spaced"
    if kind == "a fourth joint":
        return f.assign(q4=0.0), "columns q4 name joints"
    if kind == "degrees":
        return f.assign(q2=np.degrees(f.q2)), "angles must be in rad"
    if kind == "one row":
        return f.iloc[:1], "at least 2"
    raise AssertionError(kind)


@pytest.mark.parametrize("kind", ["missing column", "no torque", "text column", "NaN",
                                  "time reversed", "time uneven", "a fourth joint", "degrees",
                                  "one row", "not parquet", "absent", "wrong robot"])
def test_import_refuses_bad_files(kind, logged, tmp_path):
    frame = pd.read_parquet(logged / "dataset.parquet")
    path = tmp_path / "bad.parquet"
    args = []
    if kind == "not parquet":
        path.write_bytes(b"PAR1" + bytes(range(256)))  # Parquet's magic, then damage
        message = "not a readable Parquet file"
    elif kind == "absent":
        path = tmp_path / "absent.parquet"
        message = "no such file"
    elif kind == "wrong robot":
        frame.to_parquet(path)
        args, message = ["--robot", "yaw_pitch_pitch_pitch"], "missing columns q4"
    else:
        damaged, message = _damage(kind, frame)
        damaged.to_parquet(path)
    store = tmp_path / "store"
    code, out, err = in_process(["import-dataset", str(path), *args], store)
    assert code == 2, (code, err)
    assert err.startswith("error:") and len(err.strip().splitlines()) == 1, err
    assert message in err, err
    assert not store.exists() or not any(store.rglob("meta.json"))


def test_train_on_an_unregistered_dataset_is_bad_input(tmp_path):
    code, _, err = in_process(["train", *CHEAP, "dataset=0123456789abcdef"], tmp_path / "s")
    assert code == 2 and "import-dataset" in err, err
    code, _, err = in_process(["train", *CHEAP, "dataset=nothex"], tmp_path / "s")
    assert code == 2 and "16 hex digits" in err, err


@pytest.mark.parametrize("command", ["table", "reproduce"])
def test_table_and_reproduce_refuse_an_imported_dataset(command, tmp_path):
    code, _, err = in_process([command, CHEAP[0], "dataset=0123456789abcdef"], tmp_path / "s")
    assert code == 2 and "selects one imported log" in err, err
    assert not (tmp_path / "s").exists() or not any((tmp_path / "s").rglob("meta.json"))

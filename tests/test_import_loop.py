"""The hardware loop closed: `catalyst export` → a controller plays the trajectory on the arm and
logs it → `catalyst import-dataset` → `catalyst train`, with the arm a real MuJoCo plant.

Oracles: closed-form derivatives (the differentiator), the log the plant recorded (what import
must store, or derive within a stated tolerance), the README's round-trip block (the log form a
user is told to write), and the store's own meta.json files (what train read).
"""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from reliability_tools import TINY, in_process

DOF = 3
EXPORT = (TINY, "trajectory=cubic")
IMPORT = (TINY, "stage1.c_max=2")  # the overrides the training will run with
UNITS = {"t": "s", "q": "rad", "qd": "rad/s", "qdd": "rad/s^2", "tau": "N m", "tau_applied": "N m"}
README = Path(__file__).resolve().parents[1] / "README.md"


def _columns(name):
    return ["t"] if name == "t" else [f"{name}{j}" for j in range(1, DOF + 1)]


def _unit(column):
    return UNITS[re.sub(r"[0-9]+$", "", column)]


def _export_names(frame):
    return frame.rename(columns={c: f"{c} [{_unit(c)}]" for c in frame})


@pytest.fixture(scope="module")
def played(tmp_path_factory):
    """`catalyst export --format csv` of a tiny cubic trajectory, played on the plant under the
    controller collect uses: (store, the exported file, the log the arm recorded, as collect's
    dataset.parquet names it)."""
    from catalyst_cli.config import compose
    from catalyst_cli.configured import cad_model, make_plant
    from catalyst_cli.sim import run_computed_torque

    folder = tmp_path_factory.mktemp("loop")
    store = folder / "store"
    code, out, err = in_process(["export", *EXPORT, "--format", "csv", "--out",
                                 str(folder / "exported") + "/", "--quiet"], store)
    assert code == 0, err
    exported = Path(out.strip().splitlines()[-1].split(" -> ")[1])
    traj = pd.read_csv(exported)
    cfg = compose(EXPORT)
    ref = {b: traj[[f"{c} [{UNITS[b]}]" for c in _columns(b)]].to_numpy() for b in ("q", "qd", "qdd")}
    run = run_computed_torque(make_plant(cfg), cad_model(cfg), ref["q"], ref["qd"], ref["qdd"],
                              kp=cfg.collect.kp, kd=cfg.collect.kd, dt=1e-3,
                              rng=np.random.default_rng(7), range_margin=cfg.collect.range_margin)
    log = {"t": traj["t [s]"].to_numpy()}
    for b in ("q", "qd", "qdd", "tau", "tau_applied"):
        log.update({c: run[b][:, j] for j, c in enumerate(_columns(b))})
    return store, exported, pd.DataFrame(log)


def _import(path, store, *args):
    code, out, err = in_process(["import-dataset", str(path), *args], store)
    return code, out, err


def _stored(store, out):
    key = out.strip().splitlines()[-1].split()[1]
    return key, pd.read_parquet(store / "collect" / key / "dataset.parquet")


def _meta(store, stage, key):
    import json

    return json.loads((store / stage / key / "meta.json").read_text())


def _readme_log_header() -> list[str]:
    """The column header of the log the README's round trip tells the user to write."""
    text = README.read_text()
    block = re.search(r"```\n(catalyst export[^`]*?)```", text)
    assert block, "the README has no round-trip block beginning `catalyst export`"
    header = [ln for ln in block.group(1).splitlines() if ln.lstrip("# ").startswith("t [s],")]
    assert header, "the README's round trip does not show the log's columns"
    return [c.strip() for c in header[0].lstrip("# ").split(",")]


# -- the round trip ------------------------------------------------------------------------------
def test_round_trip_export_log_import_train(played, tmp_path):
    """export (csv) → the arm's log in the README's form (q and tau_applied, float32 time stamps,
    export's column names, CSV) → import with overrides → the printed train command, run as is."""
    store, exported, recorded = played
    header = _readme_log_header()
    assert any(c.startswith("tau_applied1") for c in header), header  # what hardware gives
    names = {f"{c} [{_unit(c)}]": c for c in recorded}
    log = pd.DataFrame({h: recorded[names[h]] for h in header})
    log["t [s]"] = log["t [s]"].astype(np.float32)  # a logger's float32 clock
    path = tmp_path / "arm.log"  # CSV, found by content: no suffix says so
    log.to_csv(path, index=False)
    code, out, err = _import(path, store, *IMPORT)
    assert code == 0, err
    lines = out.strip().splitlines()
    ident = lines[0].split()[1].rstrip(":")
    hint = next(ln for ln in lines if ln.startswith("train on it with: "))
    assert hint == f"train on it with: catalyst train dataset={ident} {' '.join(IMPORT)}"
    key, stored = _stored(store, out)
    assert f"collect {key} dataset={ident}: built" in err  # labelled as the imported dataset
    assert "trajectory=" not in err, err
    # the derived velocity is the arm's own, to the noise of its encoder (1e-4 rad)
    inner = slice(100, -100)
    qd = recorded[_columns("qd")].to_numpy()[inner]
    assert np.abs(stored[_columns("qd")].to_numpy()[inner] - qd).max() < 0.03 * np.abs(qd).max()
    code, out, err = in_process(shlex.split(hint.removeprefix("train on it with: catalyst ")),
                                store)
    assert code == 0, err
    train_key = out.strip().splitlines()[-1].split()[1]
    meta = _meta(store, "train", train_key)
    assert meta["inputs"]["collect"] == key
    assert meta["config"]["train"]["max_iter"] == 30  # experiment=tiny was carried forward
    assert f"train {train_key} dataset={ident} seed=0: built" in err and "trajectory=" not in err
    assert len(list(store.glob("collect/*/meta.json"))) == 1  # nothing simulated for it
    code, out, _ = in_process(["ls", "collect"], store)
    assert code == 0 and f"dataset={ident}" in out, out


# -- what import reads ---------------------------------------------------------------------------
@pytest.mark.parametrize("form", ["csv, export's names", "parquet, export's names", "csv, bare"])
def test_import_reads_csv_or_parquet_by_content(form, played, tmp_path):
    _, _, recorded = played
    fmt, names = form.split(", ")
    log = _export_names(recorded) if names == "export's names" else recorded
    # the suffix names the other format: the content decides
    path = tmp_path / ("log.parquet" if fmt == "csv" else "log.csv")
    log.to_csv(path, index=False, float_format="%.17g") if fmt == "csv" else log.to_parquet(path)
    store = tmp_path / "store"
    code, out, err = _import(path, store, "--quiet")
    assert code == 0, err
    _, stored = _stored(store, out)
    assert list(stored.columns) == list(recorded.columns)
    assert np.array_equal(stored.to_numpy(), recorded.to_numpy())


@pytest.mark.parametrize("column, unit, expected", [
    ("q2", "deg", "rad"), ("tau_applied1", "mNm", "N m"), ("t", "ms", "s"), ("qdd3", "rad/s",
                                                                             "rad/s^2")])
def test_a_unit_other_than_exports_is_refused(column, unit, expected, played, tmp_path):
    _, _, recorded = played
    log = _export_names(recorded)
    log = log.rename(columns={f"{column} [{_unit(column)}]": f"{column} [{unit}]"})
    path = tmp_path / "log.csv"
    log.to_csv(path, index=False)
    store = tmp_path / "store"
    code, _, err = _import(path, store)
    assert code == 2 and err.startswith("error:") and len(err.strip().splitlines()) == 1, err
    assert f"column '{column} [{unit}]'" in err and f"in {expected}" in err, err
    assert not store.exists() or not any(store.rglob("meta.json"))


# -- q̇ and q̈ from q ------------------------------------------------------------------------------
def test_differentiator_matches_the_closed_form():
    """A sum of sines at 1 kHz, well inside the 20 Hz pass band: q̇ and q̈ within 1e-3 of their
    peaks, 0.2 s (four time constants of the filter) away from the ends."""
    from catalyst_cli.core.differentiate import DEFAULT_CUTOFF_HZ, derivatives

    dt = 1e-3
    t = np.arange(0.0, 4.0 + dt / 2, dt)
    parts = [(0.8, 0.3, 0.1), (0.3, 1.1, 1.0), (0.1, 2.7, 2.0)]  # amplitude, Hz, phase
    x = sum(a * np.sin(2 * np.pi * f * t + p) for a, f, p in parts)
    xd = sum(a * 2 * np.pi * f * np.cos(2 * np.pi * f * t + p) for a, f, p in parts)
    xdd = sum(-a * (2 * np.pi * f) ** 2 * np.sin(2 * np.pi * f * t + p) for a, f, p in parts)
    two = np.column_stack([x, -2 * x])  # columns are joints, each differentiated alone
    got_d, got_dd = derivatives(two, dt, DEFAULT_CUTOFF_HZ)
    inner = slice(200, -200)
    for j, scale in enumerate([1.0, -2.0]):
        assert np.abs(got_d[inner, j] - scale * xd[inner]).max() < 1e-3 * np.abs(scale * xd).max()
        assert np.abs(got_dd[inner, j] - scale * xdd[inner]).max() < 1e-3 * np.abs(
            scale * xdd).max()
    # encoder-level noise (1e-4 rad) stays out of q̈: within 5 % of its peak
    noisy = x + np.random.default_rng(0).normal(0.0, 1e-4, len(x))
    _, dd = derivatives(noisy, dt, DEFAULT_CUTOFF_HZ)
    assert np.abs(dd[inner] - xdd[inner]).max() < 0.05 * np.abs(xdd).max()
    with pytest.raises(ValueError, match="Nyquist"):
        derivatives(x, dt, 500.0)


@pytest.mark.parametrize("given", ["q", "q, qd"])
def test_missing_qd_qdd_are_derived_and_recorded(given, played, tmp_path):
    _, _, recorded = played
    keep = [c for b in ("t", *given.split(", "), "tau_applied") for c in _columns(b)]
    path = tmp_path / "log.csv"
    _export_names(recorded[keep]).to_csv(path, index=False, float_format="%.17g")
    store = tmp_path / "store"
    code, out, err = _import(path, store, "--quiet")
    assert code == 0, err
    derived = ["qd", "qdd"] if given == "q" else ["qdd"]
    assert f"derived {' and '.join(derived)} from q" in out and "20 Hz" in out
    key, stored = _stored(store, out)
    summary = _meta(store, "collect", key)["summary"]
    assert summary["derived"] == derived and summary["derivative_cutoff_hz"] == 20.0
    inner = slice(100, -100)
    for block in ("q", "qd"):
        if block in given:  # given blocks are stored as logged
            assert np.array_equal(stored[_columns(block)], recorded[_columns(block)])
    from catalyst_cli.core.differentiate import derivatives

    qd, qdd = derivatives(recorded[_columns("q")].to_numpy(), 1e-3, 20.0)
    np.testing.assert_allclose(stored[_columns("qdd")], qdd, rtol=0, atol=1e-9)
    if given == "q":
        np.testing.assert_allclose(stored[_columns("qd")], qd, rtol=0, atol=1e-9)
    # the arm's measured acceleration (noisy: 0.05 rad/s^2, and the feedback's response to the
    # encoder noise) to within 5 % in RMS
    true = recorded[_columns("qdd")].to_numpy()[inner]
    err = stored[_columns("qdd")].to_numpy()[inner] - true
    assert np.sqrt((err ** 2).mean()) < 0.05 * np.sqrt((true ** 2).mean())
    # another cutoff is another artifact, and is recorded
    code, out2, err = _import(path, store, "dataset_cutoff_hz=10", "--quiet")
    assert code == 0, err
    key2, _ = _stored(store, out2)
    assert key2 != key and _meta(store, "collect", key2)["summary"]["derivative_cutoff_hz"] == 10
    assert "dataset_cutoff_hz=10" in out2  # and the train command gets it too
    code, _, err = _import(path, store, "dataset_cutoff_hz=600")
    assert code == 2 and "dataset_cutoff_hz=600" in err and "Nyquist" in err, err


# -- time stamps ---------------------------------------------------------------------------------
def _stamps(kind, t):
    rng = np.random.default_rng(3)
    if kind == "float32":
        return t.astype(np.float32)
    if kind == "jitter 50 us":
        return t + rng.uniform(-50e-6, 50e-6, len(t))
    if kind == "float32 with jitter":
        return (t + rng.uniform(-20e-6, 20e-6, len(t))).astype(np.float32)
    if kind == "a dropped sample":
        return np.delete(t, 1000)
    if kind == "a second rate":
        return np.where(t < 2.0, t, 2.0 + (t - 2.0) * 1.05)
    if kind == "20 % jitter":
        return t + rng.uniform(-200e-6, 200e-6, len(t))
    raise AssertionError(kind)


@pytest.mark.parametrize("kind", ["float32", "jitter 50 us", "float32 with jitter"])
def test_a_loggers_time_stamps_are_accepted(kind, played, tmp_path):
    _, _, recorded = played
    log = recorded.assign(t=_stamps(kind, recorded.t.to_numpy()))
    path = tmp_path / "log.parquet"
    log.to_parquet(path)
    store = tmp_path / "store"
    code, out, err = _import(path, store, "--quiet")
    assert code == 0, err
    key, stored = _stored(store, out)
    dt = np.diff(stored.t.to_numpy())
    np.testing.assert_allclose(dt, 1e-3, rtol=1e-6)  # stored on the even grid the stages assume
    assert _meta(store, "collect", key)["summary"]["rate_hz"] == pytest.approx(1000.0, rel=1e-5)


@pytest.mark.parametrize("kind, message", [("a dropped sample", "not evenly spaced"),
                                           ("20 % jitter", "not evenly spaced"),
                                           ("a second rate", "drifts from one rate")])
def test_uneven_time_stamps_are_refused(kind, message, played, tmp_path):
    _, _, recorded = played
    t = _stamps(kind, recorded.t.to_numpy())
    log = recorded.iloc[:len(t)].assign(t=t)
    path = tmp_path / "log.parquet"
    log.to_parquet(path)
    store = tmp_path / "store"
    code, _, err = _import(path, store)
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1, err
    assert not store.exists() or not any(store.rglob("meta.json"))


# -- the train command it prints -----------------------------------------------------------------
def test_the_hint_carries_robot_and_overrides_and_refuses_dataset(played, tmp_path):
    _, _, recorded = played
    path = tmp_path / "log.parquet"
    recorded.to_parquet(path)
    store = tmp_path / "store"
    code, out, err = _import(path, store, "experiment=tiny", "--robot", "yaw_pitch_pitch",
                             "--quiet")
    assert code == 0, err
    ident = out.split()[1].rstrip(":")
    assert (f"train on it with: catalyst train dataset={ident} experiment=tiny "
            f"robot=yaw_pitch_pitch") in out
    code, _, err = _import(path, store, "dataset=0123456789abcdef")
    assert code == 2 and "sets dataset= itself" in err, err
    code, _, err = _import(path, store, "robot=panda", "--robot", "yaw_pitch_pitch")
    assert code == 2 and "two robots" in err, err


# -- export's --out ------------------------------------------------------------------------------
def test_export_out_folder_and_suffix(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    store = tmp_path / "store"
    code, out, err = in_process(["export", *EXPORT, "--out", "new/", "--quiet"], store)
    assert code == 0, err
    written = list((tmp_path / "new").iterdir())
    assert len(written) == 1 and written[0].name.startswith("trajectory-cubic-")
    assert written[0].suffix == ".csv"
    # a suffix naming the other format is refused, and nothing is written
    code, _, err = in_process(["export", *EXPORT, "--out", "x.csv", "--format", "parquet"],
                              store)
    assert code == 2 and "--out x.csv" in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "x.csv").exists()
    # without --format, the suffix chooses
    code, _, err = in_process(["export", *EXPORT, "--out", "x.parquet", "--quiet"], store)
    assert code == 0 and (tmp_path / "x.parquet").read_bytes()[:4] == b"PAR1", err
    code, _, err = in_process(["export", *EXPORT, "--out", "no/such/", "--quiet"], store)
    assert code == 2 and "does not exist" in err, err


def test_imported_data_is_labelled_as_its_dataset(played, tmp_path):
    """A log in collect's own form (which import always read): its progress line and its `ls` row
    name the dataset, not the default trajectory no one ran."""
    _, _, recorded = played
    path = tmp_path / "log.parquet"
    recorded.to_parquet(path)
    store = tmp_path / "store"
    code, out, err = _import(path, store)
    assert code == 0, err
    ident = out.split()[1].rstrip(":")
    key = out.strip().splitlines()[-1].split()[1]
    assert f"collect {key} dataset={ident}: built" in err and "trajectory=" not in err, err
    code, out, _ = in_process(["ls"], store)
    assert code == 0 and f"dataset={ident}" in out, out


def test_a_file_neither_csv_nor_parquet_is_refused(tmp_path):
    path = tmp_path / "log.csv"
    path.write_bytes(bytes(range(256)) * 4)
    store = tmp_path / "store"
    code, _, err = _import(path, store)
    assert code == 2 and "neither a Parquet file nor readable CSV" in err, err
    assert len(err.strip().splitlines()) == 1 and not store.exists()


def test_the_hint_quotes_what_a_shell_would_read(played, tmp_path):
    _, _, recorded = played
    path = tmp_path / "log.csv"
    recorded.to_csv(path, index=False, float_format="%.17g", encoding="utf-8-sig")  # a BOM
    code, out, err = _import(path, tmp_path / "store", "table.datasets=[cubic]", "--quiet")
    assert code == 0, err
    assert out.splitlines()[1].endswith(" 'table.datasets=[cubic]'"), out


def test_the_cutoff_moves_only_imported_keys(tmp_path):
    """dataset_cutoff_hz enters an imported collect's key, and no simulated artifact's."""
    def key(*args):
        code, out, err = in_process(["config", *args], tmp_path / "store")
        assert code == 0, err
        return out.strip().splitlines()[-1]

    for stage in ("collect", "train"):
        assert key(stage, TINY) == key(stage, TINY, "dataset_cutoff_hz=5")
    imported = (TINY, "dataset=0123456789abcdef")
    assert key("collect", *imported) != key("collect", *imported, "dataset_cutoff_hz=5")

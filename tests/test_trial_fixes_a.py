"""What a new user's first real-arm trial ran into: a log's `[Nm]` refused as another unit, `ls`
saying `dataset=<id>` twice, the README's round trip exporting at another size than it trains,
and `export --out newdir` writing a suffix-less CSV file.

Oracles: the log written here (what import must store, unconverted), the README itself, and the
files on disk after each command.
"""

from __future__ import annotations

import json
import re
import shlex
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from reliability_tools import CHEAP, TINY, in_process

DOF = 3
README = Path(__file__).resolve().parents[1] / "README.md"


def _log(units: dict[str, str | list[str]]) -> pd.DataFrame:
    """A 1 kHz, 1 s log of the 3-joint arm inside its range (q = 0.1 sin(...) rad), with
    export's column names and the given bracketed unit per block (or per joint: a list)."""
    t = np.arange(1000) * 1e-3
    columns = {f"t [{units['t']}]": t}
    for name in ("q", "qd", "qdd", "tau_applied"):
        given = units[name]
        for j in range(1, DOF + 1):
            w = 2 * np.pi * 0.5 * j
            value = {"q": 0.1 * np.sin(w * t), "qd": 0.1 * w * np.cos(w * t),
                     "qdd": -0.1 * w * w * np.sin(w * t), "tau_applied": 0.5 * j + 0.2 * t}[name]
            unit = given[j - 1] if isinstance(given, list) else given
            columns[f"{name}{j} [{unit}]"] = value
    return pd.DataFrame(columns)


EXPORTS = {"t": "s", "q": "rad", "qd": "rad/s", "qdd": "rad/s^2", "tau_applied": "N m"}


def _import(tmp_path, units):
    log = _log({**EXPORTS, **units})
    path = tmp_path / "log.csv"
    log.to_csv(path, index=False, float_format="%.17g")
    store = tmp_path / "store"
    code, out, err = in_process(["import-dataset", str(path), "--quiet"], store)
    return log, store, code, out, err


# -- 1. a unit in any usual spelling -------------------------------------------------------------
@pytest.mark.parametrize("units", [  # one spelling per joint's column
    {"tau_applied": ["Nm", "N·m", "N*m"], "qd": ["rad s^-1", "rad·s⁻¹", "rad/sec"],
     "qdd": ["rad/s²", "rad s^-2", "rad/s/s"]},
    {"tau_applied": ["N.m", "N m", "N⋅m"], "qdd": ["rad/s2", "rad s**-2", "rad/(s^2)"],
     "t": "sec"},
], ids=["first", "second"])
def test_import_takes_every_usual_spelling_of_exports_units(units, tmp_path):
    log, store, code, out, err = _import(tmp_path, units)
    assert code == 0, err
    key = out.strip().splitlines()[-1].split()[1]
    stored = pd.read_parquet(store / "collect" / key / "dataset.parquet")
    # stored as logged: a spelling is not a conversion
    for block in ("qd", "qdd", "tau_applied"):
        np.testing.assert_array_equal(
            stored[[f"{block}{j}" for j in (1, 2, 3)]].to_numpy(),
            log[[c for c in log if c.split()[0].rstrip("123") == block]].to_numpy())


@pytest.mark.parametrize("block, unit, expected", [
    ("tau_applied", "mNm", "N m"), ("q", "deg", "rad"), ("qdd", "rad/s", "rad/s^2"),
    ("t", "ms", "s"),
])
def test_a_genuinely_different_unit_is_still_refused(block, unit, expected, tmp_path):
    _, store, code, _, err = _import(tmp_path, {block: unit})
    column = "t" if block == "t" else f"{block}1"
    assert code == 2 and err.startswith("error:") and len(err.strip().splitlines()) == 1, err
    assert f"column '{column} [{unit}]'" in err and f"in {expected}" in err, err
    assert not store.exists() or not any(store.rglob("meta.json"))


def test_unit_spellings_are_read_as_products_of_powers():
    from catalyst_cli.stages.log_units import parse, same_unit

    assert parse("N m") == parse("Nm") == parse("m N") == parse("N-m") == {"N": 1, "m": 1}
    for spelling in ("rad/s^2", "rad/s²", "rad s^-2", "rad·s⁻²", "rad/s/s", "rad/s2",
                     "rad s**-2", "rad/(s^2)", "rad / s ^ 2", "rad.s-2"):
        assert same_unit(spelling, "rad/s^2"), spelling
    for other in ("rad/s", "rad s^2", "Rad/s^2", "deg/s^2", "rad/(s^2", "rad s^-2)", "rad//s^2",
                  "rad/", "2 rad/s^2", "1/s", ""):
        assert not same_unit(other, "rad/s^2"), other
    for other in ("mNm", "kN m", "N mm", "N", "Nm/rad", "NM"):
        assert not same_unit(other, "N m"), other
    assert same_unit("m/s²", "m/s^2") and not same_unit("Nm", "N")  # a slide joint's units


# -- 2. ls says dataset=<id> once ------------------------------------------------------------------
def test_ls_shows_an_imported_dataset_once_and_json_keeps_it(tmp_path):
    _, store, code, out, err = _import(tmp_path, {})
    assert code == 0, err
    ident = out.split()[1].rstrip(":")
    key = out.strip().splitlines()[-1].split()[1]
    code, listed, err = in_process(["ls", "collect"], store)
    assert code == 0, err
    (row,) = [ln for ln in listed.splitlines() if key in ln]
    assert row.count(f"dataset={ident}") == 1, row
    assert "rows=1000" in row  # the rest of the summary is still there
    code, listed, err = in_process(["ls", "collect", "--json"], store)
    assert code == 0, err
    (entry,) = [r for r in json.loads(listed) if r["key"] == key]
    assert f"dataset={ident}" in entry["summary"]  # --json unchanged


# -- 3. the README's round trip at one size ----------------------------------------------------------
def test_readme_round_trip_gives_export_import_and_train_the_same_overrides():
    block = re.search(r"```\n(catalyst export[^`]*?)```", README.read_text())
    assert block, "the README has no round-trip block beginning `catalyst export`"
    overrides = {}
    for line in block.group(1).splitlines():
        words = shlex.split(line.split("#")[0])
        if words[:1] == ["catalyst"]:
            # what selects the data differs by design: the trajectory out, the dataset back in
            overrides[words[1]] = sorted(w for w in words[2:] if "=" in w and not w.startswith(
                ("trajectory=", "dataset=")))
    assert set(overrides) == {"export", "import-dataset", "train"}, overrides
    assert overrides["export"] == overrides["import-dataset"] == overrides["train"], overrides


# -- 4. export --out without a suffix --------------------------------------------------------------
@pytest.mark.parametrize("fmt, suggested", [(None, "newdir2.csv"), ("parquet", "newdir2.parquet")])
def test_export_refuses_an_out_that_is_neither_folder_nor_file(fmt, suggested, tmp_path,
                                                               monkeypatch):
    monkeypatch.chdir(tmp_path)
    args = ["export", *CHEAP[:2], "--out", "newdir2"] + (["--format", fmt] if fmt else [])
    code, out, err = in_process(args, tmp_path / "store")
    assert code == 2 and err.startswith("error:") and len(err.strip().splitlines()) == 1, err
    assert "--out newdir2" in err and "newdir2/" in err and suggested in err, err
    assert list(tmp_path.iterdir()) == []  # no file, no store, no Stage 2 built


def test_export_out_an_existing_folder_or_a_suffixed_file_still_works(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "newdir2").mkdir()
    store = tmp_path / "store"
    code, _, err = in_process(["export", TINY, "trajectory=cubic", "--out", "newdir2", "--quiet"],
                              store)
    assert code == 0, err
    (written,) = (tmp_path / "newdir2").iterdir()
    assert written.name.startswith("trajectory-cubic-") and written.suffix == ".csv"
    code, _, err = in_process(["export", TINY, "trajectory=cubic", "--out", "newdir3.csv",
                               "--quiet"], store)
    assert code == 0 and (tmp_path / "newdir3.csv").is_file(), err

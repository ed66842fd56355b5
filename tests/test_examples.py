"""Every script in examples/ runs, as a user runs it, at tiny sizes, on real artifacts.

Each is a separate process in a scratch folder over a copy of a session store. Oracles: the
evaluate artifact's metrics.parquet (for the nRMSE the plotting example computes from the
series), the Stage 2 artifacts' meta.json (for the sweep's plotted points).
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import matplotlib.image
import numpy as np
import pandas as pd
import pytest

from reliability_tools import CHEAP, env_for

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def run_example(name: str, args, root: Path, cwd: Path) -> dict:
    proc = subprocess.run([sys.executable, str(EXAMPLES / name), *args], cwd=cwd,
                          env=env_for(root), capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


def copy_store(src: Path, dst: Path, stages) -> Path:
    for stage in stages:
        shutil.copytree(src / stage, dst / stage, ignore=shutil.ignore_patterns(".locks"))
    return dst


def png_shape(path: Path) -> tuple:
    return matplotlib.image.imread(path).shape


def test_every_example_has_a_test():
    scripts = {p.name for p in EXAMPLES.glob("*.py") if not p.name.startswith("_")}
    assert scripts == {"feedforward_loop.py", "plot_evaluation.py", "ws_sweep.py"}


def test_feedforward_in_a_1khz_loop(cheap_chain, tmp_path):
    root, first, _ = cheap_chain
    assert first["train"][0] == 0, first["train"][2]
    (model,) = root.glob("train/*/model.npz")
    shutil.copy(model, tmp_path / "model.npz")
    out = run_example("feedforward_loop.py", ["--model", "model.npz", "--seconds", "1",
                                               CHEAP[0]], tmp_path / "store", tmp_path)
    assert out["steps"] == 1000 and out["control_hz"] == 1000
    for key in ("tracking_rms_rad", "tracking_rms_rad_cad_only"):
        rms = np.asarray(out[key])
        assert rms.shape == (3,) and np.all(np.isfinite(rms)), out
        assert np.all(rms < 0.5), out  # the loop stays on the reference (no divergence)
    lat = out["latency_us"]
    assert 0 < lat["median"] <= lat["p99"] <= lat["max"], lat
    print(f"Feedforward latency per call: median {lat['median']:.1f} us, p99 {lat['p99']:.1f} "
          f"us (budget {lat['budget']:.0f} us)")


def test_plot_evaluation_series(cheap_chain, tmp_path):
    root, first, _ = cheap_chain
    assert first["evaluate"][0] == 0, first["evaluate"][2]
    (series,) = root.glob("evaluate/*/series.parquet")
    shutil.copy(series, tmp_path / "series.parquet")
    out = run_example("plot_evaluation.py", ["--series", "series.parquet", "--out", "ev.png"],
                      tmp_path / "store", tmp_path)
    assert png_shape(tmp_path / "ev.png")[:2] == (600, 1200)
    metrics = pd.read_parquet(series.parent / "metrics.parquet")
    rows = metrics[(metrics.reference == out["reference"]) & (metrics.joint > 0)]
    expected = dict(zip(rows.joint.astype(str), rows.torque_nrmse))
    assert expected.keys() == out["torque_nrmse"].keys()
    for j, v in expected.items():
        assert out["torque_nrmse"][j] == pytest.approx(v, rel=1e-9)


def test_ws_sweep_plot(tiny_reference, tmp_path):
    store = copy_store(tiny_reference.root, tmp_path / "store", ("stage1", "stage2"))
    out = run_example("ws_sweep.py", ["--w-s", "0,2.0", "--out", "ws.png", "experiment=tiny"],
                      store, tmp_path)
    assert png_shape(tmp_path / "ws.png")[:2] == (350, 500)
    assert [p["w_s"] for p in out["points"]] == [0.0, 2.0]
    for p in out["points"]:
        meta = json.loads((store / "stage2" / p["key"] / "meta.json").read_text())
        assert meta["config"]["trajectory"]["w_s"] == p["w_s"]
        assert p["align_rmse"] == meta["summary"]["align_rmse"]
        assert p["paper_align_rmse"] == {0.0: 0.081, 2.0: 0.144}[p["w_s"]]

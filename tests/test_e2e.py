"""The main job end to end: `catalyst reproduce experiment=tiny` in a real process builds every
artifact and every table cell, finite; a second run is all cache hits.

The reproduction runs once per session (the `tiny_reference` fixture, shared with the
reliability tests); these tests only read it.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from reliability_tools import (LINE, TINY, artifact_dirs, copy_store, run_cli, source_note,
                               temporaries)

from catalyst_cli.config import compose
from catalyst_cli.pipeline.base import Job
from catalyst_cli.stages.evaluate import RUN_METRICS, SERIES, metrics_from_series
from catalyst_cli.pipeline.runner import Runner
from catalyst_cli.store import Store

FIGURES = ("fig3a", "fig3b", "fig3c", "fig5", "fig6")
DATASETS = ("catalyst", "spread", "ill_centered", "chirp", "cubic")


@pytest.fixture(scope="module")
def ref(tiny_reference):
    return tiny_reference


@pytest.fixture(scope="module")
def waves(ref):
    """stage -> keys of every artifact the reproduction needs (reproduce.plan, computed once
    per session next to the run)."""
    return ref.info["waves"]


def _table_dir(ref) -> Path:
    line = LINE.match(ref.info["stdout"].strip().splitlines()[-1])
    return Path(line["path"])


def test_reproduction_runs_and_publishes_the_report(ref):
    # The wall time is recorded, not asserted (measured on 2 cores under load: 25-50 s).
    print(f"tiny reproduction: {ref.info['wall_s']:.1f} s wall")
    lines = ref.info["stdout"].strip().splitlines()
    last = LINE.match(lines[-1])
    published = ref.root / "report" / f"tiny-yaw_pitch_pitch-{last['key']}"
    assert lines[-2] == f"report {published}"
    assert (ref.root / "report" / "latest").resolve() == published
    assert last and last["stage"] == "table" and last["state"] == "built"
    assert "Traceback" not in ref.info["stderr"]


def test_every_planned_artifact_exists_and_verifies(ref, waves):
    store = Store(ref.root)
    planned = {(s, k) for s, jobs in waves.items() for k in jobs}
    # tiny: one seed; 5 datasets; stage2 also has the Fig. 6 w_s sweep (w_s = 0.2 is catalyst's);
    # no diagnose: the support diagnostics are beyond the paper (table.diagnostics=false)
    assert {s: len(j) for s, j in waves.items() if j} == {
        "stage1": 1, "stage2": 7, "collect": 5, "train": 5, "evaluate": 10, "table": 1}
    assert set(artifact_dirs(ref.root)) == planned, source_note()
    assert {store.status(s, k) for s, k in planned} == {"ok"}
    assert temporaries(ref.root) == []


@pytest.mark.parametrize("name", ["table1.csv", "table2.csv"])
def test_table_cells_exist_and_are_finite(ref, name):
    table = pd.read_csv(ref.root / "report" / "latest" / name)
    assert list(table.dataset) == list(DATASETS)
    for col in ("torque_error", "tracking_error", "fb_torque_pct", "paper_torque_error",
                "paper_tracking_error", "paper_fb_torque_pct"):
        values = table[col].to_numpy(dtype=float)
        assert np.isfinite(values).all(), (col, values)
    assert (table.torque_error > 0).all() and (table.fb_torque_pct.between(0, 100)).all()


def test_table_cells_equal_the_stored_metrics(ref, waves):
    """Each Table I/II cell is the mean over the references of the stored joint-0 metric."""
    runner = Runner(Store(ref.root))
    for number, case in ((1, "case1"), (2, "case2")):
        table = pd.read_csv(ref.root / "report" / "latest" / f"table{number}.csv").set_index("dataset")
        for dataset in DATASETS:
            key = runner.key(Job("evaluate", (TINY, f"trajectory={dataset}", f"evaluate={case}",
                                              "seed=0")))
            assert key in waves["evaluate"]
            metrics = pd.read_parquet(ref.root / "evaluate" / key / "metrics.parquet")
            joint0 = metrics[metrics.joint == 0]
            assert table.loc[dataset, "torque_error"] == pytest.approx(
                joint0.torque_nrmse.mean(), rel=1e-12)
            assert table.loc[dataset, "fb_torque_pct"] == pytest.approx(
                joint0.c_fb_pct.mean(), rel=1e-12)


def test_per_joint_table_is_finite(ref):
    per_joint = pd.read_csv(ref.root / "report" / "latest" / "per_joint.csv")
    assert set(per_joint.case) == {"case1", "case2"} and set(per_joint.dataset) == set(DATASETS)
    assert set(per_joint.joint) == {1, 2, 3}
    assert np.isfinite(per_joint.select_dtypes("number").to_numpy()).all()


@pytest.mark.parametrize("figure", FIGURES)
def test_figures_are_non_empty_png_and_pdf(ref, figure):
    png = (ref.root / "report" / "latest" / f"{figure}.png").read_bytes()
    pdf = (ref.root / "report" / "latest" / f"{figure}.pdf").read_bytes()
    assert png.startswith(b"\x89PNG\r\n\x1a\n") and len(png) > 5000
    assert pdf.startswith(b"%PDF-") and len(pdf) > 2000
    assert b"/CreationDate" not in pdf  # reruns give byte-identical figures


def test_report_lists_every_artifact_key(ref, waves):
    text = (ref.root / "report" / "latest" / "REPORT.md").read_text()
    for stage in ("stage1", "stage2", "collect", "train", "evaluate"):
        for key in waves[stage]:
            assert f"| {stage} | `{key}` |" in text
    for figure in FIGURES:
        assert f"]({figure}.png)" in text


def test_report_folder_is_a_copy_of_the_table_artifact(ref):
    table = _table_dir(ref)
    meta = json.loads((table / "meta.json").read_text())
    assert json.loads((ref.root / "report" / "latest" / "meta.json").read_text()) == meta
    for name in meta["files"]:
        assert (ref.root / "report" / "latest" / name).read_bytes() == (table / name).read_bytes(), name


def test_metrics_recomputed_from_stored_series_equal_stored_metrics(ref, waves):
    dof = len(compose((TINY,)).robot.q_min)
    for key in waves["evaluate"]:
        folder = ref.root / "evaluate" / key
        frame = pd.read_parquet(folder / "series.parquet")
        series = {}
        for name, part in frame.groupby("reference", sort=False):
            series[name] = {s: np.ascontiguousarray(part[[f"{s}{j}" for j in range(1, dof + 1)]])
                            for s in SERIES}
        recomputed = pd.DataFrame(metrics_from_series(series)).reset_index(drop=True)
        stored = pd.read_parquet(folder / "metrics.parquet").reset_index(drop=True)
        # A reference that diverged keeps its metrics up to the divergence in partial_* (the
        # series stop there); which did is the run's outcome, recorded in the summary.
        summary = json.loads((folder / "meta.json").read_text())["summary"]
        diverged = stored["reference"].isin(summary["diverged_references"]).to_numpy()
        assert set(stored.loc[diverged, "status"]) <= {"diverged"}
        assert not set(stored.loc[~diverged, "status"]) & {"diverged"}
        for m in RUN_METRICS:
            if m == "torque_nrmse_fixed":  # its range is the reference's, not in the series
                continue
            expected = np.where(diverged, stored[f"partial_{m}"], stored[m])
            np.testing.assert_array_equal(recomputed[m].to_numpy(), expected, err_msg=m)
        # the fixed-range error by hand: RMS(tau - tau_pred) over the stored range, per joint
        for name, part in frame.groupby("reference", sort=False):
            rows = stored[(stored["reference"] == name) & (stored["joint"] > 0)]
            err = part[[f"tau{j}" for j in range(1, dof + 1)]].to_numpy() - \
                part[[f"tau_pred{j}" for j in range(1, dof + 1)]].to_numpy()
            by_hand = np.sqrt(np.mean(err ** 2, axis=0)) / rows["torque_range_fixed"].to_numpy()
            column = "partial_torque_nrmse_fixed" if rows["status"].eq("diverged").any() \
                else "torque_nrmse_fixed"
            np.testing.assert_allclose(rows[column].to_numpy(), by_hand, rtol=1e-12)
        pd.testing.assert_frame_equal(recomputed[["reference", "joint"]],
                                      stored[["reference", "joint"]])


def test_second_run_is_all_cache_hits(ref, tmp_path):
    # On a copy, so that tests reading the reference's report/ on another worker never see it
    # being swapped.
    root = copy_store(ref.root, tmp_path / "store")
    before = {(s, k): (root / s / k / "meta.json").stat().st_mtime_ns
              for s, k in artifact_dirs(root)}
    start = time.perf_counter()
    proc = run_cli(["reproduce", TINY], root, timeout=120)
    wall = time.perf_counter() - start
    assert proc.returncode == 0, proc.stderr
    last = LINE.match(proc.stdout.strip().splitlines()[-1])
    assert last["state"] == "cached" and last["key"] == _table_dir(ref).name, source_note()
    after = {(s, k): (root / s / k / "meta.json").stat().st_mtime_ns
             for s, k in artifact_dirs(root)}
    assert after == before  # nothing rebuilt, nothing added
    # a process start plus hashing every artifact once; recorded, not asserted (measured 3-6 s)
    print(f"all-cached reproduction: {wall:.1f} s wall")
    assert json.loads((root / "report" / "latest" / "meta.json").read_text())["key"] == last["key"]

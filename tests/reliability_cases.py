"""The bad-input table of the reliability tests: overrides, robot files and hand-edited payloads
that every command must refuse with exit 2, one `error:` line naming the problem, and nothing
written.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

ROBOT = Path(__file__).resolve().parents[1] / "robots" / "yaw_pitch_pitch"

# (id, command, overrides, fragment the single error line must contain)
OVERRIDES = [
    ("unknown-key", "stage1", ["stage1.nope=1"], "stage1.nope"),
    ("unknown-key-added", "stage1", ["+stage1.nope=1"], "stage1.nope"),
    ("unknown-root-key", "stage1", ["foo=1"], "foo"),
    ("unknown-section", "stage1", ["+foo.bar=1"], "foo"),
    ("unknown-group-trajectory", "stage2", ["trajectory=nope"],
     "trajectory=nope: no such trajectory config"),
    ("unknown-group-plant", "collect", ["plant=nope"], "plant=nope: no such plant config"),
    ("unknown-group-evaluate", "evaluate", ["evaluate=nope"], "evaluate=nope: no such evaluate"),
    ("unknown-group-experiment", "stage1", ["experiment=nope"], "experiment=nope: no such"),
    ("type-int", "stage1", ["stage1.c_max=abc"], "stage1.c_max"),
    ("type-seed", "stage2", ["seed=abc"], "seed"),
    ("type-float", "stage2", ["trajectory.w_s=abc"], "trajectory.w_s"),
    ("type-list", "stage1", ["robot.q_min=abc"], "robot.q_min"),
    ("type-bool", "train", ["train.standardize=maybe"], "train.standardize"),
    ("range-c-min", "stage1", ["stage1.c_min=0"], "stage1.c_min"),
    ("range-n-samples", "stage1", ["stage1.n_samples=3"], "stage1.n_samples"),
    ("range-sampler", "stage1", ["stage1.sampler=grid"], "stage1.sampler"),
    ("range-seed", "stage2", ["seed=-1"], "seed"),
    ("range-n-jobs", "stage1", ["n_jobs=0"], "n_jobs"),
    ("range-em", "train", ["train.em=magic"], "train.em"),
    ("range-n-components", "train", ["train.n_components=0"], "train.n_components"),
    ("range-t-fin", "stage2", ["trajectory.t_fin=-1"], "trajectory.t_fin"),
    ("range-w-s", "stage2", ["trajectory.w_s=-1"], "trajectory.w_s"),
    ("range-evaluate-t-fin", "evaluate", ["evaluate.t_fin=0"], "evaluate.t_fin"),
    ("range-substeps", "collect", ["plant.substeps=0"], "plant.substeps"),
    ("range-payload-mass", "collect", ["plant.payload_mass=-1"], "plant.payload_mass"),
    ("range-gain", "collect", ["collect.kp=-1"], "collect.kp"),
    ("range-decimals", "table", ["table.decimals=99"], "table.decimals"),
    ("c-min-above-c-max", "stage1", ["stage1.c_min=5", "stage1.c_max=2"],
     "stage1.c_min=5, stage1.c_max=2: c_min must not exceed c_max"),
    ("q-min-above-q-max", "stage1", ["robot.q_min=[2.0,2.0,2.0]"], "robot.q_min"),
    ("limits-wrong-length", "stage1", ["robot.qd_max=[1.0]"], "robot.qd_max"),
    ("limits-non-positive", "stage2", ["trajectory=cubic", "robot.qd_max=[0,1,1]"],
     "robot.qd_max"),
    ("per-joint-wrong-length", "collect", ["plant.damping=[1,2]"], "plant.damping"),
    ("gains-wrong-length", "collect", ["collect.kp=[1,2]"], "collect.kp"),
    ("duplicate-seeds", "table", ["seeds=[0,0]"], "seeds"),
    ("qd-too-small-cubic", "stage2", ["trajectory=cubic", "robot.qd_max=[0.01,0.01,0.01]"],
     "qd limit"),
    ("qdd-too-small-cubic", "stage2", ["trajectory=cubic", "robot.qdd_max=[0.01,0.01,0.01]"],
     "qdd limit"),
    ("qdd-too-small-spread", "stage2", ["trajectory=spread", "robot.qdd_max=[0.01,0.01,0.01]"],
     "infeasible trajectory limits"),
    ("qd-too-small-ill-centered", "stage2",
     ["trajectory=ill_centered", "robot.qd_max=[0.01,0.01,0.01]"], "infeasible trajectory"),
    # (stage1.c_max=2 only makes the Stage 1 build these cases trigger cheaper)
    pytest.param("qd-too-small-opcet", "stage2",
                 ["stage1.c_max=2", "robot.qd_max=[0.01,0.01,0.01]"],
                 "infeasible trajectory limits",
                 id="qd-too-small-opcet"),
    pytest.param("t-fin-not-multiple-of-dt", "stage2",
                 ["stage1.c_max=2", "trajectory.t_fin=4.0005"],
                 "trajectory.t_fin", id="t-fin-not-multiple-of-dt"),
    ("ill-joints-beyond-robot", "stage2", ["trajectory=ill_centered", "trajectory.ill_joints=[5]"],
     "trajectory.ill_joints"),
    ("syntax", "stage1", ["a=b=c=="], "mismatched input"),
    ("no-value", "stage1", ["stage1.c_max"], "stage1.c_max"),
    ("sweep-without-m", "stage1", ["stage1.c_max=1,2"], "-m/--multirun"),
]


def _edit_xml(text: str, old: str, new: str) -> str:
    assert old in text, old
    return text.replace(old, new)


def robot_files(folder: Path) -> dict[str, Path]:
    """Broken copies of the robot's URDF and MJCF in ``folder``."""
    urdf = (ROBOT / "robot.urdf").read_text()
    xml = (ROBOT / "robot.xml").read_text()
    link2 = 'ixx="0.060" iyy="0.060" izz="0.008"'
    limit3 = '<limit lower="-1.5" upper="1.5" effort="80" velocity="5.0"/>\n  </joint>\n</robot>'
    two = re.sub(r'<link name="link3">.*?</link>', "", urdf.split('<joint name="joint3"')[0],
                 flags=re.S) + "</robot>\n"
    files = {
        "malformed.urdf": urdf[: len(urdf) // 2],
        "empty.urdf": "",
        "non_pd.urdf": _edit_xml(urdf, link2, 'ixx="0.001" iyy="0.001" izz="0.5"'),
        "no_range.urdf": _edit_xml(urdf, limit3, "</joint>\n</robot>"),
        "continuous.urdf": _edit_xml(urdf, '<joint name="joint3" type="revolute">',
                                     '<joint name="joint3" type="continuous">'),
        "negative_mass.urdf": _edit_xml(urdf, '<mass value="4.0"/>', '<mass value="-4.0"/>'),
        "two_joints.urdf": two,
        "robot.txt": urdf,
        "non_pd.xml": _edit_xml(xml, 'fullinertia="0.060 0.060 0.008 0 0 0"',
                                'fullinertia="0.001 0.001 0.5 0 0 0"'),
        "no_range.xml": _edit_xml(xml, '<joint name="joint3" axis="0 1 0" range="-1.5 1.5"/>',
                                  '<joint name="joint3" axis="0 1 0"/>'),
        "malformed.xml": xml.replace("</mujoco>", ""),
    }
    folder.mkdir(parents=True, exist_ok=True)
    for name, text in files.items():
        (folder / name).write_text(text)
    return {name: folder / name for name in files}


# (id, command, overrides with {robot file}, fragment)
ROBOT_CASES = [
    ("urdf-missing", "stage1", ["robot.urdf={dir}/missing.urdf"], "no such file"),
    ("urdf-malformed", "stage1", ["robot.urdf={dir}/malformed.urdf"], "malformed XML"),
    ("urdf-empty", "stage1", ["robot.urdf={dir}/empty.urdf"], "malformed XML"),
    ("urdf-non-pd-inertia", "stage1", ["robot.urdf={dir}/non_pd.urdf"], "inertia"),
    ("urdf-joint-without-range", "stage1", ["robot.urdf={dir}/no_range.urdf"], "no range"),
    ("urdf-continuous-joint", "stage1", ["robot.urdf={dir}/continuous.urdf"], "no range"),
    ("urdf-negative-mass", "stage1", ["robot.urdf={dir}/negative_mass.urdf"], "mass"),
    ("urdf-wrong-dof", "stage1", ["robot.urdf={dir}/two_joints.urdf"], "2 joints"),
    ("urdf-wrong-extension", "stage1", ["robot.urdf={dir}/robot.txt"], "extension"),
    ("urdf-non-pd-for-train", "train", ["trajectory=cubic", "robot.urdf={dir}/non_pd.urdf"],
     "inertia"),
    ("mjcf-missing", "collect", ["trajectory=cubic", "robot.mjcf={dir}/missing.xml"],
     "no such file"),
    ("mjcf-malformed", "collect", ["robot.mjcf={dir}/malformed.xml"], "malformed XML"),
    ("mjcf-non-pd-inertia", "collect", ["robot.mjcf={dir}/non_pd.xml"], "inertia"),
    ("mjcf-joint-without-range", "collect", ["robot.mjcf={dir}/no_range.xml"], "no range"),
    ("mjcf-non-pd-for-evaluate", "evaluate",
     ["trajectory=cubic", "robot.mjcf={dir}/non_pd.xml"], "inertia"),
]


# A hand edit of the URDF: (stage, trajectory, whether the stage's build reads the URDF, directly
# or through an input, so that its key must change)
ROBOT_EDITS = [
    ("stage1", "catalyst", True),
    ("stage2", "catalyst", True),  # through Stage 1's key
    ("stage2", "ill_centered", True),  # its targets sit on the joints M depends on
    ("stage2", "spread", False),
    ("stage2", "cubic", False),
    ("collect", "cubic", True),
    ("train", "cubic", True),
    ("evaluate", "cubic", True),
]


# -- hand-edited payloads: a proper artifact whose payload was changed and whose meta.json
#    sha256 was rewritten to match (a buggy writer, or a hand edit) ------------------------------
def _drop(col):
    return lambda df: df.drop(columns=[col])


def _nan(col):
    def edit(df):
        df = df.copy()
        df.loc[df.index[len(df) // 2], col] = np.nan
        return df
    return edit


def _rows(n):
    return lambda df: df.iloc[:n]


CUBIC = ("trajectory=cubic",)
TABLE_CUBIC = ("table.datasets=[cubic]", "table.cases=[case1]", "table.figures=false")

# (id, artifact stage, its overrides, file, edit, consumer, consumer overrides, fragment)
# kind: "frame" edits a Parquet table, "arrays" an NPZ file, "summary" meta.json's summary.
HAND_EDITS = [
    ("trajectory-missing-column", "stage2", CUBIC, "trajectory.parquet", "frame", _drop("qd2"),
     "collect", CUBIC, "missing columns qd2"),
    ("trajectory-nan", "stage2", CUBIC, "trajectory.parquet", "frame", _nan("q1"),
     "collect", CUBIC, "non-finite values in columns q1"),
    ("trajectory-no-rows", "stage2", CUBIC, "trajectory.parquet", "frame", _rows(0),
     "collect", CUBIC, "trajectory.parquet"),
    pytest.param("trajectory-one-row", "stage2", CUBIC, "trajectory.parquet", "frame", _rows(1),
                 "collect", CUBIC, "trajectory.parquet", id="trajectory-one-row"),
    pytest.param("trajectory-text-column", "stage2", CUBIC, "trajectory.parquet", "frame",
                 lambda df: df.assign(q1=df.q1.astype(str)), "collect", CUBIC, "q1", id="trajectory-text-column"),
    pytest.param("trajectory-past-limits", "stage2", CUBIC, "trajectory.parquet", "frame",
                 lambda df: df.assign(q1=df.q1 * 5), "collect", CUBIC, "beyond robot.q_", id="trajectory-past-limits"),
    ("trajectory-time-reversed", "stage2", CUBIC, "trajectory.parquet", "frame",
     lambda df: df.assign(t=df.t[::-1].to_numpy()), "collect", CUBIC, "dt"),
    ("dataset-missing-column", "collect", CUBIC, "dataset.parquet", "frame", _drop("tau3"),
     "train", CUBIC, "missing columns tau3"),
    ("dataset-nan", "collect", CUBIC, "dataset.parquet", "frame", _nan("qdd1"),
     "train", CUBIC, "non-finite values in columns qdd1"),
    pytest.param("dataset-three-rows", "collect", CUBIC, "dataset.parquet", "frame", _rows(3),
                 "train", CUBIC, "dataset.parquet", id="dataset-three-rows"),
    ("model-nan-weights", "train", CUBIC, "model.npz", "arrays",
     lambda d: {**d, "weights": d["weights"] * np.nan}, "evaluate", CUBIC, "not finite"),
    ("model-missing-array", "train", CUBIC, "model.npz", "arrays",
     lambda d: {k: v for k, v in d.items() if k != "means"}, "evaluate", CUBIC, "means"),
    ("model-not-positive-definite", "train", CUBIC, "model.npz", "arrays",
     lambda d: {**d, "covariances": -d["covariances"]}, "evaluate", CUBIC, "positive definite"),
    ("psi-nan-means", "stage1", (), "psi.npz", "arrays",
     lambda d: {**d, "means": d["means"] * np.nan}, "stage2", (), "psi.npz"),
    ("psi-missing-array", "stage1", (), "psi.npz", "arrays",
     lambda d: {k: v for k, v in d.items() if k != "weights"}, "stage2", (), "missing arrays"),
    ("psi-bad-joints", "stage1", (), "psi.npz", "arrays",
     lambda d: {**d, "q_joints": np.array([7, 9])}, "stage2", (), "dependent joints"),
    ("metrics-nan", "evaluate", CUBIC, "metrics.parquet", "frame", _nan("torque_nrmse"),
     "table", TABLE_CUBIC, "non-finite values in columns torque_nrmse"),
    ("metrics-missing-column", "evaluate", CUBIC, "metrics.parquet", "frame", _drop("c_fb_pct"),
     "table", TABLE_CUBIC, "missing columns c_fb_pct"),
    pytest.param("samples-missing-column", "stage1", (), "samples.parquet", "frame",
                 _drop("M11"), "table", (), "samples.parquet",
                 id="samples-missing-column"),
    pytest.param("summary-c-star-zero", "stage1", (), "meta.json", "summary",
                 lambda s: s.update(c_star=0), "train", CUBIC, "c_star",
                 id="summary-c-star-zero"),
    pytest.param("summary-c-star-text", "stage1", (), "meta.json", "summary",
                 lambda s: s.update(c_star="abc"), "train", CUBIC, "c_star",
                 id="summary-c-star-text"),
    pytest.param("summary-c-star-missing", "stage1", (), "meta.json", "summary",
                 lambda s: s.pop("c_star"), "train", CUBIC, "c_star",
                 id="summary-c-star-missing"),
]


def apply_edit(folder: Path, name: str, kind: str, edit) -> None:
    import json

    from reliability_tools import rewrite_checksum

    path = folder / name
    if kind == "frame":
        edit(pd.read_parquet(path)).to_parquet(path, index=False)
    elif kind == "arrays":
        with np.load(path) as data:
            arrays = {k: data[k] for k in data.files}
        with open(path, "wb") as fh:
            np.savez(fh, **edit(arrays))
    elif kind == "summary":
        meta = json.loads(path.read_text())
        edit(meta["summary"])
        path.write_text(json.dumps(meta, indent=2, sort_keys=True))
        return
    rewrite_checksum(folder, name)


def params(rows) -> list:
    """pytest params with the first field as the id (rows already wrapped are kept)."""
    return [pytest.param(*r, id=r[0]) if type(r) is tuple else r for r in rows]

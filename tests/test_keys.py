"""Code in the key: what enters it, what does not, and the commands that read it (status, path,
gc), on a copy of the package edited the way a researcher edits it."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from catalyst_cli.pipeline.base import Job
from catalyst_cli.reproduce import plan, report_overrides
from catalyst_cli.pipeline.runner import Runner
from catalyst_cli.store import Store, code
from catalyst_cli.store.code import closure, source_hash

TINY = "experiment=tiny"
CUBIC = (TINY, "trajectory=cubic")
CUBIC_PY = Path("catalyst_cli/core/trajectories/_cubic.py")
CONSTANT = "h = (d + 0.1 * d.mean() + 1e-12) ** spacing_power"

SOURCE = '''"""Module docstring."""
import numpy as np


def f(x):
    """Docstring."""
    return np.sqrt(x) * 2.0  # a comment
'''


def test_comments_docstrings_and_layout_do_not_change_the_source_hash():
    edited = ('"""Another module docstring,\n\nlonger."""\nimport numpy as np\n\n\n\n'
              'def f( x ):\n    """Another docstring."""\n    # a new comment\n'
              '    return (np.sqrt(x)\n            * 2.0)\n')
    assert source_hash(edited) == source_hash(SOURCE)
    assert source_hash(SOURCE.replace("2.0", "2.5")) != source_hash(SOURCE)
    assert source_hash(SOURCE.replace("np.sqrt", "np.abs")) != source_hash(SOURCE)
    assert source_hash(SOURCE.replace('    """Docstring."""\n', "")) == source_hash(SOURCE)


def test_a_stage_hashes_the_modules_its_build_runs_and_not_the_others():
    stage2 = closure("catalyst_cli.stages.stage2")
    # imported inside build() and inside stages/opcet.py: lazy imports count
    assert {"catalyst_cli.core.trajectories._cubic", "catalyst_cli.stages.opcet",
            "catalyst_cli.core.excitation.optimise"} <= set(stage2)
    assert "catalyst_cli.report.render" not in stage2
    assert "catalyst_cli.report.render" in closure("catalyst_cli.stages.table")
    # printing only, and an import under TYPE_CHECKING, never enter
    assert "catalyst_cli.progress" not in closure("catalyst_cli.pipeline.base")
    assert "catalyst_cli.stages.evaluate" not in closure("catalyst_cli.stages.train")
    # every EM engine train can run, the default (onepass) included, is in train's key
    assert {"catalyst_cli.core.mixture._em_onepass",
            "catalyst_cli.core.mixture._em_fast"} <= set(closure("catalyst_cli.stages.train"))


def test_planning_hashes_each_module_once():
    code._parsed.cache_clear()
    code.closure.cache_clear()
    code.code_hash.cache_clear()
    runner = Runner(Store(Path("/nonexistent")))
    waves = plan(runner, Job("table", report_overrides((TINY, "seeds=0,1"))))
    assert sum(len(w) for w in waves.values()) > 50
    modules = set().union(*(closure(f"catalyst_cli.stages.{s}") for s in waves))
    assert code._parsed.cache_info().misses == len(modules)


def test_libraries_enter_as_major_minor():
    libs = code.library_versions()
    assert set(libs) == {"mujoco", "numpy", "scipy", "scikit-learn"}
    assert all(v is None or v.count(".") == 1 for v in libs.values())


# -- a copy of the project, edited --------------------------------------------------------------
def _run(root: Path, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(root), "CATALYST_OUTPUTS": str(root / "out")}
    return subprocess.run([sys.executable, "-m", "catalyst_cli", *args], cwd=root, env=env,
                          capture_output=True, text=True, timeout=300)


_KEYS = ("import json, sys; from catalyst_cli.pipeline.runner import Runner; "
         "from catalyst_cli.pipeline.base import Job; from catalyst_cli.store import Store; "
         "r = Runner(Store('/nonexistent')); ov = tuple(sys.argv[1:]); "
         "print(json.dumps({s: r.keys(Job(s, ov)).__dict__ for s in "
         "('stage1', 'stage2', 'collect', 'table')}))")


def _keys(root: Path) -> dict:
    env = {**os.environ, "PYTHONPATH": str(root)}
    proc = subprocess.run([sys.executable, "-c", _KEYS, *CUBIC, "table.datasets=[cubic]",
                           "table.figures=false"], cwd=root, env=env, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


def _edit(root: Path, rel: Path, old: str, new: str) -> None:
    path = root / rel
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new, 1))


def test_edits_that_do_and_do_not_change_keys(project):
    base = _keys(project)
    assert base == _keys(project)  # the copy hashes like itself
    # comment, docstring and formatting edits in a module stage2 runs: no key changes
    _edit(project, CUBIC_PY, '"""Cubic-spline trajectory', '"""A cubic-spline trajectory')
    _edit(project, CUBIC_PY, "# unit response of the first auxiliary knot", "# first knot")
    _edit(project, CUBIC_PY, CONSTANT, CONSTANT.replace(") ** ", ")**") + "\n\n")
    assert _keys(project) == base
    # a module no stage2/collect build runs (the report's rendering): only the table changes
    _edit(project, Path("catalyst_cli/report/render.py"), "decimals: int = 4", "decimals: int = 5")
    after_render = _keys(project)
    for stage in ("stage1", "stage2", "collect"):
        assert after_render[stage] == base[stage]
    assert after_render["table"]["key"] != base["table"]["key"]
    assert after_render["table"]["config_key"] == base["table"]["config_key"]
    # a numeric constant in a module stage2 runs: stage2 and everything downstream change
    _edit(project, CUBIC_PY, "0.1 * d.mean()", "0.2 * d.mean()")
    edited = _keys(project)
    assert edited["stage1"] == base["stage1"]
    assert edited["stage2"]["code"] != base["stage2"]["code"]
    assert edited["collect"]["code"] == base["collect"]["code"]
    for stage in ("stage2", "collect"):
        assert edited[stage]["key"] != base[stage]["key"]
        assert edited[stage]["config_key"] == base[stage]["config_key"]  # same config


def test_status_path_and_gc_after_a_code_edit(project):
    proc = _run(project, "stage2", *CUBIC, "--quiet")
    assert proc.returncode == 0, proc.stderr
    key, folder = proc.stdout.split()[-4], proc.stdout.split()[-1]
    meta = json.loads((Path(folder) / "meta.json").read_text())
    assert {"code", "config_key", "libs"} <= set(meta) and set(meta["git"]) == {"commit", "dirty"}
    status = _run(project, "status", "stage2", *CUBIC)
    assert status.returncode == 0 and status.stdout.splitlines()[0].split()[:3] == [
        "stage2", key, "cached"]
    path = _run(project, "path", "stage2", *CUBIC)
    assert path.stdout.strip() == folder and path.stderr == ""

    _edit(project, CUBIC_PY, "0.1 * d.mean()", "0.2 * d.mean()")
    status = _run(project, "status", "collect", *CUBIC)
    lines = status.stdout.splitlines()
    assert status.returncode == 0, status.stderr
    assert lines[0].split()[0] == "stage2" and "rebuild (code changed)" in lines[0]
    assert lines[1].split()[0] == "collect" and lines[1].split()[2] == "build"
    new = _run(project, "path", "stage2", *CUBIC)
    assert new.stdout.strip() != folder and "not built yet" in new.stderr
    assert not Path(new.stdout.strip()).exists()

    gc = _run(project, "gc", "--dry-run")
    assert gc.returncode == 0 and "built by other code" in gc.stdout
    assert not any(line.startswith("would remove") for line in gc.stdout.splitlines())
    assert _run(project, "gc").returncode == 0 and Path(folder).is_dir()  # kept by default
    gone = _run(project, "gc", "--old-code")
    assert gone.returncode == 0 and f"removed {folder} (built by other code" in gone.stdout
    assert not Path(folder).exists()


# -- reproduce: overrides as a user means them, --force, provenance ---------------------------
CHEAP_REPORT = (TINY, "stage1.c_max=2", "table.datasets=[cubic]", "table.cases=[case1]",
                "table.figures=false")
FOUR_CHEAP = CHEAP_REPORT + ("robot=yaw_pitch_pitch_pitch", "evaluate.kp=[225,225,225,60]",
                             "evaluate.kd=[30,30,30,8]")


def test_seed_and_seed_lists_are_read_as_meant():
    assert report_overrides((TINY, "seed=3")) == (TINY, "seeds=[3]")
    assert report_overrides(("seeds=0,1",)) == ("seeds=[0,1]",)
    assert report_overrides(("seeds=range(0,3)",)) == ("seeds=[0,1,2]",)
    assert report_overrides(("stage1.c_max=3",)) == ("stage1.c_max=3",)


@pytest.mark.parametrize("override, said", [
    ("trajectory=cubic", "table.datasets"), ("evaluate=case2", "table.cases"),
    ("stage1.c_max=3,4", "catalyst STAGE -m"), ("seeds=[0,1] seed=2", "give the seeds once")])
def test_reproduce_refuses_what_it_would_ignore(tmp_path, override, said):
    from reliability_tools import error_lines, in_process

    code, out, err = in_process(["reproduce", TINY, *override.split()], tmp_path / "out")
    assert code == 2 and out == "" and len(error_lines(err)) == 1 and said in err, err
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").rglob("meta.json"))


def test_trajectory_overrides_reach_the_datasets_that_have_the_key():
    from catalyst_cli.config import compose

    runner = Runner(Store(Path("/nonexistent")))
    waves = plan(runner, Job("table", report_overrides((TINY, "trajectory.w_s=2.0"))))
    seen = {}
    for job in waves["evaluate"].values():
        cfg = compose(job.overrides)
        seen[cfg.trajectory.name] = cfg.trajectory.get("w_s")
    assert seen == {"catalyst": 2.0, "spread": 2.0, "ill_centered": 2.0, "chirp": None,
                    "cubic": None}
    with pytest.raises(Exception, match="no dataset of table.datasets"):
        plan(runner, Job("table", (TINY, "trajectory.w_s=2.0", "table.datasets=[cubic]")))


def test_force_rebuilds_everything_and_reports_do_not_overwrite_each_other(tmp_path):
    from reliability_tools import artifact_dirs, in_process

    root = tmp_path / "out"
    code, out, err = in_process(["reproduce", *CHEAP_REPORT, "--quiet"], root)
    assert code == 0, err
    created = {a: (root / a[0] / a[1] / "meta.json").stat().st_mtime_ns
               for a in artifact_dirs(root)}
    assert {s for s, _ in created} == {"stage1", "stage2", "collect", "train", "evaluate",
                                       "table"}  # no diagnose: beyond the paper's report
    table_key = next(k for s, k in created if s == "table")
    first = root / "report" / f"tiny-yaw_pitch_pitch-{table_key}"
    assert (root / "report" / "latest").resolve() == first
    head = (first / "REPORT.md").read_text().split("\n\n")[1].splitlines()
    assert head[0] == "- Experiment: `tiny`"
    assert head[1].startswith("- Robot: `yaw_pitch_pitch` (the paper's arm: yes)")
    assert head[2] == "- Seeds: 1 (seed 0)" and all(f"`{o}`" in head[3] for o in CHEAP_REPORT)
    assert head[4].startswith("- Commit: ") and "dirty: " in head[4]
    assert "paper_torque_error" in (first / "table1.csv").read_text().splitlines()[0]

    code, out, err = in_process(["reproduce", *CHEAP_REPORT, "--force", "--quiet"], root)
    assert code == 0, err
    after = {a: (root / a[0] / a[1] / "meta.json").stat().st_mtime_ns for a in artifact_dirs(root)}
    assert set(after) == set(created) and all(after[a] > created[a] for a in created)

    code, out, err = in_process(["reproduce", *CHEAP_REPORT, "table.decimals=2", "--quiet"], root)
    assert code == 0, err
    latest = (root / "report" / "latest").resolve()
    assert latest != first and first.is_dir() and latest.name.startswith("tiny-yaw_pitch_pitch-")


def test_another_robot_gets_no_paper_columns_or_verdicts(tmp_path):
    from reliability_tools import in_process

    root = tmp_path / "out"
    code, out, err = in_process(["reproduce", *FOUR_CHEAP, "--quiet"], root)
    assert code == 0, err
    report = (root / "report" / "latest").resolve()
    assert report.name.startswith("tiny-yaw_pitch_pitch_pitch-")
    header = (report / "table1.csv").read_text().splitlines()[0]
    assert "torque_error" in header and "paper_" not in header
    assert (report / "verdicts.md").read_text().startswith("None: the paper's claims")
    text = (report / "REPORT.md").read_text()
    assert "(paper)" not in text and "the paper's arm: no" in text


_STAGE_KEYS = ("import json, sys; from catalyst_cli.pipeline.runner import Runner; "
               "from catalyst_cli.pipeline.base import Job; from catalyst_cli.store import Store; "
               "r = Runner(Store('/nonexistent')); "
               "print(json.dumps({line: r.key(Job(line.split()[0], tuple(line.split()[1:]))) "
               "for line in sys.argv[1:]}))")
TRAJECTORIES = ("catalyst", "spread", "ill_centered", "chirp", "cubic", "fourier_optimal",
                "catalyst_plus")


def _stage_keys(root: Path) -> dict:
    lines = [f"stage2 {TINY} trajectory={t}" for t in TRAJECTORIES]
    lines += [f"train {TINY} trajectory=cubic", f"train {TINY} trajectory=cubic train.model=ls"]
    proc = subprocess.run([sys.executable, "-c", _STAGE_KEYS, *lines], cwd=root,
                          env={**os.environ, "PYTHONPATH": str(root)}, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


def test_a_pplm_edit_leaves_every_stage2_key_and_an_em_edit_moves_train(project):
    base = _stage_keys(project)
    # the PPLM's regression (gmr.py): no Stage 2 key moves, the PPLM's train key does
    _edit(project, Path("catalyst_cli/core/mixture/gmr.py"), "_LOGLIK_BLOCK = 8192",
          "_LOGLIK_BLOCK = 4096")
    pplm = _stage_keys(project)
    for t in TRAJECTORIES:
        line = f"stage2 {TINY} trajectory={t}"
        assert pplm[line] == base[line], t
    assert pplm[f"train {TINY} trajectory=cubic"] != base[f"train {TINY} trajectory=cubic"]
    # the default EM engine, which no import statement names by string: train's key moves
    _edit(project, Path("catalyst_cli/core/mixture/_em_onepass.py"), "_BLOCK_ROWS = 2048",
          "_BLOCK_ROWS = 1024")
    em = _stage_keys(project)
    assert em[f"train {TINY} trajectory=cubic"] != pplm[f"train {TINY} trajectory=cubic"]

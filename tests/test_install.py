"""The package as `pip install .` (not editable) leaves it, run from an empty directory outside
the repository: it must carry conf/ and robots/, reproduce the tiny run there, start a robot of
one's own with `new-robot` and reproduce that, and find the user's configs by `--config-dir`.

The package is installed with `pip install --no-deps --no-build-isolation --target DIR` from a
copy of the sources (so the checkout gets no build/ folder) and run with this interpreter, its
dependencies coming from this environment.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from reliability_tools import LINE, TINY, copy_store, env_for, error_lines

PROJECT = Path(__file__).resolve().parents[1]
SOURCES = ("catalyst_cli", "conf", "robots", "setup.py", "pyproject.toml", "README.md", ".gitignore")


def _files(folder: Path) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file() and "__pycache__" not in p.parts}


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Path:
    """The folder the package was installed into."""
    base = tmp_path_factory.mktemp("install")
    src, target = base / "src", base / "site"
    src.mkdir()
    for name in SOURCES:
        copy = shutil.copytree if (PROJECT / name).is_dir() else shutil.copy2
        copy(PROJECT / name, src / name, **({"ignore": shutil.ignore_patterns("__pycache__")}
                                            if (PROJECT / name).is_dir() else {}))
    # a checkout of its own, as a user's clone is: the build records its commit
    git = ["git", "-C", str(src), "-c", "user.name=t", "-c", "user.email=t@example.org"]
    for args in (["init", "-q"], ["add", "-A"], ["commit", "-q", "-m", "sources"]):
        subprocess.run([*git, *args], check=True, capture_output=True, timeout=120)
    proc = subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps",
                           "--no-build-isolation", "--target", str(target), str(src)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    (target / "commit").write_text(subprocess.run([*git, "rev-parse", "HEAD"], check=True,
                                                  capture_output=True, text=True).stdout.strip())
    return target


def _run(args, installed: Path, cwd: Path, root: Path) -> subprocess.CompletedProcess:
    env = env_for(root, PYTHONPATH=str(installed))
    env.pop("CATALYST_CONFIG_DIR", None)
    cwd.mkdir(parents=True, exist_ok=True)
    return subprocess.run([sys.executable, "-m", "catalyst_cli", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=900)


def _last(proc: subprocess.CompletedProcess):
    assert proc.returncode == 0 and error_lines(proc.stderr) == [], proc.stderr[-3000:]
    line = LINE.match(proc.stdout.strip().splitlines()[-1])
    assert line, proc.stdout
    return line


def test_the_package_carries_conf_and_robots(installed, tmp_path):
    for name in ("conf", "robots"):
        assert _files(installed / "catalyst_cli" / name) == _files(PROJECT / name), name
    where = subprocess.run(
        [sys.executable, "-c", "import sys, catalyst_cli.config; "
         "c = sys.modules['catalyst_cli.config.compose']; print(c.__file__); print(c.CONF_DIR)"],
        cwd=tmp_path, env={**os.environ, "PYTHONPATH": str(installed)}, capture_output=True,
        text=True, timeout=120)
    module, conf = where.stdout.split()
    assert Path(module).is_relative_to(installed)
    assert Path(conf) == installed / "catalyst_cli" / "conf"


def test_the_installed_package_reproduces_the_tiny_run(installed, tiny_reference, tmp_path):
    """Over a copy of the session's reference store: the installed package composes the same
    configs and robot files into the same keys, so every artifact is found and the report is
    published."""
    root = copy_store(tiny_reference.root, tmp_path / "out")
    proc = _run(["reproduce", TINY], installed, tmp_path / "empty", root)
    line = _last(proc)
    reference = LINE.match(tiny_reference.info["stdout"].strip().splitlines()[-1])
    assert (line["stage"], line["key"]) == ("table", reference["key"])
    assert (root / "report" / "latest" / "REPORT.md").is_file()
    assert list((tmp_path / "empty").iterdir()) == []  # nothing lands in the working directory


def test_new_robot_then_reproduce_it_and_find_it_by_config_dir(installed, tiny_reference,
                                                                 tmp_path):
    """A renamed copy of the paper's arm, built from scratch by the installed package: the
    tables must equal the reference's (the name enters the keys but no number)."""
    home, root = tmp_path / "home", tmp_path / "out"
    proc = _run(["new-robot", "mybot", "--from", "yaw_pitch_pitch"], installed, home, root)
    assert proc.returncode == 0, proc.stderr
    assert (home / "conf" / "robot" / "mybot.yaml").is_file()
    shipped = installed / "catalyst_cli" / "robots" / "yaw_pitch_pitch"
    for name in ("robot.urdf", "robot.xml"):
        # a copy but for its own name in the root element (<robot name>, <mujoco model>)
        copied = (home / "robots" / "mybot" / name).read_text()
        assert copied.replace('"mybot"', '"yaw_pitch_pitch"', 1) == (shipped / name).read_text()
    line = _last(_run(["reproduce", TINY, "robot=mybot"], installed, home, root))
    assert line["state"] == "built"
    table = Path(line["path"])
    # built by a package with no .git: the commit comes from the build's record
    commit = (installed / "commit").read_text()
    assert json.loads((table / "meta.json").read_text())["git"]["commit"] == commit
    assert f"- Commit: `{commit}`; dirty: no" in (table / "REPORT.md").read_text()
    ref_table = Path(LINE.match(tiny_reference.info["stdout"].strip().splitlines()[-1])["path"])
    for name in ("table1.csv", "table2.csv"):
        # the same numbers; the paper's columns appear only for the paper's arm, not for mybot
        ours, ref = pd.read_csv(table / name), pd.read_csv(ref_table / name)
        ref = ref.drop(columns=[c for c in ref.columns if c.startswith("paper_")])
        assert not any(c.startswith("paper_") for c in ours.columns), name
        pd.testing.assert_frame_equal(ours, ref, check_exact=True, obj=name)
    # from elsewhere, the same robot through --config-dir (before or after the command)
    for args in (["--config-dir", str(home / "conf"), "reproduce", TINY, "robot=mybot"],
                 ["reproduce", TINY, "robot=mybot", f"--config-dir={home / 'conf'}"]):
        again = _last(_run(args, installed, tmp_path / "elsewhere", root))
        assert (again["key"], again["state"]) == (line["key"], "cached")
    refused = _run(["new-robot", "mybot"], installed, home, root)
    assert refused.returncode == 2 and "exists already" in refused.stderr


@pytest.mark.slow
def test_make_install_log_is_clean(tmp_path):
    """`make install` (the editable install a newcomer runs first) prints no warning and no
    traceback, and the installed command names its commit."""
    src = tmp_path / "src"
    src.mkdir()
    for name in (*SOURCES, "Makefile"):
        copy = shutil.copytree if (PROJECT / name).is_dir() else shutil.copy2
        copy(PROJECT / name, src / name, **({"ignore": shutil.ignore_patterns("__pycache__")}
                                            if (PROJECT / name).is_dir() else {}))
    env = {k: v for k, v in os.environ.items() if not k.startswith(("VIRTUAL_ENV", "PYTHON"))}
    proc = subprocess.run(["make", "install", f"PYTHON={sys.base_prefix}/bin/python3"], cwd=src,
                          env=env, capture_output=True, text=True, timeout=900)
    log = proc.stdout + proc.stderr
    assert proc.returncode == 0, log[-3000:]
    # pip's own notes about index locations of the machine's configuration are not the project's
    noise = [ln for ln in log.splitlines() if not ln.startswith("WARNING: Location ")]
    assert not [ln for ln in noise if "Warning:" in ln or "Traceback" in ln], "\n".join(noise)
    version = subprocess.run([str(src / ".venv" / "bin" / "catalyst"), "--version"], cwd=tmp_path,
                             env=env, capture_output=True, text=True, timeout=120)
    assert version.returncode == 0 and "catalyst" in version.stdout, version.stderr

"""What a new user's first session ran into: where the store and the configs are, what `show`
prints, checks across two keys naming both, a bare word instead of KEY=VALUE, a robot config
missed from another folder, and SIGTERM (SLURM's time limit, `timeout`) ending a run as
gracefully as Ctrl-C.

`cli.main` in this process where it is enough; a real `catalyst reproduce` for SIGTERM (slow).
"""

from __future__ import annotations

import os
import re
import signal
import subprocess

import numpy as np
import pytest

from reliability_tools import (TINY, artifact_dirs, command, env_for, error_lines, in_process,
                               kill_group, signal_while_building, temporaries)

from catalyst_cli.errors import BadInput


def _one_error(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    return lines[0]


# -- where the store and the configs are -------------------------------------------------------
def test_top_level_help_says_where_the_store_and_the_configs_are(tmp_path):
    code, out, _ = in_process(["--help"], tmp_path / "out")
    text = " ".join(out.replace("│", " ").split())
    assert code == 0
    assert "./outputs" in text and "CATALYST_OUTPUTS" in text, text
    assert "--config-dir" in text and "CATALYST_CONFIG_DIR" in text and "./conf" in text, text


@pytest.mark.parametrize("option,args", [
    ("--root", ["stage1", "--root", "x", TINY]), ("--out", ["stage1", TINY, "--out=x"]),
    ("--store", ["reproduce", "--store", "x"]), ("--output", ["train", "--output", "x"])])
def test_a_store_option_points_to_catalyst_outputs(option, args, tmp_path):
    root = tmp_path / "out"
    code, out, err = in_process(args, root)
    assert code == 2 and out == "" and not root.exists()
    line = _one_error(err)
    assert "CATALYST_OUTPUTS" in line and "./outputs" in line, line
    assert line.startswith(f"error: no option {option}: "), line
    # any other unknown option keeps click's message
    code, _, err = in_process(["stage1", "--frobnicate", TINY], root)
    assert code == 2 and "CATALYST_OUTPUTS" not in err and "--frobnicate" in err


# -- show -------------------------------------------------------------------------------------
def test_show_help_says_it_prints_yaml_and_json_with_the_flag(tmp_path):
    code, out, _ = in_process(["show", "--help"], tmp_path / "out")
    text = " ".join(out.replace("│", " ").split())
    assert code == 0
    assert "YAML" in text and "JSON" in text, text


# -- checks across two keys -------------------------------------------------------------------
@pytest.mark.parametrize("stage,given,both", [
    ("stage1", ["stage1.c_max=1"], ("stage1.c_min=2", "stage1.c_max=1")),
    ("stage1", ["stage1.c_min=9"], ("stage1.c_min=9", "stage1.c_max=")),
    ("stage2", ["trajectory=chirp", "trajectory.f1=0.01"], ("trajectory.f0=", "trajectory.f1=0.01")),
    ("stage2", ["trajectory=chirp", "trajectory.dt=0.01", "trajectory.t_fin=0.02"],
     ("trajectory.dt=0.01", "trajectory.t_fin=0.02")),
    ("evaluate", ["evaluate.t_fin=0.002"], ("evaluate.dt=", "evaluate.t_fin=0.002")),
    ("train", ["train.n_fits=1", "train.fit=1"], ("train.fit=1", "train.n_fits=1")),
], ids=["c_max", "c_min", "chirp-f1", "t_fin", "evaluate-t_fin", "n_fits"])
def test_a_check_across_two_keys_names_both(stage, given, both, tmp_path):
    """Whichever of the two keys the user set, the message names it with its value."""
    root = tmp_path / "out"
    code, out, err = in_process([stage, TINY, *given], root)
    assert code == 2 and out == "" and not root.exists(), err
    line = _one_error(err)
    assert all(part in line for part in both), line


# -- a bare word ------------------------------------------------------------------------------
@pytest.mark.parametrize("word,override", [("tiny", "experiment=tiny"),
                                           ("chirp", "trajectory=chirp"),
                                           ("case2", "evaluate=case2")])
def test_a_bare_word_suggests_the_group_override(word, override, tmp_path):
    root = tmp_path / "out"
    code, out, err = in_process(["stage1", word], root)
    assert code == 2 and out == "" and not root.exists()
    line = _one_error(err)
    assert line == f"error: {word}: overrides are KEY=VALUE; did you mean {override}?", line
    assert "EQUAL" not in line and "EOF" not in line


def test_a_bare_word_of_no_group_says_key_value(tmp_path):
    code, _, err = in_process(["stage1", TINY, "nonsense"], tmp_path / "out")
    line = _one_error(err)
    assert code == 2 and line.startswith("error: nonsense: overrides are KEY=VALUE"), line
    assert "EQUAL" not in line and "did you mean" not in line


# -- a user's robot config, from another folder ------------------------------------------------
def _user_folder(tmp_path):
    """A user's folder with its own robot config, and another folder to work from."""
    from catalyst_cli.config.compose import CONF_DIR

    user = tmp_path / "mine"
    (user / "conf" / "robot").mkdir(parents=True)
    text = (CONF_DIR / "robot" / "yaw_pitch_pitch.yaml").read_text()
    (user / "conf" / "robot" / "arm2.yaml").write_text(
        text.replace("name: yaw_pitch_pitch", "name: arm2"))
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    return user, elsewhere


def test_feedforward_load_from_another_folder_says_where_configs_are_found(
        tmp_path, monkeypatch):
    from catalyst_cli import PPLM, Feedforward

    user, elsewhere = _user_folder(tmp_path)
    rng = np.random.default_rng(0)
    X, Y = rng.normal(size=(60, 9)), rng.normal(size=(60, 3))
    path = elsewhere / "model.npz"
    PPLM(n_components=1, random_state=0, max_iter=5).fit(X, Y).save(path, {"robot": "arm2"})
    monkeypatch.chdir(elsewhere)
    monkeypatch.delenv("CATALYST_CONFIG_DIR", raising=False)
    with pytest.raises(BadInput) as caught:
        Feedforward.load(path, robot="arm2")
    text = str(caught.value)
    assert text.startswith("robot=arm2: no such robot config"), text
    assert "./conf of the working directory" in text and "--config-dir" in text
    assert "CATALYST_CONFIG_DIR" in text
    assert re.search(r"searched \S+/conf/robot", text), text  # what was looked through


def test_cli_robot_from_another_folder_says_where_configs_are_found(tmp_path, monkeypatch):
    _, elsewhere = _user_folder(tmp_path)
    monkeypatch.chdir(elsewhere)
    monkeypatch.delenv("CATALYST_CONFIG_DIR", raising=False)
    code, _, err = in_process(["stage1", TINY, "robot=arm2"], elsewhere / "out")
    line = _one_error(err)
    assert code == 2 and "no such robot config" in line
    assert "--config-dir" in line and "CATALYST_CONFIG_DIR" in line and "searched " in line


# -- SIGTERM ----------------------------------------------------------------------------------
@pytest.mark.slow
def test_sigterm_during_a_reproduction_is_as_graceful_as_ctrl_c(tmp_path):
    """SIGTERM to the whole process group (SLURM signals every process of the job) once the
    first artifact is in and a pool worker is building the next: exit 143, the one interrupted
    line counting what is kept, no leaked-semaphore warnings, no temporary folder left."""
    root = tmp_path / "out"
    # SIGINT and SIGTERM at their defaults in the child, whatever this suite inherited
    proc = subprocess.Popen(command("reproduce", TINY), env=env_for(root),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True,
                            preexec_fn=lambda: [signal.signal(s, signal.SIG_DFL)
                                                for s in (signal.SIGINT, signal.SIGTERM)])
    lines, building = [], False
    try:
        # the first artifact is published ("[1/"); SIGTERM the group once the next is building
        lines, building = signal_while_building(
            proc, "[1/", lambda: any(root.glob("*/.tmp-*")),
            lambda: os.killpg(proc.pid, signal.SIGTERM), 120)
        _, rest = proc.communicate(timeout=180)
    finally:
        kill_group(proc)
    lines += (rest or "").splitlines()
    assert building, lines
    assert proc.returncode == 143, lines
    errors = error_lines("\n".join(lines))
    m = re.fullmatch(r"error: interrupted \(SIGTERM\); (\d+) finished artifacts? (?:is|are) "
                     r"kept; anything still building was discarded",
                     errors[-1]) if len(errors) == 1 else None
    assert m, lines
    assert int(m[1]) == len(artifact_dirs(root)) >= 1, lines
    assert not any("leaked" in line or "Traceback" in line for line in lines), lines
    assert temporaries(root) == [], temporaries(root)

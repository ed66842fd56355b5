"""Bad input keeps the useful half of the message: the available options, a close match, a
quoting hint, the key that is wrong, the robot file's own limit. Each case: exit 2, one `error:`
line, nothing written. Through `cli.main` in this process; the expected option lists come from
the config folders themselves, not from the code under test.
"""

from __future__ import annotations

import re
import shutil

import pytest

from reliability_tools import TINY, error_lines, in_process

from catalyst_cli.config import CONF_DIR


def _options(group: str) -> str:
    return " ".join(sorted(p.stem for p in (CONF_DIR / group).glob("*.yaml")))


def _refused(args, tmp_path) -> str:
    root = tmp_path / "out"
    code, out, err = in_process(args, root)
    assert code == 2, (code, out, err)
    assert error_lines(err) == err.strip().splitlines() and len(error_lines(err)) == 1, err
    assert "Traceback" not in err and not root.exists()
    return error_lines(err)[0]


# reproduce refuses trajectory= itself (it trains on every dataset), so it is asked about plant=
@pytest.mark.parametrize("command, group, typo, meant", [("stage1", "trajectory", "cubci", "cubic"),
                                                          ("reproduce", "plant", "defualt",
                                                           "default")])
def test_an_unknown_group_option_lists_the_available_ones(command, group, typo, meant, tmp_path):
    line = _refused([command, TINY, f"{group}={typo}"], tmp_path)
    assert f"Available options: {_options(group)}" in line
    assert f"did you mean {meant}?" in line


def test_the_options_of_every_group_are_listed(tmp_path):
    for group in ("robot", "evaluate", "experiment", "plant"):
        line = _refused(["stage1", TINY, f"{group}=nope"], tmp_path)
        assert line.endswith(f"Available options: {_options(group)}"), line


@pytest.mark.parametrize("override", ["trajectory.w_z=1", "+trajectory.w_z=1"])
def test_a_misspelt_key_is_named_with_its_close_match(override, tmp_path):
    line = _refused(["stage2", TINY, override], tmp_path)
    assert "trajectory.w_z: no such key" in line and "w_s" in line
    assert "Could not override" not in line and "To append" not in line


def test_a_list_the_shell_split_asks_for_quotes(tmp_path):
    # what `catalyst reproduce seeds=[0, 1]` passes on: the shell splits at the space
    line = _refused(["reproduce", TINY, "seeds=[0,", "1]"], tmp_path)
    assert "quote it ('seeds=[0,1]')" in line and "no viable alternative" not in line


@pytest.mark.parametrize("override, said", [
    ("seeds=[0,1", "seeds=[0,1: '[' is never closed"),
    ("trajectory.name='cubic", "trajectory.name='cubic: unclosed ' quote"),
    ("seeds=[0,1]]", "seeds=[0,1]]: extraneous input ']'"),  # Hydra's words, said once
])
def test_a_syntax_error_names_its_override(override, said, tmp_path):
    line = _refused(["reproduce", TINY, "plant=default", override], tmp_path)
    assert line.startswith(f"error: {said}"), line
    assert "no viable alternative" not in line and "Error parsing override" not in line


def test_a_list_of_the_wrong_length_blames_that_list(tmp_path):
    line = _refused(["stage1", TINY, "robot.q_min=[-1,-1]"], tmp_path)
    assert line.startswith("error: invalid config robot.q_min=[-1.0, -1.0]: needs one value "
                           "per joint (3)"), line
    assert "q_max" not in line


def test_a_negative_c_max_blames_c_max(tmp_path):
    line = _refused(["stage1", TINY, "stage1.c_max=-3"], tmp_path)
    assert "stage1.c_max=-3" in line and "c_min" not in line


@pytest.mark.parametrize("command", ["stage1", "reproduce"])
def test_a_range_beyond_the_urdf_is_refused_before_anything_is_built(command, tmp_path):
    # robots/yaw_pitch_pitch/robot.urdf: <limit lower="-1.5" upper="1.5" velocity="5.0"/>
    line = _refused([command, TINY, "robot.q_max=[3.0,1.5,1.5]"], tmp_path)
    assert re.search(r"robot\.q_max\[1\] = 3 is beyond joint joint1's upper limit 1\.5 in "
                     r"\S+/robots/yaw_pitch_pitch/robot\.urdf$", line), line


def test_a_velocity_beyond_the_urdf_is_refused(tmp_path):
    line = _refused(["stage2", TINY, "trajectory=chirp", "robot.qd_max=[5,9,5]"], tmp_path)
    assert "robot.qd_max[2] = 9 exceeds joint joint2's velocity limit 5 in" in line


def test_a_range_beyond_the_mjcf_is_refused(tmp_path):
    """A user's robot whose plant (MJCF) is narrower than its CAD model on one joint: the files
    disagree, which is said first (the range is then beyond the MJCF's too)."""
    user = tmp_path / "mine"
    shutil.copytree(CONF_DIR.parent / "robots" / "yaw_pitch_pitch", user / "robots" / "narrow")
    xml = user / "robots" / "narrow" / "robot.xml"
    text = xml.read_text()
    assert text.count('name="joint3" axis="0 1 0" range="-1.5 1.5"') == 1
    xml.write_text(text.replace('name="joint3" axis="0 1 0" range="-1.5 1.5"',
                                'name="joint3" axis="0 1 0" range="-1.2 1.5"'))
    (user / "conf" / "robot").mkdir(parents=True)
    (user / "conf" / "robot" / "narrow.yaml").write_text(
        (CONF_DIR / "robot" / "yaw_pitch_pitch.yaml").read_text()
        .replace("robots/yaw_pitch_pitch/", "robots/narrow/"))
    line = _refused(["--config-dir", str(user / "conf"), "stage1", TINY, "robot=narrow"],
                    tmp_path)
    assert line == (f"error: {xml.parent}: URDF and MJCF disagree: joint3 range (-1.5 1.5) in "
                    "robot.urdf, (-1.2 1.5) in robot.xml"), line


def test_a_missing_config_dir_is_refused(tmp_path):
    line = _refused(["stage1", TINY, "--config-dir", str(tmp_path / "nowhere")], tmp_path)
    assert line == f"error: --config-dir {tmp_path / 'nowhere'}: no such directory"


def test_new_robot_refuses_to_overwrite_or_guess(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = in_process(["new-robot", "arm", "--from", "yaw_pitch_pitch"], tmp_path / "o")
    assert code == 0 and err == "", err
    written = sorted(p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("*")
                     if p.is_file())
    assert written == ["conf/robot/arm.yaml", "robots/arm/README.md", "robots/arm/robot.urdf",
                       "robots/arm/robot.xml"]
    source = CONF_DIR.parent / "robots" / "yaw_pitch_pitch"
    for name in ("robot.urdf", "robot.xml"):
        # a copy but for its own name in the root element (<robot name>, <mujoco model>)
        copied = (tmp_path / "robots" / "arm" / name).read_text()
        assert copied.replace('"arm"', '"yaw_pitch_pitch"', 1) == (source / name).read_text()
    before = {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()}
    for args, fragment in ((["new-robot", "arm"], "exists already"),
                           (["new-robot", "yaw_pitch_pitch"], "exists already"),
                           (["new-robot", "other", "--from", "yaw_pitch_pich"],
                            "did you mean yaw_pitch_pitch"),
                           (["new-robot", "9lives"], "letters, digits and underscores")):
        line = _refused(args, tmp_path)
        assert fragment in line, line
    assert {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()} == before

"""Robot onboarding catches mistakes: a URDF and an MJCF that disagree, an inertial that is not
physical, a user's robot whose files are missing. Each bad robot is a shipped one copied (by
`catalyst new-robot` or file copies) with one value edited; each is refused with one line in the
project's words, exit 2, before anything is built or written."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from reliability_tools import TINY, error_lines, in_process

from catalyst_cli.errors import BadInput
from catalyst_cli.sim import RobotModel
from catalyst_cli.sim.agreement import check_files_agree

ROOT = Path(__file__).resolve().parents[1]
ROBOTS = sorted(p for p in (ROOT / "robots").iterdir() if p.is_dir())
ARM = ROOT / "robots" / "yaw_pitch_pitch"
CHEAP_STAGE1 = ("stage1", TINY, "stage1.c_max=2")  # a one-second build if nothing refused it


def _copy(tmp_path: Path, name: str = "arm", source: Path = ARM) -> Path:
    folder = tmp_path / name
    shutil.copytree(source, folder)
    return folder


def _edit(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert text.count(old) == 1, (path, old)
    path.write_text(text.replace(old, new))


def _refused_by_agreement(folder: Path) -> str:
    with pytest.raises(BadInput) as exc:
        check_files_agree(folder / "robot.urdf", folder / "robot.xml")
    line = str(exc.value)
    assert "\n" not in line
    return line


def _refused(args, cwd: Path, monkeypatch) -> str:
    """`catalyst ARGS` run in ``cwd``: exit 2, one error line, no traceback, no store written."""
    monkeypatch.chdir(cwd)
    store = cwd / "out"
    code, out, err = in_process(args, store)
    assert code == 2, (code, out, err)
    lines = error_lines(err)
    assert lines == err.strip().splitlines() and len(lines) == 1, err
    assert "Traceback" not in err and not store.exists()
    return lines[0]


def _user_robot(tmp_path: Path, monkeypatch, name: str = "myarm") -> Path:
    """A user's robot made by `catalyst new-robot` in ``tmp_path``; returns its folder."""
    monkeypatch.chdir(tmp_path)
    code, out, err = in_process(["new-robot", name, "--from", "yaw_pitch_pitch"],
                                tmp_path / "unused")
    assert code == 0, err
    return tmp_path / "robots" / name


# ------------------------------------------------------------- URDF and MJCF agree


@pytest.mark.parametrize("robot", ROBOTS, ids=lambda p: p.name)
def test_every_shipped_robot_has_agreeing_files(robot):
    check_files_agree(robot / "robot.urdf", robot / "robot.xml")


# (file, old text, new text, the difference named)
DIFFERENCES = {
    "mass": ("robot.xml", 'mass="4.0"', 'mass="3.125"',
             "link2 mass 4.0 kg in robot.urdf, 3.125 kg in robot.xml"),
    "mass_within_1e-6": ("robot.xml", 'mass="4.0"', 'mass="4.000001"', None),
    "com": ("robot.xml", 'pos="0 0 0.22" mass', 'pos="0 0.0001 0.22" mass',
            "link2 COM (0 0 0.22) m in robot.urdf, (0 0.0001 0.22) m in robot.xml (in the "
            "frame of link2 in robot.urdf, at q = 0)"),
    "inertia": ("robot.xml", 'fullinertia="0.060 0.060 0.008 0 0 0"',
                'fullinertia="0.060 0.0601 0.008 0 0 0"',
                "link2 inertia about its COM (Ixx Iyy Izz Ixy Ixz Iyz) (0.06 0.06 0.008 0 0 0) "
                "kg m^2 in robot.urdf, (0.06 0.0601 0.008 0 0 0) kg m^2 in robot.xml"),
    "inertia_product": ("robot.urdf", 'izz="0.006" ixy="0" ixz="0" iyz="0.001"',
                        'izz="0.006" ixy="0" ixz="0" iyz="0.0011"',
                        "link3 inertia about its COM (Ixx Iyy Izz Ixy Ixz Iyz) (0.032 0.032 "
                        "0.006 0 0 0.0011) kg m^2 in robot.urdf, (0.032 0.032 0.006 0 0 0.001)"),
    # The same tensor as diaginertia + quat (principal axes turned 90 degrees about x): agrees.
    "diaginertia_quat": ("robot.xml", 'fullinertia="0.060 0.060 0.008 0 0 0"',
                         'diaginertia="0.060 0.008 0.060" '
                         'quat="0.7071067811865476 0.7071067811865475 0 0"', None),
    # ... and with the quat left out it is another tensor.
    "diaginertia_unturned": ("robot.xml", 'fullinertia="0.060 0.060 0.008 0 0 0"',
                             'diaginertia="0.060 0.008 0.060"',
                             "link2 inertia about its COM (Ixx Iyy Izz Ixy Ixz Iyz) (0.06 0.06 "
                             "0.008 0 0 0) kg m^2 in robot.urdf, (0.06 0.008 0.06 0 0 0)"),
    # A URDF inertia given in a frame turned by rpy: the same tensor when the moments follow.
    "urdf_rpy": ("robot.urdf", '<origin xyz="0 0 0.22" rpy="0 0 0"/>\n      <mass value="4.0"/>'
                 '\n      <inertia ixx="0.060" iyy="0.060" izz="0.008"',
                 '<origin xyz="0 0 0.22" rpy="1.5707963267948966 0 0"/>\n      <mass value="4.0"'
                 '/>\n      <inertia ixx="0.060" iyy="0.008" izz="0.060"', None),
    "urdf_rpy_unfollowed": ("robot.urdf", '<origin xyz="0 0 0.22" rpy="0 0 0"/>',
                            '<origin xyz="0 0 0.22" rpy="1.5707963267948966 0 0"/>',
                            "link2 inertia about its COM (Ixx Iyy Izz Ixy Ixz Iyz) (0.06 0.008 "
                            "0.06 0 0 0) kg m^2 in robot.urdf, (0.06 0.06 0.008 0 0 0)"),
    "axis": ("robot.xml", 'name="joint2" axis="0 1 0"', 'name="joint2" axis="1 0 0"',
             "joint2 axis (0 1 0) in robot.urdf, (1 0 0) in robot.xml"),
    "axis_sign": ("robot.xml", 'name="joint3" axis="0 1 0"', 'name="joint3" axis="0 -1 0"',
                  "joint3 axis (0 1 0) in robot.urdf, (0 -1 0) in robot.xml"),
    "joint_placement": ("robot.xml", '<body name="link3" pos="0 0 0.40">',
                        '<body name="link3" pos="0.01 0 0.40">',
                        "joint3 axis passes through (0 0 0) m in robot.urdf, (0.01 0 0) m in "
                        "robot.xml"),
    "range": ("robot.xml", 'name="joint3" axis="0 1 0" range="-1.5 1.5"',
              'name="joint3" axis="0 1 0" range="-1.2 1.5"',
              "joint3 range (-1.5 1.5) in robot.urdf, (-1.2 1.5) in robot.xml"),
    "effort_is_the_urdfs_alone": ("robot.urdf", 'effort="80" velocity="5.0"/>\n  </joint>\n\n'
                                  '  <joint name="joint3"', 'effort="55" velocity="5.0"/>\n  '
                                  '</joint>\n\n  <joint name="joint3"', None),
}


@pytest.mark.parametrize("case", sorted(DIFFERENCES))
def test_a_difference_between_urdf_and_mjcf_is_named(case, tmp_path):
    file, old, new, named = DIFFERENCES[case]
    folder = _copy(tmp_path)
    _edit(folder / file, old, new)
    if named is None:
        check_files_agree(folder / "robot.urdf", folder / "robot.xml")
        return
    line = _refused_by_agreement(folder)
    assert line.startswith(f"{folder}: URDF and MJCF disagree: {named}"), line


def test_joints_and_links_are_matched_by_name(tmp_path):
    folder = _copy(tmp_path)
    xml = folder / "robot.xml"
    xml.write_text(xml.read_text().replace('"joint3"', '"elbow"'))  # the joint and its motor
    assert _refused_by_agreement(folder) == (f"{folder}: URDF and MJCF disagree: joint joint3 "
                                             "is in robot.urdf but not in robot.xml")
    folder = _copy(tmp_path, "renamed_link")
    _edit(folder / "robot.xml", '<body name="link3"', '<body name="forearm"')
    assert _refused_by_agreement(folder) == (
        f"{folder}: URDF and MJCF disagree: joint3 moves link link3 in robot.urdf, link forearm "
        "in robot.xml; link link3 is not in robot.xml")


def test_a_link_fixed_to_a_moving_one_counts_with_it(tmp_path):
    """The Panda's URDF has a massless panda_link8 fixed to panda_link7; its MJCF none. Mass
    given to it in the URDF alone is a difference, named with the link it is fixed to."""
    folder = _copy(tmp_path, "panda", ROOT / "robots" / "panda")
    check_files_agree(folder / "robot.urdf", folder / "robot.xml")
    _edit(folder / "robot.urdf", '<link name="panda_link8" />',
          '<link name="panda_link8"><inertial><origin xyz="0 0 0.02" rpy="0 0 0"/>'
          '<mass value="0.5"/><inertia ixx="0.001" iyy="0.001" izz="0.001" ixy="0" ixz="0" '
          'iyz="0"/></inertial></link>')
    line = _refused_by_agreement(folder)
    assert line.endswith("panda_link7 (with panda_link8 fixed to it) mass 1.23552 kg in "
                         "robot.urdf, 0.735522 kg in robot.xml"), line


def test_a_link_fixed_in_the_mjcf_alone_is_named(tmp_path):
    folder = _copy(tmp_path)
    _edit(folder / "robot.xml", '<site name="ee"',
          '<body name="tool" pos="0 0 0.35"><inertial pos="0 0 0.02" mass="0.5" '
          'diaginertia="0.001 0.001 0.001"/></body>\n            <site name="ee"')
    assert _refused_by_agreement(folder).endswith(
        "link3 (with tool fixed to it) mass 3.0 kg in robot.urdf, 3.5 kg in robot.xml")


def test_a_urdf_joint_without_limits_is_named_before_pinocchio_reads_it(tmp_path):
    folder = _copy(tmp_path)
    _edit(folder / "robot.urdf", '<joint name="joint3" type="revolute">',
          '<joint name="joint3" type="continuous">')
    assert _refused_by_agreement(folder) == (f"robot file {folder / 'robot.urdf'}: joint joint3 "
                                             "has no range; give it limits")


def test_the_check_follows_the_files_content(tmp_path):
    folder = _copy(tmp_path)
    check_files_agree(folder / "robot.urdf", folder / "robot.xml")
    _edit(folder / "robot.xml", 'mass="4.0"', 'mass="3.125"')  # same paths, new bytes
    assert "link2 mass" in _refused_by_agreement(folder)


def test_a_users_robot_whose_files_disagree_is_refused_before_anything_is_built(
        tmp_path, monkeypatch):
    folder = _user_robot(tmp_path, monkeypatch)
    _edit(folder / "robot.urdf", '<mass value="4.0"/>', '<mass value="2.5"/>')
    _edit(folder / "robot.xml", 'mass="4.0"', 'mass="3.125"')
    for command in (CHEAP_STAGE1, ("reproduce", TINY)):
        line = _refused([*command, "robot=myarm"], tmp_path, monkeypatch)
        assert line == (f"error: {folder}: URDF and MJCF disagree: link2 mass 2.5 kg in "
                        "robot.urdf, 3.125 kg in robot.xml"), line


def test_a_shipped_robot_is_checked_too(tmp_path, monkeypatch):
    """The shipped arm's config, its MJCF swapped for an edited copy by an override."""
    folder = _copy(tmp_path)
    _edit(folder / "robot.urdf", '0.12" rpy="0 0 0"/>\n    <axis xyz="0 1 0"/>\n    <limit lower="-1.5"',
          '0.12" rpy="0 0 0"/>\n    <axis xyz="0 1 0"/>\n    <limit lower="-1.4"')
    line = _refused([*CHEAP_STAGE1, f"robot.urdf={folder / 'robot.urdf'}",
                     f"robot.mjcf={ARM / 'robot.xml'}"], tmp_path, monkeypatch)
    assert line == (f"error: URDF and MJCF disagree: joint2 range (-1.4 1.5) in "
                    f"{folder / 'robot.urdf'}, (-1.5 1.5) in {ARM / 'robot.xml'}"), line


# ------------------------------------------------- physically invalid inertials, in our words

INERTIALS = {
    "negative_mass_mjcf": ("robot.xml", 'mass="4.0"', 'mass="-2.0"',
                           "link2: mass -2.0 kg must be positive"),
    "negative_mass_urdf": ("robot.urdf", '<mass value="4.0"/>', '<mass value="-2.0"/>',
                           "link2: mass -2.0 kg must be positive"),
    "zero_mass": ("robot.xml", 'mass="3.0"', 'mass="0"', "link3: mass 0.0 kg must be positive"),
    "triangle_mjcf": ("robot.xml", 'fullinertia="0.060 0.060 0.008 0 0 0"',
                      'fullinertia="0.010 0.010 0.030 0 0 0"',
                      "link2: inertia breaks the triangle inequality: Ixx + Iyy = 0.01 + 0.01 "
                      "kg m^2 is less than Izz = 0.03 kg m^2"),
    "triangle_urdf": ("robot.urdf", 'ixx="0.060" iyy="0.060" izz="0.008"',
                      'ixx="0.060" iyy="0.008" izz="0.1"',
                      "link2: inertia breaks the triangle inequality: Ixx + Iyy = 0.06 + 0.008 "
                      "kg m^2 is less than Izz = 0.1 kg m^2"),
    "triangle_rotated": ("robot.xml", 'fullinertia="0.060 0.060 0.008 0 0 0"',
                         'fullinertia="0.03 0.03 0.1 0.02 0 0"',
                         "link2: inertia breaks the triangle inequality: its principal moments "
                         "0.01 + 0.05 kg m^2 sum to less than the third, 0.1 kg m^2"),
    "not_positive_definite": ("robot.xml", 'fullinertia="0.060 0.060 0.008 0 0 0"',
                              'fullinertia="0.060 0.060 0.008 0.1 0 0"',
                              "link2: inertia tensor is not positive definite (principal "
                              "moments -0.04, 0.008, 0.16 kg m^2)"),
    "negative_moment": ("robot.urdf", 'ixx="0.060" iyy="0.060" izz="0.008"',
                        'ixx="-0.060" iyy="0.060" izz="0.008"',
                        "link2: inertia Ixx = -0.06 kg m^2 must be positive"),
}


@pytest.mark.parametrize("case", sorted(INERTIALS))
def test_a_bad_inertial_is_named_in_the_projects_words(case, tmp_path):
    file, old, new, said = INERTIALS[case]
    folder = _copy(tmp_path)
    _edit(folder / file, old, new)
    path = folder / file
    for check in (lambda: RobotModel.from_file(path),
                  lambda: check_files_agree(folder / "robot.urdf", folder / "robot.xml")):
        with pytest.raises(BadInput) as exc:
            check()
        assert str(exc.value) == f"robot file {path}: {said}"
        assert "balanceinertia" not in str(exc.value) and "mjMINVAL" not in str(exc.value)


def test_a_users_robot_with_a_negative_mass_is_refused(tmp_path, monkeypatch):
    folder = _user_robot(tmp_path, monkeypatch)
    _edit(folder / "robot.urdf", '<mass value="4.0"/>', '<mass value="-2.0"/>')
    _edit(folder / "robot.xml", 'mass="4.0"', 'mass="-2.0"')
    line = _refused([*CHEAP_STAGE1, "robot=myarm"], tmp_path, monkeypatch)
    assert line == f"error: robot file {folder / 'robot.urdf'}: link2: mass -2.0 kg must be positive"


# ------------------------------------------------------------- missing files of a user's robot


@pytest.mark.parametrize("kind, file", [("urdf", "robot.urdf"), ("mjcf", "robot.xml")])
def test_a_users_missing_robot_file_is_named_where_it_belongs(kind, file, tmp_path, monkeypatch):
    folder = _user_robot(tmp_path, monkeypatch)
    (folder / file).unlink()
    line = _refused([*CHEAP_STAGE1, "robot=myarm"], tmp_path, monkeypatch)
    assert line == (f"error: robot file {folder / file}: no such file (robot.{kind} = "
                    f"robots/myarm/{file}, relative to the folder that holds conf/)"), line
    # The same from elsewhere, the config folder given by --config-dir.
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    line = _refused(["--config-dir", str(tmp_path / "conf"), *CHEAP_STAGE1, "robot=myarm"],
                    elsewhere, monkeypatch)
    assert line.startswith(f"error: robot file {folder / file}: no such file"), line
    # new-robot, copying that robot, names the same place.
    line = _refused(["new-robot", "second", "--from", "myarm"], tmp_path, monkeypatch)
    assert line == f"error: robot myarm: file not found: {folder / file}", line


def test_new_robot_names_its_copies_after_the_new_arm(tmp_path, monkeypatch):
    """The copied URDF and MJCF carry the new name in their root element, and still agree."""
    folder = _user_robot(tmp_path, monkeypatch, name="arm2")
    assert '<robot name="arm2">' in (folder / "robot.urdf").read_text()
    assert '<mujoco model="arm2">' in (folder / "robot.xml").read_text()
    check_files_agree(str(folder / "robot.urdf"), str(folder / "robot.xml"))

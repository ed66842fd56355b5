"""`catalyst new-robot NAME --from ROBOT`: the files a robot of one's own starts from.

It writes ``robots/NAME/`` (copies of ROBOT's files and a README) and ``conf/robot/NAME.yaml``
(ROBOT's limits, paths to the copies) in the user's folder: beside ``--config-dir DIR``
(``DIR/robot/`` and ``DIR/../robots/``), else in the working directory. Nothing is overwritten.
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import yaml

from catalyst_cli.config.compose import config_dirs, resolve_path
from catalyst_cli.config.schema import did_you_mean
from catalyst_cli.errors import BadInput

_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]*")


def new_robot(name: str, source: str) -> list[Path]:
    """Write the new robot's files; returns the paths written. BadInput, with nothing written,
    if NAME is not a plain name or is taken, or ROBOT is unknown."""
    if not _NAME.fullmatch(name):
        raise BadInput(f"robot name {name!r}: use letters, digits and underscores, starting "
                       f"with a letter")
    dirs = config_dirs()
    conf = dirs[0] if len(dirs) > 1 else Path.cwd() / "conf"
    root = conf.parent
    known = {p.stem: p for d in reversed(dirs) for p in sorted((d / "robot").glob("*.yaml"))}
    if source not in known:
        raise BadInput(f"--from {source}: no such robot{did_you_mean(source, known)}; "
                       f"Available options: {' '.join(sorted(known))}")
    if name in known:
        raise BadInput(f"a robot named {name!r} exists already ({known[name]}); choose another "
                       f"name")
    spec = yaml.safe_load(known[source].read_text())
    urdf, mjcf = resolve_path(spec["urdf"]), resolve_path(spec["mjcf"])
    folder, yaml_path = root / "robots" / name, conf / "robot" / f"{name}.yaml"
    for path in (folder, yaml_path):
        if path.exists():
            raise BadInput(f"{path} exists; new-robot does not overwrite it")
    mine = len(dirs) > 1 and known[source].is_relative_to(dirs[0])
    for key, path in (("urdf", urdf), ("mjcf", mjcf)):
        if not path.is_file():
            if mine and not Path(spec[key]).expanduser().is_absolute():
                # A user's robot: its files belong beside their conf/, not in the package
                # (the last place looked).
                path = root / spec[key]
            raise BadInput(f"robot {source}: file not found: {path}")
    try:
        # The whole folder, so that meshes or included files next to the URDF come along.
        shutil.copytree(urdf.parent, folder)
        if mjcf.parent != urdf.parent:
            shutil.copy2(mjcf, folder / mjcf.name)
        _rename(folder / urdf.name, r'(<robot\s+name=")[^"]*(")', name)
        _rename(folder / mjcf.name, r'(<mujoco\s+model=")[^"]*(")', name)
        source_readme = folder / "README.md"
        notes = source_readme.read_text() if source_readme.is_file() else ""
        source_readme.write_text(_readme(name, source, notes))
        spec.update(name=name, urdf=f"robots/{name}/{urdf.name}",
                    mjcf=f"robots/{name}/{mjcf.name}")
        yaml_path.parent.mkdir(parents=True, exist_ok=True)
        yaml_path.write_text(_HEADER.format(name=name, source=source)
                             + yaml.safe_dump(spec, sort_keys=False, default_flow_style=None))
    except BaseException:
        shutil.rmtree(folder, ignore_errors=True)
        yaml_path.unlink(missing_ok=True)
        raise
    return [yaml_path, *sorted(p for p in folder.rglob("*") if p.is_file())]


def _rename(path: Path, pattern: str, name: str) -> None:
    """The copy's own name in its root element, so that tools showing a model's name (MuJoCo's
    viewer, URDF checkers) do not call the user's arm by its source's name."""
    text = path.read_text()
    path.write_text(re.sub(pattern, rf"\g<1>{name}\g<2>", text, count=1))


_HEADER = """\
# Robot {name}, started from {source} by `catalyst new-robot`.
# Paths are relative to the folder that holds conf/ (looked up there first, then in the
# package). Limits: one value per joint, in rad, rad/s and rad/s^2, inside the joint ranges
# and velocity limits of both files (checked before anything is built).
"""


def _readme(name: str, source: str, notes: str) -> str:
    head = f"""# {name}

Started from `{source}` by `catalyst new-robot {name} --from {source}`:
the files here are copies of {source}'s, to be made {name}'s.

1. Edit `robot.urdf` (the CAD model: Stage 1's M(q) and the controllers' model) and the MJCF
   (the plant) so that both describe {name}, with the same kinematics and inertia.
2. Edit `conf/robot/{name}.yaml`: `q_min`/`q_max` inside both files' joint ranges, `qd_max`
   inside the URDF's velocity limits, `qdd_max`, one value per joint.
3. Replace this README with a table of {name}'s numbers (link lengths, masses, COMs, inertia
   tensors, limits) and where each comes from.
4. Check it in about a minute: `catalyst reproduce experiment=tiny robot={name}`. Then check the
   evaluation's feedback gains (`evaluate.kp`, `evaluate.kd`; see the robots README, step 5).
"""
    if not notes.strip():
        return head
    return head + f"\n## Notes of {source} (they describe {source} until edited)\n\n" + notes

"""Packaging beyond pyproject.toml: ship conf/ and robots/ inside the package.

Both folders stay at the top of the repository, where users and docs find them; an installed
package carries them as ``catalyst_cli/conf`` and ``catalyst_cli/robots``
(``catalyst_cli.config.compose.DATA_ROOT`` finds either).
"""

import json
import subprocess
from pathlib import Path

from setuptools import find_packages, setup
from setuptools.command.build_py import build_py

BUILD_INFO = "_build_info.json"  # read by catalyst_cli.pipeline.base.git_state

HERE = Path(__file__).parent
DATA = {"conf": "catalyst_cli.conf", "robots": "catalyst_cli.robots"}
# Every folder of the data trees is a package of data files, so setuptools copies it as it is.
folders = {f"{package}{'.'.join(('', *d.relative_to(HERE / top).parts))}": d.relative_to(HERE)
           for top, package in DATA.items()
           for d in [HERE / top, *sorted(p for p in (HERE / top).rglob("*") if p.is_dir())]}


def _git(*args: str) -> str | None:
    try:
        res = subprocess.run(["git", "-C", str(HERE), *args], capture_output=True, text=True,
                             timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return res.stdout.strip() if res.returncode == 0 else None


class BuildWithCommit(build_py):
    """Also write the source checkout's commit into the built package: an installed copy has
    no .git of its own, and its artifacts should still name the commit they came from."""

    def run(self):
        super().run()
        if getattr(self, "editable_mode", False):
            return  # an editable install runs the checkout itself, whose .git names the commit
        commit = _git("rev-parse", "HEAD") if (HERE / ".git").exists() else None
        status = _git("status", "--porcelain") if commit else None
        info = {"commit": commit, "dirty": None if status is None else bool(status.strip())}
        out = Path(self.build_lib) / "catalyst_cli" / BUILD_INFO
        out.write_text(json.dumps(info) + "\n")


setup(cmdclass={"build_py": BuildWithCommit},
      packages=find_packages(include=["catalyst_cli*"]) + list(folders),
      package_dir={name: str(path) for name, path in folders.items()},
      package_data={name: ["*"] for name in folders})

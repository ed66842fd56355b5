"""Packaging beyond pyproject.toml: ship conf/ and robots/ inside the package.

Both folders stay at the top of the repository, where users and docs find them; an installed
package carries them as ``catalyst_cli/conf`` and ``catalyst_cli/robots``
(``catalyst_cli.config.compose.DATA_ROOT`` finds either).
"""

from pathlib import Path

from setuptools import find_packages, setup

HERE = Path(__file__).parent
DATA = {"conf": "catalyst_cli.conf", "robots": "catalyst_cli.robots"}
# Every folder of the data trees is a package of data files, so setuptools copies it as it is.
folders = {f"{package}{'.'.join(('', *d.relative_to(HERE / top).parts))}": d.relative_to(HERE)
           for top, package in DATA.items()
           for d in [HERE / top, *sorted(p for p in (HERE / top).rglob("*") if p.is_dir())]}
setup(packages=find_packages(include=["catalyst_cli*"]) + list(folders),
      package_dir={name: str(path) for name, path in folders.items()},
      package_data={name: ["*"] for name in folders})

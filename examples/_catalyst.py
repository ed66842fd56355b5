"""What the examples share: run a `catalyst` command and read back the artifact it names."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path


def catalyst(*args: str) -> list[str]:
    """Run ``catalyst ARGS`` (this interpreter's install) and return its stdout lines.

    A failure prints catalyst's own ``error:`` line and exits with its status.
    """
    proc = subprocess.run([sys.executable, "-m", "catalyst_cli", *args], text=True,
                          capture_output=True)
    if proc.returncode != 0:
        sys.stderr.write(proc.stderr)
        raise SystemExit(proc.returncode)
    return proc.stdout.splitlines()


def artifact(stage: str, *overrides: str) -> Path:
    """The folder of a stage's artifact, built first if missing (the last line names it)."""
    last = catalyst(stage, *overrides, "--quiet")[-1].split()
    assert last[0] == stage, last
    return Path(last[-1])

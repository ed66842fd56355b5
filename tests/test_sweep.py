"""Workers compose the config again from conf/: a key that differs from the planned one (conf/
edited while a run is in progress) must stop the worker before it builds anything."""

from __future__ import annotations

import pytest

from catalyst_cli.errors import RuntimeFailure
from catalyst_cli.stages.base import Job
from catalyst_cli.stages.runner import Runner
from catalyst_cli.store import Store
from catalyst_cli.sweep import run_one

JOB = Job("stage2", ("experiment=tiny", "trajectory=cubic"))


def test_a_worker_refuses_a_key_other_than_the_planned_one(tmp_path):
    with pytest.raises(RuntimeFailure, match="conf/ or a robot file changed while the run was in progress"):
        run_one(JOB, str(tmp_path), quiet=True, expected_key="0" * 16)
    assert not (tmp_path / "stage2").exists() or not any((tmp_path / "stage2").iterdir())


def test_a_worker_builds_the_planned_key(tmp_path):
    key = Runner(Store(tmp_path)).key(JOB)
    assert run_one(JOB, str(tmp_path), quiet=True, expected_key=key).key == key

"""Thread pools pinned in every build, whatever the process imported before.

threadpoolctl limits only the native libraries already loaded, so a BLAS or OpenMP runtime loaded
inside a build used to keep its own thread count. The oracles: threadpoolctl's own report of
every loaded pool, and the payload of the same build made in two processes that import in
different orders (byte for byte).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from reliability_tools import CHEAP

from catalyst_cli.pipeline.base import Job
from catalyst_cli.pipeline.runner import Runner, available_cores, build_threads
from catalyst_cli.store import Store

PROJECT = Path(__file__).resolve().parents[1]

# Reports the thread count of every pool loaded inside pinned_threads, in a process that loaded
# no OpenMP runtime before (scikit-learn's comes in with the import inside the context).
PINNED = """
import json
from threadpoolctl import threadpool_info
from catalyst_cli.pipeline.runner import pinned_threads
before = sorted(lib["user_api"] for lib in threadpool_info())
with pinned_threads(1):
    import sklearn.cluster  # noqa: F401  (what a build's k-means start imports)
    inside = [(lib["user_api"], lib["num_threads"]) for lib in threadpool_info()]
print(json.dumps({"before": before, "inside": inside}))
"""

# Builds one train artifact the way a pool worker does (max_threads=1) or the driver does
# (None), after importing SciPy and scikit-learn first ("eager") or not at all ("lazy").
BUILD = """
import json, sys
order, root, cap, *overrides = sys.argv[1:]
if order == "eager":
    import scipy.linalg, scipy.optimize, sklearn.cluster, sklearn.mixture  # noqa: F401
from threadpoolctl import threadpool_info
from catalyst_cli.pipeline.base import Job
from catalyst_cli.pipeline.runner import Runner
from catalyst_cli.store import Store
loaded = sorted(lib["user_api"] for lib in threadpool_info())
runner = Runner(Store(root), max_threads=None if cap == "none" else int(cap))
built = runner.ensure(Job("train", tuple(overrides)))
print(json.dumps({"loaded_before": loaded, "path": str(built.path)}))
"""


def _python(code: str, *args: str) -> dict:
    env = {**os.environ, "PYTHONPATH": str(PROJECT)}
    for name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        env.pop(name, None)  # the libraries' own defaults: every core
    out = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True,
                         env=env, cwd=PROJECT, timeout=600)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_build_threads_takes_the_stage_count_under_the_cap():
    cores = available_cores()
    assert build_threads(1) == 1
    assert build_threads(None) == cores
    assert build_threads(None, 1) == 1
    assert build_threads(3, 2) == 2


def test_a_runtime_loaded_inside_the_pin_runs_the_pinned_thread_count():
    report = _python(PINNED)
    assert "openmp" not in report["before"]  # else the import order under test did not happen
    apis = {api for api, _ in report["inside"]}
    assert {"openmp", "blas"} <= apis
    assert all(n == 1 for _, n in report["inside"]), report["inside"]


@pytest.fixture(scope="module")
def upstream(tmp_path_factory) -> Path:
    """A store holding the train job's upstream artifacts (CHEAP's cubic chain)."""
    root = tmp_path_factory.mktemp("upstream")
    runner = Runner(Store(root))
    job = Job("train", CHEAP)
    for up in runner.stage("train").inputs(job).values():
        runner.ensure(up)
    return root


def _payload(path: Path) -> dict[str, bytes]:
    files = {p.relative_to(path).as_posix(): p.read_bytes()
             for p in sorted(path.rglob("*")) if p.is_file() and p.name != "meta.json"}
    meta = json.loads((path / "meta.json").read_text())
    files["meta.json:summary"] = json.dumps(
        {k: v for k, v in meta["summary"].items() if not k.endswith("_s")},
        sort_keys=True).encode()
    return files


@pytest.mark.parametrize("cap", ["1", "none"])
def test_the_same_build_imported_in_two_orders_gives_the_same_bytes(upstream, tmp_path, cap):
    payloads = {}
    for order in ("eager", "lazy"):
        root = tmp_path / order
        shutil.copytree(upstream, root)
        report = _python(BUILD, order, str(root), cap, *CHEAP)
        if order == "lazy":  # nothing with a thread pool of its own before the build
            assert "openmp" not in report["loaded_before"], report
        else:
            assert "openmp" in report["loaded_before"], report
        payloads[order] = _payload(Path(report["path"]))
    assert payloads["eager"].keys() == payloads["lazy"].keys()
    for name in payloads["eager"]:
        assert payloads["eager"][name] == payloads["lazy"][name], name

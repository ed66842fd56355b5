"""Run benchmark modules' ``run()`` and write outputs/bench/bench.json.

Each row: name, value, unit, and where there is one, the reference measured in the same run and
the ratio to it. ``python -m bench`` runs every bench/bench_*.py module; ``python -m bench
collect em`` only those; ``python -m bench goals`` (``make bench``) the speed goal table
(bench/goals.py).
"""

from __future__ import annotations

import importlib
import json
import os
import pkgutil
import platform
import sys
import time
from pathlib import Path

import bench


def main(selected: list[str]) -> int:
    names = sorted(m.name for m in pkgutil.iter_modules(bench.__path__)
                   if m.name.startswith("bench_"))
    if selected:
        names = [n for n in ["goals", *names] if n.removeprefix("bench_") in selected]
    rows, failures = [], []
    for name in names:
        start = time.perf_counter()
        print(f"# {name}", flush=True)
        try:
            module_rows = importlib.import_module(f"bench.{name}").run()
        except Exception as exc:  # a broken benchmark is reported, the others still run
            failures.append(f"{name}: {type(exc).__name__}: {exc}")
            continue
        values = {r["name"]: r["value"] for r in module_rows}
        for row in module_rows:
            row.setdefault("module", name)
            if row.get("reference") in values:  # the reference row's value, beside the ratio
                row.setdefault("reference_value", values[row["reference"]])
            rows.append(row)
            print(_format(row), flush=True)
        print(f"  ({time.perf_counter() - start:.1f} s)", flush=True)
    out = Path(os.environ.get("CATALYST_OUTPUTS", "outputs")) / "bench"
    out.mkdir(parents=True, exist_ok=True)
    report = {"machine": {"python": platform.python_version(), "cpus": os.cpu_count(),
                          "platform": platform.platform()},
              "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "rows": rows, "failures": failures}
    tmp = out / "bench.json.tmp"
    tmp.write_text(json.dumps(report, indent=2))
    tmp.replace(out / "bench.json")
    print(f"wrote {out / 'bench.json'}")
    for f in failures:
        print(f"failed: {f}", file=sys.stderr)
    return 0


def _format(row: dict) -> str:
    value = "-" if row["value"] is None else f"{row['value']:.4g}"
    text = f"  {row['name']:<48} {value:>12} {row['unit']:<8}"
    if row.get("ratio") is not None:
        ref = row.get("reference_value")
        text += f"  {row['ratio']:.2f}x vs {row.get('reference')}" + (
            f" ({ref:.4g})" if isinstance(ref, (int, float)) else "")
    if row.get("goal"):
        text += f"  [goal {row['goal']}]"
    if row.get("note"):
        text += f"  ({row['note']})"
    return text


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

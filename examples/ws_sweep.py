"""Run a w_s sweep of the OPCET (Stage 2) and plot its alignment to PNG (the paper's Fig. 6).

    python examples/ws_sweep.py [--w-s 0,0.2,2.0] [--out ws_sweep.png] [OVERRIDES...]

Runs ``catalyst stage2 -m trajectory.w_s=<values> OVERRIDES`` (the points in parallel, cached
ones reused), reads each artifact's meta.json and plots the alignment RMSE between the OPCET's
fitted means and Stage 1's targets against w_s: from a fresh EM, from an EM started at the
targets, and the paper's values. Prints one JSON line with the numbers plotted.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from _catalyst import catalyst  # noqa: E402

CURVES = {"align_rmse": "fresh EM", "align_rmse_target_init": "EM started at the targets",
          "paper_align_rmse": "paper"}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--w-s", default="0,0.2,2.0", help="comma-separated w_s values")
    parser.add_argument("--out", default="ws_sweep.png")
    parser.add_argument("overrides", nargs="*", help="Hydra overrides, e.g. experiment=tiny")
    args = parser.parse_args(argv)
    lines = catalyst("stage2", "-m", f"trajectory.w_s={args.w_s}", *args.overrides, "--quiet")
    folders = [Path(line.split()[-1]) for line in lines if line.startswith("stage2 ")]
    points = []
    for folder in folders:
        meta = json.loads((folder / "meta.json").read_text())
        summary = meta["summary"]
        points.append({"w_s": meta["config"]["trajectory"]["w_s"], "key": meta["key"],
                       **{k: summary.get(k) for k in CURVES}})
    points.sort(key=lambda p: p["w_s"])
    fig, ax = plt.subplots(figsize=(5, 3.5))
    for field, label in CURVES.items():
        xs = [p["w_s"] for p in points if p[field] is not None]
        ys = [p[field] for p in points if p[field] is not None]
        ax.plot(xs, ys, marker="o", ls=":" if field == "paper_align_rmse" else "-", label=label)
    ax.set_xlabel("w_s")
    ax.set_ylabel("alignment RMSE [rad]")
    ax.set_title("OPCET means against Stage 1's targets")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(args.out, dpi=100)
    print(json.dumps({"png": args.out, "points": points}))


if __name__ == "__main__":
    main()

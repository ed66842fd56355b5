"""Load an evaluate artifact's Parquet with pandas and plot its series to PNG.

    python examples/plot_evaluation.py [--series PATH] [--reference NAME] [--out FILE] [OVERRIDES...]

Without ``--series`` it runs ``catalyst evaluate OVERRIDES`` first. Top row: the model's torque
tau_pred against the measured compensated torque tau, per joint; bottom row: q against q_ref.
Prints one JSON line with the torque nRMSE per joint (Eq. 15: RMSE over the range of tau),
computed here from the series.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from _catalyst import artifact  # noqa: E402


def joints(frame: pd.DataFrame) -> list[int]:
    return sorted(int(c[3:]) for c in frame.columns if c.startswith("tau") and c[3:].isdigit())


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--series", help="an evaluate series.parquet (default: run evaluate)")
    parser.add_argument("--reference", help="which reference to plot (default: the first)")
    parser.add_argument("--out", default="evaluation.png")
    parser.add_argument("overrides", nargs="*", help="Hydra overrides, e.g. experiment=tiny")
    args = parser.parse_args(argv)
    path = Path(args.series) if args.series else artifact("evaluate", *args.overrides) / \
        "series.parquet"
    series = pd.read_parquet(path)
    name = args.reference or series["reference"].iloc[0]
    s = series[series["reference"] == name]
    js = joints(s)
    fig, axes = plt.subplots(2, len(js), figsize=(4 * len(js), 6), sharex=True, squeeze=False)
    nrmse = {}
    for col, j in enumerate(js):
        tau, pred = s[f"tau{j}"].to_numpy(), s[f"tau_pred{j}"].to_numpy()
        nrmse[j] = float(np.sqrt(np.mean((pred - tau) ** 2)) / np.ptp(tau))
        top, bottom = axes[0, col], axes[1, col]
        top.plot(s["t"], tau, label="τ (measured, Eq. 6)", lw=1)
        top.plot(s["t"], pred, label="τ_pred (PPLM)", lw=1, ls="--")
        top.set_title(f"joint {j}: torque nRMSE {nrmse[j]:.3f}")
        top.set_ylabel("N m")
        bottom.plot(s["t"], s[f"q_ref{j}"], label="q_ref", lw=1)
        bottom.plot(s["t"], s[f"q{j}"], label="q", lw=1, ls="--")
        bottom.set_xlabel("t [s]")
        bottom.set_ylabel("rad")
    axes[0, 0].legend(loc="best", fontsize=8)
    axes[1, 0].legend(loc="best", fontsize=8)
    fig.suptitle(f"{path.parent.name}: reference {name}")
    fig.tight_layout()
    fig.savefig(args.out, dpi=100)
    print(json.dumps({"series": str(path), "reference": name, "png": args.out,
                      "torque_nrmse": nrmse}))


if __name__ == "__main__":
    main()

"""Joint 1, explained by experiment: what the store holds, measured, paired over seeds.

    python -m bench.joint1 [--seeds 0 1 2] [--n-fits 3] [--out FILE] [override ...]

Arms: the paper's five datasets as built, and the three OPCET-family datasets (catalyst, spread,
ill_centered) without the five high harmonics (``trajectory.harmonics_extra=[]``; chirp and cubic
have none). For each arm, case and seed whose evaluations of every EM fit are in the store
(nothing is built), it reads

- the torque nRMSE per joint and C_FB, averaged over the fits as the table does;
- the training data's RMS torque, the models' own fit RMSE on it (N m), its RMS velocity and
  acceleration per joint, its slow fraction (|qd| < 0.3 rad/s and |qdd| < 2 rad/s^2);
- the diagnose artifact (fit 0) when it is built: out-of-support fractions, predictive std;

then pairs arms on the same seed (Student t interval over the seeds): the cause (CATALYST with
and without the harmonics), the paper's comparison as built, and the rate-budget-matched one.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

from catalyst_cli.core.diagnostics import slow_fraction
from catalyst_cli.pipeline.base import Job
from catalyst_cli.configured import joint_columns, read_states
from catalyst_cli.pipeline.runner import Runner
from catalyst_cli.store import Store

NO_HH = "trajectory.harmonics_extra=[]"  # the five high harmonics (90-250) removed
ARMS = {
    **{d: (f"trajectory={d}",) for d in ("catalyst", "spread", "ill_centered", "chirp", "cubic")},
    # the rate-budget arms: only the OPCET family has the high harmonics
    **{f"{d}_no_hh": (f"trajectory={d}", NO_HH) for d in ("catalyst", "spread", "ill_centered")},
}
# (name, baseline arm, other arms): the cause (only the harmonics changed), the paper's
# comparison as built, and the rate-budget-matched comparison of the five datasets
COMPARISONS = (
    ("cause", "catalyst", ("catalyst_no_hh",)),
    ("as_built", "catalyst", ("spread", "ill_centered", "chirp", "cubic")),
    ("rate_matched", "catalyst_no_hh", ("spread_no_hh", "ill_centered_no_hh", "chirp", "cubic")),
)
CASES = ("case1", "case2")
DOF = 3


def _fit_metrics(runner: Runner, store: Store, overrides: tuple, n_fits: int):
    """The evaluate metrics of each EM fit that is in the store (the table averages them)."""
    fits = []
    for f in range(n_fits):
        ev = Job("evaluate", (*overrides, f"train.fit={f}") if n_fits > 1 else overrides)
        if store.status("evaluate", runner.key(ev)) == "ok":
            fits.append((ev, runner.ensure(ev)))
    return fits


def _cell(runner: Runner, store: Store, arm: tuple, seed: int, case: str,
          n_fits: int) -> dict | None:
    overrides = (*arm, f"evaluate={case}", f"seed={seed}")
    fits = _fit_metrics(runner, store, overrides, n_fits)
    if len(fits) < n_fits:
        return None
    frames = [pd.read_parquet(built.path / "metrics.parquet") for _, built in fits]
    per_fit = [m[m.joint > 0].groupby("joint").torque_nrmse.mean().to_numpy() for m in frames]
    collect = runner.ensure(Job("collect", overrides))
    _, tr = read_states(collect.path / "dataset.parquet", DOF, ("q", "qd", "qdd", "tau"))
    X_train = np.hstack([tr["q"], tr["qd"], tr["qdd"]])
    from catalyst_cli.core.mixture import PPLM

    fit_rmse = []
    for ev, _ in fits:
        train = runner.ensure(Job("train", ev.overrides))
        err = tr["tau"] - PPLM.load(train.path / "model.npz").predict(X_train)
        fit_rmse.append(np.sqrt((err ** 2).mean(axis=0)))
    ev0, built0 = fits[0]
    series = pd.read_parquet(built0.path / "series.parquet")
    qd = series[joint_columns("qd", DOF)].to_numpy()
    qdd = series[joint_columns("qdd", DOF)].to_numpy()
    err1 = (series.tau1 - series.tau_pred1).to_numpy()
    slow1 = (np.abs(qd[:, 0]) < 0.3) & (np.abs(qdd[:, 0]) < 2.0)
    cell = {
        "n_fits": len(fits),
        "torque_nrmse": float(np.mean([m[m.joint == 0].torque_nrmse.mean() for m in frames])),
        "torque_nrmse_per_joint": np.mean(per_fit, axis=0).round(6).tolist(),
        "c_fb_pct": float(np.mean([m[m.joint == 0].c_fb_pct.mean() for m in frames])),
        "torque_rmse_nm_per_joint": np.mean(
            [m[m.joint > 0].groupby("joint").torque_rmse_nm.mean().to_numpy() for m in frames],
            axis=0).round(6).tolist(),
        "train_rms_tau": np.sqrt((tr["tau"] ** 2).mean(axis=0)).round(4).tolist(),
        "train_fit_rmse": np.mean(fit_rmse, axis=0).round(4).tolist(),
        "test_rms_tau": np.sqrt((series[joint_columns("tau", DOF)].to_numpy() ** 2).mean(
            axis=0)).round(4).tolist(),
        "train_rms_qd": np.sqrt((tr["qd"] ** 2).mean(axis=0)).round(4).tolist(),
        "train_rms_qdd": np.sqrt((tr["qdd"] ** 2).mean(axis=0)).round(4).tolist(),
        "test_rms_qd": np.sqrt((qd ** 2).mean(axis=0)).round(4).tolist(),
        "test_rms_qdd": np.sqrt((qdd ** 2).mean(axis=0)).round(4).tolist(),
        "train_median_abs_qdd": np.median(np.abs(tr["qdd"]), axis=0).round(4).tolist(),
        "train_slow_fraction": slow_fraction(tr["qd"], tr["qdd"]).round(5).tolist(),
        "test_slow_fraction": slow_fraction(qd, qdd).round(5).tolist(),
        "joint1_mse_slow_fit0": float(np.mean(err1[slow1] ** 2)) if slow1.any() else None,
        "joint1_mse_other_fit0": float(np.mean(err1[~slow1] ** 2)) if (~slow1).any() else None,
        "keys": {"evaluate": [built.meta["key"] for _, built in fits]},
    }
    diag = Job("diagnose", overrides)  # fit 0's; read when built (reproduce builds the paper's)
    if store.status("diagnose", runner.key(diag)) == "ok":
        d = pd.read_parquet(runner.ensure(diag).path / "diagnostics.parquet").groupby(
            "joint").mean(numeric_only=True)
        cell.update(oos_fraction=d.oos_fraction.round(5).tolist(),
                    oos_fraction_9d=d.oos_fraction_9d.round(5).tolist(),
                    std_rms=d.std_rms.round(6).tolist())
    return cell


def _paired(a: list[float], b: list[float]) -> dict:
    d = np.asarray(a) - np.asarray(b)
    n = d.size
    out = {"n_seeds": int(n), "mean_diff": float(d.mean()), "diffs": d.round(6).tolist()}
    if n > 1:
        half = stats.t.ppf(0.975, n - 1) * d.std(ddof=1) / np.sqrt(n)
        out.update(ci_low=float(d.mean() - half), ci_high=float(d.mean() + half))
    return out


METRICS = {
    "joint1": lambda c: c["torque_nrmse_per_joint"][0],
    "joints23": lambda c: float(np.mean(c["torque_nrmse_per_joint"][1:])),
    "all": lambda c: c["torque_nrmse"],
    "c_fb": lambda c: c["c_fb_pct"],
}


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--n-fits", type=int, default=3, help="EM fits per cell (train.n_fits)")
    parser.add_argument("--out", type=Path, default=Path("outputs/bench/joint1.json"))
    parser.add_argument("overrides", nargs="*", help="extra overrides for every arm")
    args = parser.parse_args(argv)
    store = Store()
    runner = Runner(store)
    cells = {arm: {case: {} for case in CASES} for arm in ARMS}
    for arm, overrides in ARMS.items():
        for case in CASES:
            for seed in args.seeds:
                cell = _cell(runner, store, (*args.overrides, *overrides), seed, case,
                             args.n_fits)
                if cell is not None:
                    cells[arm][case][seed] = cell
    pairs = {}
    for comparison, base, others in COMPARISONS:
        for other in others:
            for case in CASES:
                seeds = sorted(set(cells[base][case]) & set(cells[other][case]))
                for name, pick in METRICS.items():
                    if seeds:
                        pairs[f"{comparison}:{case}:{base}-{other}:{name}"] = {
                            "seeds": seeds,
                            **_paired([pick(cells[base][case][s]) for s in seeds],
                                      [pick(cells[other][case][s]) for s in seeds])}
    result = {"cells": cells, "pairs": pairs, "n_fits": args.n_fits,
              "overrides": args.overrides}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2, sort_keys=True, default=str))
    for arm in ARMS:
        for case in CASES:
            if cells[arm][case]:
                c = cells[arm][case]
                qd = np.mean([v["train_rms_qd"] for v in c.values()], axis=0)
                qdd = np.mean([v["train_rms_qdd"] for v in c.values()], axis=0)
                print(f"{arm} {case}: n={len(c)} seeds; training RMS qd {np.round(qd, 2)} "
                      f"qdd {np.round(qdd, 2)}")
                break
    for name, p in pairs.items():
        ci = f" [{p['ci_low']:+.3f}, {p['ci_high']:+.3f}]" if "ci_low" in p else ""
        print(f"{name}: n={p['n_seeds']} mean diff {p['mean_diff']:+.3f}{ci}")
    return result


if __name__ == "__main__":
    main()

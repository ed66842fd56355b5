"""Joint 1, explained by experiment (issue 17): what the store holds, measured, paired over seeds.

    python -m bench.joint1 [--seeds 0 1 2] [--out docs/results/joint1.json] [override ...]

For each arm (CATALYST as built, CATALYST without the five high harmonics, Cubic) and each seed
whose Case 1 / Case 2 evaluations are in the store (nothing is built but the cheap `diagnose`
artifacts), it reads

- the torque nRMSE per joint and reference (the evaluate artifact's metrics.parquet);
- the training data's RMS torque, the model's own fit RMSE on it (N m), its RMS velocity and
  acceleration per joint, its slow fraction (|qd| < 0.3
  rad/s and |qdd| < 2 rad/s^2) and median |qdd|;
- the diagnose artifact: out-of-support fractions, predictive std;
- the joint-1 squared torque error split into slow and other test states;

then pairs CATALYST with each other arm on the same seed (Student t interval over the seeds).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

from catalyst_cli.core.diagnostics import slow_fraction
from catalyst_cli.stages.base import Job
from catalyst_cli.stages.common import joint_columns, read_states
from catalyst_cli.stages.runner import Runner
from catalyst_cli.store import Store

ARMS = {
    "catalyst": ("trajectory=catalyst",),
    "catalyst_no_high_harmonics": ("trajectory=catalyst", "trajectory.harmonics_extra=[]"),
    "cubic": ("trajectory=cubic",),
}
CASES = ("case1", "case2")
DOF = 3


def _cell(runner: Runner, store: Store, arm: tuple, seed: int, case: str) -> dict | None:
    overrides = (*arm, f"evaluate={case}", f"seed={seed}")
    ev = Job("evaluate", overrides)
    if store.status("evaluate", runner.key(ev)) != "ok":
        return None
    built = runner.ensure(ev)
    diag = runner.ensure(Job("diagnose", overrides))
    collect = runner.ensure(Job("collect", overrides))
    metrics = pd.read_parquet(built.path / "metrics.parquet")
    per_joint = metrics[metrics.joint > 0].groupby("joint").torque_nrmse.mean()
    _, tr = read_states(collect.path / "dataset.parquet", DOF, ("q", "qd", "qdd", "tau"))
    d = pd.read_parquet(diag.path / "diagnostics.parquet").groupby("joint").mean(
        numeric_only=True)
    series = pd.read_parquet(built.path / "series.parquet")
    qd = series[joint_columns("qd", DOF)].to_numpy()
    qdd = series[joint_columns("qdd", DOF)].to_numpy()
    err1 = (series.tau1 - series.tau_pred1).to_numpy()
    X_test = np.hstack([series[joint_columns(n, DOF)].to_numpy() for n in ("q", "qd", "qdd")])
    X_train = np.hstack([tr["q"], tr["qd"], tr["qdd"]])
    train = runner.ensure(Job("train", overrides))
    from catalyst_cli.core.mixture import PPLM

    fit_err = tr["tau"] - PPLM.load(train.path / "model.npz").predict(X_train)
    slow1 = (np.abs(qd[:, 0]) < 0.3) & (np.abs(qdd[:, 0]) < 2.0)
    return {
        "torque_nrmse": float(metrics[metrics.joint == 0].torque_nrmse.mean()),
        "torque_nrmse_per_joint": per_joint.round(6).tolist(),
        "torque_rmse_per_joint": d.torque_rmse.round(6).tolist(),
        "train_rms_tau": np.sqrt((tr["tau"] ** 2).mean(axis=0)).round(4).tolist(),
        "train_fit_rmse": np.sqrt((fit_err ** 2).mean(axis=0)).round(4).tolist(),
        "test_rms_tau": np.sqrt((series[joint_columns("tau", DOF)].to_numpy() ** 2).mean(
            axis=0)).round(4).tolist(),
        "train_rms_qd": np.sqrt((tr["qd"] ** 2).mean(axis=0)).round(4).tolist(),
        "train_rms_qdd": np.sqrt((tr["qdd"] ** 2).mean(axis=0)).round(4).tolist(),
        "train_median_abs_qdd": np.median(np.abs(tr["qdd"]), axis=0).round(4).tolist(),
        "train_slow_fraction": slow_fraction(tr["qd"], tr["qdd"]).round(5).tolist(),
        "test_slow_fraction": slow_fraction(qd, qdd).round(5).tolist(),
        "test_median_abs_qdd": np.median(np.abs(qdd), axis=0).round(4).tolist(),
        "oos_fraction": d.oos_fraction.round(5).tolist(),
        "oos_fraction_9d": d.oos_fraction_9d.round(5).tolist(),
        "std_rms": d.std_rms.round(6).tolist(),
        "density_below_train_p1_9d": _density_below_p1(train.path / "model.npz", X_train,
                                                       X_test),
        "joint1_mse_slow": float(np.mean(err1[slow1] ** 2)) if slow1.any() else None,
        "joint1_mse_other": float(np.mean(err1[~slow1] ** 2)) if (~slow1).any() else None,
        "joint1_share_of_sq_error_in_slow_states": float((err1[slow1] ** 2).sum()
                                                         / (err1 ** 2).sum()),
        "keys": {"evaluate": built.meta["key"], "diagnose": diag.meta["key"]},
    }


def _density_below_p1(model_path: Path, X_train: np.ndarray, X_test: np.ndarray) -> float:
    """The issue's caution measure: the share of test states whose 9-D PPLM input log-density is
    below the 1st percentile of the training states' own (every 10th training row)."""
    from catalyst_cli.core.mixture import PPLM, log_gates, precision_cholesky

    m = PPLM.load(model_path)
    dx = m.n_inputs_
    pc = precision_cholesky(m.covariances_[:, :dx, :dx])
    _, lp_train = log_gates(X_train[::10], m.weights_, m.means_[:, :dx], pc)
    _, lp_test = log_gates(X_test, m.weights_, m.means_[:, :dx], pc)
    return float(np.mean(lp_test < np.quantile(lp_train, 0.01)))


def _paired(a: list[float], b: list[float]) -> dict:
    d = np.asarray(a) - np.asarray(b)
    n = d.size
    out = {"n_seeds": int(n), "mean_diff": float(d.mean()), "diffs": d.round(6).tolist()}
    if n > 1:
        half = stats.t.ppf(0.975, n - 1) * d.std(ddof=1) / np.sqrt(n)
        out.update(ci_low=float(d.mean() - half), ci_high=float(d.mean() + half))
    return out


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--out", type=Path, default=Path("outputs/bench/joint1.json"))
    parser.add_argument("overrides", nargs="*", help="extra overrides for every arm")
    args = parser.parse_args(argv)
    store = Store()
    runner = Runner(store)
    cells = {arm: {case: {} for case in CASES} for arm in ARMS}
    for arm, overrides in ARMS.items():
        for case in CASES:
            for seed in args.seeds:
                cell = _cell(runner, store, (*args.overrides, *overrides), seed, case)
                if cell is not None:
                    cells[arm][case][seed] = cell
    pairs = {}
    for other in ("catalyst_no_high_harmonics", "cubic"):
        for case in CASES:
            seeds = sorted(set(cells["catalyst"][case]) & set(cells[other][case]))
            if not seeds:
                continue
            for name, pick in (("joint1", lambda c: c["torque_nrmse_per_joint"][0]),
                               ("joints23", lambda c: float(np.mean(c["torque_nrmse_per_joint"]
                                                                    [1:]))),
                               ("all", lambda c: c["torque_nrmse"])):
                pairs[f"{case}:catalyst-{other}:{name}"] = {
                    "seeds": seeds, **_paired([pick(cells["catalyst"][case][s]) for s in seeds],
                                              [pick(cells[other][case][s]) for s in seeds])}
    result = {"cells": cells, "pairs": pairs}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2, sort_keys=True, default=str))
    for name, p in pairs.items():
        ci = f" [{p['ci_low']:+.3f}, {p['ci_high']:+.3f}]" if "ci_low" in p else ""
        print(f"{name}: n={p['n_seeds']} mean diff {p['mean_diff']:+.3f}{ci}")
    return result


if __name__ == "__main__":
    main()

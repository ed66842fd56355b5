"""The speed goal table, each row beside its reference measured in the same run (`make bench`).

Rows, and the size each is measured at:

- the cold rows (the default 10-seed reproduction, the 3-seed one, the extended report, the small
  regime map and the default grid's estimate from its store): each is a timed ``catalyst
  reproduce`` into an empty store (tens of minutes), run outside the bench; read from
  <outputs>/bench/cold_reproduction.json, cold_extended.json and cold_regimes.json when they are
  there
  (``{"rows": [{"name", "value", "unit", "reference", "ratio", "note"}]}``), else one row per
  missing file saying it was not measured in this run;
- warm rerun and planning 10 seeds (bench_planning: the plan cache against the same command with
  it off; planning at the paper's sizes, which cost nothing to plan; the warm rerun at tiny sizes,
  the paper's graph shape);
- the launcher's start order (bench_schedule): the tiny 2-seed store's measured build times
  replayed on 2 workers, longest remaining path first against the planner's order;
- one EM iteration, the default engine (``onepass``) against scikit-learn's E + M step, at the
  paper's size (180,001 x 12 rows, C = 39, one BLAS thread, CPU time, median of 3 iterations
  from the same k-means start): the ratio depends on the size, so the size is the paper's;
- one CATALYST OPCET with the real Stage 1 targets (paper size, seed 0, one thread, CPU time),
  against the same OPCET from SLSQP's own BFGS start (``trajectory.hessian_init=1``) and the goal
  of 20 CPU-s; the same OPCET with bench_stage2's 27 compact synthetic targets (the earlier
  benchmark's problem) is printed beside them. The paper-size Stage 1 is built into the store
  first (about a minute on 2 cores), or read when cached.

It takes about 5 minutes on an idle 2-core machine, 7-12 on a loaded one (the OPCETs and the
planning rows are most of it; the first run also builds the tiny 2-seed store).
"""

from __future__ import annotations

import json
import os

from threadpoolctl import threadpool_limits

from bench import bench_planning

BENCH_DIR = bench_planning.OUTPUTS / "bench"
# The cold rows: file -> the timed command that writes it (outside the bench).
COLD = {"cold_reproduction.json": "`catalyst reproduce` (10 seeds) and `'seeds=[0,1,2]'`",
        "cold_extended.json": "`catalyst reproduce experiment=extended`",
        "cold_regimes.json": "`catalyst reproduce experiment=regimes_small`, with the default "
                             "grid's estimate from its store (`python -m bench.regime_estimate`)"}
# The goal of each row of its table, printed beside the row.
GOALS = {"cold_reproduction": "<= 30 min (10 seeds)", "cold_reproduction_10_seeds": "<= 30 min",
         "cold_reproduction_3_seeds": "<= 10 min; moonshot <= 3 min",
         "cold_extended": "<= 75 min (with the learners' rows)",
         "cold_regimes_small": "<= 30 min",
         "regimes_default_estimate": "<= 120 min cold (the speed goal: <= 60 min)", "warm_rerun": "<= 3 s", "plan_10_seeds": "<= 5 s",
         "em_iteration_onepass": ">= 10x faster than scikit-learn (ratio <= 0.1)",
         "opcet_real_targets_cpu": "<= 20 CPU s, unchanged constraints, no worse an objective"}


def _row(name, value, unit, reference=None, ratio=None, note=""):
    return {"name": name, "value": None if value is None else float(value), "unit": unit,
            "reference": reference, "ratio": None if ratio is None else float(ratio),
            "note": note}


def cold_rows() -> list[dict]:
    """The rows of each cold-run file, or one "not measured" row for a missing one."""
    out = []
    for name, command in COLD.items():
        path = BENCH_DIR / name
        try:
            rows = json.loads(path.read_text())["rows"]
            out += [{**r, "note": f"{r.get('note', '')}; read from {name}".lstrip("; ")}
                    for r in rows]
        except (OSError, ValueError, KeyError, TypeError):
            out.append(_row(name.removesuffix(".json"), None, "s",
                            note=f"not measured in this run (a timed {command} into an empty "
                                 f"store writes {name})"))
    return out


def em_rows() -> list[dict]:
    from bench import bench_em

    Z = bench_em.stand_in_data()
    per = bench_em._iteration_times(Z, threads=1, r_sk=3, r_own=3)  # (wall, CPU) medians
    sk = per["sklearn"][1]
    return [_row("em_iteration_sklearn", sk, "CPU s",
                 note=f"{Z.shape[0]}x{Z.shape[1]} stand-in, C={bench_em.C}, 1 BLAS thread"),
            _row("em_iteration_onepass", per["onepass"][1], "CPU s", "em_iteration_sklearn",
                 per["onepass"][1] / sk, "train.em=onepass (the default); goal >= 10x faster"),
            _row("em_iteration_fast", per["fast"][1], "CPU s", "em_iteration_sklearn",
                 per["fast"][1] / sk, "train.em=fast (scikit-learn's iterates)")]


def opcet_rows() -> list[dict]:
    import dataclasses

    from bench import bench_stage2
    from catalyst_cli.core.excitation.optimise import optimize_opcet

    lim, cat = bench_stage2._limits(), bench_stage2._settings("catalyst")
    real, t_stage1 = bench_stage2.stage1_targets()
    own = dataclasses.replace(cat, hessian_init=1.0)   # SLSQP's own BFGS start
    with threadpool_limits(1):
        synth = optimize_opcet(cat, lim, bench_stage2.synthetic_targets(), seed=0)
        r = optimize_opcet(cat, lim, real, seed=0)   # before its reference: no warm-up favours it
        ref = optimize_opcet(own, lim, real, seed=0)
    goal = bench_stage2.GOAL_REAL_CPU_S

    def what(res):
        return (f"objective {res.losses['total']:.5f}, repair scale {res.repair_scale:.4f}, "
                f"wall {res.wall_s:.1f} s, {res.n_iter} SLSQP iterations")

    return [_row("opcet_synthetic_targets_cpu", synth.cpu_s, "CPU s",
                 note=f"trajectory=catalyst, seed 0, 27 synthetic targets, 1 thread; {what(synth)}"),
            _row("opcet_real_targets_slsqp_start_cpu", ref.cpu_s, "CPU s",
                 note=f"Stage 1's {len(real[0])} targets, trajectory.hessian_init=1 (SLSQP's own "
                      f"BFGS start), 1 thread; {what(ref)}"),
            _row("opcet_real_targets_cpu", r.cpu_s, "CPU s", "opcet_real_targets_slsqp_start_cpu",
                 r.cpu_s / ref.cpu_s,
                 f"the same at hessian_init={cat.hessian_init:g}; {r.cpu_s / goal:.2f}x the goal of "
                 f"{goal:g} CPU s; {what(r)}; Stage 1 "
                 + (f"built in {t_stage1:.0f} s" if t_stage1 else "cached"))]


def run() -> list[dict]:
    load = os.getloadavg()[0]
    from bench import bench_schedule

    rows = cold_rows() + bench_planning.run() + bench_schedule.run() + em_rows() + opcet_rows()
    for row in rows:
        if row["name"] in GOALS:
            row.setdefault("goal", GOALS[row["name"]])
        if "load average" not in row["note"]:
            row["note"] += f"; load average {load:.1f} at the start of the bench"
    return rows

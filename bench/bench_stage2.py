"""Stage 2 (OPCET) at the paper's size: 180 s at 1 kHz, the default harmonics, 27 targets.

Stage 1's real psi is not used here, so the targets are a plausible stand-in: 27 centres of a 6 x 5
grid of cells over [-1.5, 1.5]^2 (three cells dropped at random), jittered by up to 0.08 rad, with
covariances 0.1^2 I on the dependent joints q2, q3 of the 3-DoF arm; limits from
conf/robot/yaw_pitch_pitch.yaml. Rows:

- wall and CPU time of one OPCET optimisation (trajectory=catalyst, median of REPEATS seeds, one
  BLAS thread), against the 120 s budget (CPU time is the steadier figure on a shared machine);
- the same for trajectory=catalyst with the real Stage 1 targets (the paper-size Stage 1 is built
  into the store first, or read from it when cached), against the speed goal of 20 CPU-s;
- the same for trajectory=spread (no targets) and trajectory=ill_centered;
- one loss-plus-gradient evaluation on the loss grid, FFT path against the dense design matrices
  (both measured here);
- the Fig. 3(c) alignment RMSE, fresh EM and EM started at the targets, against the paper's 0.0674,
  and the fresh-EM figure when the optimiser starts from random sines instead of the tour;
- the final loss terms, and l_mu against its value at the start.
"""

from __future__ import annotations

import dataclasses
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import yaml
from threadpoolctl import threadpool_limits

from catalyst_cli.config.opcet_settings import OpcetSettings
from catalyst_cli.core.excitation.optimise import JointLimits, optimize_opcet
from catalyst_cli.core.excitation._basis import HarmonicBasis
from catalyst_cli.core.trajectories import time_grid
from catalyst_cli.core.excitation.losses import TargetMixture
from catalyst_cli.core.excitation._problem import FullGrid, GroupProblem
from catalyst_cli.core.excitation.targets import align_rmse, ill_centered_setup

ROOT = Path(__file__).resolve().parents[1]
REPEATS = 2
PAPER_ALIGN = 0.0674
BUDGET_S = 120.0
GOAL_REAL_CPU_S = 20.0  # the speed goal: one CATALYST OPCET with the real Stage 1 targets


def synthetic_targets(seed: int = 0, C: int = 27, sigma: float = 0.1):
    """(weights, means, covariances, dep_joints) of the stand-in Stage 1 mixture."""
    rng = np.random.default_rng(seed)
    xs = np.linspace(-1.5, 1.5, 7)[:-1] + 0.25
    ys = np.linspace(-1.5, 1.5, 6)[:-1] + 0.3
    cells = np.array([(x, y) for x in xs for y in ys])
    means = cells[rng.choice(len(cells), C, replace=False)] + rng.uniform(-0.08, 0.08, (C, 2))
    covs = np.broadcast_to(sigma**2 * np.eye(2), (C, 2, 2)).copy()
    return np.full(C, 1.0 / C), means, covs, np.array([1, 2])


def _settings(name: str) -> OpcetSettings:
    return OpcetSettings.from_mapping(yaml.safe_load((ROOT / "conf/trajectory" / f"{name}.yaml").read_text()))


def _limits() -> JointLimits:
    robot = yaml.safe_load((ROOT / "conf/robot/yaw_pitch_pitch.yaml").read_text())
    return JointLimits(*(np.asarray(robot[k], dtype=float) for k in ("q_min", "q_max", "qd_max", "qdd_max")))


def stage1_targets():
    """(weights, means, covariances, dep_joints) of the paper-size Stage 1 (the q-marginal of
    psi_opt, as Stage 2 reads it), and the seconds `catalyst stage1` took (0 when cached)."""
    out = subprocess.run([sys.executable, "-m", "catalyst_cli", "stage1", "--quiet"],
                         capture_output=True, text=True, check=True, cwd=ROOT, env=os.environ)
    _, _, status, seconds, path = out.stdout.strip().splitlines()[-1].split()
    psi = np.load(Path(path) / "psi.npz")
    dep = psi["q_joints"].astype(int) - 1
    d = len(dep)
    targets = psi["weights"], psi["means"][:, :d], psi["covariances"][:, :d, :d], dep
    return targets, (float(seconds.rstrip("s")) if status == "built" else 0.0)


def _row(name, value, unit, reference=None, ratio=None, note=""):
    return {"name": name, "value": float(value), "unit": unit, "reference": reference,
            "ratio": None if ratio is None else float(ratio), "note": note}


def _eval_times(settings, lim, targets, n=50):
    basis = HarmonicBasis(settings.t_fin, settings.harmonic_k)
    grid = FullGrid(basis, time_grid(settings.t_fin, settings.dt))
    tgt = TargetMixture.build(targets[0], targets[1], targets[2], [0, 1])
    lim_dep = JointLimits(*(a[targets[3]] for a in lim))
    problem = GroupProblem(basis, settings, lim_dep, tgt, grid)
    x = 0.01 * np.random.default_rng(0).standard_normal(2 * basis.n_z)
    out = {}
    for mode in ("fft", "dense"):
        if mode == "dense":
            problem.loss_grid.fft = False
            problem.loss_grid.D = [basis.design(problem.loss_grid.t, o) for o in range(3)]
        problem.fun(x)
        t0 = time.perf_counter()
        for _ in range(n):
            problem.fun(x)
        out[mode] = (time.perf_counter() - t0) / n
    return out


def run() -> list[dict]:
    lim, targets = _limits(), synthetic_targets()
    cat, spread = _settings("catalyst"), _settings("spread")
    rows = []
    with threadpool_limits(1):
        runs = [optimize_opcet(cat, lim, targets, seed=r) for r in range(REPEATS)]
        res = runs[0]
        note = (f"{cat.n_starts} starts, {len(cat.harmonic_k)} harmonics, 27 targets, median of "
                f"{REPEATS} seeds, 1 thread")
        for kind in ("wall", "cpu"):
            v = statistics.median(getattr(r, f"{kind}_s") for r in runs)
            rows.append(_row(f"stage2.opcet_{kind}", v, "s", f"budget {BUDGET_S:g} s", v / BUDGET_S,
                             f"trajectory=catalyst, {note}"))
        real, t_stage1 = stage1_targets()
        r = optimize_opcet(cat, lim, real, seed=0)
        rows.append(_row("stage2.opcet_real_targets_cpu", r.cpu_s, "CPU s",
                         f"goal {GOAL_REAL_CPU_S:g} CPU s", r.cpu_s / GOAL_REAL_CPU_S,
                         f"trajectory=catalyst, seed 0, Stage 1's {len(real[0])} targets, 1 thread; "
                         f"wall {r.wall_s:.1f} s; objective {r.losses['total']:.6f}, l_mu "
                         f"{r.losses['l_mu']:.5f}, {r.n_iter} SLSQP iterations, "
                         f"{r.n_constraints} constraint rows; Stage 1 "
                         + (f"built in {t_stage1:.0f} s" if t_stage1 else "cached")))
        ill = _settings("ill_centered")
        ill_targets = ill_centered_setup(ill, lim.q_min, lim.q_max, np.random.default_rng(0),
                                         dep_joints=targets[3])
        for name, s, tg in (("spread", spread, None), ("ill_centered", ill, ill_targets)):
            r = optimize_opcet(s, lim, tg, seed=0)
            rows.append(_row(f"stage2.{name}_cpu", r.cpu_s, "s", f"budget {BUDGET_S:g} s",
                             r.cpu_s / BUDGET_S, f"trajectory={name}, wall {r.wall_s:.1f} s, "
                             f"repair scale {r.repair_scale:.4f}"))
        ev = _eval_times(cat, lim, targets)
        rows.append(_row("stage2.loss_eval_fft", ev["fft"] * 1e3, "ms", "dense design matrices",
                         ev["fft"] / ev["dense"], f"value + gradient on n_grid={cat.n_grid}, 2 joints"))
        al = align_rmse(res.q[:, targets[3]], targets[1], seed=0, n_init=cat.align_n_init,
                        max_samples=cat.align_max_samples)
        # The same optimisation from random-phase 1/k sines instead of the tour start.
        sines = optimize_opcet(dataclasses.replace(cat, start="sines"), lim, targets, seed=0)
        al_sines = align_rmse(sines.q[:, targets[3]], targets[1], seed=0, n_init=cat.align_n_init,
                              max_samples=cat.align_max_samples)
    rows.append(_row("stage2.align_rmse_fresh", al["align_rmse"], "rad", f"paper {PAPER_ALIGN}",
                     al["align_rmse"] / PAPER_ALIGN, f"fresh EM, k-means++ init, n_init={cat.align_n_init}"))
    rows.append(_row("stage2.align_rmse_target_init", al["align_rmse_target_init"], "rad",
                     f"paper {PAPER_ALIGN}", al["align_rmse_target_init"] / PAPER_ALIGN,
                     "EM initialised at the targets"))
    rows.append(_row("stage2.align_rmse_fresh_sines_start", al_sines["align_rmse"], "rad",
                     f"paper {PAPER_ALIGN}", al_sines["align_rmse"] / PAPER_ALIGN,
                     f"start=sines instead of tour; target-init EM "
                     f"{al_sines['align_rmse_target_init']:.4f} rad"))
    rows.append(_row("stage2.l_mu", res.losses["l_mu"], "rad^2", "l_mu at the start",
                     res.losses["l_mu"] / res.start_losses["l_mu"], "Eq. 9, full output grid"))
    for k in ("l_nll", "l_r", "l_vol", "l_iso", "l_decol", "total"):
        rows.append(_row(f"stage2.{k}", res.losses[k], "-", note="final value, full output grid"))
    rows.append(_row("stage2.min_margin", min(res.margins["qd"], res.margins["qdd"], res.margins["q"]),
                     "-", note=f"relative; end residual {res.margins['end']:.1e}, "
                               f"repair scale {res.repair_scale:.6f}"))
    return rows

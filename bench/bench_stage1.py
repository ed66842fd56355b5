"""Stage 1 sweep wall time with n_jobs=1 and n_jobs=2 (defaults of conf/stage1/default.yaml).

Data: the closed-form inertia matrix of a yaw base carrying a planar pitch-pitch 2-link arm,
over (q2, q3) in [-1.5, 1.5]^2 -- a realistic stand-in for the 3-DoF robot.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np
import yaml

from catalyst_cli.core import centres as stage1

CONF = Path(__file__).resolve().parents[1] / "conf" / "stage1" / "default.yaml"

# Link 2 and 3: length, centre-of-mass distance from the joint, mass, radius of a solid rod.
L2, LC2, M2, R2 = 0.40, 0.20, 2.0, 0.03
L3, LC3, M3, R3 = 0.35, 0.175, 1.5, 0.025
I1 = 0.01  # base link about the yaw axis


def _rod(m, r, length):
    """Principal inertias about the centre of mass: (about the long axis, transverse)."""
    return 0.5 * m * r * r, m * (3 * r * r + length * length) / 12.0


def inertia_yaw_pitch_pitch(q23: np.ndarray) -> np.ndarray:
    """M(q), shape (n, 3, 3), for q23 (n, 2) = (q2, q3); pitch angles from the horizontal.

    M11 = I1 + sum_l [m_l r_l^2 + I_axial,l sin^2 th_l + I_trans,l cos^2 th_l], with th_2 = q2,
    th_3 = q2 + q3 and r_l the horizontal distance of link l's centre of mass from the yaw axis;
    M22, M23, M33 are the planar 2-link terms; M12 = M13 = 0 (yaw and pitch motions are orthogonal
    and the pitch axis is principal for both rods).
    """
    q2, q3 = q23[:, 0], q23[:, 1]
    a2, t2 = _rod(M2, R2, L2)
    a3, t3 = _rod(M3, R3, L3)
    th3 = q2 + q3
    r2 = LC2 * np.cos(q2)
    r3 = L2 * np.cos(q2) + LC3 * np.cos(th3)
    M = np.zeros((q23.shape[0], 3, 3))
    M[:, 0, 0] = (I1 + M2 * r2**2 + M3 * r3**2 + a2 * np.sin(q2) ** 2 + t2 * np.cos(q2) ** 2
                  + a3 * np.sin(th3) ** 2 + t3 * np.cos(th3) ** 2)
    M[:, 1, 1] = t2 + t3 + M2 * LC2**2 + M3 * (L2**2 + LC3**2 + 2 * L2 * LC3 * np.cos(q3))
    M[:, 1, 2] = M[:, 2, 1] = t3 + M3 * (LC3**2 + L2 * LC3 * np.cos(q3))
    M[:, 2, 2] = t3 + M3 * LC3**2
    return M


def stand_in_data(cfg: dict):
    """(q (N, 2), Y (N, m), kept names, dropped names) for the stand-in arm."""
    q = stage1.sample_configurations([-1.5, -1.5], [1.5, 1.5], cfg["n_samples"], cfg["seed"],
                                     cfg["sampler"])
    Y, names = stage1.upper_triangle(inertia_yaw_pitch_pitch(q))
    kept, dropped = stage1.drop_constant_entries(Y, names, rtol=cfg["constant_rtol"])
    return q, Y[:, kept], [names[i] for i in kept], dropped


def _sweep(q, Y, cfg, n_jobs):
    return stage1.sweep(q, Y, cfg["c_min"], cfg["c_max"], seed=cfg["seed"], n_jobs=n_jobs,
                        n_init=cfg["n_init"], l_tol=cfg["l_tol"], max_iter=cfg["max_iter"],
                        reg_covar=cfg["reg_covar"])


def run(repeats: int = 3) -> list[dict]:
    """Sweep wall times (median of `repeats`) for n_jobs=1 and 2, the speed-up, the summed CPU
    time of the fits (independent of other load on the machine), and the fit figures."""
    cfg = yaml.safe_load(CONF.read_text())
    q, Y, kept, dropped = stand_in_data(cfg)
    times = {1: [], 2: []}
    results = {}
    load = os.getloadavg()[0]
    for _ in range(repeats):
        for n_jobs in (1, 2):
            t0 = time.perf_counter()
            results[n_jobs] = _sweep(q, Y, cfg, n_jobs)
            times[n_jobs].append(time.perf_counter() - t0)
    t1, t2 = float(np.median(times[1])), float(np.median(times[2]))
    same = all(np.array_equal(a.means, b.means) and np.array_equal(a.covariances, b.covariances)
               and a.e == b.e for a, b in zip(results[1], results[2]))
    res = results[2]
    cpu = float(sum(r.cpu_s for r in res))
    data = (f"N={len(q)}, C={cfg['c_min']}..{cfg['c_max']}, entries {kept}, dropped {dropped}, "
            f"load average {load:.1f} -> {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    rows = [
        {"name": "stage1_sweep_n_jobs_1", "value": t1, "unit": "s", "reference": None,
         "ratio": None, "note": data},
        {"name": "stage1_sweep_n_jobs_2", "value": t2, "unit": "s",
         "reference": "stage1_sweep_n_jobs_1", "ratio": t2 / t1,
         "note": f"speed-up {t1 / t2:.2f}x; results identical to n_jobs=1: {same}"},
        {"name": "stage1_sweep_cpu", "value": cpu, "unit": "s",
         "reference": "stage1_sweep_n_jobs_2", "ratio": cpu / t2,
         "note": f"CPU seconds summed over the fits; on 2 idle cores the sweep needs about half, "
                 f"{cpu / 2:.0f} s (longest fit {max(r.cpu_s for r in res):.1f} s CPU)"},
    ]
    for crit in stage1.CRITERIA:
        c_star, boundary = stage1.select_c_star(res, crit)
        fit = next(r for r in res if r.C == c_star)
        rows.append({"name": f"stage1_c_star_{crit}", "value": float(c_star), "unit": "C",
                     "reference": None, "ratio": None,
                     "note": f"on boundary: {boundary}; rmse {fit.rmse:.3e} at C*"})
    for r in res:
        if r.C in (cfg["c_min"], 10, 20, 27, 30, cfg["c_max"]):
            rows.append({"name": f"stage1_e_C{r.C}", "value": r.e, "unit": "(kg m^2)^2",
                         "reference": f"stage1_e_em_C{r.C}", "ratio": r.e / r.e_em,
                         "note": f"e_em {r.e_em:.3e}, rmse {r.rmse:.3e}, n_iter {r.n_iter}, "
                                 f"cpu {r.cpu_s:.2f}s"})
    return rows


if __name__ == "__main__":
    for row in run():
        print(row)

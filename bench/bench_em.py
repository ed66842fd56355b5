"""EM at the PPLM's size: ``engine="fast"`` against scikit-learn's GaussianMixture, same run.

Problem: 180,001 x 12 rows (180 s at 1 kHz of [q, qd, qdd, tau] for 3 joints, as in the paper's
datasets), C = 27, full covariances, reg_covar 1e-6, tol 1e-3, max_iter 200, n_init 1, seed 0.
Data: a stand-in trajectory -- a 5-harmonic Fourier excitation of each joint with torques from a
simplified rigid-body model -- z-scored per column as the PPLM fit does.

Rows: per-iteration time (median of repeats, iterations 1..R from the k-means start) and per-fit
time (k-means initialisation included) for both engines with the BLAS (and OpenMP) thread limit
at 2 and at 1; the k-means initialisation alone; and how far the fast engine's iterates are from
scikit-learn's. A scikit-learn fit is measured once per thread limit (it takes minutes); when
the time budget would be exceeded, the 1-thread one is estimated from its parts and says so.
"""

from __future__ import annotations

import os
import time
import warnings

import numpy as np
from sklearn.exceptions import ConvergenceWarning
from sklearn.mixture import GaussianMixture
from threadpoolctl import threadpool_limits

from catalyst_cli.core.mixture import _em_fast as em_fast
from catalyst_cli.core.mixture.em import fit_gaussian_mixture

C, REG, TOL, MAX_ITER, SEED = 27, 1e-6, 1e-3, 200, 0
BUDGET_S = 330.0  # stay under ~6 minutes in all


def stand_in_data(n: int = 180_001, dof: int = 3, seed: int = 0) -> np.ndarray:
    """Z (n, 4 dof) = z-scored [q, qd, qdd, tau] of a Fourier-excited 3-joint arm at 1 kHz."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / 1000.0
    w_f = 2 * np.pi * 0.1
    q, qd, qdd = (np.zeros((n, dof)) for _ in range(3))
    for j in range(dof):
        for harm in range(1, 6):
            a, b = rng.normal(0.0, 0.5 / harm, 2)
            w = w_f * harm
            s, c = np.sin(w * t), np.cos(w * t)
            q[:, j] += (a * s - b * c) / w
            qd[:, j] += a * c + b * s
            qdd[:, j] += w * (b * c - a * s)
    c2, c3, s2 = np.cos(q[:, 1]), np.cos(q[:, 2]), np.sin(q[:, 1])
    tau = np.column_stack([
        (1.0 + 0.5 * c2**2) * qdd[:, 0] + 0.3 * s2 * qd[:, 0] * qd[:, 1],
        (0.8 + 0.2 * c3) * qdd[:, 1] + 0.1 * qdd[:, 2] + 9.81 * 0.5 * c2,
        0.2 * qdd[:, 2] + 0.1 * c3 * qdd[:, 1] + 9.81 * 0.1 * np.cos(q[:, 1] + q[:, 2]),
    ])
    Z = np.hstack([q, qd, qdd, tau])
    return (Z - Z.mean(axis=0)) / Z.std(axis=0)


def _sk(**kw) -> GaussianMixture:
    return GaussianMixture(C, covariance_type="full", reg_covar=REG, tol=TOL,
                           random_state=SEED, **kw)


def _fit_sklearn(Z):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        t0 = time.perf_counter()
        gm = _sk(max_iter=MAX_ITER).fit(Z)
        return gm, time.perf_counter() - t0


def _iteration_times(Z, threads: int, r_sk: int, r_fast: int):
    """Median seconds per EM iteration (E step + M step) of each engine from the same start."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        gm = _sk(max_iter=0).fit(Z)  # the k-means start
    start = em_fast.EMState(gm.weights_.copy(), gm.means_.copy(), gm.covariances_.copy(),
                            gm.precisions_cholesky_.copy())
    sk = []
    for _ in range(r_sk):  # the body of scikit-learn's loop (private methods; bench only)
        t0 = time.perf_counter()
        _, log_resp = gm._e_step(Z)
        gm._m_step(Z, log_resp)
        sk.append(time.perf_counter() - t0)
    ws = em_fast._Workspace(Z, C, n_workers=threads)
    fast, state = [], start
    with threadpool_limits(limits=1, user_api="blas"):  # as em_fast.fit runs its steps
        for _ in range(r_fast):
            t0 = time.perf_counter()
            em_fast.e_step(ws, state)
            state = em_fast.m_step(ws, REG)
            fast.append(time.perf_counter() - t0)
    ws.close()
    return float(np.median(sk)), float(np.median(fast))


def _fit_fast(Z, repeats: int):
    times, fit = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        fit = fit_gaussian_mixture(Z, C, reg_covar=REG, max_iter=MAX_ITER, tol=TOL, n_init=1,
                                   random_state=SEED, engine="fast")
        times.append(time.perf_counter() - t0)
    return fit, float(np.median(times))


def _row(name, value, unit, reference=None, ratio=None, note=""):
    return {"name": name, "value": float(value), "unit": unit, "reference": reference,
            "ratio": None if ratio is None else float(ratio), "note": note}


def _max_rel(a, b):
    """Largest |a - b| over the array, relative to the largest |b|."""
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))) / np.max(np.abs(b)))


def run(repeats: int = 3) -> list[dict]:
    begin = time.perf_counter()
    load_start = os.getloadavg()[0]
    Z = stand_in_data()
    rows, per_iter, fits = [], {}, {}
    for threads in (2, 1):
        with threadpool_limits(limits=threads):
            per_iter[threads] = _iteration_times(Z, threads, r_sk=repeats, r_fast=3 * repeats)
            fits[threads] = _fit_fast(Z, repeats)
    with threadpool_limits(limits=2):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConvergenceWarning)
            t0 = time.perf_counter()
            _sk(max_iter=0).fit(Z)
            t_init = time.perf_counter() - t0
        history = []
        em_fast.fit(Z, C, reg_covar=REG, max_iter=MAX_ITER, tol=TOL, n_init=1, random_state=SEED,
                    means_init=None, n_workers=2,
                    callback=lambda init, it, lb, state: history.append(lb))
        gm, t_sk2 = _fit_sklearn(Z)
    fit2 = fits[2][0]
    spent = time.perf_counter() - begin
    estimate_1 = t_init + gm.n_iter_ * per_iter[1][0]
    if spent + 1.1 * estimate_1 < BUDGET_S:
        with threadpool_limits(limits=1):
            t_sk1, how = _fit_sklearn(Z)[1], "measured once"
    else:
        t_sk1 = estimate_1
        how = (f"ESTIMATED (time budget): k-means start {t_init:.1f}s + {gm.n_iter_} x "
               f"per-iteration time")

    data = (f"180001x12 stand-in trajectory, C={C}, reg {REG:g}, tol {TOL:g}, "
            f"n_iter {gm.n_iter_}")
    for threads in (2, 1):
        sk, fast = per_iter[threads]
        rows += [
            _row(f"em_iter_sklearn_blas{threads}", sk, "s", note=f"median of {repeats}; {data}"),
            _row(f"em_iter_fast_blas{threads}", fast, "s", f"em_iter_sklearn_blas{threads}",
                 fast / sk, f"median of {3 * repeats}; speed-up {sk / fast:.1f}x"),
        ]
    for threads, t_sk, note in ((2, t_sk2, "measured once"), (1, t_sk1, how)):
        t_fast = fits[threads][1]
        rows += [
            _row(f"em_fit_sklearn_blas{threads}", t_sk, "s", note=f"{note}; k-means included"),
            _row(f"em_fit_fast_blas{threads}", t_fast, "s", f"em_fit_sklearn_blas{threads}",
                 t_fast / t_sk, f"median of {repeats}; speed-up {t_sk / t_fast:.1f}x"),
        ]
    lb_sk = np.asarray(getattr(gm, "lower_bounds_", [gm.lower_bound_]))
    lb_fast = np.asarray(history[-len(lb_sk):])
    same_path = len(history) == gm.n_iter_ and fit2.n_iter == gm.n_iter_
    rows += [
        _row("em_kmeans_start", t_init, "s", note="scikit-learn's k-means start, shared by both "
             "engines (GaussianMixture max_iter=0)"),
        _row("em_equal_lower_bound", float(np.max(np.abs(lb_fast - lb_sk) / np.abs(lb_sk))),
             "rel", note=f"max over {len(lb_sk)} iterations of |lb_fast - lb_sklearn| / |lb|; "
             f"n_iter fast {fit2.n_iter} / sklearn {gm.n_iter_}, converged "
             f"{fit2.converged} / {gm.converged_}, same path {same_path}"),
        _row("em_equal_params", max(_max_rel(fit2.weights, gm.weights_),
                                    _max_rel(fit2.means, gm.means_),
                                    _max_rel(fit2.covariances, gm.covariances_)), "rel",
             note="final weights, means, covariances: max |diff| / max |value|, worst of three"),
        _row("em_load_average", os.getloadavg()[0], "procs", note=f"1-min load average at the "
             f"end ({load_start:.1f} at the start) on {os.cpu_count()} CPUs: other work running "
             "alongside slows both engines, multi-threaded BLAS most"),
    ]
    return rows


if __name__ == "__main__":
    for row in run():
        print(row)

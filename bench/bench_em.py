"""EM at the PPLM's size: our engines against scikit-learn's GaussianMixture, same run.

Problem: 180,001 x 12 rows (180 s at 1 kHz of [q, qd, qdd, tau] for 3 joints, as in the paper's
datasets), C = 39 (Stage 1's C* at paper size), full covariances, reg_covar 1e-6, tol 1e-3,
max_iter 200, n_init 1, seed 0. Data: a stand-in trajectory -- a 5-harmonic Fourier excitation of
each joint with torques from a simplified rigid-body model -- z-scored per column as the PPLM fit
does.

Rows: one core's float64 GEMM peak; the floating-point operations of one iteration (counted from
the algorithm) and the GFLOP/s each engine achieves against that peak; per-iteration time (median,
iterations 1..R from the k-means start) of every engine at 1 BLAS thread (CPU time) and at 2 (wall
time); whole fits at 1 thread (k-means start included; scikit-learn's measured once, or estimated
from its parts when the time budget would be exceeded, and then said so); and how far the exact
engine's iterates are from scikit-learn's and the one-pass engine's from the exact engine's.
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
from catalyst_cli.core.mixture import _em_onepass as em_onepass

C, REG, TOL, MAX_ITER, SEED = 39, 1e-6, 1e-3, 200, 0  # C = 39: Stage 1's C* at paper size
BUDGET_S = 420.0  # stay under ~8 minutes in all
ENGINES = ("fast", "onepass")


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


def _clock():
    return time.perf_counter(), time.process_time()


def _since(t):
    """(wall s, CPU s) since t = _clock()."""
    return time.perf_counter() - t[0], time.process_time() - t[1]


def flops_per_iteration(n: int, d: int, C: int) -> dict:
    """Floating-point operations of one EM iteration, counted from the algorithm.

    ``algorithm``: scikit-learn's formulation, which is also `_em_fast`'s: E step, the whitened
    residuals (x - mu_k) P_k (2 n d^2 C; P_k stored full) and their squared norms (2 n d C); M step,
    the means (2 n d C), the weighted residuals (2 n d C) and the scatter sums (2 n d^2 C). The exp
    and log of the E step (n C and n) are not counted. ``onepass``: the engine's two GEMMs over the
    m = d(d+1)/2 + d + 1 moment features (2 n m C each; the M-step GEMM counted over every
    component, though the engine skips those absent from a block) and its element-wise work on the
    (C, n) log-densities (about 6 n C).
    """
    m = d * (d + 1) // 2 + d + 1
    return {"algorithm": 4 * n * d * d * C + 6 * n * d * C,
            "onepass": 4 * n * m * C + 6 * n * C}


def gemm_peak(size: int = 3000, repeats: int = 3) -> tuple[float, float]:
    """Peak float64 GFLOP/s of one core: a (size x size) GEMM at 1 BLAS thread, best of repeats,
    by wall time and by CPU time."""
    rng = np.random.default_rng(0)
    a, b = rng.random((size, size)), rng.random((size, size))
    out = np.empty_like(a)
    walls, cpus = [], []
    with threadpool_limits(limits=1):
        for _ in range(repeats):
            t = _clock()
            np.matmul(a, b, out=out)
            w, c = _since(t)
            walls.append(w)
            cpus.append(c)
    flops = 2.0 * size**3
    return flops / min(walls) / 1e9, flops / min(cpus) / 1e9


def _start_state(Z):
    """The k-means start (scikit-learn's GaussianMixture max_iter=0) as a fitted model and state."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        gm = _sk(max_iter=0).fit(Z)
    state = em_fast.EMState(gm.weights_.copy(), gm.means_.copy(), gm.covariances_.copy(),
                            gm.precisions_cholesky_.copy())
    return gm, state


def _iteration_times(Z, threads: int, r_sk: int, r_own: int) -> dict:
    """Median (wall, CPU) seconds per EM iteration (E step + M step) of each engine, from the same
    k-means start; iterations 1..r."""
    gm, start = _start_state(Z)
    out = {"sklearn": []}
    for _ in range(r_sk):  # the body of scikit-learn's loop (private methods; bench only)
        t = _clock()
        _, log_resp = gm._e_step(Z)
        gm._m_step(Z, log_resp)
        out["sklearn"].append(_since(t))
    with threadpool_limits(limits=1, user_api="blas"):  # as the engines run their steps
        ws = em_fast._Workspace(Z, C, n_workers=threads)
        out["fast"], state = [], start
        for _ in range(r_own):
            t = _clock()
            em_fast.e_step(ws, state)
            state = em_fast.m_step(ws, REG)
            out["fast"].append(_since(t))
        ws.close()
        mo = em_onepass._Moments(Z, C, threads, None)
        out["onepass"], state = [], start
        for _ in range(r_own):
            t = _clock()
            _, state = em_onepass.iteration(mo, state, REG)
            out["onepass"].append(_since(t))
        mo.close()
    return {k: tuple(float(np.median([x[i] for x in v])) for i in (0, 1)) for k, v in out.items()}


def _fit(Z, engine: str, callback=None):
    """One fit (k-means start included, n_init 1) at the thread limit in force: (fit, wall, CPU)."""
    t = _clock()
    if engine == "sklearn":
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConvergenceWarning)
            fit = _sk(max_iter=MAX_ITER).fit(Z)
    else:
        module = em_fast if engine == "fast" else em_onepass
        fit = module.fit(Z, C, reg_covar=REG, max_iter=MAX_ITER, tol=TOL, n_init=1,
                         random_state=SEED, means_init=None, n_workers=1, callback=callback)
    return (fit, *_since(t))


def _row(name, value, unit, reference=None, ratio=None, note=""):
    return {"name": name, "value": float(value), "unit": unit, "reference": reference,
            "ratio": None if ratio is None else float(ratio), "note": note}


def _max_rel(a, b):
    """Largest |a - b| over the array, relative to the largest |b|."""
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))) / np.max(np.abs(b)))


def _params_rel(a, b) -> float:
    """Worst of weights, means, covariances of two fits (EMState or GaussianMixture)."""
    get = (lambda f, k: getattr(f, k + "_")) if hasattr(b, "weights_") else getattr
    a = getattr(a, "state", a)
    b = getattr(b, "state", b)
    return max(_max_rel(getattr(a, k), get(b, k)) for k in ("weights", "means", "covariances"))


def run(repeats: int = 3) -> list[dict]:
    begin = time.perf_counter()
    load_start = os.getloadavg()[0]
    Z = stand_in_data()
    n, d = Z.shape
    rows = []
    peak_wall, peak_cpu = gemm_peak()
    flops = flops_per_iteration(n, d, C)
    data = f"{n}x{d} stand-in trajectory, C={C}"
    rows += [
        _row("gemm_peak_blas1", peak_cpu, "GFLOP/s", note=f"3000x3000 float64 GEMM, 1 BLAS "
             f"thread, best of 3 by CPU time ({peak_wall:.1f} by wall time): one core's peak"),
        _row("em_flops_per_iter_algorithm", flops["algorithm"] / 1e9, "GFLOP",
             note=f"{data}, d={d}: scikit-learn's formulation (also the fast engine's), "
             "4 n d^2 C + 6 n d C"),
        _row("em_flops_per_iter_onepass", flops["onepass"] / 1e9, "GFLOP",
             "em_flops_per_iter_algorithm", flops["onepass"] / flops["algorithm"],
             note="one-pass engine's GEMMs over m = d(d+1)/2 + d + 1 = "
             f"{d * (d + 1) // 2 + d + 1} moment features, 4 n m C + 6 n C (M-step GEMM counted "
             "over all components; the engine skips those absent from a block)"),
    ]
    per_iter = {}
    for threads in (1, 2):
        with threadpool_limits(limits=threads):
            per_iter[threads] = _iteration_times(Z, threads, r_sk=repeats, r_own=3 * repeats)
    for threads in (1, 2):
        # 1 thread: CPU time (steadier on a shared machine, and what a fit costs while another
        # runs beside it); 2 threads: wall time.
        i, unit = (1, "CPU s") if threads == 1 else (0, "s")
        sk = per_iter[threads]["sklearn"][i]
        rows.append(_row(f"em_iter_sklearn_blas{threads}", sk, unit,
                         note=f"median of {repeats}; {data}; wall "
                         f"{per_iter[threads]['sklearn'][0]:.3f} s"))
        for engine in ENGINES:
            t = per_iter[threads][engine][i]
            note = f"median of {3 * repeats}; speed-up {sk / t:.1f}x (goal >= 10x at 1 thread)"
            if threads == 1:
                note += (f"; {flops['algorithm'] / t / 1e9:.1f} GFLOP/s of the algorithm's "
                         f"count = {flops['algorithm'] / t / 1e9 / peak_cpu:.0%} of peak")
            rows.append(_row(f"em_iter_{engine}_blas{threads}", t, unit,
                             f"em_iter_sklearn_blas{threads}", t / sk, note))
    for engine in ("sklearn", *ENGINES):
        t = per_iter[1][engine][1]
        rows.append(_row(f"em_gflops_{engine}_blas1", flops["algorithm"] / t / 1e9, "GFLOP/s",
                         "gemm_peak_blas1", flops["algorithm"] / t / 1e9 / peak_cpu,
                         note="the algorithm's FLOPs per iteration / CPU s per iteration "
                         "(1 thread) against one core's GEMM peak"
                         + (f"; executed GEMM FLOPs {flops['onepass'] / t / 1e9:.1f} GFLOP/s"
                            if engine == "onepass" else "")))

    # Whole fits at 1 thread, k-means start included (train runs each fit on one thread).
    histories = {e: [] for e in ENGINES}
    fits = {}
    with threadpool_limits(limits=1):
        t = _clock()
        _start_state(Z)
        t_init = _since(t)
        for engine in ENGINES:
            fits[engine] = _fit(Z, engine, lambda i, it, lb, s, h=histories[engine]: h.append(lb))
        spent = time.perf_counter() - begin
        n_iter = fits["fast"][0].n_iter
        estimate = t_init[1] + n_iter * per_iter[1]["sklearn"][1]
        if spent + 1.2 * estimate < BUDGET_S:
            fits["sklearn"] = _fit(Z, "sklearn")
            how = "measured once"
        else:
            fits["sklearn"] = (None, estimate, estimate)
            how = (f"ESTIMATED (time budget): k-means start {t_init[1]:.1f} CPU s + {n_iter} x "
                   "per-iteration time")
    sk_fit, _, sk_cpu = fits["sklearn"]
    rows.append(_row("em_fit_sklearn_blas1", sk_cpu, "CPU s",
                     note=f"{how}; k-means start included; wall {fits['sklearn'][1]:.1f} s"))
    for engine in ENGINES:
        fit, wall, cpu = fits[engine]
        rows.append(_row(f"em_fit_{engine}_blas1", cpu, "CPU s", "em_fit_sklearn_blas1",
                         cpu / sk_cpu, f"n_init 1, {fit.n_iter} iterations; speed-up "
                         f"{sk_cpu / cpu:.1f}x; wall {wall:.1f} s"))
    rows.append(_row("em_kmeans_start", t_init[1], "CPU s", "em_fit_onepass_blas1",
                     t_init[1] / fits["onepass"][2], note="scikit-learn's k-means start (shared "
                     f"by all engines) at 1 thread; wall {t_init[0]:.1f} s"))

    # Agreement: the exact engine against scikit-learn, the one-pass engine against the exact one.
    fast, onepass = fits["fast"][0], fits["onepass"][0]
    if sk_fit is not None:
        lb_sk = np.asarray(getattr(sk_fit, "lower_bounds_", [sk_fit.lower_bound_]))
        lb_fast = np.asarray(histories["fast"][-len(lb_sk):])
        rows += [
            _row("em_equal_lower_bound", float(np.max(np.abs(lb_fast - lb_sk) / np.abs(lb_sk))),
                 "rel", note=f"fast vs sklearn: max over {len(lb_sk)} iterations of "
                 f"|lb_fast - lb_sklearn| / |lb|; n_iter {fast.n_iter} / {sk_fit.n_iter_}, "
                 f"converged {fast.converged} / {sk_fit.converged_}"),
            _row("em_equal_params", _params_rel(fast, sk_fit), "rel",
                 note="fast vs sklearn: final weights, means, covariances: max |diff| / "
                 "max |value|, worst of three"),
        ]
    h_one, h_fast = np.asarray(histories["onepass"]), np.asarray(histories["fast"])
    same = len(h_one) == len(h_fast)
    worst = float(np.max(np.abs(h_one - h_fast) / np.abs(h_fast))) if same else float("nan")
    rows += [
        _row("em_onepass_final_lower_bound", abs(onepass.lower_bound - fast.lower_bound)
             / abs(fast.lower_bound), "rel", note=f"one-pass vs fast at paper size: final "
             f"log-likelihood per sample (criterion 1e-5); n_iter {onepass.n_iter} / "
             f"{fast.n_iter}, converged {onepass.converged} / {fast.converged}; worst iterate "
             f"{worst:.1e}"),
        _row("em_onepass_params", _params_rel(onepass, fast), "rel",
             note="one-pass vs fast: final weights, means, covariances, worst of three"),
        _row("em_load_average", os.getloadavg()[0], "procs", note=f"1-min load average at the "
             f"end ({load_start:.1f} at the start) on {os.cpu_count()} CPUs: other work running "
             "alongside slows every engine, wall times and multi-threaded BLAS most"),
    ]
    return rows


if __name__ == "__main__":
    for row in run():
        print(row)

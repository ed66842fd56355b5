"""Tukey-windowed chirp training trajectory (paper Sec. IV-A.3).

Per joint j:  q_j(t) = A_j * w(t) * s_j(t),  s_j(t) = sign_j * sin(theta_j(t)),
with w the Tukey window (``scipy.signal.windows.tukey``) and sin(theta_j) the chirp
``scipy.signal.chirp(t, f0_j, T, f1_j, method, phi=-90)``. qd and qdd are the exact derivatives of
this closed form (product rule with the analytic window and the analytic instantaneous frequency
f_j(t) = theta_j'(t) / 2 pi); no finite differences.

Rest at both ends, exactly: w(0) = w'(0) = 0 and w(T) = w'(T) = 0 make q and qd vanish, but w''
does not vanish at the ends, so qdd(0) = A w''(0) s(0) and qdd(T) = A w''(T) s(T). The chirp is
therefore a sine (s(0) = sin 0 = 0) and f1_j is nudged (by less than ~1/T Hz) so that
theta_j(T) is a whole multiple of pi, giving s(T) = 0 as well. The residuals are rounding only.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import brentq
from scipy.signal import chirp as scipy_chirp
from scipy.signal.windows import tukey

from catalyst_cli.core.trajectories._common import Trajectory, as_limits, fit_scale, time_grid

METHODS = ("linear", "quadratic", "logarithmic", "hyperbolic")


def instantaneous_frequency(
    t: np.ndarray, f0: float, f1: float, T: float, method: str
) -> tuple[np.ndarray, np.ndarray]:
    """f(t) and f'(t) in Hz and Hz/s of scipy's chirp with t1 = T (quadratic: vertex_zero=True)."""
    t = np.asarray(t, dtype=float)
    if method == "linear":
        return f0 + (f1 - f0) * t / T, np.full_like(t, (f1 - f0) / T)
    if method == "quadratic":
        return f0 + (f1 - f0) * (t / T) ** 2, 2.0 * (f1 - f0) * t / T**2
    if f0 == f1:
        return np.full_like(t, f0), np.zeros_like(t)
    if method == "logarithmic":
        f = f0 * (f1 / f0) ** (t / T)
        return f, f * np.log(f1 / f0) / T
    if method == "hyperbolic":
        den = (f0 - f1) * t + f1 * T
        return f0 * f1 * T / den, -f0 * f1 * T * (f0 - f1) / den**2
    raise ValueError(f"chirp method ({method!r}) must be one of {METHODS}")


def end_phase(f0: float, f1: float, T: float, method: str) -> float:
    """theta(T) = 2 pi * integral_0^T f(t) dt, in rad, for the chirp with t1 = T."""
    if method == "linear":
        mean_f = 0.5 * (f0 + f1)
    elif method == "quadratic":
        mean_f = f0 + (f1 - f0) / 3.0
    elif f0 == f1:
        mean_f = f0
    elif method == "logarithmic":
        mean_f = (f1 - f0) / np.log(f1 / f0)
    elif method == "hyperbolic":
        mean_f = f0 * f1 * np.log(f1 / f0) / (f1 - f0)
    else:
        raise ValueError(f"chirp method ({method!r}) must be one of {METHODS}")
    return 2.0 * np.pi * T * mean_f


def snap_end_frequency(f0: float, f1: float, T: float, method: str) -> float:
    """The f1' nearest f1 with theta(T; f0, f1') a whole multiple of pi (so sin theta(T) = 0)."""
    target = np.pi * round(end_phase(f0, f1, T, method) / np.pi)

    def g(f: float) -> float:  # increasing in f for every method
        return end_phase(f0, f, T, method) - target

    if g(f1) == 0.0:
        return f1
    # theta(T) grows by at least ~pi*T*df/2 per df for every method, so the root lies within ~2/T.
    step = 1.0 / T
    lo = hi = f1
    while g(lo) > 0.0:
        lo = max(lo - step, 0.5 * lo) if method in ("logarithmic", "hyperbolic") else lo - step
        step *= 2.0
    step = 1.0 / T
    while g(hi) < 0.0:
        hi += step
        step *= 2.0
    return float(brentq(g, lo, hi, xtol=1e-15, rtol=4 * np.finfo(float).eps))


def tukey_derivatives(t: np.ndarray, T: float, alpha: float) -> tuple[np.ndarray, np.ndarray]:
    """w'(t), w''(t) of the Tukey window on [0, T] with taper fraction alpha (the scipy shape)."""
    k = 2.0 * np.pi / (alpha * T)
    rise = t < 0.5 * alpha * T
    fall = t > T - 0.5 * alpha * T
    wd = np.zeros_like(t)
    wdd = np.zeros_like(t)
    wd[rise] = 0.5 * k * np.sin(k * t[rise])
    wdd[rise] = 0.5 * k**2 * np.cos(k * t[rise])
    u = T - t[fall]
    wd[fall] = -0.5 * k * np.sin(k * u)
    wdd[fall] = 0.5 * k**2 * np.cos(k * u)
    return wd, wdd


def chirp(
    t_fin: float,
    dt: float,
    limits,
    rng: np.random.Generator,
    *,
    f0: float = 0.05,
    f1: float = 0.3,
    method: str = "linear",
    tukey_alpha: float = 0.1,
    amplitude_fraction: float = 0.95,
    band_jitter: float = 0.3,
) -> Trajectory:
    """Tukey-windowed chirp, one per joint, at rest at both ends (paper Sec. IV-A.3).

    A_j is the largest amplitude that keeps |q_j| <= the target and the velocity and acceleration
    limits at every sample; if a rate limit binds, the joint covers less than the target range.

    Parameters
    ----------
    t_fin, dt : float
        Horizon and sampling (s); see `time_grid`.
    limits : JointLimits or anything `as_limits` takes
    rng : numpy Generator
        Band jitter and signs.
    f0, f1 : float
        Start and end frequency (Hz) of the sweep over the whole horizon.
    method : {"linear", "quadratic", "logarithmic", "hyperbolic"}
        scipy.signal.chirp's method.
    tukey_alpha : float in (0, 1]
        Fraction of the horizon spent in the two cosine tapers.
    amplitude_fraction : float in (0, 1]
        Target peak |q_j| as a fraction of min(-q_min_j, q_max_j).
    band_jitter : float in [0, 1)
        Each joint's f0 and f1 are multiplied by factors in [1 - band_jitter, 1 + band_jitter],
        stratified across joints (see below), and its sign is drawn at random, so that the
        joints drift out of phase and are not identical.

    Returns
    -------
    trajectory : Trajectory
        t (N,), q, qd, qdd (N, dof).

    Raises
    ------
    ValueError
        On bad limits or time grid, an unknown method, or a setting out of its range.
    """
    lim = as_limits(limits)
    t = time_grid(t_fin, dt)
    if method not in METHODS:
        raise ValueError(f"chirp method ({method!r}) must be one of {METHODS}")
    if not 0.0 < tukey_alpha <= 1.0:
        raise ValueError(f"tukey_alpha ({tukey_alpha}) must lie in (0, 1]; 0 would not start at rest")
    if not 0.0 < amplitude_fraction <= 1.0:
        raise ValueError(f"amplitude_fraction ({amplitude_fraction}) must lie in (0, 1]")
    if not 0.0 <= band_jitter < 1.0:
        raise ValueError(f"band_jitter ({band_jitter}) must lie in [0, 1)")
    positive = method in ("logarithmic", "hyperbolic")
    if f1 <= 0.0 or f0 < 0.0 or (positive and f0 <= 0.0):
        raise ValueError(f"chirp band f0 ({f0}), f1 ({f1}) must be positive (f0 >= 0 if polynomial)")

    T = float(t[-1])
    dof = lim.dof
    w = tukey(t.shape[0], tukey_alpha)
    wd, wdd = tukey_derivatives(t, T, tukey_alpha)
    # Latin-hypercube band offsets: across joints, the f0 (and, independently, the f1) multipliers
    # take one draw from each of dof equal strata of [1 - jitter, 1 + jitter], so no two joints
    # sweep nearly the same band and their phases drift apart (plain uniform draws often collide).
    strata = rng.permuted(np.tile(np.arange(dof), (2, 1)), axis=1).T + rng.random((dof, 2))
    jitter = 1.0 + band_jitter * (2.0 * strata / dof - 1.0)
    sign = np.where(rng.random(dof) < 0.5, -1.0, 1.0)

    shape = np.empty((3, t.shape[0], dof))
    for j in range(dof):
        f0_j = f0 * jitter[j, 0]
        f1_j = snap_end_frequency(f0_j, f1 * jitter[j, 1], T, method)
        s = scipy_chirp(t, f0_j, T, f1_j, method=method, phi=-90.0)  # sin(theta)
        c = scipy_chirp(t, f0_j, T, f1_j, method=method, phi=0.0)  # cos(theta)
        f, fd = instantaneous_frequency(t, f0_j, f1_j, T, method)
        om, omd = 2.0 * np.pi * f, 2.0 * np.pi * fd
        sd = c * om
        sdd = c * omd - s * om**2
        shape[0, :, j] = sign[j] * w * s
        shape[1, :, j] = sign[j] * (wd * s + w * sd)
        shape[2, :, j] = sign[j] * (wdd * s + 2.0 * wd * sd + w * sdd)

    half = amplitude_fraction * np.minimum(-lim.q_min, lim.q_max)
    scale, _ = fit_scale(*shape, -half, half, lim.qd_max, lim.qdd_max)
    return Trajectory(t, shape[0] * scale, shape[1] * scale, shape[2] * scale)

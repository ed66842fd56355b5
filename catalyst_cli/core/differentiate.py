"""Numerical differentiation of a sampled signal (a joint angle into its velocity and
acceleration): zero-phase offline (``derivatives``), causal sample by sample
(``CausalDifferentiator``, what a controller has at each step).

The signal is low-passed with a 2nd-order Butterworth filter run forwards and backwards
(``scipy.signal.filtfilt``: no phase lag, so the derivatives line up in time with the signal, and
the magnitude response is the filter's squared, 1 / (1 + (f / f_c)^4)); the filtered signal is
then differentiated with second-order central differences (``numpy.gradient``), once for the
velocity and again for the acceleration. Differentiation multiplies noise at frequency f by
2πf (twice: (2πf)²); the low-pass is what keeps an encoder's quantisation out of q̈.

Near the ends the filter runs on padding (filtfilt's odd extension), so the first and last few
filter time constants (about 1 / f_c) are less accurate than the middle.

The causal variant differentiates first, with the backward difference (x[k] − x[k−1]) / dt, and
then runs the same 2nd-order Butterworth once, forwards only (``scipy.signal.lfilter``'s
recursion): at frequency f it passes H(f) · D(f) of the true derivative, H the Butterworth's
response (magnitude 1 / sqrt(1 + (f / f_c)^4), a phase lag of about sqrt(2) f / f_c rad at
low f) and D(f) = (1 − exp(−j 2πf dt)) / (j 2πf dt) the backward difference's (half a sample
of lag). A controller cannot look ahead, so this lag is part of what its feedback sees.
"""

from __future__ import annotations

import numpy as np

ORDER = 2  # Butterworth order (each pass); the zero-phase result is of order 2 * ORDER
DEFAULT_CUTOFF_HZ = 20.0  # well above arm motion (a few Hz), well below a 1 kHz log's Nyquist


def min_samples(order: int = ORDER) -> int:
    """The fewest samples filtfilt's default padding (3 * filter length) can filter."""
    return 3 * (order + 1) + 1


def check_cutoff(cutoff_hz: float, rate_hz: float) -> None:
    """ValueError unless 0 < cutoff_hz < the Nyquist frequency rate_hz / 2."""
    if not (np.isfinite(cutoff_hz) and 0.0 < cutoff_hz < rate_hz / 2.0):
        raise ValueError(f"cutoff {cutoff_hz:g} Hz must lie in (0, {rate_hz / 2.0:g}) Hz, below "
                         f"the Nyquist frequency of a {rate_hz:g} Hz signal")


def butterworth(dt: float, cutoff_hz: float, order: int = ORDER
                ) -> tuple[np.ndarray, np.ndarray]:
    """(b, a) of the digital Butterworth low-pass at cutoff_hz for samples dt seconds apart."""
    from scipy.signal import butter

    rate = 1.0 / dt
    check_cutoff(cutoff_hz, rate)
    b, a = butter(order, cutoff_hz / (rate / 2.0))
    return np.asarray(b, dtype=float), np.asarray(a, dtype=float)


def lowpass(x: np.ndarray, dt: float, cutoff_hz: float = DEFAULT_CUTOFF_HZ,
            order: int = ORDER) -> np.ndarray:
    """x (samples along axis 0, step dt in s) through the zero-phase Butterworth low-pass."""
    from scipy.signal import filtfilt

    x = np.asarray(x, dtype=float)
    b, a = butterworth(dt, cutoff_hz, order)
    if len(x) < min_samples(order):
        raise ValueError(f"{len(x)} samples; the filter needs at least {min_samples(order)}")
    return filtfilt(b, a, x, axis=0)


def derivatives(x: np.ndarray, dt: float, cutoff_hz: float = DEFAULT_CUTOFF_HZ,
                order: int = ORDER) -> tuple[np.ndarray, np.ndarray]:
    """(ẋ, ẍ) of x (samples along axis 0, evenly spaced by dt seconds), from the zero-phase
    low-passed x; same shape as x. ValueError for a cutoff at or above Nyquist or too few
    samples."""
    smooth = lowpass(x, dt, cutoff_hz, order)
    xd = np.gradient(smooth, dt, axis=0)
    return xd, np.gradient(xd, dt, axis=0)


def _difference_filter(dt: float, cutoff_hz: float, order: int) -> tuple[np.ndarray, np.ndarray]:
    """(B, A): the backward difference (1 − z⁻¹) / dt followed by the Butterworth, as one filter;
    A is zero-padded to B's length."""
    b, a = butterworth(dt, cutoff_hz, order)
    B = np.convolve(b, [1.0, -1.0]) / dt
    return B, np.concatenate([a, np.zeros(len(B) - len(a))])


def causal_derivative(x: np.ndarray, dt: float, cutoff_hz: float = DEFAULT_CUTOFF_HZ,
                      order: int = ORDER) -> np.ndarray:
    """ẋ of x (samples along axis 0) as :class:`CausalDifferentiator` gives it sample by sample,
    in one ``scipy.signal.lfilter`` call (the signal taken at rest at x[0] before it starts)."""
    from scipy.signal import lfilter

    x = np.asarray(x, dtype=float)
    B, A = _difference_filter(dt, cutoff_hz, order)
    if not len(x):
        return x.copy()
    y, _ = lfilter(B, A, x, axis=0, zi=_rest_state(B, A, x[0]))
    return y


def _rest_state(B: np.ndarray, A: np.ndarray, x0) -> np.ndarray:
    """The transposed direct-form state (len(B) − 1, *x0.shape) of a filter that has seen x0 for
    ever and, because B sums to 0, outputs 0: z[i] = sum_{k > i} (B[k] x0 − A[k] · 0)."""
    x0 = np.asarray(x0, dtype=float)
    tail = np.cumsum(B[::-1])[::-1][1:]  # sum of B[k] for k > i
    return np.multiply.outer(tail, x0)


class CausalDifferentiator:
    """The derivative of a signal sample by sample: the backward difference, then the causal
    Butterworth low-pass (``causal_derivative``'s numbers, one sample at a time).

    ``step(x, out)`` takes sample k (shape (dof,)) and writes the estimate of ẋ into ``out``.
    The recursion is lfilter's transposed direct form written as a state update, five array
    operations a step: y = B0 x + s[0], s ← F s + c xᵀ (F the companion matrix of A).
    """

    def __init__(self, dt: float, cutoff_hz: float, x0, order: int = ORDER):
        B, A = _difference_filter(dt, cutoff_hz, order)
        x0 = np.asarray(x0, dtype=float)
        p = len(B) - 1
        self._b0 = float(B[0])
        self._F = np.zeros((p, p))
        self._F[:, 0] = -A[1:]
        self._F[:-1, 1:] = np.eye(p - 1)
        self._c = B[1:] - A[1:] * B[0]
        self._s = _rest_state(B, A, x0)
        self._next = np.empty_like(self._s)
        self._scaled = np.empty_like(self._s)

    def step(self, x: np.ndarray, out: np.ndarray) -> np.ndarray:
        np.multiply(self._b0, x, out=out)
        np.add(out, self._s[0], out=out)
        np.dot(self._F, self._s, out=self._next)
        np.multiply.outer(self._c, x, out=self._scaled)
        np.add(self._next, self._scaled, out=self._s)
        return out

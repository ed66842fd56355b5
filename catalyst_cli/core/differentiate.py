"""Zero-phase numerical differentiation of a sampled signal (a joint angle into its velocity and
acceleration).

The signal is low-passed with a 2nd-order Butterworth filter run forwards and backwards
(``scipy.signal.filtfilt``: no phase lag, so the derivatives line up in time with the signal, and
the magnitude response is the filter's squared, 1 / (1 + (f / f_c)^4)); the filtered signal is
then differentiated with second-order central differences (``numpy.gradient``), once for the
velocity and again for the acceleration. Differentiation multiplies noise at frequency f by
2πf (twice: (2πf)²); the low-pass is what keeps an encoder's quantisation out of q̈.

Near the ends the filter runs on padding (filtfilt's odd extension), so the first and last few
filter time constants (about 1 / f_c) are less accurate than the middle.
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


def lowpass(x: np.ndarray, dt: float, cutoff_hz: float = DEFAULT_CUTOFF_HZ,
            order: int = ORDER) -> np.ndarray:
    """x (samples along axis 0, step dt in s) through the zero-phase Butterworth low-pass."""
    from scipy.signal import butter, filtfilt

    x = np.asarray(x, dtype=float)
    rate = 1.0 / dt
    check_cutoff(cutoff_hz, rate)
    if len(x) < min_samples(order):
        raise ValueError(f"{len(x)} samples; the filter needs at least {min_samples(order)}")
    b, a = butter(order, cutoff_hz / (rate / 2.0))
    return filtfilt(b, a, x, axis=0)


def derivatives(x: np.ndarray, dt: float, cutoff_hz: float = DEFAULT_CUTOFF_HZ,
                order: int = ORDER) -> tuple[np.ndarray, np.ndarray]:
    """(ẋ, ẍ) of x (samples along axis 0, evenly spaced by dt seconds), from the zero-phase
    low-passed x; same shape as x. ValueError for a cutoff at or above Nyquist or too few
    samples."""
    smooth = lowpass(x, dt, cutoff_hz, order)
    xd = np.gradient(smooth, dt, axis=0)
    return xd, np.gradient(xd, dt, axis=0)

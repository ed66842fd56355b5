"""An incremental encoder as the joint sensor: q quantised, q̇ and q̈ differentiated from it.

What a real arm measures: the encoder gives q to the nearest count (2π / counts_per_rev rad);
nothing measures q̇ or q̈, they are differentiated from the quantised q and low-passed with a
2nd-order Butterworth at ``cutoff_hz``; a torque sensor (or the motor current) adds white noise of
``tau_noise`` N·m.

Two estimates of q̇ exist, because two readers need them at different times:

- inside the control loop (the PD feedback and the CAD terms Ĉ(q, q̇)q̇ + ĝ(q)) only the samples
  so far are known: the causal differentiator (``core.differentiate.CausalDifferentiator``),
  with the filter's phase lag, sample by sample (``Encoder.loop``);
- offline (the training dataset, the evaluation's model prediction along the measured states)
  the whole record is known: zero-phase filtfilt differentiation (``core.differentiate.
  derivatives``), no lag (``Encoder.offline``).

The plant's Gaussian noise levels (q_noise, qd_noise, qdd_noise, tau_noise) are not used with an
encoder: quantisation and differentiation are the sensor's errors.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from catalyst_cli.core import differentiate


@dataclasses.dataclass(frozen=True)
class Encoder:
    """counts_per_rev : encoder counts per joint revolution (a positive integer).
    cutoff_hz : the Butterworth low-pass of the differentiation, below the Nyquist 1 / (2 dt).
    tau_noise : N·m, standard deviation of the torque measurement's white noise, a scalar or one
        value per joint.
    dt : s, the sampling (control) period.
    loop_cutoff_hz : the loop's causal filter, if it differs from ``cutoff_hz`` (None: the same
        filter in the loop and offline)."""

    counts_per_rev: int
    cutoff_hz: float
    tau_noise: object
    dt: float
    loop_cutoff_hz: float | None = None

    def __post_init__(self):
        c = self.counts_per_rev
        if isinstance(c, bool) or not float(c).is_integer() or c <= 0:
            raise ValueError(f"counts_per_rev ({c}) must be a positive whole number of counts")
        if not (np.isfinite(self.dt) and self.dt > 0):
            raise ValueError(f"dt ({self.dt}) must be positive")
        differentiate.check_cutoff(float(self.cutoff_hz), 1.0 / self.dt)
        if self.loop_cutoff_hz is not None:
            differentiate.check_cutoff(float(self.loop_cutoff_hz), 1.0 / self.dt)
        noise = np.asarray(self.tau_noise, dtype=float)
        if noise.ndim > 1 or not np.all(np.isfinite(noise)) or np.any(noise < 0):
            raise ValueError(f"tau_noise ({self.tau_noise}) must be a non-negative scalar or "
                             "one value per joint")

    @property
    def loop_cutoff(self) -> float:
        """Hz, the cutoff of the loop's causal filter."""
        return float(self.cutoff_hz if self.loop_cutoff_hz is None else self.loop_cutoff_hz)

    @property
    def resolution(self) -> float:
        """rad per count."""
        return 2.0 * np.pi / int(self.counts_per_rev)

    def quantise(self, q: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """q to the nearest count (a multiple of ``resolution``)."""
        out = np.multiply(q, 1.0 / self.resolution, out=out)
        np.rint(out, out=out)
        return np.multiply(out, self.resolution, out=out)

    def loop(self, q0: np.ndarray) -> "LoopSensor":
        """The sensor of one control run that starts at rest at q0."""
        return LoopSensor(self, np.asarray(q0, dtype=float))

    def offline(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, q̇, q̈) as recorded, from the true q (n, dof): quantised q and its zero-phase
        derivatives. Below filtfilt's fewest samples (a run cut short at the start) the
        derivatives are plain central differences of the quantised q."""
        qq = self.quantise(np.asarray(q, dtype=float))
        if len(qq) >= differentiate.min_samples():
            qd, qdd = differentiate.derivatives(qq, self.dt, float(self.cutoff_hz))
        elif len(qq) >= 2:
            qd = np.gradient(qq, self.dt, axis=0)
            qdd = np.gradient(qd, self.dt, axis=0)
        else:
            qd, qdd = np.zeros_like(qq), np.zeros_like(qq)
        return qq, qd, qdd

    def torque_noise(self, n: int, dof: int, rng: np.random.Generator) -> np.ndarray:
        """White Gaussian torque measurement noise (n, dof) at ``tau_noise``."""
        std = np.broadcast_to(np.asarray(self.tau_noise, dtype=float), (dof,))
        return rng.standard_normal((n, dof)) * std


class LoopSensor:
    """What the controller measures at each step of one run: ``measure(q, out)`` writes
    [quantised q, causal q̇] (2 dof) into ``out`` from the plant's true q at that step."""

    def __init__(self, encoder: Encoder, q0: np.ndarray):
        self._encoder = encoder
        self._dof = len(q0)
        self._diff = differentiate.CausalDifferentiator(
            encoder.dt, encoder.loop_cutoff, encoder.quantise(q0))

    def measure(self, q: np.ndarray, out: np.ndarray) -> np.ndarray:
        dof = self._dof
        self._encoder.quantise(q, out=out[:dof])
        self._diff.step(out[:dof], out[dof:])
        return out

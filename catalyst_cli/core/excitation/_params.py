"""OpcetParams: the numbers `optimize_opcet` reads (types only; the values come from the config)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from catalyst_cli.core.excitation._basis import harmonic_indices
from catalyst_cli.core.excitation.losses import LossWeights


@dataclass(frozen=True)
class OpcetParams:
    """Horizon, design frequencies, limit handling, optimiser and Eq. 8 weights of one OPCET.

    Every field is a key of the trajectory config group (conf/trajectory/catalyst.yaml holds the
    values and says what each means); this class holds only their types and range checks, which
    raise ValueError naming the field.

    Parameters
    ----------
    t_fin, dt : float
        Horizon T_fin and output sampling T_s, in s (paper Sec. IV-A: 180 s at 1 kHz).
    n_sinu, harmonic_first, harmonic_step : int
        The low band of harmonic indices, ``first + step * arange(n_sinu)``.
    harmonics_extra : list of float
        Harmonic indices appended to the low band.
    harmonics : list of float
        If non-empty, the harmonic indices themselves (the three fields above are then unused).
    n_grid : int
        Loss samples over one period.
    n_con : int
        Extra uniform constraint samples besides the peaks near a limit.
    add_band, max_rows, guard, max_exchange, limit_margin : float, int, float, int, float
        Constraint exchange: the band (relative) within which peaks join the rows, the row cap per
        problem, the guard penalty's weight, the extra SLSQP rounds, the constraints' margin.
    q_hard : bool
        Whether q_min <= q <= q_max is a hard constraint too.
    n_starts, n_starts_free, max_iter, ftol : int, int, int, float
        SLSQP starts (blocks with and without targets), iterations per round, tolerance.
    hessian_init : float
        SLSQP's BFGS matrix starts each round from this multiple of the identity in z (SLSQP's
        own start is 1).
    start_fill : float
        Starts are scaled to this fraction of the nearest limit.
    start : {"tour", "sines"}
        Start of the blocks with targets.
    tour_transit : float
        Fraction of the horizon a tour start spends moving between targets.
    min_reach_fraction : float
        Fraction of each joint's range the rate limits must let it reach.
    lambda_mu, lambda_l2, lambda_nll, lambda_iso, lambda_decol, w_r, w_s, eps, eps_iso : float
        The weights and regularisers of Eq. 8 (see `LossWeights`).
    seed_offset : int
        The starts draw from ``SeedSequence([seed, seed_offset])``.
    start_jitter : float
        Relative perturbation of every start: z <- z (1 + start_jitter * e), e ~ N(0, 1) drawn
        from ``SeedSequence([seed, seed_offset, seeds.JITTER, jitter_draw])``. 0 (the default) leaves
        the starts untouched. A measurement of how far rounding-sized changes carry, not a setting.
    jitter_draw : int
        Which perturbation: OPCETs that differ only here differ only by start_jitter-sized noise.
    """

    t_fin: float
    dt: float
    # The paper leaves w_des open: a low band carries the tour of the operating points, a few high
    # harmonics let l_s excite qd and qdd around each without leaving it (with the low band alone
    # the dependent joints' qdd std was ~0.3 rad/s^2 and the fresh-EM alignment 0.020 rad on
    # synthetic targets; with the extra harmonics ~3 rad/s^2 and 0.010 rad).
    n_sinu: int
    harmonic_first: int
    harmonic_step: int
    harmonics_extra: list[float]
    harmonics: list[float]
    n_grid: int
    n_con: int
    add_band: float
    max_rows: int
    guard: float
    max_exchange: int
    limit_margin: float
    q_hard: bool
    n_starts: int
    n_starts_free: int
    max_iter: int
    ftol: float
    hessian_init: float
    start_fill: float
    # Not in the paper: Eq. 8 is very non-convex, and from random sines the optimiser abandons some
    # operating points (fresh-EM alignment ~0.35 rad); from a tour with equal dwell at each it does
    # not (~0.01 rad). Blocks without targets always start from sines.
    start: str
    tour_transit: float
    min_reach_fraction: float
    # w_s = 0.2 is the paper's; the lambdas are ours, picked on the fresh-EM alignment with
    # synthetic targets (low band only, w_s = 0.2: lambda_nll = 1 gave 0.20 rad, 3 gave 0.020,
    # 10 gave 0.032; lambda_mu 20-300 mattered little).
    lambda_mu: float
    lambda_l2: float
    lambda_nll: float
    lambda_iso: float
    lambda_decol: float
    w_r: float
    w_s: float
    eps: float
    eps_iso: float
    seed_offset: int
    start_jitter: float
    jitter_draw: int

    def __post_init__(self):
        for key in ("t_fin", "dt", "start_fill"):
            self._require(getattr(self, key) > 0, key, "must be positive")
        self._require(0 < self.hessian_init < np.inf, "hessian_init", "must be positive and finite")
        self._require(self.start in ("tour", "sines"), "start", "must be 'tour' or 'sines'")
        self._require(0 < self.tour_transit < 1, "tour_transit", "must lie in (0, 1)")
        self._require(self.start_fill <= 1, "start_fill", "must not exceed 1")
        self._require(0 <= self.start_jitter < 0.1, "start_jitter", "must lie in [0, 0.1)")
        self._require(int(self.jitter_draw) >= 0, "jitter_draw", "must not be negative")
        for key in ("n_grid", "n_starts", "n_starts_free", "max_iter", "max_rows"):
            self._require(int(getattr(self, key)) >= 1, key, "must be at least 1")
        self._require(self.n_grid >= 16, "n_grid", "must be at least 16")
        for key in ("n_con", "max_exchange"):
            self._require(getattr(self, key) >= 0, key, "must not be negative")
        self._require(0 < self.add_band <= 1, "add_band", "must lie in (0, 1]")
        self._require(self.guard >= 0, "guard", "must not be negative")
        self._require(0 <= self.limit_margin < 0.5, "limit_margin", "must lie in [0, 0.5)")
        self._require(0 <= self.min_reach_fraction <= 1, "min_reach_fraction", "must lie in [0, 1]")
        _ = self.weights  # LossWeights checks the Eq. 8 weights
        object.__setattr__(self, "harmonics", list(self.harmonics or []))
        object.__setattr__(self, "harmonics_extra", list(self.harmonics_extra or []))
        _ = self.harmonic_k  # validates the frequency settings

    @property
    def harmonic_k(self) -> np.ndarray:
        """The harmonic indices k_j, shape (n_s,), sorted."""
        if self.harmonics:
            return harmonic_indices(0, explicit=self.harmonics)
        base = harmonic_indices(self.n_sinu, self.harmonic_first, self.harmonic_step)
        return harmonic_indices(0, explicit=np.concatenate([base, self.harmonics_extra]))

    @property
    def weights(self) -> LossWeights:
        """The Eq. 8 weights and regularisers."""
        return LossWeights(self.lambda_mu, self.lambda_l2, self.lambda_nll, self.lambda_iso,
                           self.lambda_decol, self.w_r, self.w_s, self.eps, self.eps_iso)

    def _require(self, ok, key: str, why: str) -> None:
        if not ok:
            raise ValueError(f"{key} {why}, got {getattr(self, key)!r}")

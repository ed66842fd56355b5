"""OpcetSettings: the trajectory config group of the OPCET family (catalyst, spread, ill_centered)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from catalyst_cli.core.excitation._basis import harmonic_indices
from catalyst_cli.core.excitation.losses import LossWeights
from catalyst_cli.errors import BadInput


_LISTS = ("harmonics", "harmonics_extra", "ill_joints")


@dataclass
class OpcetSettings:
    """Mirror of conf/trajectory/{catalyst,spread,ill_centered}.yaml; every field is a YAML key.

    Defaults are those of trajectory=catalyst. The paper gives w_s = 0.2; every other weight is a
    choice of this implementation (see the YAML comments and the README list of choices).
    """

    name: str = "catalyst"
    family: str = "opcet"
    uses_stage1: bool = True
    # Horizon and output sampling (paper Sec. IV-A: 180 s at 1 kHz, 180,001 samples).
    t_fin: float = 180.0
    dt: float = 0.001
    # Design frequencies w_j = 2 pi k_j / t_fin: k = harmonics if given, else
    # first + step * arange(n_sinu) followed by harmonics_extra. The paper leaves w_des open. We
    # chose a low band (to 0.33 Hz at 180 s) that carries the tour of the operating points, plus a
    # few high harmonics that let l_s excite qd and qdd around each operating point without leaving
    # it: with the low band alone the dependent joints' qdd std was ~0.3 rad/s^2 and the fresh-EM
    # alignment 0.020 rad on synthetic targets, with the extra harmonics ~3 rad/s^2 and 0.010 rad.
    n_sinu: int = 60
    harmonic_first: int = 1
    harmonic_step: int = 1
    harmonics_extra: list[float] = field(default_factory=lambda: [90.0, 120.0, 160.0, 200.0, 250.0])
    harmonics: list[float] = field(default_factory=list)
    # Optimisation grids: the losses on n_grid uniform samples of one period. The linear limit
    # constraints sit at the peaks of the full output grid within add_band (relative) of a limit,
    # found at the start and after each SLSQP round (at most max_exchange extra rounds, at most
    # max_rows rows per block), plus n_con uniform samples; guard weighs the penalty that keeps
    # the loss-grid samples inside the limits between rounds (zero on the feasible set).
    # limit_margin: relative safety margin of the constraints.
    n_grid: int = 3600
    n_con: int = 0
    add_band: float = 0.05
    max_rows: int = 600
    guard: float = 1e4
    max_exchange: int = 5
    limit_margin: float = 1e-3
    q_hard: bool = True
    # Optimiser: SLSQP from n_starts seeded starts (n_starts_free for joints without targets),
    # best objective wins.
    n_starts: int = 3
    n_starts_free: int = 1       # starts for joints without targets (l_r + l_s only)
    max_iter: int = 500
    ftol: float = 1e-6
    start_fill: float = 0.9
    # Not in the paper: Eq. 8 is very non-convex, and from random sines the optimiser abandons some
    # operating points (fresh-EM alignment ~0.35 rad); from a tour with equal dwell at each it does
    # not (~0.01 rad). Blocks without targets always start from sines.
    start: str = "tour"          # tour | sines
    tour_transit: float = 0.3    # tour start: fraction of the horizon spent moving between targets
    min_reach_fraction: float = 0.25
    # Eq. 8 weights and regularisers. w_s = 0.2 is the paper's; the lambdas are ours, picked on the
    # fresh-EM alignment with synthetic targets (low band only, w_s = 0.2: lambda_nll = 1 gave
    # 0.20 rad, 3 gave 0.020, 10 gave 0.032; lambda_mu 20-300 mattered little).
    lambda_mu: float = 20.0
    lambda_l2: float = 1.0
    lambda_nll: float = 3.0
    lambda_iso: float = 1.0
    lambda_decol: float = 1.0
    w_r: float = 1.0
    w_s: float = 0.2
    eps: float = 1e-6
    eps_iso: float = 1e-6
    # ill_centered: synthetic targets in place of Stage 1 (see targets.ill_centered_targets).
    ill_n_targets: int = 27
    ill_centre_box: float = 0.5
    ill_spread: float = 0.2
    ill_sigma: float = 0.1
    ill_joints: list[int] = field(default_factory=list)   # 1-based; [] = the joints M depends on
    # Alignment check (Fig. 3(c)): EM restarts and the sample budget of the fit.
    align_n_init: int = 5
    align_max_samples: int = 20000
    seed_offset: int = 0

    def __post_init__(self):
        if self.family != "opcet":
            raise BadInput(f"trajectory.family must be 'opcet' for these settings, got {self.family!r}")
        for key in ("t_fin", "dt", "start_fill"):
            if not getattr(self, key) > 0:
                raise BadInput(f"trajectory.{key} must be positive, got {getattr(self, key)}")
        if self.start not in ("tour", "sines"):
            raise BadInput(f"trajectory.start must be 'tour' or 'sines', got {self.start!r}")
        if not 0 < self.tour_transit < 1:
            raise BadInput(f"trajectory.tour_transit must lie in (0, 1), got {self.tour_transit}")
        if self.start_fill > 1:
            raise BadInput(f"trajectory.start_fill must not exceed 1, got {self.start_fill}")
        for key in ("n_grid", "n_starts", "n_starts_free", "max_iter", "align_n_init",
                    "align_max_samples"):
            if int(getattr(self, key)) < 1:
                raise BadInput(f"trajectory.{key} must be at least 1, got {getattr(self, key)}")
        if self.n_grid < 16:
            raise BadInput(f"trajectory.n_grid must be at least 16, got {self.n_grid}")
        if self.n_con < 0 or self.max_exchange < 0:
            raise BadInput(f"trajectory.n_con ({self.n_con}) and max_exchange ({self.max_exchange}) "
                           "must not be negative")
        if self.max_rows < 1:
            raise BadInput(f"trajectory.max_rows must be at least 1, got {self.max_rows}")
        if not 0 < self.add_band <= 1 or self.guard < 0:
            raise BadInput(f"trajectory.add_band ({self.add_band}) must lie in (0, 1] and guard "
                           f"({self.guard}) must not be negative")
        if not 0 <= self.limit_margin < 0.5:
            raise BadInput(f"trajectory.limit_margin must lie in [0, 0.5), got {self.limit_margin}")
        if not 0 <= self.min_reach_fraction <= 1:
            raise BadInput(f"trajectory.min_reach_fraction must lie in [0, 1], got {self.min_reach_fraction}")
        for key in ("lambda_mu", "lambda_l2", "lambda_nll", "lambda_iso", "lambda_decol", "w_r", "w_s"):
            val = getattr(self, key)
            if not (np.isfinite(val) and val >= 0):
                raise BadInput(f"trajectory.{key} must be finite and non-negative, got {val}")
        for key in ("eps", "eps_iso", "ill_sigma"):
            if not getattr(self, key) > 0:
                raise BadInput(f"trajectory.{key} must be positive, got {getattr(self, key)}")
        if self.ill_spread < 0 or not 0 <= self.ill_centre_box <= 1 or self.ill_n_targets < 1:
            raise BadInput(f"ill-centred settings out of range: ill_spread {self.ill_spread} (>= 0), "
                           f"ill_centre_box {self.ill_centre_box} (in [0, 1]), "
                           f"ill_n_targets {self.ill_n_targets} (>= 1)")
        self.ill_joints = [int(j) for j in (self.ill_joints or [])]
        if any(j < 1 for j in self.ill_joints) or len(set(self.ill_joints)) != len(self.ill_joints):
            raise BadInput(f"trajectory.ill_joints must be distinct 1-based joints, got {self.ill_joints}")
        self.harmonics = list(self.harmonics or [])
        self.harmonics_extra = list(self.harmonics_extra or [])
        _ = self.harmonic_k  # validates the frequency settings

    @classmethod
    def from_mapping(cls, cfg: Mapping[str, Any]) -> "OpcetSettings":
        """Settings from a plain mapping (the resolved trajectory group); unknown keys are BadInput."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(cfg) - names)
        if unknown:
            raise BadInput(f"unknown trajectory key(s) {unknown} for family 'opcet'")
        return cls(**{k: (list(v) if k in _LISTS and v is not None else v)
                      for k, v in cfg.items()})

    @property
    def harmonic_k(self) -> np.ndarray:
        if self.harmonics:
            return harmonic_indices(0, explicit=self.harmonics)
        base = harmonic_indices(self.n_sinu, self.harmonic_first, self.harmonic_step)
        return harmonic_indices(0, explicit=np.concatenate([base, self.harmonics_extra]))

    @property
    def weights(self) -> LossWeights:
        return LossWeights(self.lambda_mu, self.lambda_l2, self.lambda_nll, self.lambda_iso,
                           self.lambda_decol, self.w_r, self.w_s, self.eps, self.eps_iso)

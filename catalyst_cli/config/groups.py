"""Schemas of the stage-owned config groups: stage1, trajectory (by family), plant, collect,
evaluate. Types come from the fields; ranges from ``__post_init__``; cross-section checks
(one value per joint) from ``check_consistency``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Optional

from omegaconf import DictConfig

from catalyst_cli.config.schema import per_joint, require
from catalyst_cli.core.excitation import OpcetSettings



@dataclass
class Stage1Config:
    n_samples: int = 2048
    sampler: str = "sobol"
    seed: int = 0
    c_min: int = 5
    c_max: int = 40
    c_star: Optional[int] = None
    aic: str = "regression"
    n_init: int = 3
    l_tol: float = 1e-5
    max_iter: int = 500
    reg_covar: float = 1e-6
    constant_rtol: float = 1e-9

    def __post_init__(self):
        require(self.n_samples >= 16, "stage1.n_samples", self.n_samples, "must be >= 16")
        require(self.sampler in ("sobol", "lhs"), "stage1.sampler", self.sampler,
                "must be 'sobol' or 'lhs'")
        require(self.c_min >= 1, "stage1.c_min", self.c_min, "must be >= 1")
        require(self.c_min <= self.c_max, "stage1.c_min", self.c_min,
                f"c_min ({self.c_min}) must not exceed c_max ({self.c_max})")
        if self.c_star is not None:
            require(self.c_star >= 1, "stage1.c_star", self.c_star, "must be >= 1 or null")
        require(self.aic in ("joint", "regression"), "stage1.aic", self.aic,
                "must be 'joint' or 'regression'")
        for key in ("n_init", "max_iter"):
            require(getattr(self, key) >= 1, f"stage1.{key}", getattr(self, key), "must be >= 1")
        for key in ("l_tol", "reg_covar", "constant_rtol"):
            require(getattr(self, key) > 0, f"stage1.{key}", getattr(self, key), "must be > 0")
        require(self.seed >= 0, "stage1.seed", self.seed, "must be >= 0")


@dataclass
class _Baseline:
    name: str = "???"
    family: str = "???"
    uses_stage1: bool = False
    t_fin: float = 180.0
    dt: float = 0.001
    tag: int = 0

    def __post_init__(self):
        require(self.t_fin > 0, "trajectory.t_fin", self.t_fin, "must be > 0")
        require(0 < self.dt <= self.t_fin / 4, "trajectory.dt", self.dt,
                "must be > 0 and allow at least 4 steps")
        require(not self.uses_stage1, "trajectory.uses_stage1", self.uses_stage1,
                f"the {self.family} family does not use Stage 1")


@dataclass
class ChirpConfig(_Baseline):
    f0: float = 0.05
    f1: float = 0.3
    method: str = "linear"
    tukey_alpha: float = 0.1
    amplitude_fraction: float = 0.95
    band_jitter: float = 0.3

    def __post_init__(self):
        super().__post_init__()
        require(0 < self.f0 < self.f1, "trajectory.f0", self.f0, f"must be in (0, f1={self.f1})")
        require(0 <= self.tukey_alpha <= 1, "trajectory.tukey_alpha", self.tukey_alpha,
                "must be in [0, 1]")
        require(0 < self.amplitude_fraction <= 1, "trajectory.amplitude_fraction",
                self.amplitude_fraction, "must be in (0, 1]")
        require(0 <= self.band_jitter < 1, "trajectory.band_jitter", self.band_jitter,
                "must be in [0, 1)")


@dataclass
class CubicConfig(_Baseline):
    n_waypoints: int = 100
    amplitude_fraction: float = 0.95
    amplitude: Optional[float] = None
    spacing_power: float = 0.5
    min_scale: float = 0.5

    def __post_init__(self):
        super().__post_init__()
        require(self.n_waypoints >= 3, "trajectory.n_waypoints", self.n_waypoints, "must be >= 3")
        require(0 < self.amplitude_fraction <= 1, "trajectory.amplitude_fraction",
                self.amplitude_fraction, "must be in (0, 1]")
        if self.amplitude is not None:
            require(self.amplitude > 0, "trajectory.amplitude", self.amplitude, "must be > 0")
        require(0 < self.min_scale <= 1, "trajectory.min_scale", self.min_scale,
                "must be in (0, 1]")


@dataclass
class FourierOptimalConfig(_Baseline):
    """trajectory=fourier_optimal (issue 19): OPCET basis and limits, log-det objective."""

    harmonics: list[float] = field(default_factory=list)
    n_grid: int = 900
    add_band: float = 0.05
    max_rows: int = 600
    guard: float = 1e4
    max_exchange: int = 5
    limit_margin: float = 1e-3
    n_starts: int = 2
    max_iter: int = 200
    ftol: float = 1e-6
    start_fill: float = 0.9
    min_reach_fraction: float = 0.25
    rank_tol: float = 1e-8
    n_base_states: int = 1000

    def __post_init__(self):
        super().__post_init__()
        require(len(self.harmonics) > 0, "trajectory.harmonics", self.harmonics,
                "must list the harmonic indices k (w = 2 pi k / t_fin)")
        require(0 < self.rank_tol < 1, "trajectory.rank_tol", self.rank_tol, "must lie in (0, 1)")
        require(self.n_base_states >= 1, "trajectory.n_base_states", self.n_base_states,
                "must be >= 1")


TRAJECTORY_FAMILIES = {"opcet": OpcetSettings, "chirp": ChirpConfig, "cubic": CubicConfig,
                       "fourier_optimal": FourierOptimalConfig}


@dataclass
class PlantConfig:
    substeps: int = 1
    integrator: str = "rk4"
    damping: Any = 0.0  # a scalar (every joint) or one value per joint
    frictionloss: Any = 0.0
    armature: Any = 0.0
    mass_scale: Any = 1.0
    com_offset: Any = field(default_factory=lambda: [0.0, 0.0, 0.0])
    payload_mass: float = 0.0
    payload_radius: float = 0.03
    payload_com: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    q_noise: Any = 0.0
    qd_noise: Any = 0.0
    qdd_noise: Any = 0.0
    tau_noise: Any = 0.0
    # plant=realistic only (issue 19); absent keys are off, so other plants' keys are unchanged.
    sigmoid_phi1: Any = None
    sigmoid_phi2: Any = None
    sigmoid_phi3: Any = None
    ripple_amplitude: Any = None
    ripple_harmonics: Any = None
    load_friction: Any = None
    load_friction_velocity: Optional[float] = None

    def __post_init__(self):
        require(self.substeps >= 1, "plant.substeps", self.substeps, "must be >= 1")
        require(self.payload_mass >= 0, "plant.payload_mass", self.payload_mass, "must be >= 0")
        require(self.payload_radius > 0, "plant.payload_radius", self.payload_radius,
                "must be > 0")


@dataclass
class CollectConfig:
    kp: Any = 400.0
    kd: Any = 40.0
    range_margin: float = 0.1
    tag: int = 301

    def __post_init__(self):
        require(self.range_margin >= 0, "collect.range_margin", self.range_margin, "must be >= 0")


@dataclass
class EvaluateConfig:
    name: str = "???"
    family: str = "???"
    t_fin: float = 10.0
    dt: float = 0.001
    n_references: int = 3
    amplitude: float = 0.5
    kp: Any = 225.0
    kd: Any = 30.0
    tag: int = 0
    # cubic references
    n_waypoints: Optional[int] = None
    spacing_power: Optional[float] = None
    amplitude_fraction: Optional[float] = None
    min_scale: Optional[float] = None
    # Fourier references
    orders: Optional[list[int]] = None
    base_frequencies: Optional[list[float]] = None
    coefficient_decay: Optional[float] = None

    def __post_init__(self):
        require(self.family in ("cubic", "fourier"), "evaluate.family", self.family,
                "must be 'cubic' or 'fourier'")
        require(self.t_fin > 0, "evaluate.t_fin", self.t_fin, "must be > 0")
        require(0 < self.dt <= self.t_fin / 4, "evaluate.dt", self.dt, "must allow 4 steps")
        require(self.n_references >= 1, "evaluate.n_references", self.n_references, "must be >= 1")
        require(self.amplitude > 0, "evaluate.amplitude", self.amplitude, "must be > 0")
        if self.family == "fourier":
            for key in ("orders", "base_frequencies"):
                v = getattr(self, key)
                require(v is not None and len(v) == self.n_references, f"evaluate.{key}", v,
                        f"needs one value per reference ({self.n_references})")


def sections(cfg: DictConfig) -> dict[str, type]:
    out = {"stage1": Stage1Config, "plant": PlantConfig, "collect": CollectConfig,
           "evaluate": EvaluateConfig}
    family = cfg.get("trajectory", {}).get("family")
    if family not in TRAJECTORY_FAMILIES:
        raise ValueError(f"trajectory.family={family!r}: must be one of "
                         f"{', '.join(TRAJECTORY_FAMILIES)}")
    out["trajectory"] = TRAJECTORY_FAMILIES[family]
    return out


def check_consistency(cfg: DictConfig) -> None:
    """Per-joint entries must have one value per joint of the robot (or be a scalar)."""
    n = len(cfg.robot.q_min)
    for section, keys in (("plant", ("damping", "frictionloss", "armature", "mass_scale",
                                     "q_noise", "qd_noise", "qdd_noise", "tau_noise")),
                          ("collect", ("kp", "kd")), ("evaluate", ("kp", "kd"))):
        for key in keys:
            value = cfg[section][key]
            if not isinstance(value, (int, float)):
                per_joint(list(value), n, f"{section}.{key}")
    for key in ("kp", "kd"):
        for section in ("collect", "evaluate"):
            value = cfg[section][key]
            values = [value] if isinstance(value, (int, float)) else list(value)
            require(all(v > 0 for v in values), f"{section}.{key}", value, "gains must be > 0")

"""Schemas of the stage-owned config groups: stage1, trajectory (by family), plant, sensing,
collect, evaluate. Types come from the fields; ranges from ``__post_init__``; cross-section checks
(one value per joint) from ``check_consistency``.

No field has a default: every value lives in conf/ (one home), so a YAML that lacks a key fails
composition instead of silently taking a second copy of it. Only keys that some variants of a
group leave out (the evaluate group's cubic-only and Fourier-only keys) default to None.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Optional

from omegaconf import DictConfig

from catalyst_cli.config.checks import per_joint, require, require_pair



@dataclass
class Stage1Config:
    n_samples: int
    sampler: str
    seed: int
    c_min: int
    c_max: int
    c_star: Optional[int]
    c_grid: Optional[list[int]]  # null: the full sweep; else the coarse C grid
    refine: int
    aic: str
    n_init: int
    l_tol: float
    max_iter: int
    reg_covar: float
    constant_rtol: float
    gate_ratio: Optional[float]  # null: the paper's Eq. 7 | kappa > 0: EM-recoverable gates

    def __post_init__(self):
        require(self.n_samples >= 16, "stage1.n_samples", self.n_samples, "must be >= 16")
        require(self.sampler in ("sobol", "lhs"), "stage1.sampler", self.sampler,
                "must be 'sobol' or 'lhs'")
        require(self.c_min >= 1, "stage1.c_min", self.c_min, "must be >= 1")
        require(self.c_max >= 1, "stage1.c_max", self.c_max, "must be >= 1")
        require_pair(self.c_min <= self.c_max, "stage1.c_min", self.c_min, "stage1.c_max",
                     self.c_max, "c_min must not exceed c_max")
        if self.c_star is not None:
            require(self.c_star >= 1, "stage1.c_star", self.c_star, "must be >= 1 or null")
        if self.c_grid is not None:
            grid = list(self.c_grid)
            require(len(grid) > 0 and all(self.c_min <= C <= self.c_max for C in grid),
                    "stage1.c_grid", grid, f"must be a non-empty list of C within "
                    f"[stage1.c_min, stage1.c_max] = [{self.c_min}, {self.c_max}]")
        require(self.refine >= 0, "stage1.refine", self.refine, "must be >= 0")
        require(self.c_grid is not None or self.refine == 0, "stage1.refine", self.refine,
                "needs stage1.c_grid (null: every C is fitted)")
        require(self.aic in ("joint", "regression"), "stage1.aic", self.aic,
                "must be 'joint' or 'regression'")
        for key in ("n_init", "max_iter"):
            require(getattr(self, key) >= 1, f"stage1.{key}", getattr(self, key), "must be >= 1")
        for key in ("l_tol", "reg_covar", "constant_rtol"):
            require(getattr(self, key) > 0, f"stage1.{key}", getattr(self, key), "must be > 0")
        require(self.seed >= 0, "stage1.seed", self.seed, "must be >= 0")
        if self.gate_ratio is not None:
            require(0 < self.gate_ratio < float("inf"), "stage1.gate_ratio", self.gate_ratio,
                    "must be a positive number or null")


@dataclass
class _Baseline:
    name: str
    family: str
    uses_stage1: bool
    t_fin: float
    dt: float
    tag: int

    def __post_init__(self):
        require(self.t_fin > 0, "trajectory.t_fin", self.t_fin, "must be > 0")
        require(self.dt > 0, "trajectory.dt", self.dt, "must be > 0")
        require_pair(self.dt <= self.t_fin / 4, "trajectory.dt", self.dt, "trajectory.t_fin",
                     self.t_fin, "dt must allow at least 4 steps (dt <= t_fin / 4)")
        require(not self.uses_stage1, "trajectory.uses_stage1", self.uses_stage1,
                f"the {self.family} family does not use Stage 1")


@dataclass
class ChirpConfig(_Baseline):
    f0: float
    f1: float
    method: str
    tukey_alpha: float
    amplitude_fraction: float
    band_jitter: float

    def __post_init__(self):
        super().__post_init__()
        require(self.f0 > 0, "trajectory.f0", self.f0, "must be > 0")
        require_pair(self.f0 < self.f1, "trajectory.f0", self.f0, "trajectory.f1", self.f1,
                     "f0 must be below f1")
        require(0 <= self.tukey_alpha <= 1, "trajectory.tukey_alpha", self.tukey_alpha,
                "must be in [0, 1]")
        require(0 < self.amplitude_fraction <= 1, "trajectory.amplitude_fraction",
                self.amplitude_fraction, "must be in (0, 1]")
        require(0 <= self.band_jitter < 1, "trajectory.band_jitter", self.band_jitter,
                "must be in [0, 1)")


@dataclass
class CubicConfig(_Baseline):
    n_waypoints: int
    amplitude_fraction: float
    amplitude: Optional[float]
    spacing_power: float
    min_scale: float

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
    """trajectory=fourier_optimal: OPCET basis and limits, log-det objective."""

    harmonics: list[float]
    n_grid: int
    add_band: float
    max_rows: int
    guard: float
    max_exchange: int
    limit_margin: float
    n_starts: int
    max_iter: int
    ftol: float
    start_fill: float
    min_reach_fraction: float
    rank_tol: float
    n_base_states: int

    def __post_init__(self):
        super().__post_init__()
        require(len(self.harmonics) > 0, "trajectory.harmonics", self.harmonics,
                "must list the harmonic indices k (w = 2 pi k / t_fin)")
        require(0 < self.rank_tol < 1, "trajectory.rank_tol", self.rank_tol, "must lie in (0, 1)")
        require(self.n_base_states >= 1, "trajectory.n_base_states", self.n_base_states,
                "must be >= 1")


TRAJECTORY_FAMILIES = ("opcet", "chirp", "cubic", "fourier_optimal")


def trajectory_schema(family: str) -> type:
    """The schema of the trajectory group of ``family`` (one of TRAJECTORY_FAMILIES)."""
    if family == "opcet":
        # Imported here: OpcetSettings extends core/excitation's parameters, which load SciPy
        # and scikit-learn, seconds that a planning served from the plan cache never needs.
        from catalyst_cli.config.opcet_settings import OpcetSettings

        return OpcetSettings
    return {"chirp": ChirpConfig, "cubic": CubicConfig,
            "fourier_optimal": FourierOptimalConfig}[family]


@dataclass
class PlantConfig:
    substeps: int
    integrator: str
    damping: Any  # a scalar (every joint) or one value per joint
    frictionloss: Any
    armature: Any
    mass_scale: Any
    com_offset: Any
    payload_mass: float
    payload_radius: float
    payload_com: list[float]
    q_noise: Any
    qd_noise: Any
    qdd_noise: Any
    tau_noise: Any
    # plant=realistic only; absent keys are off, so other plants' keys are unchanged.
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


SENSINGS = ("gaussian", "encoder")
_ENCODER_KEYS = ("counts_per_rev", "cutoff_hz", "tau_noise", "loop_cutoff_hz")


@dataclass
class SensingConfig:
    name: str  # gaussian | encoder
    # encoder only (conf/sensing/encoder.yaml); absent with gaussian
    counts_per_rev: Any = None
    cutoff_hz: Any = None
    tau_noise: Any = None  # a scalar (every joint) or one value per joint
    loop_cutoff_hz: Any = None  # null: the loop's causal filter is at cutoff_hz too

    def __post_init__(self):
        require(self.name in SENSINGS, "sensing.name", self.name,
                f"must be one of {', '.join(SENSINGS)} (sensing=gaussian|encoder)")
        given = [k for k in _ENCODER_KEYS if getattr(self, k) is not None]
        if self.name == "gaussian":
            if given:
                require(False, f"sensing.{given[0]}", getattr(self, given[0]),
                        "is read with sensing=encoder only (sensing=gaussian takes the plant's "
                        "q_noise, qd_noise, qdd_noise and tau_noise)")
            return
        for key in _ENCODER_KEYS[:-1]:  # loop_cutoff_hz may be null
            require(getattr(self, key) is not None, f"sensing.{key}", None,
                    "must be set for sensing=encoder")
        c = self.counts_per_rev
        require(isinstance(c, (int, float)) and not isinstance(c, bool) and float(c).is_integer()
                and c > 0, "sensing.counts_per_rev", c,
                "must be a positive whole number of encoder counts per revolution")
        for key in ("cutoff_hz", "loop_cutoff_hz"):
            f = getattr(self, key)
            require((f is None and key == "loop_cutoff_hz")
                    or (isinstance(f, (int, float)) and not isinstance(f, bool) and f > 0),
                    f"sensing.{key}", f, "must be a positive frequency in Hz"
                    + (" or null (the same as sensing.cutoff_hz)" if key[0] == "l" else ""))
        noise = self.tau_noise if isinstance(self.tau_noise, list) else [self.tau_noise]
        require(all(isinstance(v, (int, float)) and v >= 0 for v in noise), "sensing.tau_noise",
                self.tau_noise, "must be a torque noise level >= 0 N·m (a scalar or one per "
                "joint)")


@dataclass
class CollectConfig:
    kp: Any
    kd: Any
    range_margin: float
    tag: int

    def __post_init__(self):
        require(self.range_margin >= 0, "collect.range_margin", self.range_margin, "must be >= 0")


@dataclass
class EvaluateConfig:
    name: str
    family: str
    t_fin: float
    dt: float
    n_references: int
    amplitude: float
    kp: Any
    kd: Any
    tag: int
    split: str  # test | validation (references from the validation_tag seed space)
    validation_tag: Optional[int] = None
    # the loop's feedback is kp g, kd sqrt(g) (collect's gains are not scaled); a user's own
    # evaluate config may leave it out
    gain_scale: float = 1.0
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
        require(self.dt > 0, "evaluate.dt", self.dt, "must be > 0")
        require_pair(self.dt <= self.t_fin / 4, "evaluate.dt", self.dt, "evaluate.t_fin",
                     self.t_fin, "dt must allow at least 4 steps (dt <= t_fin / 4)")
        require(self.n_references >= 1, "evaluate.n_references", self.n_references, "must be >= 1")
        require(self.amplitude > 0, "evaluate.amplitude", self.amplitude, "must be > 0")
        require(0 < self.gain_scale < float("inf"), "evaluate.gain_scale", self.gain_scale,
                "must be > 0 (the feedback runs kp g and kd sqrt(g))")
        require(self.split in ("test", "validation"), "evaluate.split", self.split,
                "must be 'test' or 'validation'")
        if self.split == "validation":
            require(self.validation_tag is not None and self.validation_tag != self.tag,
                    "evaluate.validation_tag", self.validation_tag,
                    f"must be set and differ from evaluate.tag={self.tag} for the validation "
                    f"split (evaluate.split=validation)")
        if self.family == "fourier":
            for key in ("orders", "base_frequencies"):
                v = getattr(self, key)
                require(v is not None and len(v) == self.n_references, f"evaluate.{key}", v,
                        f"needs one value per reference (evaluate.n_references="
                        f"{self.n_references})")


@dataclass
class DiagnoseConfig:
    n_blocks: int = 10
    stride: int = 10
    quantile: float = 0.99
    slow_qd: float = 0.3
    slow_qdd: float = 2.0
    figures: bool = True

    def __post_init__(self):
        require(self.n_blocks >= 2, "diagnose.n_blocks", self.n_blocks, "must be >= 2")
        require(self.stride >= 1, "diagnose.stride", self.stride, "must be >= 1")
        require(0 < self.quantile <= 1, "diagnose.quantile", self.quantile, "must be in (0, 1]")
        for key in ("slow_qd", "slow_qdd"):
            require(getattr(self, key) > 0, f"diagnose.{key}", getattr(self, key), "must be > 0")


def sections(cfg: DictConfig) -> dict[str, type]:
    out = {"stage1": Stage1Config, "plant": PlantConfig, "sensing": SensingConfig,
           "collect": CollectConfig,
           "evaluate": EvaluateConfig, "diagnose": DiagnoseConfig}
    family = cfg.get("trajectory", {}).get("family")
    if family not in TRAJECTORY_FAMILIES:
        raise ValueError(f"trajectory.family={family!r}: must be one of "
                         f"{', '.join(TRAJECTORY_FAMILIES)}")
    out["trajectory"] = trajectory_schema(family)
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
    _check_sensing(cfg, n)
    for key in ("kp", "kd"):
        for section in ("collect", "evaluate"):
            value = cfg[section][key]
            values = [value] if isinstance(value, (int, float)) else list(value)
            require(all(v > 0 for v in values), f"{section}.{key}", value, "gains must be > 0")


def _check_sensing(cfg: DictConfig, n: int) -> None:
    """An encoder's cutoff lies below the Nyquist frequency of every signal it filters (the
    training trajectory's and the test references' samples); its tau_noise has one value per
    joint or one for all."""
    sensing = cfg.get("sensing")
    if sensing is None or sensing.name != "encoder":
        return
    for section in ("trajectory", "evaluate"):
        dt = cfg.get(section, {}).get("dt")
        if dt is None:
            continue
        nyquist = 0.5 / float(dt)
        for key in ("cutoff_hz", "loop_cutoff_hz"):
            f = sensing.get(key)
            if f is not None:
                require(float(f) < nyquist, f"sensing.{key}", f,
                        f"must lie below {nyquist:g} Hz, the Nyquist frequency of samples "
                        f"{section}.dt = {float(dt):g} s apart")
    if not isinstance(sensing.tau_noise, (int, float)):
        per_joint(list(sensing.tau_noise), n, "sensing.tau_noise")

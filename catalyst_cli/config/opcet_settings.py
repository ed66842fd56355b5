"""OpcetSettings: the schema of the trajectory config group of the OPCET family (catalyst,
spread, ill_centered): the core's OpcetParams plus the keys the stage reads itself."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Mapping

from catalyst_cli.core.excitation._params import OpcetParams
from catalyst_cli.errors import BadInput

_LISTS = ("harmonics", "harmonics_extra", "ill_joints")


@dataclass(frozen=True)
class OpcetSettings(OpcetParams):
    """Mirror of conf/trajectory/{catalyst,spread,ill_centered}.yaml; every field is a YAML key.

    Types only: the values (and what each means) live in the YAML. The fields the optimiser reads
    come from `OpcetParams`; these are the ones the stage reads: the name, whether the targets
    come from Stage 1, the ill-centred targets (targets.ill_centered_targets) and the Fig. 3(c)
    alignment check. Range errors are ValueError naming ``trajectory.<key>``.
    """

    name: str
    family: str
    uses_stage1: bool
    ill_n_targets: int
    ill_centre_box: float
    ill_spread: float
    ill_sigma: float
    ill_joints: list[int]   # 1-based; [] = the joints M depends on
    align_n_init: int
    align_max_samples: int

    def __post_init__(self):
        try:
            super().__post_init__()
        except ValueError as exc:
            raise ValueError(f"trajectory.{exc}") from exc
        if self.family != "opcet":
            raise ValueError(f"trajectory.family must be 'opcet' for these settings, "
                             f"got {self.family!r}")
        for key in ("align_n_init", "align_max_samples"):
            if int(getattr(self, key)) < 1:
                raise ValueError(f"trajectory.{key} must be at least 1, got {getattr(self, key)}")
        if not self.ill_sigma > 0:
            raise ValueError(f"trajectory.ill_sigma must be positive, got {self.ill_sigma}")
        if self.ill_spread < 0 or not 0 <= self.ill_centre_box <= 1 or self.ill_n_targets < 1:
            raise ValueError(f"ill-centred settings out of range: ill_spread {self.ill_spread} "
                             f"(>= 0), ill_centre_box {self.ill_centre_box} (in [0, 1]), "
                             f"ill_n_targets {self.ill_n_targets} (>= 1)")
        joints = [int(j) for j in (self.ill_joints or [])]
        if any(j < 1 for j in joints) or len(set(joints)) != len(joints):
            raise ValueError(f"trajectory.ill_joints must be distinct 1-based joints, got {joints}")
        object.__setattr__(self, "ill_joints", joints)

    @classmethod
    def from_mapping(cls, cfg: Mapping[str, Any]) -> "OpcetSettings":
        """Settings from a plain mapping (the resolved trajectory group).

        Raises
        ------
        BadInput
            On an unknown or missing key, or a value out of range.
        """
        names = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(cfg) - set(names))
        if unknown:
            raise BadInput(f"unknown trajectory key(s) {unknown} for family 'opcet'")
        missing = [n for n in names if n not in cfg]
        if missing:
            raise BadInput(f"trajectory config lacks key(s) {missing} for family 'opcet'")
        try:
            return cls(**{k: (list(v) if k in _LISTS and v is not None else v)
                          for k, v in cfg.items()})
        except ValueError as exc:
            raise BadInput(str(exc)) from exc

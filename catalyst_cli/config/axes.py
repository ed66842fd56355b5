"""The regime axes that are resolved when the config is composed, so that every key, every stage
and ``catalyst config`` see the values that are built, never the knob that made them.

- ``plant.mismatch_scale`` s (plant=default only): the default plant's mismatch against the CAD
  model, scaled. mass_scale becomes 1 + s (mass_scale - 1); com_offset, armature, damping,
  frictionloss and payload_mass are multiplied by s; the noise is untouched. The key itself
  leaves the plant section, so s = 1 is plant=default exactly (same keys); s = 0 is the CAD
  model's rigid body with the default plant's noise.
- ``trajectory.t_fin``, the data budget: the trajectory configs give their counts as values at
  the paper's 180 s (``${per_180s:60,${.t_fin}}``) or their frequencies in Hz
  (``${hz_harmonics:[0.1,...],${.t_fin}}``), and these resolvers turn them into the counts and
  harmonic indices of the horizon chosen, so that each design keeps its content in Hz.
"""

from __future__ import annotations

import math

from omegaconf import OmegaConf

from catalyst_cli.errors import BadInput

PAPER_T_FIN = 180.0  # s: the horizon the per-180 s counts are given at (paper Sec. IV-A)
MISMATCH_KEY = "mismatch_scale"
_SCALED = ("com_offset", "armature", "damping", "frictionloss", "payload_mass")
# Keys that composing resolves away, with the value that leaves the config as written: a
# composed config holds no mismatch_scale, and its plant is s = 1's unless overridden.
RESOLVED_AWAY = {f"plant.{MISMATCH_KEY}": 1.0}


# -- plant.mismatch_scale -------------------------------------------------------------------------
def check_mismatch_override(values, plant, chosen_plant) -> None:
    """Refuse ``plant.mismatch_scale=...`` (or ``+plant.mismatch_scale``) on a plant config that
    has no such key (plant=exact, plant=realistic): their mismatch is theirs, not a scale of
    the default's. ``values``: the parsed value overrides; ``plant``: the merged plant section;
    ``chosen_plant()``: the plant config's name, for the message."""
    if MISMATCH_KEY in plant:
        return
    for o in values:
        if o.key_or_group == f"plant.{MISMATCH_KEY}" and not o.is_delete():
            raise BadInput(f"plant.{MISMATCH_KEY} applies to plant=default only; plant="
                           f"{chosen_plant()} sets its own mismatch (leave the scale out, or "
                           f"choose plant=default)")


def resolve_mismatch(plant: dict) -> dict:
    """The plant section with ``mismatch_scale`` applied and removed (unchanged without it)."""
    if MISMATCH_KEY not in plant:
        return plant
    out = {k: v for k, v in plant.items() if k != MISMATCH_KEY}
    s = plant[MISMATCH_KEY]
    if isinstance(s, bool) or not isinstance(s, (int, float)) or not (math.isfinite(s) and s >= 0):
        raise BadInput(f"plant.{MISMATCH_KEY} ({s!r}) must be a number >= 0 (1: plant=default, "
                       "0: the CAD model's rigid body)")
    if s == 1:  # exactly plant=default, not a rounding of it
        return out
    out["mass_scale"] = _map(plant["mass_scale"], lambda m: 1 + s * (m - 1), "mass_scale")
    for key in _SCALED:
        out[key] = _map(plant[key], lambda v: s * v, key)
    return out


def _map(value, fn, key: str):
    """``fn`` on a scalar, or on every number of a (nested) list."""
    if isinstance(value, (list, tuple)):
        return [_map(v, fn, key) for v in value]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise BadInput(f"plant.{key} ({value!r}) must be a number or a list of numbers to take "
                       f"plant.{MISMATCH_KEY}")
    return float(fn(value))


# -- trajectory.t_fin -----------------------------------------------------------------------------
def _round_half_up(x: float) -> int:
    return int(math.floor(x + 0.5))


def per_180s(value, t_fin, least=1) -> int:
    """A count given at the paper's 180 s horizon, at ``t_fin``: round(value t_fin / 180), at
    least ``least`` (e.g. the OPCET's n_sinu: the same band in Hz at any horizon)."""
    if float(t_fin) == PAPER_T_FIN:
        return int(value)
    return max(int(least), _round_half_up(float(value) * float(t_fin) / PAPER_T_FIN))


def harmonics_per_180s(harmonics, t_fin) -> list[int]:
    """Harmonic indices given at 180 s, at ``t_fin``: each round(k t_fin / 180), at least 1, the
    duplicates rounding makes dropped (the same frequencies in Hz, to within 1 / (2 t_fin))."""
    if float(t_fin) == PAPER_T_FIN:
        return [int(k) for k in harmonics]
    out = []
    for k in harmonics:
        scaled = max(1, _round_half_up(float(k) * float(t_fin) / PAPER_T_FIN))
        if scaled not in out:
            out.append(scaled)
    return out


def hz_harmonics(frequencies, t_fin) -> list[int]:
    """Harmonic indices k = f t_fin of frequencies given in Hz; each must be a whole number, so
    the horizon must hold a whole number of their common period (else BadInput, exit 2)."""
    t = float(t_fin)
    out = []
    for f in frequencies:
        k = float(f) * t
        if abs(k - round(k)) > 1e-6 * max(1.0, abs(k)) or round(k) < 1:
            period = _common_period(frequencies)
            raise BadInput(f"trajectory.t_fin ({t:g} s) must be a whole multiple of "
                           f"{period:g} s: the design's frequencies {list(frequencies)} Hz are "
                           f"harmonics of 1/{period:g} Hz and must repeat whole periods")
        out.append(int(round(k)))
    return out


def _common_period(frequencies) -> float:
    """The period (s) of the fundamental the frequencies are multiples of (to 1e-6 Hz)."""
    micro = [round(float(f) * 1e6) for f in frequencies]
    return 1e6 / math.gcd(*micro) if all(micro) else float("nan")


RESOLVERS = {"per_180s": per_180s, "harmonics_per_180s": harmonics_per_180s,
             "hz_harmonics": hz_harmonics}


def register_resolvers() -> None:
    """Make the trajectory configs' resolvers known to OmegaConf (idempotent)."""
    for name, fn in RESOLVERS.items():
        if not OmegaConf.has_resolver(name):
            OmegaConf.register_new_resolver(name, fn)

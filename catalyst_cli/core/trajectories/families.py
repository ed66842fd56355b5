"""Training baselines and test references from plain config dicts (see the package docstring)."""


from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from catalyst_cli.core.trajectories._chirp import chirp
from catalyst_cli.core.trajectories._common import (
    FAMILY_TAGS,
    Trajectory,
    family_rng,
)
from catalyst_cli.core.trajectories._cubic import cubic
from catalyst_cli.core.trajectories.fourier import fourier_reference


# Keys of a trajectory / evaluate config that are not parameters of the family function.
_META_KEYS = {"name", "family", "uses_stage1", "t_fin", "dt", "tag"}
_TRAINING = {
    "chirp": (chirp, {"f0", "f1", "method", "tukey_alpha", "amplitude_fraction", "band_jitter"}),
    "cubic": (cubic, {"n_waypoints", "amplitude_fraction", "amplitude", "spacing_power",
                      "min_scale"}),
}
_CASE_CUBIC = {"n_waypoints", "amplitude_fraction", "spacing_power", "min_scale"}
_CASE_FOURIER = {"orders", "base_frequencies", "coefficient_decay"}
# kp, kd, gain_scale: read by the evaluate stage
_CASE_COMMON = {"n_references", "amplitude", "kp", "kd", "gain_scale"}
_SPLIT_KEYS = {"split", "validation_tag"}
SPLITS = ("test", "validation")


def _need(cfg: Mapping, key: str):
    if key not in cfg:
        raise ValueError(f"config {cfg.get('name', '?')!r} lacks {key!r}")
    return cfg[key]


def training_trajectory(cfg: Mapping, limits, seed: int) -> Trajectory:
    """The baseline training trajectory that a ``conf/trajectory`` group entry describes.

    Parameters
    ----------
    cfg : mapping
        family ("chirp" | "cubic"), t_fin, dt, optional tag (default FAMILY_TAGS[family]) and
        the family's keyword parameters.
    limits : JointLimits or anything `as_limits` takes
    seed : int
        The generator is family_rng(seed, tag).

    Returns
    -------
    trajectory : Trajectory

    Raises
    ------
    ValueError
        On an unknown family or parameter, a missing key, or whatever the family refuses.
    """
    family = _need(cfg, "family")
    if family not in _TRAINING:
        raise ValueError(f"training family ({family!r}) must be one of {sorted(_TRAINING)}")
    fn, allowed = _TRAINING[family]
    params = {k: v for k, v in cfg.items() if k not in _META_KEYS}
    unknown = sorted(set(params) - allowed)
    if unknown:
        raise ValueError(f"unknown {family} parameters {unknown}; allowed {sorted(allowed)}")
    rng = family_rng(seed, int(cfg.get("tag", FAMILY_TAGS[family])))
    return fn(float(_need(cfg, "t_fin")), float(_need(cfg, "dt")), limits, rng, **params)


def references(
    case_cfg: Mapping, limits, seed: int
) -> list[tuple[str, np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
    """The test (or validation) references of one evaluation case: [(name, t, q, qd, qdd), ...].

    case_cfg : mapping with name, t_fin, dt, family ("cubic" | "fourier"), n_references,
        amplitude (rad), tag (default FAMILY_TAGS[name]), kp/kd/gain_scale (ignored here),
        optional split ("test" | "validation", default "test") and validation_tag (see
        `reference_tag`), and
        cubic: n_waypoints [, amplitude_fraction, spacing_power, min_scale]
        fourier: orders (int or list), base_frequencies (list of distinct values, Hz)
        [, coefficient_decay].
    Reference r (1-based) draws from family_rng(seed, reference_tag(case_cfg), r) and is named
    "<name>_ref<r>" ("<name>_val<r>" for the validation split).

    Parameters
    ----------
    case_cfg : mapping
        As above.
    limits : JointLimits or anything `as_limits` takes
    seed : int

    Returns
    -------
    references : list of (name, t, q, qd, qdd)
        t (N,); q, qd, qdd (N, dof).

    Raises
    ------
    ValueError
        On an unknown family or parameter, a missing key, n_references not a positive integer,
        orders or base_frequencies of the wrong length or repeated frequencies, or a bad tag.
    """
    name = str(_need(case_cfg, "name"))
    family = _need(case_cfg, "family")
    n_ref = _need(case_cfg, "n_references")
    if int(n_ref) != n_ref or n_ref < 1:
        raise ValueError(f"n_references ({n_ref}) must be a positive integer")
    n_ref = int(n_ref)
    tag = reference_tag(case_cfg)
    family_keys = {"cubic": _CASE_CUBIC, "fourier": _CASE_FOURIER}
    if family not in family_keys:
        raise ValueError(f"reference family ({family!r}) must be one of {sorted(family_keys)}")
    unknown = sorted(set(case_cfg) - _META_KEYS - _CASE_COMMON - _SPLIT_KEYS
                     - family_keys[family])
    if unknown:
        raise ValueError(f"unknown {family} reference parameters {unknown}")
    t_fin, dt = float(_need(case_cfg, "t_fin")), float(_need(case_cfg, "dt"))
    amplitude = float(_need(case_cfg, "amplitude"))
    stem = "val" if case_cfg.get("split", "test") == "validation" else "ref"

    out = []
    if family == "cubic":
        params = {k: case_cfg[k] for k in _CASE_CUBIC if k in case_cfg}
        # Case 1 bounds the waypoints by the amplitude alone, so the default fraction is 1.
        params.setdefault("amplitude_fraction", 1.0)
        _need(case_cfg, "n_waypoints")
        for r in range(1, n_ref + 1):
            tr = cubic(t_fin, dt, limits, family_rng(seed, tag, r), amplitude=amplitude, **params)
            out.append((f"{name}_{stem}{r}", *tr))
        return out

    orders = _need(case_cfg, "orders")
    orders = [orders] * n_ref if np.isscalar(orders) else list(orders)
    freqs = list(_need(case_cfg, "base_frequencies"))
    if len(orders) != n_ref or len(freqs) != n_ref:
        raise ValueError(
            f"orders ({orders}) and base_frequencies ({freqs}) need n_references ({n_ref}) entries"
        )
    if len({float(f) for f in freqs}) != n_ref:
        raise ValueError(f"base_frequencies ({freqs}) must be distinct")
    decay = float(case_cfg.get("coefficient_decay", 1.0))
    for r in range(1, n_ref + 1):
        tr = fourier_reference(
            t_fin, dt, limits, family_rng(seed, tag, r), order=orders[r - 1],
            base_frequency=float(freqs[r - 1]), amplitude=amplitude, coefficient_decay=decay,
        )
        out.append((f"{name}_{stem}{r}", *tr))
    return out


def reference_tag(case_cfg: Mapping) -> int:
    """The seed-space tag of a case's references.

    Parameters
    ----------
    case_cfg : mapping
        name, tag (default FAMILY_TAGS[name]), split ("test" | "validation", default "test") and,
        for the validation split, validation_tag.

    Returns
    -------
    tag : int
        ``tag`` for the test split, ``validation_tag`` for the validation split.

    Raises
    ------
    ValueError
        If no tag is known, the split is unknown, the validation split lacks a validation_tag or
        it equals the test tag, or the tag is a training family's.
    """
    name = str(case_cfg.get("name", "?"))
    if "tag" in case_cfg:
        tag = int(case_cfg["tag"])
    elif name in FAMILY_TAGS:
        tag = FAMILY_TAGS[name]
    else:
        raise ValueError(f"case {name!r} needs a tag (its seed space)")
    split = case_cfg.get("split", "test")
    if split not in SPLITS:
        raise ValueError(f"evaluate.split ({split!r}) must be one of {list(SPLITS)}")
    training_tags = {FAMILY_TAGS["chirp"], FAMILY_TAGS["cubic"]}
    if split == "validation":
        if case_cfg.get("validation_tag") is None:
            raise ValueError(f"case {name!r} needs a validation_tag for evaluate.split=validation")
        vtag = int(case_cfg["validation_tag"])
        if vtag == tag:
            raise ValueError(f"validation_tag ({vtag}) must differ from the test tag ({tag})")
        tag = vtag
    if tag in training_tags:
        raise ValueError(f"case tag ({tag}) must differ from the training tags {sorted(training_tags)}")
    return tag

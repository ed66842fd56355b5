"""Baseline training trajectories and held-out test references, built from plain config dicts.

Training baselines (paper Sec. IV-A.3-4): ``chirp`` (Tukey-windowed chirp) and ``cubic`` (cubic
spline through 100 waypoints). Test references (Sec. IV-C): Case 1, three cubic references within
+-0.5 rad; Case 2, three Fourier-series references within +-1 rad, each with its own base
frequency. Every trajectory is sampled on t = 0, dt, ..., t_fin and is at rest at q = 0 at both
ends. Each family and each case draws from its own seed space (FAMILY_TAGS), so the references
never share waypoints or coefficients with a training trajectory of the same global seed.

Validation references (``split="validation"``) are drawn like the case's test references from a
seed space of their own (the case's ``validation_tag``, e.g. 251 for Case 1 and 252 for Case 2),
so that settings can be chosen on them without ever looking at the test references.

The names load lazily: a module that imports only ``core.trajectories._common`` (the OPCET's
basis, and through the config every stage) does not load the families, and their edits stay
out of its key.
"""

__all__ = [
    "FAMILY_TAGS",
    "JointLimits",
    "Trajectory",
    "as_limits",
    "chirp",
    "cubic",
    "describe",
    "family_rng",
    "fourier_reference",
    "reference_tag",
    "references",
    "time_grid",
    "training_trajectory",
]


def __getattr__(name):
    if name in ("FAMILY_TAGS", "JointLimits", "Trajectory", "as_limits", "describe", "family_rng", "time_grid"):
        from catalyst_cli.core.trajectories import _common

        return getattr(_common, name)
    if name == "chirp":
        from catalyst_cli.core.trajectories._chirp import chirp

        return chirp
    if name == "cubic":
        from catalyst_cli.core.trajectories._cubic import cubic

        return cubic
    if name == "fourier_reference":
        from catalyst_cli.core.trajectories.fourier import fourier_reference

        return fourier_reference
    if name in ("SPLITS", "reference_tag", "references", "training_trajectory"):
        from catalyst_cli.core.trajectories import families

        return getattr(families, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))

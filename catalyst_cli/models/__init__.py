"""The model kinds, one home each: how train fits it, how its model.npz is read back bound to
its robot, and what its prediction means.

Every kind predicts the same quantity from [q, q̇, q̈]: Eq. 6's compensated torque
τ_applied − Ĉ(q, q̇)q̇ − ĝ(q). evaluate's loop and `Feedforward` add Ĉq̇ + ĝ at the state
they run at. model.npz names its kind (``kind``), so nothing is guessed from its members.

=========  ===========================================  =======================
kind       what it is                                   module
=========  ===========================================  =======================
pplm       the paper's GMM/GMR model (Sec. II-B)        models/pplm.py
ls         least squares on the base parameters          models/ls.py
ls_pplm    LS, then a PPLM on its residual              models/ls_pplm.py
ls_consistent  LS over consistent standard parameters  models/ls_consistent.py
           (every pseudo-inertia PSD, friction >= 0)
cad        M̂_CAD(q) q̈: the CAD model alone (the floor)  models/fixed.py
oracle     the plant's own inverse dynamics (the bound)  models/fixed.py
=========  ===========================================  =======================

model.npz also names its ``target``, what its GMR learns: ``paper`` (the compensated torque
itself) or ``residual`` (what a prior leaves: M̂(q)q̈ for train.target=residual, the LS model for
ls_pplm; models/residual.py). A residual model still predicts the compensated torque.
"""

from __future__ import annotations

KINDS = ("pplm", "ls", "ls_pplm", "ls_consistent", "cad", "oracle")
FIXED = ("cad", "oracle")  # fitted to no data: the same model for every seed and dataset


def module(kind: str):
    """The module that fits and loads ``kind``: train_config(keyed, cfg), inputs(job),
    check(cfg), fit(ctx) -> summary, load(path, cfg); ValueError for an unknown kind."""
    if kind == "pplm":
        from catalyst_cli.models import pplm

        return pplm
    if kind == "ls":
        from catalyst_cli.models import ls

        return ls
    if kind == "ls_pplm":
        from catalyst_cli.models import ls_pplm

        return ls_pplm
    if kind == "ls_consistent":
        from catalyst_cli.models import ls_consistent

        return ls_consistent
    if kind in FIXED:
        from catalyst_cli.models import fixed

        return fixed
    raise ValueError(f"unknown model kind {kind!r}; expected one of {', '.join(KINDS)}")


def kind_of(path) -> str:
    """The kind a model.npz names. Files written before the field existed: a PPLM holds
    ``weights``, an LS model ``robot_urdf`` (their only other difference is their members).
    ValueError when the file is no readable model."""
    import zipfile

    try:
        z = zipfile.ZipFile(path)
    except (OSError, zipfile.BadZipFile) as exc:
        raise ValueError(f"cannot read model file {path}: {exc}") from exc
    with z:
        names = set(z.namelist())
        if "kind.npy" in names:
            import numpy as np

            with z.open("kind.npy") as fh:
                kind = np.lib.format.read_array(fh, allow_pickle=False)
            if kind.ndim != 0 or kind.dtype.kind != "U" or str(kind) not in KINDS:
                raise ValueError(f"model file {path}: kind {kind!r} is none of "
                                 f"{', '.join(KINDS)}")
            return str(kind)
    if "robot_urdf.npy" in names:
        return "ls"
    if "weights.npy" in names:
        return "pplm"
    raise ValueError(f"model file {path}: no kind and none of a known kind's arrays")


def load(path, cfg):
    """The model in a train model.npz, bound to ``cfg``'s robot files; its ``predict`` returns
    the compensated torque."""
    return module(kind_of(path)).load(path, cfg)

"""train.model=ls_pplm: a semi-parametric model. The LS model on the base parameters
(models/ls.py), then a PPLM (models/pplm.py: the same inputs, EM, C and starts) fitted to what it
leaves, r = τ − τ̂_LS; it predicts τ̂_LS + r̂, the compensated torque.

One model.npz holds both parts: the LS model's arrays with the prefix ``ls_``, the GMR's under
their own names, and the metadata every model.npz carries (kind ``ls_pplm``, target
``residual``: the GMR's raw output is r, not τ).
"""

from __future__ import annotations

import numpy as np

from catalyst_cli.models import ls, pplm
from catalyst_cli.pipeline.base import ALWAYS, Unused, drop_unused

KIND, TARGET = "ls_pplm", "residual"
# The LS model's own metadata: the file carries one set, the whole model's.
_SHARED = ("kind", "robot", "joint_names", "units", "output")
# train.target is the PPLM's alone: this kind's GMR always learns the LS model's residual.
UNUSED = (Unused("target", ALWAYS, ("target",)),)


def train_config(keyed: dict, cfg) -> dict:
    """Train's keyed config: the PPLM's keys, the LS model's and the robot."""
    from catalyst_cli.configured import robot_section

    section = drop_unused(dict(keyed["train"]), pplm.UNUSED + UNUSED)
    section.update({k: cfg.train[k] for k in ls.KEYS})
    return {**keyed, "train": section, "robot": robot_section(cfg)}


def inputs(job) -> dict:
    """The PPLM's: the collected dataset, and Stage 1 when C* or the EM start comes from it."""
    return pplm.inputs(job)


def check(cfg) -> None:
    """BadInput before anything is built: what either part refuses."""
    ls.check(cfg)
    pplm.check(cfg)


def fit(ctx) -> dict:
    """Fit the LS model, then the GMR on its residual; writes model.npz, returns the summary
    (the PPLM's, the LS model's identification figures under ``ls``)."""
    from catalyst_cli.models.metadata import model_metadata
    from catalyst_cli.models.residual import LS_OUTPUT
    from catalyst_cli.store import catalog

    parametric, ls_summary, s, tau_ls = ls.identify_dataset(ctx)
    t, X, tau = pplm.training_data(ctx)
    model, summary = pplm.fit_mixture(ctx, t, X, tau, tau_ls)
    meta = {**model_metadata(ctx.cfg), "kind": KIND, "target": TARGET, "output": LS_OUTPUT}
    arrays = {**model.to_arrays(meta),
              **{f"ls_{k}": np.asarray(v) for k, v in parametric.arrays.items()
                 if k not in _SHARED}}
    catalog.save(ctx.out, "train.model", arrays)
    keep = ("n_base", "condition", "residual_std", "rel_std_pct", "train_nrmse", "fit_s")
    return {**summary, "model": KIND, "ls": {k: ls_summary[k] for k in keep}}


def load(path, cfg=None):
    """The LS + PPLM model of a model.npz: its LS part bound to the URDF the file names."""
    from catalyst_cli.models.residual import PriorPlusGMR, gmr_of, read_arrays

    arrays = read_arrays(path)
    source = f"model file {path}"
    parts = {k[3:]: v for k, v in arrays.items() if k.startswith("ls_")}
    parametric = ls.ParametricModel.from_arrays(parts, source)
    gmr = gmr_of(arrays, source)
    return PriorPlusGMR(parametric, gmr, KIND, TARGET, gmr.metadata_)

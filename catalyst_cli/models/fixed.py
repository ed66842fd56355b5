"""train.model=cad|oracle: the two feedforwards that need no training data.

Both fill the learned model's slot of evaluate (its prediction is Eq. 6's compensated torque;
evaluate adds the CAD Ĉq̇ + ĝ and the feedback), so they bound every learned model's Cases 1/2:

- ``cad``: M̂_CAD(q) q̈, the CAD model's own prediction of the compensated torque. A learned
  model that does not beat it has learnt nothing the URDF did not already know: the floor.
- ``oracle``: the plant's own inverse dynamics (its mismatch, friction and, on plant=realistic,
  its extra effects) minus the CAD Ĉq̇ + ĝ: the best any feedforward can do on this plant.

The train artifact holds no fit: model.npz records which of the two it is (and, for the oracle,
the plant config), so train and evaluate keys and the store stay as for the learned models.
"""

from __future__ import annotations

import json

import numpy as np

from catalyst_cli.config import resolve_path
from catalyst_cli.configured import cad_model, check_plant, plain, robot_section
from catalyst_cli.models.metadata import metadata_of, model_metadata

OUTPUT = {
    "cad": "M_cad(q) qdd: the CAD model's compensated torque (Eq. 6 without N)",
    "oracle": "tau_motor_plant(q, qd, qdd) - C_cad(q, qd) qd - g_cad(q): the plant's own "
              "inverse dynamics as Eq. 6's compensated torque",
}


def train_config(keyed: dict, cfg) -> dict:
    """The keyed config of a fixed model: the robot, and for the oracle the plant; no seed (the
    model is the same for every seed; evaluate's key still has the seed)."""
    out = {"train": {"model": cfg.train.model}, "robot": robot_section(cfg)}
    if cfg.train.model == "oracle":
        out["plant"] = plain(cfg.plant)
    return out


def inputs(job) -> dict:
    """None: the model is fitted to no data."""
    return {}


def check(cfg) -> None:
    """BadInput before anything is built: the oracle is the plant's, so the plant must build."""
    if cfg.train.model == "oracle":
        check_plant(cfg)


def fit(ctx) -> dict:
    """Train with train.model=cad|oracle: writes model.npz (no fit), returns the summary."""
    from catalyst_cli.store import catalog

    cfg, kind = ctx.cfg, ctx.cfg.train.model
    meta = {**model_metadata(cfg), "output": OUTPUT[kind]}
    arrays = {"kind": np.array(kind), **{k: np.array(v) for k, v in meta.items()}}
    if kind == "oracle":
        arrays["plant"] = np.array(json.dumps(plain(cfg.plant), sort_keys=True))
    catalog.save(ctx.out, "train.model", arrays)
    return {"model": kind, "n_components": None, "fit_s": 0.0}


def load(path, cfg):
    """The model of a fixed-model train artifact, bound to ``cfg``'s robot files."""
    from catalyst_cli.store.files import read_npz

    arrays = read_npz(path, ("kind",))
    kind = str(arrays["kind"])
    if kind == "cad":
        model = CadModel(cad_model(cfg))
    else:
        from catalyst_cli.sim import Plant, PlantSpec

        spec = PlantSpec.from_dict(json.loads(str(arrays["plant"])))
        model = OracleModel(Plant(resolve_path(cfg.robot.mjcf), spec), cad_model(cfg))
    model.metadata_ = metadata_of(arrays)
    return model


def _split(X, dof):
    X = np.asarray(X, dtype=float)
    return X[:, :dof], X[:, dof:2 * dof], X[:, 2 * dof:]


class CadModel:
    """predict([q, q̇, q̈]) = M̂_CAD(q) q̈."""

    kind = "cad"

    def __init__(self, cad):
        self.cad = cad

    def predict(self, X) -> np.ndarray:
        q, _, qdd = _split(X, self.cad.dof)
        return np.einsum("nij,nj->ni", self.cad.mass_matrix(q), qdd)


class OracleModel:
    """predict([q, q̇, q̈]) = τ_motor of the plant − (Ĉq̇ + ĝ)_CAD."""

    kind = "oracle"

    def __init__(self, plant, cad):
        self.plant, self.cad = plant, cad

    def predict(self, X) -> np.ndarray:
        from catalyst_cli.sim.oracle import compensated_inverse_dynamics

        return compensated_inverse_dynamics(self.plant, self.cad, *_split(X, self.cad.dof))

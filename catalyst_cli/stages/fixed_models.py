"""train.model=cad|oracle: the two feedforwards that need no training data (issue 19).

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
from catalyst_cli.stages.common import cad_model, plain, robot_section

FIXED = ("cad", "oracle")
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


def build_fixed(ctx) -> dict:
    """Train with train.model=cad|oracle: writes model.npz (no fit), returns the summary."""
    from catalyst_cli.stages.train import model_metadata
    from catalyst_cli.store import catalog

    cfg, kind = ctx.cfg, ctx.cfg.train.model
    meta = {**model_metadata(cfg), "output": OUTPUT[kind]}
    arrays = {"kind": np.array(kind), **{k: np.array(v) for k, v in meta.items()}}
    if kind == "oracle":
        arrays["plant"] = np.array(json.dumps(plain(cfg.plant), sort_keys=True))
    catalog.save(ctx.out, "train.model", arrays)
    return {"model": kind, "n_components": None, "fit_s": 0.0}


def is_fixed(arrays_names) -> bool:
    return "kind.npy" in arrays_names


def load_fixed(path, cfg):
    """The model of a fixed-model train artifact, bound to ``cfg``'s robot files."""
    from catalyst_cli.store.files import read_npz

    arrays = read_npz(path, ("kind",))
    kind = str(arrays["kind"])
    if kind == "cad":
        return CadModel(cad_model(cfg))
    from catalyst_cli.sim import Plant, PlantSpec

    spec = PlantSpec.from_dict(json.loads(str(arrays["plant"])))
    return OracleModel(Plant(resolve_path(cfg.robot.mjcf), spec), cad_model(cfg))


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
        from catalyst_cli.sim.oracle import plant_inverse_dynamics

        q, qd, qdd = _split(X, self.cad.dof)
        return plant_inverse_dynamics(self.plant, q, qd, qdd) - self.cad.bias(q, qd)

"""The full feedforward torque a controller applies: a model's Eq. 6 torque plus the CAD terms.

Every model kind (models/) predicts the Eq. 6 torque τ − Ĉ(q, q̇)q̇ − ĝ(q) = M(q)q̈ + N
(`PPLM.predict`, for one): the data it learnt from had the nominal Coriolis, centrifugal and gravity terms removed (collect records
τ = τ_applied − Ĉq̇ − ĝ). A controller must add them back::

    from catalyst_cli import Feedforward
    ff = Feedforward.load("outputs/train/<key>/model.npz", robot="yaw_pitch_pitch")
    tau = ff(q, qd, qdd)            # (dof,) each -> (dof,), one state per control period

The CAD terms come from the robot's URDF (conf/robot/<name>.yaml) through sim/; the model file's
robot, joint names and units must match that robot.
"""

from __future__ import annotations

import warnings

import numpy as np

from catalyst_cli.errors import BadInput


class Feedforward:
    """τ_FF(q, q̇, q̈) = model([q, q̇, q̈]) + Ĉ(q, q̇)q̇ + ĝ(q) for one robot: any model kind
    (PPLM of either target, LS, LS + PPLM, CAD-only, oracle) composed with its robot's prior.

    Parameters
    ----------
    model : PPLM, ParametricModel, a residual model (models/residual.py) or a fixed model
        Predicts the Eq. 6 torque from [q, q̇, q̈] (3·dof inputs, dof outputs).
    robot_model : sim.RobotModel
        The robot's CAD (URDF) model.
    robot : str
        The robot's name (conf/robot/<robot>.yaml).
    source : str
        How messages name the model (e.g. its file).

    Raises
    ------
    BadInput
        When the model's dimensions or its metadata (robot, joint_names, units) do not match
        the robot.

    Warns
    -----
    UserWarning
        When the model carries no robot metadata (an older file): only its dimensions are
        checked.
    """

    def __init__(self, model, robot_model, robot: str, source: str = "the model"):
        from catalyst_cli.sim import RigidBodyBias, column_units

        dof = robot_model.dof
        if hasattr(model, "n_inputs_") and (model.n_inputs_ != 3 * dof
                                            or model.n_outputs_ != dof):
            raise BadInput(f"{source} maps {model.n_inputs_} inputs to {model.n_outputs_} "
                           f"outputs; robot {robot!r} ({dof} joints) needs {3 * dof} -> {dof}")
        meta = getattr(model, "metadata_", {}) or {}
        expected = {"robot": robot, "joint_names": list(robot_model.joint_names),
                    "units": column_units(robot_model)}
        for name, want in expected.items():
            if name in meta and meta[name] != want:
                raise BadInput(f"{source} has {name} {meta[name]!r}, but robot {robot!r} has "
                               f"{want!r}")
        if "robot" not in meta:
            warnings.warn(f"{source} carries no robot metadata (written by an older version); "
                          f"only its dimensions were checked against robot {robot!r}",
                          UserWarning, stacklevel=3)
        self.model, self.robot_model, self.robot, self.dof = model, robot_model, robot, dof
        self._bias = RigidBodyBias(robot_model)
        self._x = np.empty(3 * dof)

    @classmethod
    def load(cls, model_path, robot: str | None = None) -> "Feedforward":
        """The feedforward of a train `model.npz`.

        Parameters
        ----------
        model_path : str or path-like
        robot : str or None
            The robot's name; default: the robot the file names.

        Returns
        -------
        feedforward : Feedforward

        Raises
        ------
        BadInput
            If the file names no robot and none is given, the robot's URDF and config disagree
            in joint count, or the model does not match the robot.
        ValueError
            If the file is not a valid model (`PPLM.load`).
        """
        from catalyst_cli import models
        from catalyst_cli.config import compose, resolve_path
        from catalyst_cli.core.mixture.gmr import PPLM
        from catalyst_cli.sim import RobotModel

        try:
            kind = models.kind_of(model_path)
        except ValueError:
            kind = "pplm"  # PPLM.load names what is wrong with the file, as it always has
        # A PPLM of the paper's target is its GMR alone; any other model (a residual PPLM adds
        # the CAD model's M̂(q)q̈ to its GMR) needs the robot's files to be built.
        alone = kind == "pplm" and _target_of(model_path) == "paper"
        if alone:
            model = PPLM.load(model_path)
            named = model.metadata_.get("robot")
        else:
            named = _robot_of(model_path)
        name = robot if robot is not None else named
        if name is None:
            raise BadInput(f"model file {model_path} names no robot; pass robot=NAME")
        cfg = compose((f"robot={name}",))
        if not alone:
            model = models.module(kind).load(model_path, cfg)
        robot_model = RobotModel.from_file(resolve_path(cfg.robot.urdf), cfg.robot.locked_joints)
        if robot_model.dof != len(cfg.robot.q_min):
            raise BadInput(f"robot {name}: its URDF has {robot_model.dof} joints but "
                           f"robot.q_min lists {len(cfg.robot.q_min)}")
        return cls(model, robot_model, name, source=f"model file {model_path}")

    def __call__(self, q, qd, qdd) -> np.ndarray:
        """The feedforward torque: the model's Eq. 6 torque + Ĉq̇ + ĝ.

        Parameters
        ----------
        q, qd, qdd : arrays, shape (dof,) or (n, dof)

        Returns
        -------
        tau_ff : array, shape (dof,) or (n, dof)

        Raises
        ------
        ValueError
            On wrong shapes or non-finite values.
        """
        return self.pplm(q, qd, qdd) + self.bias(q, qd)

    def pplm(self, q, qd, qdd) -> np.ndarray:
        """The model's Eq. 6 torque alone (what its ``predict`` returns; the name is the
        paper's model's, kept for every kind).

        Parameters
        ----------
        q, qd, qdd : arrays, shape (dof,) or (n, dof)

        Returns
        -------
        tau : array, shape (dof,) or (n, dof)

        Raises
        ------
        ValueError
            On wrong shapes or non-finite values.
        """
        q, qd, qdd = (np.asarray(a, dtype=np.float64) for a in (q, qd, qdd))
        if q.ndim == 2:
            return self.model.predict(np.hstack([q, qd, qdd]))
        d, x = self.dof, self._x
        if not q.shape == qd.shape == qdd.shape == (d,):
            raise ValueError(f"q, qd, qdd must each have shape ({d},); got {q.shape}, "
                             f"{qd.shape}, {qdd.shape}")
        x[:d], x[d : 2 * d], x[2 * d :] = q, qd, qdd
        if hasattr(self.model, "predict_one"):
            return self.model.predict_one(x)  # checks finiteness
        if not np.isfinite(x.sum()):
            raise ValueError("q, qd, qdd must be finite")
        return self.model.predict(x[None])[0]

    def bias(self, q, qd) -> np.ndarray:
        """The CAD terms Ĉ(q, q̇)q̇ + ĝ(q).

        Parameters
        ----------
        q, qd : arrays, shape (dof,) or (n, dof)

        Returns
        -------
        bias : array, shape (dof,) or (n, dof)

        Raises
        ------
        ValueError
            On wrong shapes or non-finite values (one state).
        """
        q, qd = np.asarray(q, dtype=np.float64), np.asarray(qd, dtype=np.float64)
        if q.ndim == 2:
            return self.robot_model.bias(q, qd)
        if not (q.shape == qd.shape == (self.dof,) and np.isfinite(q.sum() + qd.sum())):
            raise ValueError(f"q and qd must be finite with shape ({self.dof},); got {q.shape}, "
                             f"{qd.shape}")
        return self._bias(q, qd)


def _robot_of(path) -> str | None:
    with np.load(path, allow_pickle=False) as f:
        return str(f["robot"]) if "robot" in f.files else None


def _target_of(path) -> str:
    """The target a model file names (files without one: the paper's); a file numpy cannot read
    is left to `PPLM.load`, which names what is wrong with it."""
    try:
        with np.load(path, allow_pickle=False) as f:
            return str(f["target"]) if "target" in f.files else "paper"
    except Exception:
        return "paper"


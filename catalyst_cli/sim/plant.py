"""The "true" plant: the robot's MJCF plus the unmodelled effects of conf/plant/.

The nominal (CAD) model knows only the rigid body. The plant adds what a real arm has and the CAD
model lacks, so that the compensated torque τ − Ĉq̇ − ĝ holds M(q)q̈ plus the residual N of Eq. (6):
viscous damping, Coulomb friction, rotor armature, link mass and centre-of-mass errors, a payload
at the end effector, and seeded measurement noise.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Mapping

import mujoco
import numpy as np

from catalyst_cli.errors import BadInput
from catalyst_cli.sim.robot import RobotModel, compile_spec, load_mujoco_spec, lock_joints

_INTEGRATORS = {
    "euler": mujoco.mjtIntegrator.mjINT_EULER,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
    "rk4": mujoco.mjtIntegrator.mjINT_RK4,
}
_PER_JOINT = ("damping", "frictionloss", "armature", "mass_scale",
              "q_noise", "qd_noise", "qdd_noise", "tau_noise")
# Optional plant keys of the effects outside the parametric class (plant=realistic).
EFFECT_KEYS = ("sigmoid_phi1", "sigmoid_phi2", "sigmoid_phi3", "ripple_amplitude",
             "ripple_harmonics", "load_friction", "load_friction_velocity")
_PAYLOAD_BODY = "catalyst_payload"
EE_SITE = "ee"


@dataclasses.dataclass(frozen=True)
class PlantSpec:
    """Unmodelled effects of the plant; types only, the values live in conf/plant. Per-joint
    entries are a scalar (every joint) or a list of one value per joint; units are SI (N·m·s/rad, N·m, kg·m², kg, m, rad, rad/s, rad/s², N·m).

    substeps : physics steps per control step (the physics timestep is dt / substeps).
    integrator : "rk4" | "implicitfast" | "implicit" | "euler".
    damping : viscous friction coefficient per joint (MuJoCo dof_damping).
    frictionloss : Coulomb friction torque per joint (MuJoCo dof_frictionloss; see below).
    armature : rotor inertia reflected to each joint, added to M(q)'s diagonal.
    mass_scale : factor on the mass and inertia tensor of the link each joint moves.
    com_offset : shift of every link's centre of mass in the link frame: one [x, y, z] for all
        links, or a list of one [x, y, z] per joint.
    payload_mass, payload_radius, payload_com : a solid sphere at the end-effector site "ee",
        centred payload_com ([x, y, z], site frame) from it; payload_mass 0 means none.
    q_noise, qd_noise, qdd_noise, tau_noise : standard deviations of white Gaussian measurement
        noise. q and qd noise enter the feedback loop; all four enter the recorded data.
    """

    substeps: int
    integrator: str
    damping: object
    frictionloss: object
    armature: object
    mass_scale: object
    com_offset: object
    payload_mass: float
    payload_radius: float
    payload_com: object
    q_noise: object
    qd_noise: object
    qdd_noise: object
    tau_noise: object
    # Effects outside the parametric model class (plant=realistic; docs/identification.md).
    # Optional: None (absent from the config) is off, so plant=default is as before.
    sigmoid_phi1: object = None   # N·m, Gaz et al. 2019 friction amplitude per joint
    sigmoid_phi2: object = None   # s/rad, its steepness
    sigmoid_phi3: object = None   # rad/s, its velocity offset (asymmetry)
    ripple_amplitude: object = None  # N·m per joint and harmonic: list per joint of lists
    ripple_harmonics: object = None  # cycles per joint revolution, e.g. [1, 2, 3]
    load_friction: object = None  # dimensionless, extra Coulomb friction per N·m of motor torque
    load_friction_velocity: float = 0.05  # rad/s, tanh smoothing of that friction's sign

    @classmethod
    def from_dict(cls, cfg: Mapping) -> PlantSpec:
        """Build from a plain mapping (e.g. a resolved conf/plant group); every key is required."""
        names = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(cfg) - set(names))
        missing = sorted(set(names) - set(cfg) - set(EFFECT_KEYS))
        if unknown:
            raise BadInput(f"plant config has unknown keys {unknown}; expected {names}")
        if missing:
            raise BadInput(f"plant config lacks keys {missing}")
        return cls(**{n: _plain(cfg[n]) for n in names if n in cfg})

    def __post_init__(self):
        if int(self.substeps) != self.substeps or self.substeps < 1:
            raise BadInput(f"plant.substeps ({self.substeps}) must be a positive integer")
        if str(self.integrator).lower() not in _INTEGRATORS:
            raise BadInput(
                f"plant.integrator ({self.integrator!r}) must be one of {sorted(_INTEGRATORS)}"
            )
        for name in _PER_JOINT:
            v = np.asarray(getattr(self, name), dtype=float)
            if v.ndim > 1 or not np.all(np.isfinite(v)):
                raise BadInput(f"plant.{name} ({getattr(self, name)}) must be a finite scalar or list")
            low_ok = np.all(v > 0) if name == "mass_scale" else np.all(v >= 0)
            if not low_ok:
                bound = "positive" if name == "mass_scale" else "non-negative"
                raise BadInput(f"plant.{name} ({getattr(self, name)}) must be {bound}")
        for name in ("com_offset", "payload_com"):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape[-1:] != (3,) or v.ndim > (2 if name == "com_offset" else 1):
                raise BadInput(f"plant.{name} ({getattr(self, name)}) must be [x, y, z]"
                               + (" or a list of them" if name == "com_offset" else ""))
        self._check_effects()
        if not (self.payload_mass >= 0 and self.payload_radius > 0):
            raise BadInput(
                f"plant.payload_mass ({self.payload_mass}) must be >= 0 and plant.payload_radius "
                f"({self.payload_radius}) > 0"
            )

    def _check_effects(self) -> None:
        sig = [getattr(self, f"sigmoid_phi{i}") for i in (1, 2, 3)]
        if any(v is not None for v in sig) and any(v is None for v in sig):
            raise BadInput("plant.sigmoid_phi1, sigmoid_phi2 and sigmoid_phi3 go together")
        for name, low in (("sigmoid_phi1", 0.0), ("sigmoid_phi2", 0.0), ("ripple_amplitude", 0.0),
                          ("load_friction", 0.0)):
            v = getattr(self, name)
            if v is None:
                continue
            a = np.asarray(v, dtype=float)
            if not np.all(np.isfinite(a)) or np.any(a < low):
                raise BadInput(f"plant.{name} ({v}) must be non-negative (a friction or ripple "
                               "magnitude)")
        if (self.ripple_amplitude is None) != (self.ripple_harmonics is None):
            raise BadInput("plant.ripple_amplitude and plant.ripple_harmonics go together")
        if not self.load_friction_velocity > 0:
            raise BadInput(f"plant.load_friction_velocity ({self.load_friction_velocity}) must be "
                           "positive")

    @property
    def has_effects(self) -> bool:
        """Whether any effect outside the parametric class is on (plant=realistic)."""
        return any(getattr(self, n) is not None for n in EFFECT_KEYS[:-1])

    def effect_torque(self, q, qd, tau_motor) -> np.ndarray:
        """The torque the realistic effects take from the joints at one state, shape (dof,), or
        at n states, arrays (n, dof) -> (n, dof): sigmoid friction (Gaz et al. 2019) + position
        ripple + load-dependent friction."""
        q = np.asarray(q, dtype=float)
        return self.effect_terms(q.shape[-1])(q, qd, tau_motor)

    def effect_terms(self, dof: int):
        """`effect_torque` for a ``dof``-joint robot as a function of (q, q̇, τ_motor), its
        parameters converted once.

        Parameters
        ----------
        dof : int
            The robot's joint count.

        Returns
        -------
        callable
            ``f(q, qd, tau_motor) -> (..., dof)``, the same operations in the same order as
            `effect_torque`, so the same numbers: the control loop calls it at every step, where
            converting the parameters each time cost more than the arithmetic.
        """
        sigmoid = ripple = load = None
        if self.sigmoid_phi1 is not None:
            p1, p2, p3 = (self.per_joint(f"sigmoid_phi{i}", dof) for i in (1, 2, 3))
            rest = p1 / (1 + np.exp(-p2 * p3))  # the offset that makes it zero at rest
            sigmoid = (p1, -p2, p3, rest)
        if self.ripple_amplitude is not None:
            k = np.asarray(self.ripple_harmonics, dtype=float)
            ripple = (np.broadcast_to(np.asarray(self.ripple_amplitude, dtype=float),
                                      (dof, k.size)), k)
        if self.load_friction is not None:
            load = (self.per_joint("load_friction", dof), self.load_friction_velocity)
        exp, sin, tanh, outer, total = np.exp, np.sin, np.tanh, np.multiply.outer, np.add.reduce

        def terms(q, qd, tau_motor):
            q = np.asarray(q, dtype=float)
            out = np.zeros(q.shape)
            if sigmoid is not None:
                p1, minus_p2, p3, rest = sigmoid
                out += p1 / (1 + exp(minus_p2 * (qd + p3))) - rest
            if ripple is not None:
                amp, k = ripple
                out += total(amp * sin(outer(q, k)), axis=-1)  # np.sum's own reduction
            if load is not None:
                mu, v = load
                out += mu * np.abs(tau_motor) * tanh(qd / v)
            return out

        return terms

    def per_joint(self, name: str, dof: int) -> np.ndarray:
        """The entry ``name`` as an array of shape (dof,); a scalar applies to every joint."""
        v = np.asarray(getattr(self, name), dtype=float)
        if v.ndim == 0:
            return np.full(dof, float(v))
        if v.shape != (dof,):
            raise BadInput(f"plant.{name} has {v.size} entries; the robot has {dof} joints")
        return v.copy()

    def com_offsets(self, dof: int) -> np.ndarray:
        """com_offset as shape (dof, 3)."""
        v = np.asarray(self.com_offset, dtype=float)
        if v.ndim == 1:
            return np.tile(v, (dof, 1))
        if v.shape != (dof, 3):
            raise BadInput(f"plant.com_offset has {v.shape[0]} vectors; the robot has {dof} joints")
        return v.copy()

    @property
    def has_noise(self) -> bool:
        return any(np.any(np.asarray(getattr(self, n)) > 0) for n in _PER_JOINT if "noise" in n)


def _plain(v):
    """OmegaConf ListConfig / tuples -> plain lists, so the dataclass holds plain values."""
    if isinstance(v, (str, bytes)) or np.isscalar(v):
        return v
    try:
        return [_plain(x) for x in v]
    except TypeError:
        return v


def _link_of_body(model: mujoco.MjModel) -> np.ndarray:
    """For each body, the index of the joint that moves it (its own or nearest ancestor's), else -1."""
    own = np.full(model.nbody, -1)
    for j in range(model.njnt - 1, -1, -1):  # the first joint of a body wins
        own[model.jnt_bodyid[j]] = j
    link = np.full(model.nbody, -1)
    for b in range(1, model.nbody):  # parents precede children in MuJoCo's body order
        link[b] = own[b] if own[b] >= 0 else link[model.body_parentid[b]]
    return link


class Plant:
    """The simulated robot: a compiled MJCF with the effects of a PlantSpec applied.

    Torques enter through the MJCF's <motor> actuators, which must be one per joint, in joint
    order, with gear 1 (so ctrl is the joint torque). Joint limits are not enforced: the range of
    motion is a software range here and leaving it is reported as divergence by the controllers
    (a mechanical stop would inject impact torques into the training data instead).
    """

    def __init__(self, mjcf_path, spec: PlantSpec, locked=None, effort=None):
        """``locked``: joint number (1-based) -> held angle, fixed in the model (``lock_joints``).
        ``effort``: joint name -> the motor's torque limit (N·m; inf or absent: unlimited), e.g.
        ``robot.urdf_effort_limits`` of the robot's URDF; None: every motor unlimited. The
        controllers clip the motor torque to ±effort (``self.effort``, shape (dof,))."""
        if not isinstance(spec, PlantSpec):
            raise TypeError(f"spec must be a PlantSpec; got {type(spec).__name__}")
        self.path = os.fspath(mjcf_path)
        self.spec = spec
        mspec = load_mujoco_spec(self.path)
        lock_joints(mspec, locked, self.path)
        if spec.payload_mass > 0:
            self._add_payload(mspec)
        model = compile_spec(mspec, self.path)
        self._check_actuators(model)
        self.dof = int(model.nv)
        self.joint_names = [model.joint(j).name for j in range(model.njnt)]
        self.q_range = np.array(model.jnt_range, dtype=float).copy()
        self.effort = self._effort_limits(effort)
        self._apply_effects(model)
        model.opt.integrator = int(_INTEGRATORS[str(spec.integrator).lower()])
        model.opt.disableflags |= int(
            mujoco.mjtDisableBit.mjDSBL_LIMIT          # software range only, see class docstring
            | mujoco.mjtDisableBit.mjDSBL_CONTACT      # the arm is simulated without self-collision
            | mujoco.mjtDisableBit.mjDSBL_CLAMPCTRL    # the recorded torque is the applied torque
            | mujoco.mjtDisableBit.mjDSBL_AUTORESET    # keep NaNs visible so divergence is reported
        )
        self.model = model
        self.data = mujoco.MjData(model)
        mujoco.mj_setConst(model, self.data)

    def __repr__(self) -> str:
        return f"Plant({self.path!r}, dof={self.dof})"

    def _effort_limits(self, effort) -> np.ndarray:
        out = np.full(self.dof, np.inf)
        if effort is None:
            return out
        for j, name in enumerate(self.joint_names):
            value = float(effort.get(name, np.inf))
            if not value > 0:  # NaN, zero or negative: a limit of no torque at all
                raise BadInput(f"robot file {self.path}: joint {name} effort limit ({value:g}) "
                               "must be positive")
            out[j] = value
        return out

    def _add_payload(self, mspec: mujoco.MjSpec) -> None:
        site = mspec.site(EE_SITE)
        if site is None:
            raise BadInput(
                f"robot file {self.path}: plant.payload_mass > 0 needs a site named {EE_SITE!r} "
                "at the end effector"
            )
        s = self.spec
        i_sphere = 0.4 * s.payload_mass * s.payload_radius**2
        body = site.parent.add_body(name=_PAYLOAD_BODY, pos=site.pos, quat=site.quat)
        body.mass = s.payload_mass
        body.ipos = np.asarray(s.payload_com, dtype=float)
        body.inertia = [i_sphere] * 3
        body.explicitinertial = True

    def _check_actuators(self, model: mujoco.MjModel) -> None:
        ok = model.nu == model.nv == model.njnt and all(
            model.actuator_trntype[k] == mujoco.mjtTrn.mjTRN_JOINT
            and model.actuator_trnid[k, 0] == k
            and model.actuator_gear[k, 0] == 1.0
            and model.actuator_gainprm[k, 0] == 1.0
            and not np.any(model.actuator_biasprm[k])
            and model.actuator_dyntype[k] == mujoco.mjtDyn.mjDYN_NONE
            and not model.actuator_forcelimited[k]
            for k in range(model.nu)
        )
        if not ok:
            raise BadInput(
                f"robot file {self.path}: the plant needs one <motor> per joint, in joint order, "
                "with gear 1 and no force limit"
            )

    def _apply_effects(self, model: mujoco.MjModel) -> None:
        s, dof = self.spec, self.dof
        # Joint j's dof index equals j: only hinge/slide joints are accepted (one dof each).
        model.dof_damping[:] += s.per_joint("damping", dof)
        # Coulomb friction as MuJoCo's frictionloss: a soft dry-friction constraint solved each
        # physics step (no tanh smoothing), so it holds the joint near zero velocity and needs
        # no velocity threshold. A torque-level model updated at 1 kHz would chatter instead.
        model.dof_frictionloss[:] += s.per_joint("frictionloss", dof)
        model.dof_armature[:] += s.per_joint("armature", dof)
        scale, offset = s.per_joint("mass_scale", dof), s.com_offsets(dof)
        link = _link_of_body(model)
        payload = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, _PAYLOAD_BODY)
        for b in range(1, model.nbody):
            j = link[b]
            if j < 0 or b == payload or model.body_mass[b] <= 0:
                continue
            model.body_mass[b] *= scale[j]
            model.body_inertia[b] *= scale[j]
            if model.jnt_bodyid[j] == b:  # the link's own body, not rigidly attached children
                model.body_ipos[b] += offset[j]

    def rigid_body_model(self) -> RobotModel:
        """The plant's own rigid-body part (true M(q), C, g with the mass/COM/payload/armature
        changes) as a RobotModel, e.g. to measure the mismatch against the nominal model."""
        return RobotModel(self.model, self.path)

    def sample_noise(self, n: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
        """White Gaussian measurement noise for n samples: q, qd, qdd, tau, each (n, dof).

        Drawn in one batch (q, qd, qdd, tau in that order) so a seed fixes every sample.
        """
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng must be a numpy.random.Generator; got {type(rng).__name__}")
        out = {}
        for key in ("q", "qd", "qdd", "tau"):
            std = self.spec.per_joint(f"{key}_noise", self.dof)
            out[key] = rng.standard_normal((n, self.dof)) * std
        return out

"""Joint-space controllers that drive the plant along a reference (paper Fig. 4).

The controller runs at 1/dt (1 kHz) and holds its torque over the control period (zero-order
hold) while the plant integrates at dt / substeps. It sees measured (noisy) q, q̇ and evaluates the
nominal CAD model there. Sample k holds the state at t = k·dt and the torque applied over
[t_k, t_k+1); sample 0 is the initial state q_d[0], q̇_d[0].

Speed: the loop body is a fixed sequence of MuJoCo and NumPy calls on preallocated buffers (the
plant state is read in one ``mj_getState`` call straight into the output array, the nominal
torque is written by ``mj_rne`` straight into the plant's ctrl), and everything that does not feed
back (noise on q̈ and τ, the compensated torque, τ_FB) is computed in batch after the loop.

Sensing: by default the measured q, q̇, q̈, τ are the true ones plus the plant's white Gaussian
noise. A ``sensor`` (e.g. ``core.sensing.Encoder``; this package does not import it) replaces
that: ``sensor.loop(q0).measure(q, out)`` gives the loop's [q, q̇] at each step from the true q
(causal: the feedback and the CAD terms see only past samples), ``sensor.offline(q)`` the
recorded (q, q̇, q̈) after the run, and ``sensor.torque_noise(n, dof, rng)`` the torque's noise.
"""

from __future__ import annotations

import dataclasses
import re

import mujoco
import numpy as np

from catalyst_cli.errors import BadInput, RuntimeFailure
from catalyst_cli.sim.plant import Plant
from catalyst_cli.sim.robot import RobotModel

_CHUNK = 500  # control steps between divergence checks
_SIG_PLANT = int(mujoco.mjtState.mjSTATE_QPOS | mujoco.mjtState.mjSTATE_QVEL
                 | mujoco.mjtState.mjSTATE_CTRL)
_SIG_NOMINAL = int(mujoco.mjtState.mjSTATE_QPOS | mujoco.mjtState.mjSTATE_QVEL)


class SimulationDiverged(RuntimeFailure):
    """The plant left its range of motion, produced NaN/inf, or MuJoCo raised a warning."""


@dataclasses.dataclass(frozen=True)
class Divergence:
    """Where a run diverged: the time, the joint, why, and ``samples``, how many leading
    samples of the run are valid (every signal of the run is cut to them)."""

    t: float
    joint: str
    why: str
    samples: int

    @property
    def message(self) -> str:
        return f"simulation diverged at t = {self.t:.3f} s on joint {self.joint}: {self.why}"


def _gains(name: str, value, dof: int) -> np.ndarray:
    v = np.asarray(value, dtype=float)
    v = np.full(dof, float(v)) if v.ndim == 0 else v
    if v.shape != (dof,) or not np.all(np.isfinite(v)) or np.any(v < 0):
        raise BadInput(f"{name} ({value}) must be a non-negative scalar or {dof} values")
    return v


def _check_inputs(plant, nominal, arrays: dict, dt, rng, range_margin):
    if not isinstance(plant, Plant):
        raise TypeError(f"plant must be a Plant; got {type(plant).__name__}")
    if not isinstance(nominal, RobotModel):
        raise TypeError(f"nominal must be a RobotModel; got {type(nominal).__name__}")
    if nominal.joint_names != plant.joint_names:
        raise BadInput(f"nominal joints {nominal.joint_names} differ from the plant's "
                       f"{plant.joint_names} ({nominal.path} vs {plant.path})")
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator; got {type(rng).__name__}")
    if not (np.isfinite(dt) and dt > 0):
        raise BadInput(f"dt ({dt}) must be positive")
    if not (np.isfinite(range_margin) and range_margin >= 0):
        raise BadInput(f"range_margin ({range_margin}) must be non-negative")
    shape = None
    out = {}
    for name, a in arrays.items():
        a = np.ascontiguousarray(a, dtype=float)
        if a.ndim != 2 or a.shape[1] != plant.dof or a.shape[0] < 1:
            raise ValueError(f"{name} must have shape (n, {plant.dof}); got {a.shape}")
        if shape is not None and a.shape != shape:
            raise ValueError(f"{name} has shape {a.shape}; expected {shape} like the others")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name} contains NaN or inf")
        shape, out[name] = a.shape, a
    return out


def _simulate(plant: Plant, nominal: RobotModel, A, G, q0, qd0, noise, *, ctc: bool, dt,
              range_margin, sensor=None):
    """The control loop. Returns (S, b_hat, U, divergence, seen):

    - S (m + 1, 3 dof) = [q, q̇, ctrl of the previous step] of the plant (true values; ctrl is
      the motor torque after clipping at ``plant.effort``);
    - b_hat (m, dof), the nominal bias torque Ĉ(q, q̇)q̇ + ĝ(q) at the measured state (CTC only);
    - U (m, dof), the commanded torque before clipping;
    - divergence, None, or the Divergence that stopped the run after m of its n samples;
    - seen (m, 2 dof), the measured [q, q̇] the loop used: the sensor's, or None (then it is the
      true state plus ``noise``'s q and qd).

    ctc=True:  q̈_cmd = A[k] + G s_meas,  τ = M̂ q̈_cmd + b̂  (one RNE call at q̈_cmd).
    ctc=False: τ = A[k] + G s_meas + b̂.
    """
    m, d = plant.model, plant.data
    mn, dn = nominal._model, nominal._data
    n, dof = A.shape
    n2 = 2 * dof
    m.opt.timestep = dt / plant.spec.substeps
    mujoco.mj_resetData(m, d)
    d.qpos[:], d.qvel[:] = q0, qd0
    S = np.empty((n + 1, 3 * dof))
    b_hat = np.empty((n, dof))
    NS = np.ascontiguousarray(np.hstack([noise["q"], noise["qd"]]))
    sm, pd, bias = np.empty(n2), np.empty(dof), np.empty(dof)
    seen = None if sensor is None else np.empty((n, n2))
    measure = None if sensor is None else sensor.loop(np.asarray(q0, dtype=float)).measure
    ctrl, nacc = d.ctrl, dn.qacc
    armature = np.array(mn.dof_armature)
    # RNE leaves out rotor armature; add armature * q̈_cmd where the nominal model has any.
    has_armature = bool(np.any(armature))
    # A real motor cannot give more than its effort limit: the plant clips the commanded torque
    # (the paper gives no limits; docs/choices.md). Unlimited motors skip the clip, so their
    # arithmetic is the same as without limits.
    hi = plant.effort
    lo = -hi
    limited = bool(np.any(np.isfinite(hi)))
    U = np.empty((n, dof)) if limited else None
    # np.maximum then np.minimum is np.clip's arithmetic (NaN stays NaN) without its
    # per-call dispatch, which cost more than the clip at every 1 kHz step
    clip_lo, clip_hi = np.maximum, np.minimum
    get, put, step = mujoco.mj_getState, mujoco.mj_setState, mujoco.mj_step
    kin, com, vel, rne = mujoco.mj_kinematics, mujoco.mj_comPos, mujoco.mj_comVel, mujoco.mj_rne
    add, mul, dot = np.add, np.multiply, np.dot
    sub = plant.spec.substeps
    effects = plant.spec.effect_terms(dof) if plant.spec.has_effects else None
    applied = d.qfrc_applied
    if not ctc:
        nacc[:] = 0.0
    warnings: list[tuple[float, str]] = []
    previous = mujoco.get_mju_user_warning()
    # MuJoCo's own handler prints and writes a log file; collect the warnings instead and
    # report the first one (with the physics time at which it fired) as divergence.
    mujoco.set_mju_user_warning(lambda msg: warnings.append((float(d.time), str(msg))))
    divergence = None
    try:
        for start in range(0, n, _CHUNK):
            stop = min(start + _CHUNK, n)
            for k in range(start, stop):
                row = S[k]
                get(m, d, row, _SIG_PLANT)
                if measure is None:
                    add(row[:n2], NS[k], out=sm)
                else:
                    sm = measure(row[:dof], seen[k])
                put(mn, dn, sm, _SIG_NOMINAL)
                kin(mn, dn)
                com(mn, dn)
                vel(mn, dn)
                dot(G, sm, out=pd)
                if ctc:
                    add(pd, A[k], out=nacc)
                    rne(mn, dn, 1, ctrl)
                    rne(mn, dn, 0, b_hat[k])
                    if has_armature:
                        mul(armature, nacc, out=pd)
                        add(ctrl, pd, out=ctrl)
                else:
                    rne(mn, dn, 0, bias)
                    add(pd, A[k], out=ctrl)
                    add(ctrl, bias, out=ctrl)
                if limited:
                    U[k] = ctrl
                    clip_lo(ctrl, lo, out=ctrl)
                    clip_hi(ctrl, hi, out=ctrl)
                if effects is not None:  # plant=realistic: held over the control period
                    applied[:] = -effects(row[:dof], row[dof:n2], ctrl)
                step(m, d, sub)
            if stop == n:
                get(m, d, S[n], _SIG_PLANT)
            divergence = _check_divergence(plant, S, start, stop + (stop == n), dt,
                                           range_margin, warnings)
            if divergence is not None:
                break
    finally:
        mujoco.set_mju_user_warning(previous)
    n_ok = n if divergence is None else divergence.samples
    S = S[:n_ok + 1]
    if U is None:
        U = S[1:, n2:]
    return S, b_hat[:n_ok], U[:n_ok], divergence, None if seen is None else seen[:n_ok]


def _check_divergence(plant: Plant, S, start, stop, dt, margin, warnings) -> Divergence | None:
    """The first bad sample in S[start:stop] or MuJoCo warning, as a Divergence (None: none)."""
    dof = plant.dof
    q = S[start:stop, :dof]
    lo, hi = plant.q_range[:, 0] - margin, plant.q_range[:, 1] + margin
    bad_state = ~np.all(np.isfinite(S[start:stop, : 2 * dof]), axis=1)
    bad_range = np.any((q < lo) | (q > hi), axis=1)
    bad = bad_state | bad_range
    if not warnings:  # a warning that bypassed the handler still shows in the counters
        for w in range(int(mujoco.mjtWarning.mjNWARNING)):
            stat = plant.data.warning[w]
            if stat.number:
                warnings.append((stop * dt, mujoco.mju_warningText(w, int(stat.lastinfo))))
                break
    if not np.any(bad) and not warnings:
        return None
    k = start + int(np.argmax(bad)) if np.any(bad) else stop
    names = plant.joint_names
    # With no bad sample, a warning reports the divergence wherever its time falls (a warning
    # stamped past the chunk's end once sent k = stop into the sample branches: IndexError).
    if warnings and (not np.any(bad) or warnings[0][0] <= k * dt):
        t, msg = warnings[0]
        j = _warning_joint(plant, msg)
        why = f"MuJoCo warning: {msg.split(' The simulation')[0].rstrip('.')}"
        k = min(k, int(t / dt))
    elif bad_state[k - start]:
        t, j = k * dt, int(np.argmax(~np.isfinite(S[k, : 2 * dof])) % dof)
        why = "its state is NaN or inf"
    else:
        t, j = k * dt, int(np.argmax((q[k - start] < lo) | (q[k - start] > hi)))
        why = (f"q = {q[k - start, j]:.3f} rad is past its range [{plant.q_range[j, 0]:g}, "
               f"{plant.q_range[j, 1]:g}] by more than range_margin = {margin:g} rad")
    # Sample k - 1's q̈ and torque come from state k, the first bad one: keep the samples before.
    return Divergence(float(t), names[j], why, max(k - 1, 0))


def _warning_joint(plant: Plant, msg: str) -> int:
    """The joint a MuJoCo warning text points at ('... at DOF 2', '... at ACTUATOR 1'), else 0."""
    found = re.search(r"at (DOF|ACTUATOR) (\d+)", msg)
    if not found:
        return 0
    i = int(found.group(2))
    if found.group(1) == "DOF" and i < plant.model.nv:
        return int(plant.model.dof_jntid[i])
    if found.group(1) == "ACTUATOR" and i < plant.model.nu:
        return int(plant.model.actuator_trnid[i, 0])
    return 0


_ON_DIVERGENCE = ("raise", "stop")


def _check_on_divergence(value: str) -> None:
    if value not in _ON_DIVERGENCE:
        raise ValueError(f"on_divergence ({value!r}) must be one of {list(_ON_DIVERGENCE)}")


def run_computed_torque(plant: Plant, nominal: RobotModel, q_d, qd_d, qdd_d, *, kp, kd,
                        dt: float = 1e-3, rng: np.random.Generator, range_margin: float,
                        on_divergence: str = "raise", sensor=None) -> dict:
    """Collect training data under computed-torque control (paper Sec. IV-B.2, Fig. 4).

    τ_applied = M̂(q)(q̈_d + Kp e + Kd ė) + Ĉ(q, q̇)q̇ + ĝ(q), e = q_d − q, with the nominal model at
    the measured state, clipped at the plant's effort limits. q_d, qd_d, qdd_d : arrays
    (n, dof); kp (1/s²), kd (1/s) : scalar or (dof,).
    Returns a dict of arrays (n, dof): q, qd, qdd (measured), tau_applied (the clipped torque),
    tau = τ_applied − Ĉ(q, q̇)q̇ − ĝ(q), the compensated torque M(q)q̈ + N of Eq. (6), and
    clipped (bool: the step's torque was clipped on that joint); and ``divergence``: None.
    A divergence raises SimulationDiverged (``on_divergence="raise"``), or (``"stop"``) ends the
    run: every array then holds the samples before it and ``divergence`` says where.
    ``sensor``: None (the plant's Gaussian noise) or an encoder-like sensor (module docstring);
    then the measured q, qd, qdd are its offline ones, ``qd_loop`` (n, dof) is the q̇ the
    loop's feedback and CAD terms saw, and ``q_true``, ``qd_true`` the plant's own state.
    """
    _check_on_divergence(on_divergence)
    refs = _check_inputs(plant, nominal, {"q_d": q_d, "qd_d": qd_d, "qdd_d": qdd_d}, dt, rng,
                         range_margin)
    q_d, qd_d, qdd_d = refs["q_d"], refs["qd_d"], refs["qdd_d"]
    dof = plant.dof
    kp, kd = _gains("kp", kp, dof), _gains("kd", kd, dof)
    # q̈_cmd = (q̈_d + Kp q_d + Kd q̇_d) + [−Kp, −Kd] [q; q̇]_meas: the first term in batch.
    A = qdd_d + kp * q_d + kd * qd_d
    G = np.hstack([np.diag(-kp), np.diag(-kd)])
    noise = _noise(plant, sensor, len(q_d), rng)
    S, b_hat, U, divergence, seen = _simulate(plant, nominal, A, G, q_d[0], qd_d[0], noise,
                                              ctc=True, dt=dt, range_margin=range_margin,
                                              sensor=sensor)
    _raise_if(divergence, on_divergence)
    out = _measured(S, noise, dof, dt, sensor, seen)
    out["tau"] = out["tau_applied"] - b_hat
    out["clipped"] = U != S[1:, 2 * dof:]
    out["divergence"] = divergence
    return out


def run_feedforward_tracking(plant: Plant, nominal: RobotModel, q_ref, qd_ref, qdd_ref, tau_ff,
                             *, kp, kd, dt: float = 1e-3, rng: np.random.Generator,
                             range_margin: float, on_divergence: str = "raise",
                             sensor=None) -> dict:
    """Track a reference with a learned feedforward torque (paper Sec. IV-C, Fig. 4).

    τ_applied = τ_FF + τ_FB + Ĉ(q, q̇)q̇ + ĝ(q), τ_FB = Kp e + Kd ė, e = q_ref − q (measured),
    clipped at the plant's effort limits.
    q_ref, qd_ref, qdd_ref, tau_ff : arrays (n, dof) (tau_ff precomputed by the caller, e.g. the
    PPLM at the reference); kp (N·m/rad), kd (N·m·s/rad) : scalar or (dof,).
    Returns a dict of arrays (n, dof): q, qd, qdd (measured), tau_fb (the commanded feedback),
    tau_applied, tau = τ_applied − Ĉq̇ − ĝ (τ_FF + τ_FB where nothing was clipped), clipped; and
    ``divergence`` and ``sensor`` as in :func:`run_computed_torque` (τ_FB is the feedback
    the loop commanded, from the measurement it saw).
    """
    _check_on_divergence(on_divergence)
    refs = _check_inputs(plant, nominal, {"q_ref": q_ref, "qd_ref": qd_ref, "qdd_ref": qdd_ref,
                                          "tau_ff": tau_ff}, dt, rng, range_margin)
    q_ref, qd_ref, tau_ff = refs["q_ref"], refs["qd_ref"], refs["tau_ff"]
    dof = plant.dof
    kp, kd = _gains("kp", kp, dof), _gains("kd", kd, dof)
    A = tau_ff + kp * q_ref + kd * qd_ref
    G = np.hstack([np.diag(-kp), np.diag(-kd)])
    noise = _noise(plant, sensor, len(q_ref), rng)
    S, _, U, divergence, seen = _simulate(plant, nominal, A, G, q_ref[0], qd_ref[0], noise,
                                          ctc=False, dt=dt, range_margin=range_margin,
                                          sensor=sensor)
    _raise_if(divergence, on_divergence)
    n = len(U)
    out = _measured(S, noise, dof, dt, sensor, seen)
    applied = S[1:, 2 * dof:]
    q_fb, qd_fb = (out["q"], out["qd"]) if seen is None else (seen[:, :dof], seen[:, dof:])
    out["tau_fb"] = kp * (q_ref[:n] - q_fb) + kd * (qd_ref[:n] - qd_fb)
    # The compensated torque is what the motors gave beyond the CAD terms: τ_FF + τ_FB, less
    # what the clip took (zero on every unclipped step, so those steps keep exact τ_FF + τ_FB).
    out["tau"] = tau_ff[:n] + out["tau_fb"] + (applied - U) + noise["tau"][:n]
    out["clipped"] = U != applied
    out["divergence"] = divergence
    return out


def _raise_if(divergence: Divergence | None, on_divergence: str) -> None:
    if divergence is not None and on_divergence == "raise":
        raise SimulationDiverged(divergence.message)


def _noise(plant: Plant, sensor, n: int, rng: np.random.Generator) -> dict:
    """The run's measurement noise: the plant's Gaussian q, qd, qdd, tau blocks, or with a
    sensor its torque noise alone (q, qd zero: the sensor measures them)."""
    if sensor is None:
        return plant.sample_noise(n, rng)
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator; got {type(rng).__name__}")
    zero = np.zeros((n, plant.dof))
    return {"q": zero, "qd": zero, "qdd": zero,
            "tau": sensor.torque_noise(n, plant.dof, rng)}


def _measured(S, noise, dof, dt, sensor=None, seen=None) -> dict:
    """Measured signals from the recorded true states S (m + 1, 3 dof), in batch (the first m
    rows of each noise block).

    q̈ is the mean acceleration over each control period, (q̇[k+1] − q̇[k]) / dt: the acceleration
    that the held torque produced, which is what M(q)q̈ = τ − b refers to at 1 kHz.
    With a sensor, q, q̇, q̈ are its offline estimates from the true q, ``qd_loop`` the loop's
    causal q̇ (``seen``), and ``q_true``, ``qd_true`` the plant's state at each sample.
    """
    n = len(S) - 1
    if sensor is not None:
        q, qd, qdd = sensor.offline(S[:-1, :dof])
        return {"q": q, "qd": qd, "qdd": qdd, "qd_loop": seen[:, dof:],
                "q_true": S[:-1, :dof], "qd_true": S[:-1, dof:2 * dof],
                "tau_applied": S[1:, 2 * dof:] + noise["tau"][:n]}
    q, qd = S[:-1, :dof], S[:-1, dof:2 * dof]
    qdd = (S[1:, dof:2 * dof] - qd) / dt
    return {
        "q": q + noise["q"][:n],
        "qd": qd + noise["qd"][:n],
        "qdd": qdd + noise["qdd"][:n],
        "tau_applied": S[1:, 2 * dof:] + noise["tau"][:n],
    }

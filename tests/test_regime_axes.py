"""The regime axes as config names (docs/interface.md, "The regime axes"): plant.mismatch_scale,
plant.payload_mass, evaluate.gain_scale and trajectory.t_fin, each checked at tiny size."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from reliability_tools import TINY, error_lines, in_process

from catalyst_cli.config import compose, resolve_path
from catalyst_cli.config.compose import CONF_DIR
from catalyst_cli.configured import make_plant, plain
from catalyst_cli.pipeline.base import Job
from catalyst_cli.pipeline.runner import Runner
from catalyst_cli.sim import RobotModel
from catalyst_cli.sim.oracle import plant_inverse_dynamics
from catalyst_cli.store import Store

CUBIC = (TINY, "trajectory=cubic")


def _runner() -> Runner:
    return Runner(Store(Path("/nonexistent")))


def _states(n, seed=1):
    rng = np.random.default_rng(seed)
    # |q̇| >= 0.5 rad/s: MuJoCo's soft Coulomb constraint is saturated there (f_c sign q̇)
    qd = rng.uniform(0.5, 2.0, (n, 3)) * rng.choice([-1, 1], (n, 3))
    return rng.uniform(-1, 1, (n, 3)), qd, rng.uniform(-5, 5, (n, 3))


# -- plant.mismatch_scale -------------------------------------------------------------------------
def test_mismatch_scale_one_is_plant_default_with_the_same_keys():
    default, one = compose(CUBIC), compose((*CUBIC, "plant.mismatch_scale=1"))
    written = yaml.safe_load((CONF_DIR / "plant" / "default.yaml").read_text())
    assert written.pop("mismatch_scale") == 1.0
    assert plain(one.plant) == plain(default.plant) == written  # the values as written
    runner = _runner()
    for stage, extra in (("collect", ()), ("evaluate", ()), ("train", ("train.model=oracle",))):
        job = (*CUBIC, *extra)
        assert (runner.keys(Job(stage, (*job, "plant.mismatch_scale=1")))
                == runner.keys(Job(stage, job))), stage
        assert (runner.keys(Job(stage, (*job, "plant.mismatch_scale=3"))).key
                != runner.keys(Job(stage, job)).key), stage


def test_mismatch_scale_three_scales_each_effect_by_hand():
    p = plain(compose((*CUBIC, "plant.mismatch_scale=3")).plant)
    d = plain(compose(CUBIC).plant)
    assert p["mass_scale"] == pytest.approx(1.06)            # 1 + 3 (1.02 - 1)
    assert p["com_offset"] == pytest.approx([0.0, 0.0, 0.006])  # 3 x 2 mm
    assert p["armature"] == pytest.approx(0.015)
    assert p["damping"] == pytest.approx(0.15)
    assert p["frictionloss"] == pytest.approx(0.15)
    assert p["payload_mass"] == pytest.approx(0.15)
    for key in ("q_noise", "qd_noise", "qdd_noise", "tau_noise", "payload_radius",
                "payload_com", "substeps", "integrator"):
        assert p[key] == d[key], key  # the noise and the rest untouched
    plant = make_plant(compose((*CUBIC, "plant.mismatch_scale=3")))
    assert np.allclose(plant.model.dof_damping, 0.15) and np.allclose(plant.model.dof_armature,
                                                                      0.015)
    cad = make_plant(compose((*CUBIC, "plant=exact")))  # the links 6 % heavier, a 0.15 kg tool
    assert plant.model.body_mass.sum() == pytest.approx(1.06 * cad.model.body_mass.sum() + 0.15)


def test_mismatch_scale_zero_is_the_cad_model():
    zero = make_plant(compose((*CUBIC, "plant.mismatch_scale=0")))
    exact = make_plant(compose((*CUBIC, "plant=exact")))
    for field in ("body_mass", "body_inertia", "body_ipos", "dof_damping", "dof_armature",
                  "dof_frictionloss"):
        np.testing.assert_array_equal(getattr(zero.model, field), getattr(exact.model, field))
    assert zero.spec.has_noise and not exact.spec.has_noise  # the noise is not the mismatch's
    q, qd, qdd = _states(30)
    cad = RobotModel.from_file(resolve_path(compose(CUBIC).robot.urdf))
    np.testing.assert_allclose(plant_inverse_dynamics(zero, q, qd, qdd),
                               cad.inverse_dynamics(q, qd, qdd), atol=1e-9)


@pytest.mark.parametrize("plant", ["exact", "realistic"])
def test_mismatch_scale_on_another_plant_exits_2_with_one_line(tmp_path, plant):
    code, _, err = in_process(["collect", *CUBIC, f"plant={plant}", "plant.mismatch_scale=3"],
                              tmp_path)
    lines = error_lines(err)
    assert code == 2 and len(lines) == 1, err
    assert f"plant.mismatch_scale applies to plant=default only; plant={plant}" in lines[0]
    assert "struct" not in err and "Traceback" not in err
    assert not list(tmp_path.glob("*/*"))  # nothing written


def test_a_negative_mismatch_scale_exits_2(tmp_path):
    code, _, err = in_process(["collect", *CUBIC, "plant.mismatch_scale=-1"], tmp_path)
    assert code == 2 and error_lines(err) == [
        "error: plant.mismatch_scale (-1) must be a number >= 0 (1: plant=default, 0: the CAD "
        "model's rigid body)"], err


# -- plant.payload_mass ---------------------------------------------------------------------------
@pytest.mark.parametrize("mass", [0, 0.05, 0.25, 0.5, 1.0])
def test_payload_levels_compose_and_build_the_plant(mass):
    cfg = compose((*CUBIC, f"plant.payload_mass={mass}"))
    assert cfg.plant.payload_mass == mass
    plant, default = make_plant(cfg), make_plant(compose((*CUBIC, "plant.payload_mass=0")))
    # the payload body is the only mass the level adds (none at 0: MuJoCo builds no body)
    assert plant.model.body_mass.sum() == pytest.approx(default.model.body_mass.sum() + mass)
    assert plant.model.nbody == default.model.nbody + (mass > 0)


@pytest.mark.slow
def test_a_zero_payload_collects(tmp_path):
    code, out, err = in_process(["collect", *CUBIC, "plant.payload_mass=0", "--quiet"], tmp_path)
    assert code == 0, err
    line = out.strip().splitlines()[-1]
    assert line.startswith("collect ")
    meta = json.loads((Path(line.split()[-1]) / "meta.json").read_text())
    assert meta["summary"]["status"] == "ok" and meta["summary"]["rows"] == 4001


# -- evaluate.gain_scale --------------------------------------------------------------------------
def _fitted_gains(series: dict) -> tuple[np.ndarray, np.ndarray]:
    """Per joint, the (Kp, Kd) that the loop's recorded tau_fb = Kp e + Kd ė was made with."""
    s = {k: np.vstack([run[k] for run in series.values()])
         for k in ("q_ref", "q", "qd_ref", "qd", "tau_fb")}
    e, ed = s["q_ref"] - s["q"], s["qd_ref"] - s["qd"]
    fits = [np.linalg.lstsq(np.column_stack([e[:, j], ed[:, j]]), s["tau_fb"][:, j],
                            rcond=None)[0] for j in range(e.shape[1])]
    return np.array([f[0] for f in fits]), np.array([f[1] for f in fits])


def test_the_evaluate_loop_runs_kp_g_and_kd_sqrt_g():
    from catalyst_cli.configured import cad_model
    from catalyst_cli.models.fixed import CadModel
    from catalyst_cli.stages.evaluate import track_references

    base = compose(CUBIC)
    kp, kd = float(base.robot.eval_kp), float(base.robot.eval_kd)  # 225 and 30: conf/robot
    for g in (1.0, 0.3):
        cfg = compose((*CUBIC, "evaluate.n_references=1", f"evaluate.gain_scale={g}"))
        series, runs = track_references(cfg, CadModel(cad_model(cfg)))
        assert all(r["divergence"] is None for r in runs.values())
        fitted_kp, fitted_kd = _fitted_gains(series)
        np.testing.assert_allclose(fitted_kp, g * kp, rtol=1e-9)
        np.testing.assert_allclose(fitted_kd, np.sqrt(g) * kd, rtol=1e-9)
        # each joint's damping ratio on a unit inertia, zeta = Kd / (2 sqrt(Kp m)), is g's free
        zeta = fitted_kd / (2 * np.sqrt(fitted_kp * 1.0))
        np.testing.assert_allclose(zeta, kd / (2 * np.sqrt(kp)), rtol=1e-9)
    # collection's computed-torque gains are not the axis's
    assert compose((*CUBIC, "evaluate.gain_scale=0.3")).collect == base.collect


def test_gain_scale_one_keeps_the_evaluate_key_and_others_change_evaluate_only():
    runner = _runner()
    plain_key = runner.keys(Job("evaluate", CUBIC))
    assert runner.keys(Job("evaluate", (*CUBIC, "evaluate.gain_scale=1"))) == plain_key
    soft = (*CUBIC, "evaluate.gain_scale=0.3")
    assert runner.keys(Job("evaluate", soft)).key != plain_key.key
    for stage in ("stage2", "collect", "train"):  # the gain axis rebuilds only evaluate
        assert runner.keys(Job(stage, soft)) == runner.keys(Job(stage, CUBIC))


@pytest.mark.parametrize("g", ["0", "-0.5"])
def test_a_gain_scale_not_above_zero_exits_2(tmp_path, g):
    code, _, err = in_process(["evaluate", *CUBIC, f"evaluate.gain_scale={g}"], tmp_path)
    lines = error_lines(err)
    assert code == 2 and len(lines) == 1 and "evaluate.gain_scale" in lines[0], err
    assert "must be > 0" in lines[0] and not list(tmp_path.glob("*/*"))


# -- trajectory.t_fin -----------------------------------------------------------------------------
def _trajectory(*overrides):
    return plain(compose(overrides).trajectory)


@pytest.mark.parametrize("T, n_sinu, extra, n_waypoints, fourier", [
    (10, 3, [5, 7, 9, 11, 14], 6, [1, 2, 3, 4, 5]),
    (30, 10, [15, 20, 27, 33, 42], 17, [3, 6, 9, 12, 15]),
    (90, 30, [45, 60, 80, 100, 125], 50, [9, 18, 27, 36, 45]),
    (180, 60, [90, 120, 160, 200, 250], 100, [18, 36, 54, 72, 90])])
def test_t_fin_scales_each_design_to_keep_its_content_in_hz(T, n_sinu, extra, n_waypoints,
                                                            fourier):
    for name in ("catalyst", "spread", "ill_centered"):
        opcet = _trajectory(f"trajectory={name}", f"trajectory.t_fin={T}")
        assert (opcet["n_sinu"], opcet["harmonics_extra"]) == (n_sinu, extra), name
        assert opcet["t_fin"] / opcet["n_grid"] == pytest.approx(0.05)  # loss grid: 0.05 s
    assert _trajectory("trajectory=catalyst_plus", f"trajectory.t_fin={T}")["harmonics_extra"] == []
    assert _trajectory("trajectory=cubic", f"trajectory.t_fin={T}")["n_waypoints"] == n_waypoints
    fo = _trajectory("trajectory=fourier_optimal", f"trajectory.t_fin={T}")
    assert fo["harmonics"] == fourier and fo["t_fin"] / fo["n_grid"] == pytest.approx(0.2)
    chirp = _trajectory("trajectory=chirp", f"trajectory.t_fin={T}")
    assert (chirp["f0"], chirp["f1"]) == (0.05, 0.3)
    for name in ("catalyst", "cubic", "chirp", "fourier_optimal"):
        assert _trajectory(f"trajectory={name}", f"trajectory.t_fin={T}")["dt"] == 0.001


def test_at_180_s_the_keys_are_those_of_the_literal_counts():
    runner = _runner()
    literal = {"catalyst": ("trajectory.n_sinu=60", "trajectory.harmonics_extra=[90,120,160,200,250]",
                            "trajectory.n_grid=3600"),
               "cubic": ("trajectory.n_waypoints=100",),
               "fourier_optimal": ("trajectory.harmonics=[18,36,54,72,90]", "trajectory.n_grid=900")}
    for name, values in literal.items():
        given = (f"trajectory={name}",)
        assert (runner.keys(Job("stage2", given))
                == runner.keys(Job("stage2", (*given, "trajectory.t_fin=180", *values)))), name
    # a count given as a number is used as it is (experiment=tiny's sizes do so)
    assert _trajectory("trajectory.t_fin=10", "trajectory.n_sinu=4")["n_sinu"] == 4


def test_a_fourier_optimal_horizon_off_its_period_exits_2(tmp_path):
    code, _, err = in_process(["stage2", "trajectory=fourier_optimal", "trajectory.t_fin=25"],
                              tmp_path)
    assert code == 2 and error_lines(err) == [
        "error: trajectory.t_fin (25 s) must be a whole multiple of 10 s: the design's "
        "frequencies [0.1, 0.2, 0.3, 0.4, 0.5] Hz are harmonics of 1/10 Hz and must repeat whole "
        "periods"], err
    assert not list(tmp_path.glob("*/*"))


def _built(tmp_path: Path, *overrides) -> tuple[dict, dict]:
    """The keyed trajectory section and the (t, q, qd, qdd) arrays of a stage2 build."""
    import pandas as pd

    code, out, err = in_process(["stage2", *overrides, "--quiet"], tmp_path)
    assert code == 0, err
    folder = Path(out.strip().splitlines()[-1].split()[-1])
    meta = json.loads((folder / "meta.json").read_text())
    frame = pd.read_parquet(folder / "trajectory.parquet")
    arrays = {"t": frame["t"].to_numpy()}
    for name in ("q", "qd", "qdd"):
        arrays[name] = frame[[f"{name}{j}" for j in (1, 2, 3)]].to_numpy()
    cfg = compose(overrides)
    lim = {k: np.asarray(cfg.robot[k]) for k in ("q_min", "q_max", "qd_max", "qdd_max")}
    T = meta["config"]["trajectory"]["t_fin"]
    assert len(arrays["t"]) == round(1000 * T) + 1  # 1 kHz over the whole horizon
    for name in ("q", "qd", "qdd"):
        assert np.abs(arrays[name][[0, -1]]).max() < 1e-9, name  # rest at both ends
    assert np.all(arrays["q"] >= lim["q_min"]) and np.all(arrays["q"] <= lim["q_max"])
    assert np.all(np.abs(arrays["qd"]) <= lim["qd_max"] * (1 + 1e-9))
    assert np.all(np.abs(arrays["qdd"]) <= lim["qdd_max"] * (1 + 1e-9))
    return meta["config"]["trajectory"], arrays


def _harmonics_present(q: np.ndarray) -> np.ndarray:
    """The DFT bins k >= 1 (k / T Hz) of a trajectory periodic over its horizon that carry any of
    its content, over every joint (the last sample repeats the first and is left out)."""
    X = np.abs(np.fft.rfft(q[:-1], axis=0))[1:]
    return np.flatnonzero((X > 1e-6 * X.max()).any(axis=1)) + 1


@pytest.mark.slow
def test_the_opcet_keeps_its_band_in_hz_at_two_budgets(tmp_path):
    top = {}
    for T in (10, 30):
        t, a = _built(tmp_path, "trajectory=spread", f"trajectory.t_fin={T}",
                      "trajectory.max_iter=20", "trajectory.max_exchange=1")
        low = list(range(1, round(60 * T / 180) + 1))
        # exactly the design's harmonics, the low band and the scaled high ones
        assert _harmonics_present(a["q"]).tolist() == low + t["harmonics_extra"]
        top[T] = (low[-1] / T, t["harmonics_extra"][-1] / T)
    # the bands in Hz of the paper's 180 s (0.33 Hz and 250 / 180 = 1.39 Hz), to 1 / (2 T)
    for T, (low_hz, high_hz) in top.items():
        assert abs(low_hz - 60 / 180) <= 1 / (2 * T) and abs(high_hz - 250 / 180) <= 1 / (2 * T)


@pytest.mark.slow
def test_fourier_optimal_keeps_its_band_at_a_short_budget(tmp_path):
    t, a = _built(tmp_path, "trajectory=fourier_optimal", "trajectory.t_fin=10",
                  "trajectory.max_iter=20", "trajectory.n_starts=1", "trajectory.max_exchange=1",
                  "trajectory.n_base_states=200")
    assert (_harmonics_present(a["q"]) / 10.0).tolist() == pytest.approx([0.1, 0.2, 0.3, 0.4, 0.5])


def _knots(qdd: np.ndarray) -> int:
    """The knots of a cubic spline sampled densely: where its piecewise-linear q̈ kinks."""
    d2 = np.abs(np.diff(qdd, 2, axis=0))
    kinks = np.flatnonzero((d2 > 1e-6 * d2.max()).any(axis=1))
    return int(1 + np.sum(np.diff(kinks) > 2)) if kinks.size else 0


@pytest.mark.slow
def test_cubic_keeps_its_waypoint_rate_and_chirp_its_band_at_two_budgets(tmp_path):
    for T, n in ((10, 6), (30, 17)):
        t, a = _built(tmp_path, "trajectory=cubic", f"trajectory.t_fin={T}")
        # n waypoints (two of them the rest points) and the two knots that zero q̈ at the ends:
        # n interior knots
        assert t["n_waypoints"] == n and _knots(a["qdd"]) == n
        t, a = _built(tmp_path, "trajectory=chirp", f"trajectory.t_fin={T}")
        assert (t["f0"], t["f1"]) == (0.05, 0.3)
        # q = A w(t) sin(theta(t)) crosses zero theta(T) / pi - 1 times inside the horizon, and
        # theta(T) = 2 pi T mean(f): the mean frequency lies in the jittered band at either T
        crossings = np.sum(np.diff(np.sign(a["q"][1:-1]), axis=0) != 0, axis=0)
        mean_f = (crossings + 1) / (2 * T)
        j, mid = t["band_jitter"], (t["f0"] + t["f1"]) / 2
        assert np.all(mean_f >= (1 - j) * mid - 1 / T) and np.all(mean_f <= (1 + j) * mid + 1 / T)

"""The residual target of the PPLM and the LS + PPLM model: what their GMRs learn, what they
predict (the compensated torque, like every kind), and their keys; the CAD terms are computed
here apart from the package, with Pinocchio's RNEA and CRBA on the same URDF."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pinocchio as pin
import pytest

from reliability_tools import TINY, error_lines, in_process

from catalyst_cli.config import compose, resolve_path
from catalyst_cli.pipeline.base import Job
from catalyst_cli.pipeline.runner import Runner
from catalyst_cli.store import Store

CUBIC = (TINY, "trajectory=cubic", "train.n_components=3")  # no Stage 1: C is given
DOF = 3


def _pinocchio():
    cfg = compose((TINY,))
    model = pin.buildModelFromUrdf(str(resolve_path(cfg.robot.urdf)))
    return model, model.createData()


def _inertial(q, qdd):
    """M̂(q) q̈ of the URDF, by Pinocchio's CRBA (which fills the upper triangle)."""
    model, data = _pinocchio()
    out = np.empty_like(q)
    for i in range(len(q)):
        M = pin.crba(model, data, q[i])
        out[i] = (np.triu(M) + np.triu(M, 1).T) @ qdd[i]
    return out


def _rnea(q, qd, qdd):
    model, data = _pinocchio()
    return np.array([pin.rnea(model, data, q[i], qd[i], qdd[i]) for i in range(len(q))])


def _columns(frame, name):
    return frame[[f"{name}{j}" for j in range(1, DOF + 1)]].to_numpy()


def _rms(a, axis=None):
    return np.sqrt(np.mean(np.asarray(a) ** 2, axis=axis))


def _train(root: Path, *overrides):
    """Train under ``overrides`` (built here): (model.npz, [q, q̇, q̈] and τ of its dataset)."""
    code, out, err = in_process(["train", *overrides, "--quiet"], root)
    assert code == 0, err
    folder = Path(out.split()[-1])
    meta = json.loads((folder / "meta.json").read_text())
    data = pd.read_parquet(root / "collect" / meta["inputs"]["collect"] / "dataset.parquet")
    X = np.hstack([_columns(data, n) for n in ("q", "qd", "qdd")])
    return folder / "model.npz", X, _columns(data, "tau")


def _gmr(path):
    """The GMR a model file stores, read with nothing but its four arrays."""
    from catalyst_cli.core.mixture.gmr import PPLM

    with np.load(path) as f:
        return PPLM.from_arrays(f["weights"], f["means"], f["covariances"], f["n_inputs"])


# -- keys -----------------------------------------------------------------------------------------
_PAPER_KEYS = {"n_components", "reg_covar", "n_init", "max_iter", "tol", "em", "standardize",
               "fit", "select", "coarse_stride", "coarse_rows_per_parameter"}


def test_the_paper_target_leaves_the_default_train_key_as_it_was():
    runner = Runner(Store(Path("/nonexistent")))
    default = runner.keys(Job("train", (TINY, "trajectory=cubic")))
    paper = runner.keys(Job("train", (TINY, "trajectory=cubic", "train.target=paper")))
    residual = runner.keys(Job("train", (TINY, "trajectory=cubic", "train.target=residual")))
    assert paper == default
    # the keyed train section is the one before train.target existed (pipeline.base.Unused)
    from catalyst_cli.stages.train import STAGE

    keyed = STAGE.config(compose((TINY, "trajectory=cubic")))
    assert set(keyed["train"]) == _PAPER_KEYS and "robot" not in keyed
    assert residual.config_key != default.config_key
    section = STAGE.config(compose((TINY, "trajectory=cubic", "train.target=residual")))
    assert section["train"]["target"] == "residual" and "urdf_sha256" in section["robot"]
    # ls_pplm: its own key, holding the LS model's keys; train.target is not among them
    both = STAGE.config(compose((TINY, "trajectory=cubic", "train.model=ls_pplm",
                                 "train.target=residual")))
    assert both == STAGE.config(compose((TINY, "trajectory=cubic", "train.model=ls_pplm")))
    assert both["train"]["model"] == "ls_pplm" and "target" not in both["train"]
    assert set(both["train"]) == _PAPER_KEYS | {"model", "rank_tol", "n_base_states"}


def test_an_unknown_target_is_one_error_line(tmp_path):
    code, out, err = in_process(["train", *CUBIC, "train.target=cad"], tmp_path / "out")
    assert code == 2 and len(error_lines(err)) == 1, err
    assert "train.target" in err and "must be paper or residual" in err, err
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").rglob("meta.json"))


# -- Feedforward of a residual model, against Pinocchio -----------------------------------------
def test_feedforward_of_a_residual_model_is_rnea_plus_its_gmr(tmp_path):
    """A residual PPLM file (a GMR fitted here to an arbitrary r): Feedforward.load gives
    M̂q̈ + r̂ + Ĉq̇ + ĝ, i.e. the URDF's RNEA plus the GMR's raw output."""
    from catalyst_cli import Feedforward
    from catalyst_cli.core.mixture.gmr import PPLM
    from catalyst_cli.models.metadata import model_metadata

    rng = np.random.default_rng(3)
    X = np.hstack([rng.uniform(-1, 1, (400, DOF)), rng.uniform(-2, 2, (400, DOF)),
                   rng.uniform(-5, 5, (400, DOF))])
    r = np.column_stack([np.sin(X[:, 0]) + 0.1 * X[:, 3], 0.5 * X[:, 1] * X[:, 4],
                         np.cos(X[:, 2])])
    gmr = PPLM(n_components=3, random_state=0).fit(X, r)
    cfg = compose((TINY,))
    path = tmp_path / "model.npz"
    gmr.save(path, {**model_metadata(cfg), "kind": "pplm", "target": "residual"})
    ff = Feedforward.load(path)
    q, qd, qdd = X[:50, :DOF], X[:50, DOF:2 * DOF], X[:50, 2 * DOF:]
    want = _rnea(q, qd, qdd) + gmr.predict(X[:50])
    np.testing.assert_allclose(ff(q, qd, qdd), want, atol=1e-8)
    np.testing.assert_allclose(ff(q[7], qd[7], qdd[7]), want[7], atol=1e-8)  # one state
    # its Eq. 6 torque alone: M̂q̈ + r̂
    np.testing.assert_allclose(ff.pplm(q, qd, qdd), _inertial(q, qdd) + gmr.predict(X[:50]),
                               atol=1e-8)


# -- trained on the simulated plants --------------------------------------------------------------
@pytest.fixture(scope="module")
def store(tmp_path_factory):
    return tmp_path_factory.mktemp("residual")


@pytest.mark.slow
def test_on_the_exact_plant_the_residual_is_noise_and_the_model_is_cad(store):
    from catalyst_cli import models

    path, X, tau = _train(store, *CUBIC, "plant=exact", "train.target=residual")
    inertial = _inertial(X[:, :DOF], X[:, 2 * DOF:])
    r = tau - inertial
    # the plant is the URDF: what is left is the measurement's (qdd from sampled states), well
    # under 1 % of the torque on every joint
    assert (_rms(r, 0) < 0.01 * _rms(tau, 0)).all(), (_rms(r, 0), _rms(tau, 0))
    model = models.load(path, compose((TINY,)))
    pred = model.predict(X)
    assert (_rms(pred - inertial, 0) < 0.01 * _rms(tau, 0)).all()
    # on the default plant (heavier links, friction, noise) the same residual is not small
    _, X_d, tau_d = _train(store, *CUBIC, "train.target=residual")
    r_d = tau_d - _inertial(X_d[:, :DOF], X_d[:, 2 * DOF:])
    assert (_rms(r_d, 0) > 0.05 * _rms(tau_d, 0)).any()


@pytest.mark.slow
def test_residual_pplm_fits_its_data_at_least_as_well_as_cad_and_evaluates(store):
    from catalyst_cli import models
    from catalyst_cli.core.mixture.gmr import PPLM

    path, X, tau = _train(store, *CUBIC, "train.target=residual")
    with np.load(path) as f:
        recorded = {k: str(f[k]) for k in ("kind", "target", "output")}
    assert recorded["kind"] == "pplm" and recorded["target"] == "residual"
    assert "tau - M_cad(q) qdd" in recorded["output"]
    # PPLM.load refuses: its GMR's raw output is r, not the compensated torque
    with pytest.raises(ValueError, match="Feedforward.load") as info:
        PPLM.load(path)
    assert "\n" not in str(info.value) and "residual" in str(info.value)
    # training-data torque RMSE: the residual PPLM at or below the CAD model alone (by hand)
    inertial = _inertial(X[:, :DOF], X[:, 2 * DOF:])
    model = models.load(path, compose((TINY,)))
    pred = model.predict(X)
    np.testing.assert_allclose(pred, inertial + _gmr(path).predict(X), atol=1e-8)
    assert _rms(tau - pred) <= _rms(tau - inertial)
    # evaluate: tau_pred and tau_ff are that compensated torque, M̂q̈ + r̂, for this target too
    code, out, err = in_process(["evaluate", *CUBIC, "train.target=residual"], store)
    assert code == 0, err
    assert "evaluate=case1 train.target=residual seed=0: built" in err  # the log names it
    series = pd.read_parquet(Path(out.split()[-1]) / "series.parquet")
    Xs = np.hstack([_columns(series, n) for n in ("q", "qd", "qdd")])
    np.testing.assert_allclose(_columns(series, "tau_pred"),
                               _inertial(Xs[:, :DOF], Xs[:, 2 * DOF:]) + _gmr(path).predict(Xs),
                               atol=1e-8)
    ref = np.hstack([_columns(series, n) for n in ("q_ref", "qd_ref", "qdd_ref")])
    np.testing.assert_allclose(_columns(series, "tau_ff"),
                               _inertial(ref[:, :DOF], ref[:, 2 * DOF:]) + _gmr(path).predict(ref),
                               atol=1e-8)


@pytest.mark.slow
def test_ls_pplm_trains_and_evaluates_end_to_end_as_ls_plus_its_gmr(store):
    from catalyst_cli import Feedforward, models

    code, out, err = in_process(["evaluate", TINY, "train.model=ls_pplm", "--quiet"], store)
    assert code == 0, err
    folder = Path(out.split()[-1])
    metrics = pd.read_parquet(folder / "metrics.parquet")
    assert np.isfinite(metrics["torque_rmse_nm"]).all()
    series = pd.read_parquet(folder / "series.parquet")
    train = json.loads((folder / "meta.json").read_text())["inputs"]["train"]
    path = store / "train" / train / "model.npz"
    with np.load(path) as f:
        assert (str(f["kind"]), str(f["target"])) == ("ls_pplm", "residual")
        assert "tau - tau_ls" in str(f["output"])
    # the two parts by hand: the LS model train.model=ls fits on the same dataset, and the GMR
    ls_path, X, tau = _train(store, TINY, "train.model=ls")
    cfg = compose((TINY,))
    ls_model = models.load(ls_path, cfg)
    Xs = np.hstack([_columns(series, n) for n in ("q", "qd", "qdd")])
    by_hand = ls_model.predict(Xs) + _gmr(path).predict(Xs)
    np.testing.assert_allclose(_columns(series, "tau_pred"), by_hand, atol=1e-8)
    model = models.load(path, cfg)
    np.testing.assert_allclose(model.predict(X), ls_model.predict(X) + _gmr(path).predict(X),
                               atol=1e-8)
    # on its training data it is at or below the LS model alone
    assert _rms(tau - model.predict(X)) <= _rms(tau - ls_model.predict(X))
    # Feedforward: the same plus the URDF's Ĉq̇ + ĝ
    ff = Feedforward.load(path)
    q, qd, qdd = Xs[:20, :DOF], Xs[:20, DOF:2 * DOF], Xs[:20, 2 * DOF:]
    np.testing.assert_allclose(ff(q, qd, qdd), by_hand[:20] + _rnea(q, qd, 0 * qdd), atol=1e-8)


# -- the keys cover what the builds load ----------------------------------------------------------
RESIDUAL_JOBS = [("train", ("trajectory=chirp", "train.target=residual")),
                 ("train", ("trajectory=chirp", "train.model=ls_pplm")),
                 ("evaluate", ("trajectory=chirp", "train.target=residual")),
                 ("evaluate", ("trajectory=chirp", "train.model=ls_pplm")),
                 ("diagnose", ("trajectory=chirp", "train.target=residual"))]


@pytest.mark.slow
def test_residual_builds_load_only_modules_in_their_keys(tmp_path):
    from test_code_coverage import _lines, _loaded, _prepare, _uncovered

    root = tmp_path / "store"
    _prepare(root, RESIDUAL_JOBS)
    builds = _loaded(root, RESIDUAL_JOBS)
    for line in _lines(RESIDUAL_JOBS):
        assert builds[line]["loaded"], line
        assert not _uncovered(builds[line]), f"{line}: loads modules its key does not cover"
    assert "catalyst_cli.models.residual" in builds[_lines(RESIDUAL_JOBS)[0]]["loaded"]


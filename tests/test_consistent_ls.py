"""train.model=ls_consistent and the LS feasibility check: the pseudo-inertia LMI on the CAD
parameters (an oracle), LS on plant=exact, a 20 s single-joint chirp on which plain LS is
physically inconsistent and the constrained fit is not, and the kind through train, evaluate and
Feedforward on the tiny pipeline."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.signal import chirp
from scipy.signal.windows import tukey

from reliability_tools import TINY, artifact_dirs, error_lines, in_process

from catalyst_cli.base_set import base_set, full_regressor, regressor
from catalyst_cli.config import compose
from catalyst_cli.configured import make_plant
from catalyst_cli.core.identification import feasibility, fit_consistent, identify

CONSISTENT = (TINY, "trajectory=cubic", "train.model=ls_consistent")


def _pseudo_inertia(t):
    """Wensing, Kim and Slotine's J from [m, h, Ixx, Ixy, Iyy, Ixz, Iyz, Izz], written out
    here apart from the package's."""
    m, hx, hy, hz, ixx, ixy, iyy, ixz, iyz, izz = t
    inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    sigma = 0.5 * np.trace(inertia) * np.eye(3) - inertia
    return np.block([[sigma, np.array([[hx], [hy], [hz]])], [np.array([[hx, hy, hz, m]])]])


@pytest.fixture(scope="module")
def exact():
    """The 3-DoF arm on plant=exact: config, regressor, base map and CAD parameters."""
    cfg = compose((TINY, "plant=exact"))
    reg = regressor(cfg)
    bm = base_set(cfg, reg, 1e-8, 1000)
    theta_cad = np.concatenate([reg.theta, np.zeros(3 * reg.dof)])
    return cfg, reg, bm, theta_cad


def test_cad_parameters_pass_the_feasibility_check(exact):
    _, reg, bm, theta_cad = exact
    check = feasibility(bm, bm.base(theta_cad), theta_cad, reg.dof, reg.dof)
    assert check.feasible and check.n_links_infeasible_closest == 0, check
    assert all(np.linalg.eigvalsh(_pseudo_inertia(theta_cad[10 * i:10 * i + 10]))[0] > 0
               for i in range(reg.dof))
    # A link with a negative mass is no physical body: its own base estimate fails the check.
    broken = theta_cad.copy()
    broken[20] = -1.0  # the third link's mass, which gravity alone identifies
    bad = feasibility(bm, bm.base(broken), theta_cad, reg.dof, reg.dof)
    assert not bad.feasible and bad.n_links_infeasible_closest >= 1, bad


def test_ls_recovers_the_cad_base_parameters_on_plant_exact(exact):
    cfg, reg, bm, theta_cad = exact
    plant = make_plant(cfg)  # plant=exact: no mismatch, no noise, no friction
    rng = np.random.default_rng(5)
    lim = {k: np.asarray(cfg.robot[k], dtype=float) for k in ("q_min", "q_max", "qd_max",
                                                               "qdd_max")}
    q = rng.uniform(lim["q_min"], lim["q_max"], (2000, 3))
    qd = rng.uniform(-lim["qd_max"], lim["qd_max"], (2000, 3))
    qdd = rng.uniform(-lim["qdd_max"], lim["qdd_max"], (2000, 3))
    tau = plant.rigid_body_model().inverse_dynamics(q, qd, qdd)  # MuJoCo's, not Pinocchio's
    W = full_regressor(reg)(q, qd, qdd)[:, :, bm.independent].reshape(-1, bm.rank)
    beta, cad = identify(W, tau, 1e-8).beta, bm.base(theta_cad)
    # CAD base values that are zero (products of inertia, friction) are compared to the largest
    scale = np.maximum(np.abs(cad), 1e-3 * np.abs(cad).max())
    assert np.max(np.abs(beta - cad) / scale) < 1e-3


@pytest.fixture(scope="module")
def chirp_fit(exact):
    """A 20 s Tukey-windowed chirp on joint 1 only (the others held), the plant's own inverse
    dynamics, measured with 0.01 N·m torque noise and small state noise."""
    cfg, reg, bm, theta_cad = exact
    dt = 1e-3
    t = np.arange(0.0, 20.0 + dt / 2, dt)
    q = np.tile([0.0, 0.3, 0.5], (t.size, 1))
    q[:, 0] += tukey(t.size, 0.1) * chirp(t, 0.1, 20.0, 1.0, phi=-90)
    qd = np.gradient(q, dt, axis=0)
    qdd = np.gradient(qd, dt, axis=0)
    tau = make_plant(cfg).rigid_body_model().inverse_dynamics(q, qd, qdd)
    rng = np.random.default_rng(0)
    noisy = [a + sd * rng.standard_normal(a.shape)
             for a, sd in ((q, 1e-5), (qd, 1e-4), (qdd, 1e-3), (tau, 1e-2))]
    W = full_regressor(reg)(*noisy[:3])[:, :, bm.independent].reshape(-1, bm.rank)
    y = noisy[3].reshape(-1)
    plain = identify(W, y, 1e-8)
    consistent = fit_consistent(W, y, bm, theta_cad, reg.dof, reg.dof, 1e-6)
    return W, y, plain, consistent


def test_on_a_single_joint_chirp_plain_ls_is_infeasible_and_the_constrained_fit_is_not(
        exact, chirp_fit):
    _, reg, bm, theta_cad = exact
    W, y, plain, consistent = chirp_fit
    assert plain.condition > 1e4
    check = feasibility(bm, plain.beta, theta_cad, reg.dof, reg.dof)
    assert not check.feasible and check.n_links_infeasible_closest >= 1, check
    assert feasibility(bm, consistent.beta, theta_cad, reg.dof, reg.dof).feasible
    theta = consistent.theta
    for i in range(reg.dof):
        assert np.linalg.eigvalsh(_pseudo_inertia(theta[10 * i:10 * i + 10]))[0] >= -1e-9
    assert np.all(theta[30:] >= -1e-9)  # armature, viscous and Coulomb friction
    np.testing.assert_allclose(consistent.beta, bm.base(theta), atol=1e-12)

    def rmse(beta):
        return float(np.sqrt(np.mean((W @ beta - y) ** 2)))

    assert rmse(consistent.beta) <= 1.10 * rmse(plain.beta)


@pytest.fixture(scope="module")
def consistent_chain(tmp_path_factory):
    root = tmp_path_factory.mktemp("consistent")
    code, out, err = in_process(["evaluate", *CONSISTENT], root)
    assert code == 0, err
    return root


def _artifact(root: Path, stage: str) -> Path:
    (path,) = [p for p in (root / stage).iterdir() if (p / "meta.json").is_file()]
    return path


@pytest.mark.slow  # the whole tiny chain: about 9 s
def test_ls_consistent_trains_evaluates_and_loads_as_a_feedforward(consistent_chain):
    import pandas as pd

    from catalyst_cli import Feedforward, ParametricModel, models

    train = _artifact(consistent_chain, "train")
    path = train / "model.npz"
    assert models.kind_of(path) == "ls_consistent"
    s = json.loads((train / "meta.json").read_text())["summary"]
    assert s["model"] == "ls_consistent" and s["weight"] in s["weights"]
    assert len(s["validation_rmse_nm"]) == len(s["weights"]) and s["holdout_rows"] > 0
    assert min(s["min_pseudo_inertia_eigenvalue"]) >= -1e-9
    assert isinstance(s["ls_feasible"], bool) and s["ls_infeasible_links_closest"] >= 0
    with np.load(path) as f:
        theta, beta = f["theta"], f["beta"]
        assert {"kind", "output", "robot", "joint_names", "units", "weight"} <= set(f.files)
    for i in range(3):
        assert np.linalg.eigvalsh(_pseudo_inertia(theta[10 * i:10 * i + 10]))[0] >= -1e-9
    ff = Feedforward.load(path)
    data = pd.read_parquet(_artifact(consistent_chain, "collect") / "dataset.parquet")
    q, qd, qdd, tau = ([data[f"{k}{j}"].to_numpy() for j in (1, 2, 3)]
                       for k in ("q", "qd", "qdd", "tau"))
    q, qd, qdd, tau = (np.stack(a, axis=1) for a in (q, qd, qdd, tau))
    # The kind predicts the compensated torque, like every kind; Feedforward adds Ĉq̇ + ĝ.
    pred = ParametricModel.load(path).predict(np.hstack([q, qd, qdd]))
    np.testing.assert_allclose(ff.pplm(q, qd, qdd), pred)
    np.testing.assert_allclose(ff(q, qd, qdd), pred + ff.bias(q, qd))
    assert np.sqrt(np.mean((pred - tau) ** 2)) < 0.1
    assert beta.shape == (s["n_base"],)
    ev = json.loads((_artifact(consistent_chain, "evaluate") / "meta.json").read_text())
    assert np.isfinite(ev["summary"]["torque_nrmse"])


@pytest.mark.slow
def test_ls_summary_reports_the_feasibility_of_its_estimate(consistent_chain):
    # the consistent chain's collected dataset, cached: only the LS fit is built
    code, out, err = in_process(["train", TINY, "trajectory=cubic", "train.model=ls"],
                                consistent_chain)
    assert code == 0, err
    (train,) = [p for p in (consistent_chain / "train").iterdir() if (p / "meta.json").is_file()
                and json.loads((p / "meta.json").read_text())["summary"]["model"] == "ls"]
    s = json.loads((train / "meta.json").read_text())["summary"]
    assert isinstance(s["ls_feasible"], bool) and s["ls_feasibility_status"]
    assert s["ls_infeasible_links_closest"] in range(4)


@pytest.mark.parametrize("override,fragment", [
    ("train.consistent_weights=[]", "train.consistent_weights"),
    ("train.consistent_weights=[0.0]", "train.consistent_weights"),
    ("train.consistent_holdout=1.5", "train.consistent_holdout"),
])
def test_ls_consistent_bad_input_is_one_line_and_writes_no_model(override, fragment, tmp_path):
    code, out, err = in_process(["train", *CONSISTENT, override], tmp_path / "out")
    assert code == 2, err
    assert len(error_lines(err)) == 1 and fragment in err and "Traceback" not in err, err
    assert not [d for d in artifact_dirs(tmp_path / "out") if d[0] == "train"]


def test_the_python_api_does_not_import_cvxpy():
    code = ("import sys, catalyst_cli; from catalyst_cli import ParametricModel, Feedforward; "
            "import catalyst_cli.models.ls_consistent, catalyst_cli.core.identification; "
            "print('cvxpy' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "False"


@pytest.mark.slow  # a tiny extended report of one dataset, plant and case
def test_the_models_table_has_consistent_ls_rows(tmp_path):
    import pandas as pd

    code, out, err = in_process(["reproduce", TINY, "report=extended", "models.datasets=[cubic]",
                                 "models.beyond_paper=[]", "models.plants=[default]",
                                 "models.cases=[case1]", "table.datasets=[cubic]", "--quiet"],
                                tmp_path)
    assert code == 0, err
    (report,) = [p for p in (tmp_path / "report").iterdir() if p.name.startswith("tiny-ext")]
    table = pd.read_csv(report / "models.csv", keep_default_na=False)
    assert {"pplm", "ls", "ls_consistent"} <= set(table["model"])
    row = table[table["model"] == "ls_consistent"].iloc[0]
    assert row["dataset"] == "cubic" and np.isfinite(row["torque_rmse_nm"])
    ident = pd.read_csv(report / "identification.csv")
    assert ident["ls_feasible"].notna().all()
    text = (report / "REPORT.md").read_text()
    assert "LS physical consistency, plant=default (" in text
    assert "| LS, physically consistent |" in text  # its label, not the config name


def test_the_solvers_own_blas_leaves_the_machine_record_and_keys_alone():
    """cvxpy loads SCS, whose wheel brings an OpenBLAS of its own (0.3.15, another kernel). It
    computes none of our numbers, so loading it must not change the machine record, the keys'
    machine factors, or the worker check against the driver (which once refused every worker of
    a driver that had loaded cvxpy)."""
    code = ("import json; from catalyst_cli.store import machine; "
            "before = machine.blas_libraries(); import cvxpy; "
            "print(json.dumps([before, machine.blas_libraries()]))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    before, after = json.loads(out)
    assert before == after and before, (before, after)

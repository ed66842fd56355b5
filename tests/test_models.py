"""The models table: the CAD-only and oracle feedforwards, and the extended report of
`catalyst reproduce report=extended` at tiny sizes (experiment=extended at the paper's)."""

from __future__ import annotations

import json

import mujoco
import numpy as np
import pandas as pd
import pytest

from reliability_tools import TINY, artifact_dirs, error_lines, in_process

from catalyst_cli.config import compose, resolve_path
from catalyst_cli.sim import Plant, PlantSpec, RobotModel
from catalyst_cli.sim.oracle import plant_inverse_dynamics
from catalyst_cli.configured import plain

# Two cheap datasets and one seed keep the tiny extended reproduction well under a minute.
EXTENDED = (TINY, "report=extended", "models.datasets=[cubic,chirp]", "models.beyond_paper=[]",
            "models.models=[pplm,pplm@residual,ls,ls_pplm]",  # consistent LS: test_consistent_ls.py
            "table.datasets=[cubic,chirp]")  # the diagnostics section's datasets


def _plant(*overrides) -> Plant:
    cfg = compose(overrides)
    return Plant(resolve_path(cfg.robot.mjcf), PlantSpec.from_dict(plain(cfg.plant)))


def _states(n, seed=1):
    rng = np.random.default_rng(seed)
    # |q̇| >= 0.5 rad/s: MuJoCo's soft Coulomb constraint is saturated there (f_c sign q̇)
    qd = rng.uniform(0.5, 2.0, (n, 3)) * rng.choice([-1, 1], (n, 3))
    return rng.uniform(-1, 1, (n, 3)), qd, rng.uniform(-5, 5, (n, 3))


@pytest.mark.parametrize("plant", ["default", "realistic"])
def test_oracle_torque_drives_mujoco_forward_dynamics_to_the_asked_acceleration(plant):
    # The oracle's torque, applied to the plant as the simulation applies it (ctrl, and the
    # realistic effects through qfrc_applied at that ctrl), gives back q̈ in MuJoCo's own forward
    # dynamics (its damping, armature and frictionloss constraint).
    p = _plant(f"plant={plant}")
    q, qd, qdd = _states(40)
    tau = plant_inverse_dynamics(p, q, qd, qdd)
    m, d = p.model, p.data
    for i in range(len(q)):
        d.qpos[:], d.qvel[:], d.ctrl[:] = q[i], qd[i], tau[i]
        d.qfrc_applied[:] = -p.spec.effect_torque(q[i], qd[i], tau[i])
        mujoco.mj_forward(m, d)
        np.testing.assert_allclose(d.qacc, qdd[i], atol=1e-8)


def test_oracle_on_the_exact_plant_is_the_cad_model():
    # plant=exact is the CAD model (no mismatch, no friction): the MJCF's inverse dynamics must
    # equal the URDF's, an independent file of the same arm.
    cfg = compose(("plant=exact",))
    q, qd, qdd = _states(30)
    cad = RobotModel.from_file(resolve_path(cfg.robot.urdf))
    np.testing.assert_allclose(plant_inverse_dynamics(_plant("plant=exact"), q, qd, qdd),
                               cad.inverse_dynamics(q, qd, qdd), atol=1e-9)


@pytest.fixture(scope="module")
def extended(tmp_path_factory):
    root = tmp_path_factory.mktemp("extended")
    code, out, err = in_process(["reproduce", *EXTENDED, "--quiet"], root)
    assert code == 0, err
    report = (root / "report" / "latest").resolve()
    return root, report, out


def test_extended_report_has_every_model_once_per_plant(extended):
    root, report, out = extended
    assert report.name.startswith("tiny-extended-yaw_pitch_pitch-")
    assert out.strip().splitlines()[-1].startswith("models ")
    table = pd.read_csv(report / "models.csv", keep_default_na=False)
    assert set(table["plant"]) == {"default", "realistic"}
    assert set(table["case"]) == {"case1", "case2"}
    rows = set(zip(table["model"], table["target"], table["dataset"]))
    learned = {("pplm", "paper"), ("pplm", "residual"), ("ls", "paper"), ("ls_pplm", "residual")}
    assert rows == {(m, t, d) for m, t in learned for d in ("cubic", "chirp")} | {
        ("cad", "-", "-"), ("oracle", "-", "-")}
    assert len(table) == 2 * 2 * len(rows)  # each row once per plant and case
    # The oracle is the plant's own inverse dynamics, the CAD-only row lacks the plant's heavier
    # links, payload, armature and friction: on plant=default its torque error must be lower.
    d = table[(table["plant"] == "default") & (table["dataset"] == "-")].set_index(["case", "model"])
    for case in ("case1", "case2"):
        assert d.at[(case, "oracle"), "torque_error"] < d.at[(case, "cad"), "torque_error"]
        assert d.at[(case, "oracle"), "torque_rmse_nm"] < d.at[(case, "cad"), "torque_rmse_nm"]
    text = (report / "REPORT.md").read_text()
    assert "CAD only (floor)" in text and "Oracle" in text and "condition number" in text
    # the support diagnostics (beyond the paper, so in this report): 2 x 2 x 1 diagnoses
    assert "## Support diagnostics" in text and "Spearman" in text
    assert set(pd.read_csv(report / "diagnostics.csv")["dataset"]) == {"cubic", "chirp"}
    assert sum(stage == "diagnose" for stage, _ in artifact_dirs(root)) == 4


def test_extended_pairs_fill_model_and_plant(extended):
    _, report, _ = extended
    pairs = pd.read_csv(report / "pairs.csv")
    assert not pairs[["model", "plant"]].isna().any().any()
    assert list(pairs.columns[3:5]) == ["model", "target"]
    within = pairs[~pairs["model"].str.contains("-")]
    assert set(zip(within["model"], within["target"])) == {
        ("pplm", "paper"), ("pplm", "residual"), ("ls", "paper"), ("ls_pplm", "residual")}
    assert set(pairs["plant"]) == {"default", "realistic"}
    assert set(zip(within["baseline"], within["dataset"])) == {("cubic", "chirp")}
    # every learned row against CAD only, and every one but LS against LS, on its own dataset
    across = pairs[pairs["model"].str.contains("-")]
    assert (across["baseline"] == across["dataset"]).all()
    assert set(zip(across["model"], across["target"])) == {
        ("pplm-cad", "paper"), ("pplm-cad", "residual"), ("ls-cad", "paper"),
        ("ls_pplm-cad", "residual"), ("pplm-ls", "paper"), ("pplm-ls", "residual"),
        ("ls_pplm-ls", "residual")}
    assert set(across["dataset"]) == {"cubic", "chirp"}
    assert {"torque_rmse_nm", "torque_error_fixed"} <= set(across["metric"])


def test_prior_pairs_are_the_differences_of_the_models_table(extended):
    # An independent reading: with one seed the paired difference is the difference of the two
    # rows' means in models.csv (each the mean over the same references).
    _, report, _ = extended
    table = pd.read_csv(report / "models.csv", keep_default_na=False)
    pairs = pd.read_csv(report / "pairs.csv")
    t = table.set_index(["plant", "case", "model", "target", "dataset"])
    p = pairs[(pairs["model"] == "pplm-cad") & (pairs["metric"] == "torque_rmse_nm")]
    assert len(p) == 2 * 2 * 2 * 2  # plants x cases x targets x datasets
    for r in p.itertuples():
        mine = t.at[(r.plant, r.case, "pplm", r.target, r.dataset), "torque_rmse_nm"]
        cad = t.at[(r.plant, r.case, "cad", "-", "-"), "torque_rmse_nm"]
        assert r.mean_diff == pytest.approx(mine - cad, rel=1e-9, abs=1e-12)


def test_datasets_are_picked_on_validation_references(extended):
    _, report, _ = extended
    scores = pd.read_csv(report / "validation.csv")
    picks = pd.read_csv(report / "picks.csv")
    # the default picks: the residual learners on plant=realistic, among both datasets
    assert set(zip(scores["plant"], scores["model"])) == {("realistic", "pplm@residual"),
                                                          ("realistic", "ls_pplm")}
    for r in picks[picks["among"] == "all"].itertuples():
        s = scores[(scores["plant"] == r.plant) & (scores["model"] == r.model)]
        assert r.dataset == s.loc[s["score"].idxmin(), "dataset"]
    # validation references are not the test ones: the scores differ from models.csv's
    table = pd.read_csv(report / "models.csv", keep_default_na=False)
    t = table[(table["plant"] == "realistic") & (table["model"] == "pplm")
              & (table["target"] == "residual")].set_index(["dataset", "case"])
    v = scores[scores["model"] == "pplm@residual"].set_index("dataset")
    assert all(v.at[d, "case1"] != t.at[(d, "case1"), "torque_rmse_nm"] for d in v.index)
    assert "picked on the validation references" in (report / "REPORT.md").read_text()


def test_extended_reports_identification_quality(extended):
    root, report, _ = extended
    ident = pd.read_csv(report / "identification.csv")
    assert set(ident["plant"]) == {"default", "realistic"}
    assert set(ident.groupby(["plant", "dataset"])["parameter"].nunique()) == {22}
    assert (ident["condition"] >= 1).all() and (ident["rel_std_pct"] >= 0).all()


def test_fixed_models_need_no_training_data(extended):
    root, _, _ = extended
    metas = [json.loads((root / "train" / key / "meta.json").read_text())
             for stage, key in artifact_dirs(root) if stage == "train"]
    fixed = [m for m in metas if m["config"]["train"].get("model") in ("cad", "oracle")]
    # One artifact per plant for the oracle, one in all for CAD: no inputs, no seed in the key.
    assert sorted(m["config"]["train"]["model"] for m in fixed) == ["cad", "oracle", "oracle"]
    assert all(m["inputs"] == {} for m in fixed)


@pytest.mark.parametrize("override,fragment", [
    ("train.model=foo", "train.model"),
    ("+plant.backlash=0.1", "plant.backlash"),
    ("plant.frictionloss=-0.05", "plant.frictionloss"),
    ("plant.sigmoid_phi2=-8", "sigmoid_phi"),
    ("models.models=[pplm,foo]", "models.models"),
    ("models.fixed=[cad,foo]", "models.fixed"),
    ("models.plants=[default,nope]", "plant=nope"),
    ("report=foo", "report"),
    ("plant=realistic", "models.plants"),
    ("train.model=ls", "models.models"),
], ids=["unknown-model", "unknown-plant-effect", "negative-friction", "negative-sigmoid",
        "unknown-learned-model", "unknown-fixed-model", "unknown-plant", "unknown-report",
        "plant-set-per-artifact", "model-set-per-artifact"])
def test_extended_bad_input_is_one_error_line_and_writes_nothing(override, fragment, tmp_path):
    code, out, err = in_process(["reproduce", *EXTENDED, override], tmp_path / "out")
    assert code == 2, err
    assert len(error_lines(err)) == 1 and fragment in err and "Traceback" not in err, err
    assert not [p for p in (tmp_path / "out").glob("*/*") if p.is_dir()]  # any stage's folder

"""The regime map (report=regimes): the crossover against CAD only on hand-made per-seed
frames, Holm's correction in the verdict tables and the summary, the CSV columns, the figure
check, the config, the build count of a planned graph, and (slow) a tiny `catalyst reproduce
report=regimes`."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from figure_layout import drawn_ticks, layout_problems
from reliability_tools import TINY, in_process
from scipy import stats

from catalyst_cli.config.compose import compose
from catalyst_cli.errors import BadInput
from catalyst_cli.pipeline.runner import Runner
from catalyst_cli.report import fig_regimes
from catalyst_cli.report import regimes as report
from catalyst_cli.reproduce import ORDER, plan, target_job
from catalyst_cli.stages import regimes as stage
from catalyst_cli.store import Store

NOISE = np.array([-0.01, 0.01, -0.02, 0.02, 0.0])  # per-seed noise of a paired difference
LEVELS = [0, 1, 3, 10]


def _per_seed(means: dict, levels=LEVELS, failed=()) -> pd.DataFrame:
    """Per-seed rows: CAD only at 1.0 (+ a seed effect) on every level, and each row of
    ``means`` (dataset -> mean difference to CAD per level) on top of it; ``failed``: (dataset,
    level, seed) marked as a failed run."""
    rows = []
    for i, level in enumerate(levels):
        for s in range(len(NOISE)):
            cad = 1.0 + 0.3 * s
            rows.append({"level": level, "model": "cad", "target": "-", "dataset": "-",
                         "case": "case1", "seed": s, "torque_rmse_nm": cad, "failed": False})
            for d, mu in means.items():
                rows.append({"level": level, "model": "pplm", "target": "paper", "dataset": d,
                             "case": "case1", "seed": s,
                             "torque_rmse_nm": cad + mu[i] + NOISE[s],
                             "failed": (d, level, s) in failed})
    return pd.DataFrame(rows)


def test_the_crossover_is_the_first_level_separated_below_from_there_on():
    ps = _per_seed({
        "late": [-0.5, -0.5, 0.0, -0.5],   # separated at 0 and 1, not at 3: from 10 only
        "from3": [0.0, 0.5, -0.5, -0.3],   # above CAD at 1, below from 3
        "never": [-0.5, -0.5, -0.5, 0.5],  # above at the highest level: never
        "all": [-0.4, -0.4, -0.4, -0.4],
    }, failed={("from3", 3, 4)})
    cross = report.crossover(ps, "mismatch", LEVELS)
    assert list(cross.columns) == ["axis", "model", "target", "dataset", "case",
                                   "crossover_level", "mean_diff", "ci_low", "ci_high",
                                   "n_seeds", "separated_levels"]
    cross = cross.set_index("dataset")
    assert cross.at["late", "crossover_level"] == "10"
    assert cross.at["late", "separated_levels"] == "0;1;10"
    assert cross.at["from3", "crossover_level"] == "3"
    assert cross.at["never", "crossover_level"] == report.NEVER
    assert cross.at["all", "crossover_level"] == "0"
    # the difference at the crossover level: the failed seed is left out of the pair
    diff = -0.5 + NOISE[:4]
    half = stats.t.ppf(0.975, 3) * diff.std(ddof=1) / 2
    assert cross.at["from3", "n_seeds"] == 4
    assert cross.at["from3", "mean_diff"] == pytest.approx(diff.mean())
    assert cross.at["from3", "ci_high"] == pytest.approx(diff.mean() + half)
    # none: the highest level's difference, with all five seeds
    assert cross.at["never", "mean_diff"] == pytest.approx(0.5 + NOISE.mean())
    assert cross.at["never", "n_seeds"] == 5


def test_the_crossover_needs_two_seeds():
    ps = _per_seed({"one": [-0.5] * 4})
    cross = report.crossover(ps[ps["seed"] == 0], "payload", LEVELS)
    assert cross["crossover_level"].tolist() == [report.NEVER]
    assert np.isnan(cross["ci_low"].iloc[0])


# each dataset's own per-seed noise (cubic none), so no paired difference is constant
SPREAD = {"catalyst": NOISE, "chirp": np.roll(NOISE, 2), "cubic": np.zeros(5)}


def _point_rows(effects: dict, n=5) -> pd.DataFrame:
    """One point's per-seed rows: (case, model) -> dataset -> mean torque RMSE."""
    rows = []
    for (case, model), by in effects.items():
        for d, mu in by.items():
            for s in range(n):
                rows.append({"point": "paper", "case": case, "model": model, "target": "paper",
                             "dataset": d, "seed": s, "failed": False,
                             "torque_rmse_nm": 1.0 + 0.3 * s + mu + SPREAD[d][s]})
    return pd.DataFrame(rows)


def _holm(p):
    """Holm's adjusted p, written out: the i-th smallest times (m - i), then the running max."""
    order = sorted(range(len(p)), key=lambda i: p[i])
    out, running = [0.0] * len(p), 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, p[i] * (len(p) - rank)))
        out[i] = running
    return out


def test_verdicts_are_holm_corrected_within_their_table_and_only_those_reach_the_summary():
    ps = _point_rows({
        ("case1", "pplm"): {"catalyst": -0.3, "chirp": 0.0, "cubic": 0.1},   # catalyst best
        ("case1", "ls"): {"catalyst": 0.023, "chirp": 0.2, "cubic": 0.0},   # p about 0.03
        ("case2", "pplm"): {"catalyst": 0.5, "chirp": 0.0, "cubic": 0.2},   # catalyst worse
        ("case2", "ls"): {"catalyst": 0.0, "chirp": 0.3, "cubic": 0.001},   # not separated
    })
    table = report.verdict_table(ps, "paper", ["catalyst"])
    assert len(table) == 4
    best = dict(zip(zip(table["case"], table["model"]), table["best"]))
    assert best == {("case1", "pplm"): "catalyst", ("case1", "ls"): "cubic",
                    ("case2", "pplm"): "chirp", ("case2", "ls"): "catalyst"}
    against = dict(zip(zip(table["case"], table["model"]), table["against"]))
    assert against[("case1", "pplm")] == "chirp"  # the best other design
    assert against[("case2", "ls")] == "cubic"
    raw = []
    for r in table.itertuples():
        a = ps[(ps.case == r.case) & (ps.model == r.model) & (ps.dataset == r.dataset)]
        b = ps[(ps.case == r.case) & (ps.model == r.model) & (ps.dataset == r.against)]
        raw.append(stats.ttest_rel(a["torque_rmse_nm"], b["torque_rmse_nm"]).pvalue)
    assert table["p"].to_numpy() == pytest.approx(raw)
    assert table["p_holm"].to_numpy() == pytest.approx(_holm(raw))
    ls1 = table[(table.case == "case1") & (table.model == "ls")].iloc[0]
    assert ls1.p < 0.05 < ls1.p_holm and not ls1.separated  # separated only uncorrected
    verdict = dict(zip(zip(table["case"], table["model"]), table["verdict"]))
    assert verdict[("case1", "pplm")] == "lower" and verdict[("case2", "pplm")] == "higher"
    md = report.verdict_markdown(table, "paper", "the paper point")
    assert "4 comparisons; chance alone would give 0.20 false separations" in md
    summary = report.summary_markdown(table, {"paper": "the paper point"})
    cited = [line for line in summary.splitlines() if line.startswith("| the paper point")]
    assert len(cited) == 2  # the two that hold under Holm's correction, n on each
    assert all(line.split("|")[6].strip() == "5" for line in cited)
    assert "separated below the best other design in 1 comparison" in summary


def _metrics(points, levels_of_point, seeds=(0, 1, 2)) -> pd.DataFrame:
    """Evaluate metric rows of every point x row x dataset x seed x reference x joint."""
    rng = np.random.default_rng(0)
    rows = []
    for p in points:
        for model, datasets in (("pplm", ("catalyst", "cubic")), ("ls", ("catalyst", "cubic")),
                                ("cad", ("-",))):
            for d in datasets:
                for s in seeds:
                    for ref in range(2):
                        for j in range(3):
                            e = 1.0 + levels_of_point[p] + rng.uniform(0, 0.1)
                            rows.append({"point": p, "model": model, "dataset": d,
                                         "case": "case1", "seed": s, "fit": 0,
                                         "reference": ref, "joint": j, "torque_nrmse": e / 10,
                                         "tracking_nrmse": 0.01 * e, "c_fb_pct": 40 + e,
                                         "torque_rmse_nm": e, "fb_rms_nm": e,
                                         "torque_nrmse_fixed": e / 5, "torque_range_fixed": 2.0,
                                         "status": "ok"})
    return pd.DataFrame(rows)


AXIS = {"name": "payload", "key": "plant.payload_mass", "column": "payload_mass",
        "levels": [0.05, 0.5, 1.0], "paper": 0.05, "side": False, "spacing": "value",
        "datasets": ["catalyst", "cubic"],
        "points": {"0.05": "paper", "0.5": "payload=0.5", "1": "payload=1"}}


def test_the_axis_csv_has_the_interface_columns_and_reads_the_paper_point_at_its_level():
    m = _metrics(["paper", "payload=0.5", "payload=1"],
                 {"paper": 0.0, "payload=0.5": 1.0, "payload=1": 2.0})
    summary = report.point_summary(m, {p: [1, 2] for p in m["point"].unique()})
    table = report.axis_table(summary, AXIS)
    metrics = list(report.METRICS)
    assert list(table.columns[:len(report.AXIS_HEAD) + 2 * len(metrics) + 1]) == [
        *report.AXIS_HEAD, *metrics, *(f"{c}_std" for c in metrics), "payload_mass"]
    assert len(table) == 3 * 5  # levels x (2 datasets x 2 learners + CAD only)
    paper = table[table["level"] == "0.05"]
    assert set(paper["payload_mass"]) == {0.05} and (paper["n_seeds"] == 3).all()
    assert paper["torque_rmse_nm"].between(1.0, 1.1).all()  # the paper point's rows
    assert table[table["level"] == "1"]["torque_rmse_nm"].between(3.0, 3.1).all()
    assert set(zip(table["model"], table["target"])) == {("pplm", "paper"), ("ls", "paper"),
                                                         ("cad", "-")}


def test_the_axis_tables_name_the_noted_levels_and_the_paper_level_wins():
    m = _metrics(["paper", "payload=0.5", "payload=1"],
                 {"paper": 0.0, "payload=0.5": 1.0, "payload=1": 2.0})
    table = report.axis_table(report.point_summary(m, {p: [1, 2] for p in m["point"].unique()}),
                              AXIS)
    axis = {**AXIS, "notes": {"0.5": "half", "0.05": "ignored", "7": "not run"}}
    head = next(line for line in report.axis_markdown(table, axis, ["case1"]).splitlines()
                if line.startswith("| Training data"))
    assert head.split(" | ")[2:] == ["0.05 (paper)", "0.5 (half)", "1 |"]


def test_a_design_never_collected_reads_as_such_in_the_tables_and_the_verdicts():
    m = _metrics(["paper"], {"paper": 0.0})
    lost = m["dataset"] == "catalyst"
    m.loc[lost, "status"] = "not_collected"
    m.loc[lost, [c for c in m.columns if c.endswith(("_nrmse", "_nm", "_pct", "_fixed"))]] = \
        np.nan
    ps = report.point_per_seed(m, {"paper": [1, 2]})
    why = report.unusable(ps, ["catalyst"])
    assert why == {"catalyst": "the training run diverged in collection on 3 of 3 seeds, so no "
                               "model was trained"}
    assert report.unusable(ps, ["cubic"]) == {}
    axis = {**AXIS, "levels": [0.05], "points": {"0.05": "paper"}}
    table = report.axis_table(report.point_summary(m, {"paper": [1, 2]}), axis)
    text = report.axis_markdown(table, axis, ["case1"])
    assert "| (Proposed) CATALYST | PPLM | no usable run (6 not collected of 6 runs) |" in text
    assert "nan" not in text
    verdicts = report.verdict_markdown(report.verdict_table(ps, "paper", ["catalyst"]), "paper",
                                       "the paper point", why)
    assert "CATALYST has no usable run: the training run diverged in collection" in verdicts


def test_a_crossover_through_a_level_without_a_usable_run_is_not_established():
    m = _metrics(["paper", "payload=0.5", "payload=1"],
                 {"paper": 0.0, "payload=0.5": 1.0, "payload=1": 2.0})
    fixed = m["model"] == "cad"
    m.loc[fixed, "torque_rmse_nm"] += 5.0  # every learned row is far below CAD only
    lost = (m["dataset"] == "catalyst") & (m["point"] == "payload=1")
    m.loc[lost, "status"] = "not_collected"
    ps = report.point_per_seed(m, {p: [1, 2] for p in m["point"].unique()})
    cross = report.crossover(report.axis_per_seed(ps, AXIS), "payload", AXIS["levels"])
    level = dict(zip(zip(cross["model"], cross["dataset"]), cross["crossover_level"]))
    assert level[("pplm", "cubic")] == "0.05"
    assert level[("pplm", "catalyst")] == "not established: no usable run at 1"
    row = cross[(cross["model"] == "pplm") & (cross["dataset"] == "catalyst")].iloc[0]
    assert row["n_seeds"] == 3 and row["mean_diff"] < 0  # read at 0.5, its highest usable level


def test_rows_per_free_mixture_parameter_are_reported_where_they_move():
    # C = 2 in D = 4: 1 weight, 2 x 4 means, 2 x 10 covariance entries
    assert report.mixture_parameters(2, 4) == 29
    assert report.rows_per_parameter(290, 2, 4) == 10.0
    m = _metrics(["paper", "payload=0.5", "payload=1"],
                 {"paper": 0.0, "payload=0.5": 1.0, "payload=1": 2.0})
    summary = report.point_summary(m, {p: [1, 2] for p in m["point"].unique()})
    size = {"paper": 100.0, "payload=0.5": 50.0, "payload=1": 25.0}
    summary["rows_per_parameter"] = [size[p] if mo == "pplm" else np.nan
                                     for p, mo in zip(summary["point"], summary["model"])]
    table = report.axis_table(summary, AXIS)
    assert table.columns[-1] == "rows_per_parameter"
    text = report.axis_markdown(table, AXIS, ["case1"])
    assert "(Proposed) CATALYST, PPLM: 0.05: 100, 0.5: 50, 1: 25" in text
    summary["rows_per_parameter"] = np.where(summary["model"] == "pplm", 100.0, np.nan)
    text = report.axis_markdown(report.axis_table(summary, AXIS), AXIS, ["case1"])
    assert "rows per free mixture parameter" not in text  # the same at every level


@pytest.mark.parametrize("axis", [
    {**AXIS, "levels": [0, 1, 3, 10], "points": {"0": "paper", "1": "p1", "3": "p3",
                                                 "10": "p10"}, "paper": 0},
    {**AXIS, "key": "sensing", "levels": ["gaussian", "encoder"], "spacing": "even",
     "points": {"gaussian": "paper", "encoder": "p1"}, "paper": "gaussian"}],
    ids=["integer_levels", "named_levels"])
def test_the_axis_figure_keeps_its_labels_on_the_canvas_and_ticks_at_the_levels(axis):
    pts = list(axis["points"].values())
    m = _metrics(pts, {p: float(i) for i, p in enumerate(pts)})
    table = report.axis_table(report.point_summary(m, {p: [1, 2] for p in pts}), axis)
    fig, caption = fig_regimes.axis_figure(table, axis, ["case1"])
    assert layout_problems(fig) == []
    assert "95 % t bands over n = 3 seeds" in caption
    for ax in fig.axes:
        ticks = drawn_ticks(ax.xaxis)
        assert len(ticks) == len(axis["levels"]) and np.all(ticks == np.round(ticks))
        labels = [t.get_text() for t in ax.xaxis.get_ticklabels()]
        assert labels == [report.level_text(v) for v in axis["levels"]]


# -- the config ----------------------------------------------------------------------------------

def test_the_small_grid_shares_one_paper_point_across_its_axes():
    cfg = compose(("experiment=regimes_small",))
    assert cfg.report == "regimes" and list(cfg.seeds) == [0, 1, 2]
    pts = stage.points(cfg)
    # mismatch {0, 1, 3, 10}, payload {0.05, 1}, sensing {gaussian, encoder}, budget {30, 180},
    # gain {0.3, 1}: the paper levels are one point, built with no axis override
    assert list(pts) == ["paper", "mismatch=0", "mismatch=3", "mismatch=10", "payload=1",
                         "sensing=encoder", "budget=30", "gain=0.3"]
    assert pts["paper"].overrides == ()
    assert pts["sensing=encoder"].overrides == ("sensing=encoder",)
    assert pts["budget=30"].overrides == ("trajectory.t_fin=30",)
    specs = {a["name"]: a for a in stage.axis_specs(cfg)}
    assert {a["points"][report.level_text(a["paper"])] for a in specs.values()} == {"paper"}
    assert specs["mismatch"]["column"] == "mismatch_scale"
    full = compose(("experiment=regimes",))
    assert list(full.seeds) == [0, 1, 2, 3, 4] and full.train.n_fits == 1
    assert "fourier_optimal" in stage.points(full)["paper"].datasets
    assert "fourier_optimal" not in stage.points(full)["mismatch=3"].datasets


@pytest.mark.parametrize("override, message", [
    ("regimes.axes.payload.paper=0.3", "regimes.axes.payload.paper=0.3"),
    ("regimes.axes.payload.levels=[0.5,0.05]", "numeric levels must increase"),
    ("regimes.run=[payloud]", "did you mean payload"),
    ("regimes.fixed=[oracle]", "must hold cad"),
    ("regimes.axes.sensing.spacing=value", "need spacing=even"),
])
def test_a_bad_regimes_section_is_refused_naming_the_key(override, message):
    with pytest.raises(BadInput, match=message):
        compose(("report=regimes", override))


def test_the_paper_point_must_be_the_base_configuration():
    cfg = compose((TINY, "report=regimes", "regimes.run=[payload]",
                   "plant.payload_mass=0.25"))
    with pytest.raises(BadInput, match="the base configuration, which has "
                                       "plant.payload_mass=0.25"):
        stage.check_paper_point(cfg)


# -- the build count -----------------------------------------------------------------------------

KP_AXIS = ("+regimes.axes.kp={key:evaluate.kp,levels:[100.0,225.0],paper:225.0,overrides:{},"
           "fixed:[],datasets:null,side:false,spacing:value}")
SMALL = (TINY, "report=regimes", "seeds=[0,1]", "regimes.run=[payload,budget,kp]", KP_AXIS,
         "regimes.axes.payload.levels=[0.05,0.5]", "regimes.axes.budget.levels=[2.0,4.0]",
         "regimes.axes.budget.paper=4.0", "regimes.datasets=[catalyst,cubic]",
         "regimes.paper_datasets=[]", "regimes.family=[catalyst]", "regimes.models=[pplm,ls]",
         "regimes.fixed=[cad]", "regimes.cases=[case1]")


@pytest.mark.slow  # planning keys some 90 jobs: about 15 s
def test_a_planned_regime_graph_builds_each_shared_artifact_once(tmp_path):
    runner = Runner(Store(tmp_path))
    target = target_job(SMALL, runner)
    assert target.stage == "regimes"
    waves = plan(runner, target)
    counts = {s: len(waves[s]) for s in ORDER if waves[s]}
    # points: paper (payload 0.05, 4 s), payload=0.5, budget=2 (s of data), kp=100 (evaluate)
    seeds, datasets, learners = 2, 2, 2
    assert counts["stage1"] == 1  # one robot
    assert counts["stage2"] == seeds * datasets * 2  # per seed, dataset and length
    collects = seeds * datasets * 3  # per seed, dataset, length and plant: kp adds none
    assert counts["collect"] == collects
    trains = [runner.cfg(j).train.model for j in waves["train"].values()]
    assert trains.count("pplm") == trains.count("ls") == collects  # per collect and learner
    # evaluate: every point x learned row, CAD only per plant and gain (the data's length is
    # no input of CAD only)
    assert counts["evaluate"] == 4 * datasets * learners * seeds + 3 * seeds
    assert counts["regimes"] == 1
    inputs = runner.inputs(target)
    paper = {runner.key(j) for n, j in inputs.items() if n.startswith("evaluate:paper:")}
    kp = [j for n, j in inputs.items() if n.startswith("evaluate:kp=100:")]
    assert len(kp) == datasets * learners * seeds + seeds and not {runner.key(j)
                                                                   for j in kp} & paper
    # the gain point's evaluations stand on the paper point's train artifacts
    ups = {runner.key(u) for j in kp for u in runner.inputs(j).values()}
    paper_ups = {runner.key(u) for n, j in inputs.items() if n.startswith("evaluate:paper:")
                 for u in runner.inputs(j).values()}
    assert ups <= paper_ups


@pytest.mark.slow  # planning keys 794 jobs: well over 30 s
def test_regimes_small_builds_each_artifact_once_by_the_sharing_rule(tmp_path):
    """experiment=regimes_small as it ships, planned (nothing built), its builds counted stage by
    stage against the sharing rule: Stage 1 once per robot, Stage 2 per seed, dataset and
    length, collect per seed, dataset, length, plant and sensing, train per collect and learner
    (the fixed models: CAD once, the oracle per plant), and the gain point rebuilding only
    evaluate."""
    runner = Runner(Store(tmp_path))
    cfg = compose(("experiment=regimes_small",))
    seeds, datasets = len(cfg.seeds), len(cfg.regimes.datasets)
    learned, cases = len(cfg.regimes.models), len(cfg.regimes.cases)
    pts = stage.points(cfg)
    lengths = len(cfg.regimes.axes.budget.levels)
    # the (plant, sensing, length) combinations that collect: every point but the gain's
    collected = [p for p in pts if not p.startswith("gain=")]
    plants = [p for p in pts if p == "paper" or p.startswith(("mismatch=", "payload="))]
    waves = plan(runner, target_job(("experiment=regimes_small",), runner))
    counts = {s: len(waves[s]) for s in ORDER if waves[s]}
    assert counts["stage1"] == 1
    assert counts["stage2"] == seeds * datasets * lengths
    assert counts["collect"] == seeds * datasets * len(collected)
    trains = [runner.cfg(j).train.model for j in waves["train"].values()]
    assert len(trains) == learned * counts["collect"] + 1 + len(plants)
    assert trains.count("cad") == 1 and trains.count("oracle") == len(plants)
    # evaluate: every point's learned rows; CAD only and the oracle per point except the
    # budget's, whose fixed models read no data and so are the paper point's
    fixed_points = [p for p in pts if not p.startswith("budget=")]
    assert counts["evaluate"] == cases * seeds * (len(pts) * datasets * learned
                                                  + 2 * len(fixed_points))
    assert counts["regimes"] == 1
    assert sum(counts.values()) == 794  # docs/interface.md states it


def test_an_axis_that_does_not_run_stays_out_of_the_key():
    base = (TINY, "report=regimes", "regimes.run=[payload]")
    config = stage.STAGE.config(compose(base))
    assert set(config["regimes"]["axes"]) == {"payload"}
    moved = stage.STAGE.config(compose((*base, "regimes.axes.budget.levels=[2.0,180.0]")))
    assert moved == config
    assert stage.STAGE.config(compose((*base, "regimes.axes.payload.levels=[0.05,1.0]"))) \
        != config


def test_reproduce_refuses_train_model_under_report_regimes():
    with pytest.raises(BadInput, match="regimes.models"):
        target_job((*SMALL, "train.model=ls"))


# -- a tiny run ----------------------------------------------------------------------------------

@pytest.mark.slow
def test_a_tiny_regime_map_builds_its_csvs_figures_and_report(tmp_path):
    args = ["reproduce", TINY, "report=regimes", "seeds=[0]", "regimes.run=[payload]",
            "regimes.axes.payload.levels=[0.05,0.5]", "regimes.datasets=[catalyst,cubic]",
            "regimes.paper_datasets=[]", "regimes.family=[catalyst]",
            "regimes.models=[pplm,ls]", "regimes.cases=[case1]", "--quiet"]
    code, out, err = in_process(args, tmp_path)
    assert code == 0, err
    folder = (tmp_path / "report" / "latest").resolve()
    assert folder.name.startswith("tiny-regimes-yaw_pitch_pitch-")
    axis = pd.read_csv(folder / "payload.csv")
    assert list(axis.columns[:len(report.AXIS_HEAD)]) == list(report.AXIS_HEAD)
    assert set(axis["level"].astype(str)) == {"0.05", "0.5"} and "payload_mass" in axis
    assert len(axis) == 2 * (2 * 2 + 2)  # levels x (datasets x learners + cad, oracle)
    assert axis["torque_rmse_nm"].notna().all()
    assert list(axis["model"][:5]) == ["pplm", "ls", "pplm", "ls", "cad"]  # learned rows first
    assert axis[axis["model"] == "pplm"]["rows_per_parameter"].gt(0).all()
    assert axis[axis["model"] != "pplm"]["rows_per_parameter"].isna().all()
    cross = pd.read_csv(folder / "crossover.csv")
    assert len(cross) == 4 and set(cross["crossover_level"]) == {report.NEVER}  # one seed
    verdicts = pd.read_csv(folder / "verdicts.csv")
    assert set(verdicts["point"]) == {"paper", "payload=0.5"} and len(verdicts) == 4
    assert verdicts["p_holm"].isna().all() and not verdicts["separated"].any()  # one seed
    assert (folder / "payload.png").stat().st_size > 0 and (folder / "payload.pdf").exists()
    text = (folder / "REPORT.md").read_text()
    assert text.splitlines()[2] == "## When does physics-guided data help?"
    assert "![payload](payload.png)" in text

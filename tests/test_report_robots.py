"""Reports that read right off the paper's arm and with one seed: no paper numbers in the captions
of another robot's figures, "n/a (one seed)" where one seed gives no interval, test or spread
(never "nan" or "not separated"), and the seeds counted and listed."""

from __future__ import annotations

import json
import re

import numpy as np
import pandas as pd
import pytest
from figure_layout import ROBOTS, TINY_C, report_figures
from matplotlib.text import Text

from catalyst_cli.report import (pairs_markdown, paired_comparisons, render_verdicts, summarise,
                                 variance_markdown, variance_table, verdicts)
from catalyst_cli.stages.table import seeds_line

TARGETED = [2, 3]
ONE = "n/a (one seed)"


def _texts(fig) -> list[str]:
    return [t.get_text() for t in fig.findobj(Text) if t.get_text().strip()]


# --- the paper's numbers only on the paper's arm -------------------------------------------


def test_figures_quote_the_paper_only_for_its_arm():
    theirs = report_figures(ROBOTS[2], n_samples=100, c_range=TINY_C, paper=False)
    for name, fig, caption in theirs:
        for text in [caption, *_texts(fig)]:
            assert "paper" not in text.lower(), (name, text)
    quoted = {name for name, fig, caption in
              report_figures(ROBOTS[2], n_samples=100, c_range=TINY_C, paper=True)
              if "(paper" in caption}
    assert quoted == {"fig3a", "fig3c", "fig5", "fig6"}


@pytest.mark.slow
def test_a_report_for_a_two_joint_arm_quotes_no_paper_number(tmp_path):
    """The paper's arm with its yaw joint held is a 2-joint arm of the same name: the table
    stage must see that it is not the paper's, and leave the paper's numbers out of REPORT.md
    (its figures' captions included)."""
    from reliability_tools import in_process

    root = tmp_path / "out"
    code, out, err = in_process(["reproduce", *ROBOTS[2], "experiment=tiny",
                                 "table.datasets=[catalyst,cubic]", "table.cases=[case1]",
                                 "table.fig6_w_s=[0.2]", "stage1.c_max=3", "--quiet"], root)
    assert code == 0, err
    report = (root / "report" / "latest").resolve()
    text = (report / "REPORT.md").read_text()
    assert "- Robot: `yaw_pitch_pitch` with joint 1 held at 0 rad (the paper's arm: no" in text
    assert all((report / f"{f}.png").is_file() for f in ("fig3a", "fig3b", "fig3c", "fig5",
                                                         "fig6"))
    captions = [line for line in text.splitlines() if line.startswith("Fig. ")]
    assert len(captions) == 5
    # the header and the verdicts' "None: the paper's claims are about its arm" may say
    # "paper"; nothing may quote one of its numbers
    assert not re.search(r"\(paper[ :)]|paper: |\(paper\)", text), [
        line for line in text.splitlines() if "paper" in line]
    assert "paper_" not in (report / "table1.csv").read_text().splitlines()[0]
    # nor do Stage 2's artifacts, whose log line quoted the paper's alignment RMSE
    stage2 = [json.loads(m.read_text())["summary"] for m in root.glob("stage2/*/meta.json")]
    assert stage2 and all(s.get("paper_align_rmse") is None for s in stage2)


# --- one seed --------------------------------------------------------------------------------


def _metrics(n_seeds: int, failed: dict | None = None) -> pd.DataFrame:
    """catalyst and cubic, case1, 3 references, joints 0..3; cubic 10 % higher; ``failed``
    maps (dataset, seed) to a diverged status."""
    rows = []
    for d, base in (("catalyst", 0.10), ("cubic", 0.11)):
        for s in range(n_seeds):
            status = (failed or {}).get((d, s), "ok")
            for i, r in enumerate(("ref_a", "ref_b", "ref_c")):
                v = np.nan if status == "diverged" else base + 0.01 * s + 1e-3 * i
                rows += [{"dataset": d, "case": "case1", "seed": s, "reference": r, "joint": j,
                          "torque_nrmse": v, "tracking_nrmse": v / 10, "c_fb_pct": 40 + 100 * v,
                          "status": status, "fit": 0} for j in (0, 1, 2, 3)]
    return pd.DataFrame(rows)


def test_one_seed_reads_na_not_nan_or_not_separated():
    m = _metrics(1)
    pairs = paired_comparisons(m.drop(columns="fit"), TARGETED, np.random.default_rng(0),
                               n_boot=50)
    # pairs.csv keeps the undefined numbers NaN; its verdicts say why there are none
    assert pairs[["ci_low", "ci_high", "half_width", "boot_low", "boot_high", "rank_p"]
                 ].isna().all().all()
    assert (pairs["verdict"] == ONE).all() and (pairs["verdict_rank"] == ONE).all()
    assert np.isfinite(pairs["mean_diff"]).all()  # one seed's difference is still a number
    md = pairs_markdown(pairs, "case1")
    variance = variance_markdown(variance_table(m, TARGETED), 1)
    claims = render_verdicts(verdicts(summarise(m.drop(columns="fit"), TARGETED), TARGETED,
                                      pairs, m.drop(columns="fit")))
    for text in (md, variance, claims):
        assert ONE in text
        assert "nan" not in text and "not separated" not in text, text
    assert "(one seed)" in md.splitlines()[0]  # the title says n = 1, not "n = 1 seeds"
    assert "[n/a" not in md and "± 0" not in claims


def test_seeds_without_a_failed_run_decide_whether_there_is_an_interval():
    # three seeds, two of them with a diverged CATALYST run: one paired seed is left
    m = _metrics(3, failed={("catalyst", 0): "diverged", ("catalyst", 1): "diverged"})
    pairs = paired_comparisons(m.drop(columns="fit"), TARGETED, np.random.default_rng(0),
                               n_boot=50)
    assert (pairs["verdict"] == "n/a (1 of 3 seeds without a failed run)").all()
    assert pairs["ci_low"].isna().all() and (pairs["n_seeds"] == 1).all()
    # the rank test over all three seeds is defined (a failed seed ranked worst)
    assert pairs["rank_p"].notna().all() and not pairs["verdict_rank"].str.startswith("n/a").any()
    # and with every seed clean the t interval and its verdict are back
    clean = paired_comparisons(_metrics(3).drop(columns="fit"), TARGETED,
                               np.random.default_rng(0), n_boot=50)
    assert clean["ci_low"].notna().all() and (clean["verdict"] == "CATALYST lower").all()


def test_the_seeds_line_counts_and_lists():
    assert seeds_line([1]) == "1 (seed 1)"
    assert seeds_line([0, 1, 2]) == "3 (0, 1, 2)"


def test_the_tiny_report_reads_na_for_its_one_seed(tiny_reference):
    """The tiny reproduction runs one seed (seed 0) on the paper's arm: its REPORT.md, its
    verdicts.md and its pairs.csv say n/a where one seed gives nothing to test."""
    report = tiny_reference.root / "report" / "latest"
    text = (report / "REPORT.md").read_text()
    assert "- Seeds: 1 (seed 0)" in text.splitlines()
    paired = text[text.index("Paired comparisons beside Table I"):text.index("Per joint:")]
    assert "[nan, nan]" not in paired and "nan |" not in paired
    assert "not separated" not in text
    assert text.count(ONE) > 10
    claims = (report / "verdicts.md").read_text()
    assert "not separated" not in claims and ONE in claims
    pairs = pd.read_csv(report / "pairs.csv")
    assert pairs["ci_low"].isna().all() and (pairs["verdict"] == ONE).all()
    variance = text[text.index("Variance components"):text.index("Verdicts:")]
    assert "nan" not in variance and ONE in variance


# --- what the run and the report say of EM that did not converge -----------------------------


def test_unconverged_em_is_said_in_the_log_and_the_report(tiny_reference):
    """A model whose EM stopped at max_iter is a result (evaluated as it stands), yet the run's
    log and REPORT.md must say so, not only ls and table1.csv."""
    root = tiny_reference.root
    trains = [json.loads(m.read_text()) for m in root.glob("train/*/meta.json")]
    unconverged = [t for t in trains if t["summary"].get("status") == "not_converged"]
    said = [ln for ln in tiny_reference.info["stderr"].splitlines() if "EM stopped at" in ln]
    assert len(said) == len(unconverged), said
    text = (root / "report" / "latest" / "REPORT.md").read_text()
    assert ("EM stopped at train.max_iter before converging" in text) == bool(unconverged)


def test_the_legend_names_the_rows_whose_em_did_not_converge():
    from catalyst_cli.report.render import legend

    table = pd.DataFrame({"dataset": ["catalyst", "chirp"], "torque_error": [0.1, 0.2],
                          "n_runs": [6, 6], "n_diverged": [0, 0], "n_not_collected": [0, 0],
                          "n_not_converged": [0, 6]})
    text = legend(table, targeted_joints=[2])
    assert "for the models of chirp (6 of 6 runs)" in text and "catalyst (" not in text
    assert "not converge" not in legend(table.assign(n_not_converged=0))


def test_one_targeted_joint_reads_joint_not_joints():
    from catalyst_cli.report.render import _targeted_header

    assert _targeted_header([2]) == "Torque error, joint 2"
    assert _targeted_header([2, 3]) == "Torque error, joints 2, 3"

"""Reporting: Tables I and II and Figs. 3(a)-(c), 5 and 6 of the paper.

Pure functions: frames and arrays in, frames, strings and image files out. Nothing here reads the
artifact store; the table stage loads the artifacts and passes their contents in.

    summary = summarise(metrics, targeted_joints=[2, 3])
    table = main_table(summary, "case1")             # the CSV (DataFrame.to_csv(index=False))
    print(to_markdown(table, "case1", 4, targeted_joints=[2, 3]))
    print(render_verdicts(verdicts(summary, [2, 3])))
"""

from catalyst_cli.report.fig_inertia import fig3a
from catalyst_cli.report.figures import PAPER_FIGURES, fig3b, fig3c, fig5, fig6
from catalyst_cli.report.paired import pairs_markdown, variance_markdown
from catalyst_cli.report.render import latex_escape, per_joint_markdown, to_latex, to_markdown
from catalyst_cli.report.tables import (
    CASES,
    DATASETS,
    LABELS,
    METRICS,
    PAPER,
    main_table,
    marks,
    paired_comparisons,
    paper_summary,
    per_joint_table,
    per_seed,
    summarise,
    variance_table,
)
from catalyst_cli.report.verdicts import NOT_TRAINED, c_used_note, render_verdicts, verdicts

__all__ = [
    "CASES",
    "DATASETS",
    "LABELS",
    "METRICS",
    "NOT_TRAINED",
    "PAPER",
    "PAPER_FIGURES",
    "c_used_note",
    "fig3a",
    "fig3b",
    "fig3c",
    "fig5",
    "fig6",
    "latex_escape",
    "main_table",
    "marks",
    "paired_comparisons",
    "pairs_markdown",
    "paper_summary",
    "per_joint_markdown",
    "per_joint_table",
    "per_seed",
    "render_verdicts",
    "summarise",
    "to_latex",
    "to_markdown",
    "variance_markdown",
    "variance_table",
    "verdicts",
]

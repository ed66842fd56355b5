"""Markdown and LaTeX renderings of Tables I and II and of the per-joint table.

Our values print as "mean ± std" when several seeds ran; the paper's values sit in the column next
to ours. The marking rule is `tables.marks`: bold is the lowest mean of a column, "≈" marks a row
whose difference from it is smaller than the combined seed spread. No pandas Styler or jinja2.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from catalyst_cli.errors import BadInput
from catalyst_cli.report.tables import CASES, LABELS, METRICS, has_std, marks

__all__ = ["legend", "per_joint_markdown", "title", "to_latex", "to_markdown"]

_HEADERS = {"torque_error": "Torque error", "tracking_error": "Tracking error",
            "fb_torque_pct": "FB torque [%]"}
# Beside C_FB when present: the absolute figures that C_FB alone hides (see tables.ABSOLUTE).
_ABSOLUTE = (("torque_rmse_nm", "Torque RMSE [N·m]"), ("fb_rms_nm", "RMS FB torque [N·m]"))
# Beside Eq. 15's torque error: the same error over the reference's fixed range, and in N·m.
_TORQUE_BESIDE = (("torque_error_fixed", "Torque error, fixed range"),
                  ("torque_rmse_nm", "Torque RMSE [N·m]"))

_LATEX_SPECIAL = {"\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#",
                  "_": r"\_", "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}",
                  "^": r"\textasciicircum{}"}


def latex_escape(text: str) -> str:
    """Escape LaTeX's special characters in plain text."""
    return "".join(_LATEX_SPECIAL.get(ch, ch) for ch in str(text))


def _md_escape(text: str) -> str:
    return str(text).replace("|", r"\|")


def title(case: str) -> str:
    """'Table I — Case 1: cubic reference' for case1, likewise Table II for case2."""
    if case not in CASES:
        raise BadInput(f"case ({case!r}) must be one of {list(CASES)}")
    number, what = CASES[case]
    return f"{number} — {what}"


def _check(table, decimals: int, pct_decimals: int) -> None:
    if not isinstance(table, pd.DataFrame) or "dataset" not in table.columns:
        raise BadInput("table must be the DataFrame that main_table() returns")
    for name, d in (("decimals", decimals), ("pct_decimals", pct_decimals)):
        if not isinstance(d, (int, np.integer)) or d < 0:
            raise BadInput(f"{name} ({d!r}) must be a non-negative int")


def _columns(table: pd.DataFrame) -> list[tuple[str, str, bool]]:
    """(column, header, is_paper) in display order: ours then the paper's, per metric."""
    cols = []
    for m in METRICS:
        cols.append((m, _HEADERS[m], False))
        if f"paper_{m}" in table.columns:
            cols.append((f"paper_{m}", f"{_HEADERS[m]} (paper)", True))
        if m == "torque_error":  # Eq. 15 first, then the readings that do not depend on the run
            cols += [(c, h, False) for c, h in _TORQUE_BESIDE if c in table.columns]
    cols += [(c, h, False) for c, h in _ABSOLUTE if c in table.columns
             and c not in dict(_TORQUE_BESIDE)]
    if "saturated_pct" in table.columns and (table["saturated_pct"] > 0).any():
        cols.append(("saturated_pct", "Runs with a clipped torque [%]", False))
    return cols


def _targeted_header(targeted_joints) -> str:
    if targeted_joints is None:
        return "Torque error, targeted joints"
    joints = [str(int(j)) for j in targeted_joints]
    return f"Torque error, joint{'s' if len(joints) > 1 else ''} " + ", ".join(joints)


def _number(value: float, d: int) -> str:
    return "nan" if not np.isfinite(value) else f"{value:.{d}f}"


def _cell(table, mk, i, col, d, *, pm: str) -> tuple[str, str]:
    """(text, mark) of one cell; text is 'mean ± std' when the table has the std column, then
    '(k of n diverged)' when k of its n runs diverged, and 'diverged (n of n)' (or 'not collected
    (n of n)': the training run diverged) when no run is left to average."""
    failed = None if col.startswith("paper_") or col == "saturated_pct" else _failed_note(table, i)
    if failed and failed[0]:
        return failed[1], ""
    mean = float(table[col].iloc[i])
    text = _number(mean, d)
    std_col = f"{col}_std"
    if std_col in table.columns:
        text += f" {pm} " + _number(float(table[std_col].iloc[i]), d)
    if f"{col}_ci_low" in table.columns:  # the 95 % t interval of the mean over seeds
        text += (f" [{_number(float(table[f'{col}_ci_low'].iloc[i]), d)}, "
                 f"{_number(float(table[f'{col}_ci_high'].iloc[i]), d)}]")
    if failed:
        text += f" ({failed[1]})"
    return text, mk[col].iloc[i] if col in mk.columns else ""


def _failed_note(table, i) -> tuple[bool, str] | None:
    """(every run failed, text) for row i when some of its runs diverged or were never trained."""
    if "n_runs" not in table.columns:
        return None
    n = int(table["n_runs"].iloc[i])
    k = int(table["n_diverged"].iloc[i])
    u = int(table["n_not_collected"].iloc[i]) if "n_not_collected" in table.columns else 0
    if k + u == 0:
        return None
    if k + u == n:
        return True, (f"not collected ({n} of {n})" if u == n else
                      f"diverged ({n} of {n})" if k == n else
                      f"diverged ({k} of {n}), not collected ({u} of {n})")
    parts = ([f"{k} of {n} diverged"] if k else []) + ([f"{u} of {n} not collected"] if u else [])
    return False, ", ".join(parts)


def _unconverged_note(table: pd.DataFrame) -> str:
    """' EM stopped at train.max_iter ... : spread (3 of 3 runs), ...' when some rows' models did
    not converge: they are evaluated as they stand, so their numbers are results, but a reader
    should know (the counts are n_not_converged in the CSV)."""
    if not {"n_not_converged", "n_runs"} <= set(table.columns) or \
            not (table["n_not_converged"] > 0).any():
        return ""
    rows = table[table["n_not_converged"] > 0]
    which = ", ".join(f"{d} ({int(k)} of {int(n)} runs)" for d, k, n in
                      zip(rows["dataset"], rows["n_not_converged"], rows["n_runs"]))
    return (f" EM stopped at train.max_iter before converging for the models of {which}; they "
            "are evaluated as they stand.")


def legend(table: pd.DataFrame, *, n_seeds: int | None = None, targeted_joints=None) -> str:
    """The one-paragraph legend printed under a table: what the numbers are and the marking rule."""
    if has_std(table):
        over = f"{n_seeds} seeds" if n_seeds else "the seeds"
        what = (f"Ours: mean ± sample std (ddof=1) over {over} (n = {n_seeds}) of the mean over "
                "the case's references, then [the 95 % Student t interval of that mean]."
                if n_seeds else f"Ours: mean ± sample std (ddof=1) over {over} of the mean "
                "over the case's references.")
        rule = ("Bold: lowest mean in the column; ≈: its difference from the lowest mean is "
                "smaller than the combined seed spread sqrt(std² + std_best²), so the seeds do "
                "not separate it from the best.")
    else:
        what = "Ours: one seed, the mean over the case's test references (no seed spread)."
        rule = "Bold: lowest value in the column (one seed: no spread, so nothing is marked ≈)."
    tj = ("" if targeted_joints is None else
          " (" + ", ".join(str(int(j)) for j in targeted_joints) + ")")
    # the paper's columns appear only for the paper's arm (the table stage drops them otherwise)
    paper = (" Paper columns: the paper's table (no spread given), bold = lowest."
             if any(str(c).startswith("paper_") for c in table.columns) else "")
    if "n_runs" in table.columns and bool((table["n_diverged"] + table["n_not_collected"]).any()):
        rule += (" A run is one reference of one seed and fit; '(k of n diverged)': the mean "
                 "covers the runs that did not diverge, and such a row is never marked; "
                 "'not collected': the training run diverged, so no model was trained.")
    rule += _unconverged_note(table)
    return (f"{what} Lower is better in every column. {rule}{paper} Torque error, targeted "
            f"joints: per-joint torque nRMSE averaged over the joints Stage 1 targets{tj}; the "
            "other columns are the all-joint values (Eq. 15, Eq. 16)." + (
                " Torque RMSE and RMS FB torque (N·m, pooled over joints) stand beside C_FB "
                "because C_FB alone misleads: a badly wrong feedforward forces an equally large "
                "feedback and still reads about 50 %." if "fb_rms_nm" in table.columns else "")
            + (" Torque error (Eq. 15) divides by the range of the torque measured in each "
               "model's own run; torque error, fixed range divides the same RMS error by the range "
               "of the plant's noise-free compensated torque along the reference, the same for "
               "every model, so a feedforward that makes the loop's torque swing wider cannot "
               "read smaller." if "torque_error_fixed" in table.columns else ""))


def to_markdown(table: pd.DataFrame, case: str, decimals: int = 4, *, pct_decimals: int = 2,
                n_seeds: int | None = None, targeted_joints: Sequence[int] | None = None) -> str:
    """Table I/II as a Markdown pipe table: title line, table, legend (see `legend`).

    `decimals` applies to the nRMSE columns, `pct_decimals` to the FB torque share.
    """
    _check(table, decimals, pct_decimals)
    head = title(case)
    mk = marks(table)
    cols = _columns(table)
    has_tgt = "torque_error_targeted" in table.columns
    headers = ["Type of training dataset"] + [h for _, h, _ in cols]
    if has_tgt:
        headers.append(_targeted_header(targeted_joints))
    lines = [head, "", "| " + " | ".join(headers) + " |",
             "|" + "---|" + "---:|" * (len(headers) - 1)]
    for i in range(len(table)):
        d_name = table["dataset"].iloc[i]
        row = [_md_escape(LABELS.get(d_name, d_name))]
        for col, _, _ in cols + ([("torque_error_targeted", "", False)] if has_tgt else []):
            d = pct_decimals if col.endswith("_pct") else decimals
            text, mark = _cell(table, mk, i, col, d, pm="±")
            row.append(f"**{text}**" if mark == "best" else f"{text} ≈" if mark == "close" else text)
        lines.append("| " + " | ".join(row) + " |")
    lines += ["", legend(table, n_seeds=n_seeds, targeted_joints=targeted_joints)]
    return "\n".join(lines) + "\n"


def to_latex(table: pd.DataFrame, case: str, decimals: int = 4, *, pct_decimals: int = 2,
             n_seeds: int | None = None, targeted_joints: Sequence[int] | None = None) -> str:
    """Table I/II as a LaTeX tabular (booktabs-free: \\hline only), title and legend as rows."""
    _check(table, decimals, pct_decimals)
    head = title(case).replace("—", "---")
    mk = marks(table)
    cols = _columns(table)
    has_tgt = "torque_error_targeted" in table.columns
    headers = ["Type of training dataset"] + [h for _, h, _ in cols]
    if has_tgt:
        headers.append(_targeted_header(targeted_joints))
    n = len(headers)
    lines = [r"\begin{tabular}{l" + "r" * (n - 1) + "}", r"\hline",
             rf"\multicolumn{{{n}}}{{l}}{{{latex_escape(head)}}} \\", r"\hline",
             " & ".join(latex_escape(h) for h in headers) + r" \\", r"\hline"]
    for i in range(len(table)):
        d_name = table["dataset"].iloc[i]
        row = [latex_escape(LABELS.get(d_name, d_name))]
        for col, _, _ in cols + ([("torque_error_targeted", "", False)] if has_tgt else []):
            d = pct_decimals if col.endswith("_pct") else decimals
            text, mark = _cell(table, mk, i, col, d, pm=r"$\pm$")
            row.append(rf"\textbf{{{text}}}" if mark == "best"
                       else rf"{text}$\,\approx$" if mark == "close" else text)
        lines.append(" & ".join(row) + r" \\")
    text = legend(table, n_seeds=n_seeds, targeted_joints=targeted_joints)
    text = latex_escape(text).replace("±", r"$\pm$").replace("≈", r"$\approx$")
    text = text.replace("²", r"\textsuperscript{2}")
    lines += [r"\hline", rf"\multicolumn{{{n}}}{{p{{0.95\linewidth}}}}{{\footnotesize {text}}} \\",
              r"\end{tabular}"]
    return "\n".join(lines) + "\n"


def per_joint_markdown(table: pd.DataFrame, targeted_joints: Sequence[int] | None = None,
                       decimals: int = 4, *, pct_decimals: int = 2) -> str:
    """The per-joint table as Markdown: one pipe table per case, datasets as rows.

    Columns: torque nRMSE of each joint, then the FB torque share of each joint. A joint Stage 1
    does not target is flagged in its header, since it can decide the all-joint average.
    """
    if not isinstance(table, pd.DataFrame) or "joint" not in table.columns:
        raise BadInput("table must be the DataFrame that per_joint_table() returns")
    _check(table, decimals, pct_decimals)
    tj = None if targeted_joints is None else {int(j) for j in targeted_joints}
    several = "torque_nrmse_std" in table.columns
    out = []
    for case, rows in table.groupby("case", sort=False):
        joints = sorted(rows["joint"].unique())

        def head(j, what):
            flag = " (no Stage 1 target)" if tj is not None and j not in tj else ""
            return f"{what} j{j}{flag}"

        headers = (["Type of training dataset"] + [head(j, "τ nRMSE") for j in joints]
                   + [head(j, "FB [%]") for j in joints])
        name = title(case) if case in CASES else str(case)
        out += [f"Per-joint torque nRMSE and FB torque share — {name.split(' — ')[-1]}", "",
                "| " + " | ".join(headers) + " |", "|" + "---|" + "---:|" * (len(headers) - 1)]
        for dataset in dict.fromkeys(rows["dataset"]):
            r = rows[rows["dataset"] == dataset].set_index("joint")
            cells = [_md_escape(LABELS.get(dataset, dataset))]
            for col, d in (("torque_nrmse", decimals), ("c_fb_pct", pct_decimals)):
                for j in joints:
                    if j not in r.index:
                        cells.append("")
                        continue
                    text = _number(float(r.at[j, col]), d)
                    if several:
                        text += " ± " + _number(float(r.at[j, f"{col}_std"]), d)
                    cells.append(text)
            out.append("| " + " | ".join(cells) + " |")
        note = ("Mean ± sample std over seeds of the mean over references." if several
                else "One seed: the mean over references.")
        if tj is not None:
            free = [j for j in joints if j not in tj]
            note += (" Joints without a Stage 1 target: " + ", ".join(map(str, free))
                     + " — they can decide the all-joint average." if free
                     else " Every joint has a Stage 1 target.")
        out += ["", note, ""]
    return "\n".join(out)


def build_times(artifacts: Sequence[dict]) -> str:
    """REPORT.md's build times: per stage, and for the whole run, the build seconds
    summed over its artifacts and their span on the wall clock.

    Parameters
    ----------
    artifacts : sequence of dict
        One per artifact: ``stage``, ``wall_s`` (its build's seconds) and ``created`` (its
        meta's ISO 8601 time, written when the build ended, to the second).

    Returns
    -------
    str
        A Markdown table. A span runs from the earliest build start (``created`` minus
        ``wall_s``) to the latest build end, so an artifact reused from an earlier run widens it.
    """
    import datetime as dt

    def span(rows) -> float:
        ends = [dt.datetime.fromisoformat(r["created"]).timestamp() for r in rows]
        return max(ends) - min(e - r["wall_s"] for e, r in zip(ends, rows))

    stages: dict[str, list[dict]] = {}
    for a in artifacts:
        stages.setdefault(a["stage"], []).append(a)
    lines = ["| stage | artifacts | build time summed (s) | wall clock, first start to last end (s) |",
             "|---|---:|---:|---:|"]
    for name, rows in [*stages.items(), ("all", list(artifacts))]:
        label = "**all**" if name == "all" else name
        lines.append(f"| {label} | {len(rows)} | {sum(r['wall_s'] for r in rows):.1f} | "
                     f"{span(rows):.0f} |")
    return "\n".join(lines)

"""The paper's claims about Tables I and II, checked against our numbers and the paper's own table.

The paper's sentences and its tables do not always agree (Sec. IV-C says CATALYST achieves "lower
feedback torque contribution ... compared to other methods", yet ill-centered and chirp have lower
shares in Table I, and ill-centered in Table II), so every claim is judged twice: on our summary
and on `PAPER`. A claim the paper's table cannot judge (targeted joints, seed spread) gets None.

Our side is a paired verdict, not a comparison of means: each claim reads the 95 % Student t
intervals of the per-seed differences (pairs.csv). "yes" when every interval the claim needs
lies on its side of 0, "no" when one lies on the other side, else "not separated"; with fewer
than two paired seeds there is no interval and the claim reads "n/a (one seed)" (pairs.csv's
verdict). The means stay in the detail.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd

from catalyst_cli.core.stats import t_interval
from catalyst_cli.errors import BadInput
from catalyst_cli.report.tables import (CASES, LABELS, ONE_SEED, is_undefined, paper_summary,
                                        per_seed)

__all__ = ["c_used_note", "render_verdicts", "verdicts"]

_CASE_NAME = {"case1": "Case 1", "case2": "Case 2"}


def _values(summary: pd.DataFrame, case: str, column: str) -> pd.Series:
    """dataset -> mean of `column` for one case; empty when the case did not run."""
    rows = summary[summary["case"] == case]
    return pd.Series(rows[column].to_numpy(dtype=float), index=rows["dataset"].to_numpy())


def _fmt(x: float) -> str:
    return f"{x:.4g}"


def _lowest(summary, case, column, what: str):
    """Is CATALYST strictly below every other dataset in `column`? (verdict, detail)"""
    v = _values(summary, case, column)
    if "catalyst" not in v.index or len(v) < 2 or not np.isfinite(v).all():
        return None, f"{what}: not computable (datasets {list(v.index)})"
    others = v.drop("catalyst")
    rival = others.idxmin()
    ok = bool(v["catalyst"] < others.min())
    return ok, (f"{what}: CATALYST {_fmt(v['catalyst'])}, lowest other "
                f"{LABELS.get(rival, rival)} {_fmt(others[rival])}")


def _below(summary, case, column, better: str, than: Sequence[str], what: str):
    """Is `better` strictly below each dataset in `than`? (verdict, detail)"""
    v = _values(summary, case, column)
    need = [better, *than]
    if any(d not in v.index or not np.isfinite(v[d]) for d in need):
        return None, f"{what}: not computable (datasets {list(v.index)})"
    ok = bool(all(v[better] < v[d] for d in than))
    parts = ", ".join(f"{LABELS.get(d, d)} {_fmt(v[d])}" for d in need)
    return ok, f"{what}: {parts}"


def _margin(summary, case):
    """Is the torque-error winner ahead of the runner-up by more than their combined spread?"""
    rows = summary[summary["case"] == case].sort_values("torque_error", kind="stable")
    if len(rows) < 2 or not np.isfinite(rows["torque_error"].to_numpy()[:2]).all():
        return None, "ours: not computable (fewer than two datasets)"
    w, r = rows.iloc[0], rows.iloc[1]
    margin = float(r["torque_error"] - w["torque_error"])
    if min(int(w["n_seeds"]), int(r["n_seeds"])) < 2:  # no spread to print as "± 0"
        return None, (f"ours: winner {LABELS.get(w['dataset'], w['dataset'])} "
                      f"{_fmt(w['torque_error'])}, runner-up {LABELS.get(r['dataset'], r['dataset'])} "
                      f"{_fmt(r['torque_error'])}: margin {_fmt(margin)} (one seed: no spread "
                      "measured)")
    spread = float(np.hypot(w["torque_error_std"], r["torque_error_std"]))
    detail = (f"ours: winner {LABELS.get(w['dataset'], w['dataset'])} "
              f"{_fmt(w['torque_error'])} ± {_fmt(w['torque_error_std'])}, runner-up "
              f"{LABELS.get(r['dataset'], r['dataset'])} {_fmt(r['torque_error'])} ± "
              f"{_fmt(r['torque_error_std'])}: margin {_fmt(margin)} vs spread {_fmt(spread)}")
    return bool(margin > spread), detail


YES, NO, OPEN = "yes", "no", "not separated"
# The torque error's readings beside Eq. 15's own-run nRMSE (docs/statistics.md).
_READINGS = (("torque_error_fixed", "fixed-range nRMSE"), ("torque_rmse_nm", "RMSE in N·m"))


def _paired_below(pairs, case, metric, than, what: str):
    """Is CATALYST paired-lower than each dataset in ``than`` (None: every other one)?"""
    if pairs is None:
        return None, f"{what}: no paired comparisons"
    rows = pairs[(pairs["case"] == case) & (pairs["metric"] == metric)]
    if than is not None:
        rows = rows[rows["dataset"].isin(than)]
    if rows.empty or (than is not None and len(rows) < len(than)):
        return None, f"{what}: not computable"
    # The t interval covers the seeds where neither side failed; where some did, the rank test
    # over every seed (a failure ranked worst) must agree, or a model that fails on its hardest
    # seeds would read lower.
    failed = _failures(rows)
    lower = (rows["ci_high"] < 0) & (~failed | (_rank(rows) == "CATALYST lower"))
    higher = (rows["ci_low"] > 0) & (~failed | (_rank(rows) == "CATALYST higher"))
    # fewer than two paired seeds: no interval, so no test was made ("n/a", not "not separated")
    na = rows["verdict"].map(is_undefined)
    ours = (YES if lower.all() else NO if higher.any() else
            rows["verdict"][na].iloc[0] if na.any() else OPEN)
    parts = ", ".join(f"vs {LABELS.get(r.dataset, r.dataset)} "
                      f"{'n/a' if r.n_seeds == 0 else _fmt(r.mean_diff)} "
                      + (f"(no interval: {r.verdict.removeprefix('n/a (').rstrip(')')})"
                         if is_undefined(r.verdict)
                         else f"[{_fmt(r.ci_low)}, {_fmt(r.ci_high)}]") + _failed_seeds(r)
                      for r in rows.itertuples())
    return ours, f"{what} paired CATALYST − dataset (95 % t CI over seeds): {parts}"


def _failures(rows: pd.DataFrame) -> pd.Series:
    """Per pairs row: whether a seed of either side diverged or was never trained."""
    if "n_diverged_baseline" not in rows.columns:
        return pd.Series(False, rows.index)
    return (rows["n_diverged_baseline"] + rows["n_diverged_dataset"]) > 0


def _rank(rows: pd.DataFrame) -> pd.Series:
    return rows["verdict_rank"] if "verdict_rank" in rows.columns else pd.Series("", rows.index)


def _failed_seeds(r) -> str:
    b, d = getattr(r, "n_diverged_baseline", 0), getattr(r, "n_diverged_dataset", 0)
    if not (b or d):
        return ""
    return (f" over {r.n_seeds} clean seeds (failed seeds: CATALYST {b}, the other {d}; "
            f"signed rank over all: {r.verdict_rank})")


def _paired_above(pairs, case, metric, other: str, what: str):
    """Is ``other`` paired-lower than CATALYST (the CATALYST − other interval above 0)?"""
    ours, detail = _paired_below(pairs, case, metric, [other], what)
    return {YES: NO, NO: YES}.get(ours, ours), detail


def _paired_margin(metrics, targeted, summary, case):
    """Is the torque-error winner paired-lower than the runner-up?"""
    rows = summary[summary["case"] == case].sort_values("torque_error", kind="stable")
    if metrics is None or len(rows) < 2:
        return None, "ours: not computable"
    w, r = rows["dataset"].iloc[0], rows["dataset"].iloc[1]
    if (rows[["n_diverged", "n_not_collected"]].iloc[:2].to_numpy().sum()
            if "n_diverged" in rows.columns else 0):
        return OPEN, (f"ours: winner {LABELS.get(w, w)} or runner-up {LABELS.get(r, r)} has "
                      "failed runs, so the margin between their usable runs is not a finding")
    ps = per_seed(metrics, targeted)
    ps = ps[ps["case"] == case].pivot(index="seed", columns="dataset", values="torque_error")
    if len(ps) < 2:
        return ONE_SEED, (f"ours: winner {LABELS.get(w, w)} minus runner-up {LABELS.get(r, r)}: "
                          f"{_fmt(float(ps[w].iloc[0] - ps[r].iloc[0]))} on one seed, no "
                          "interval")
    mean, lo, hi = t_interval((ps[w] - ps[r]).to_numpy(dtype=float))
    ours = YES if hi < 0 else OPEN
    return ours, (f"ours: winner {LABELS.get(w, w)} minus runner-up {LABELS.get(r, r)}, paired "
                  f"over {len(ps)} seeds: {_fmt(mean)} [{_fmt(lo)}, {_fmt(hi)}]")


def verdicts(summary: pd.DataFrame, targeted_joints: Sequence[int] | None = None,
             pairs: pd.DataFrame | None = None, metrics: pd.DataFrame | None = None
             ) -> list[dict]:
    """Each claim of Sec. IV-C as {claim, ours, paper, detail}.

    ours is "yes", "no", "not separated" or "n/a (one seed)" from the paired comparisons ``pairs``
    (`tables.paired_comparisons`; the winner-vs-runner-up claim needs ``metrics``, the long
    frame), or None when not computable. paper is True, False or None from the paper's table
    (strict inequalities of its means: it gives no seeds). `summary` is `tables.summarise`'s
    frame; its means go into the detail.
    """
    if not isinstance(summary, pd.DataFrame) or not {"case", "dataset", "torque_error"} <= set(
            summary.columns):
        raise BadInput("summary must be the DataFrame that summarise() returns")
    paper = paper_summary()
    tj = "" if targeted_joints is None else " (" + ", ".join(str(int(j)) for j in
                                                            targeted_joints) + ")"
    out: list[dict] = []

    def add(claim, ours, theirs):
        out.append({"claim": claim, "ours": ours[0], "paper": None if theirs is None
                    else theirs[0], "detail": "; ".join(
                        [ours[1]] + ([] if theirs is None else [theirs[1]]))})

    def paired(fn, *args):
        means = args[-1]
        ours = fn(pairs, *args[:-1])
        return ours[0], ours[1] + "; " + means[1]

    cases = list(CASES)
    # The torque error's other readings (fixed range, N·m), where the comparisons carry them:
    # the paper's table gives Eq. 15 only, so its side is n/a.
    readings = [(m, label) for m, label in _READINGS
                if m in summary.columns and pairs is not None and (pairs["metric"] == m).any()]
    for c in cases:
        ours = paired(_paired_below, c, "torque_error", None, "torque error",
                         _lowest(summary, c, "torque_error", "ours means"))
        add(f"CATALYST has the lowest torque error in {_CASE_NAME[c]}", ours,
            _lowest(paper, c, "torque_error", "paper torque error"))
    for m, label in readings:
        for c in cases:
            ours = paired(_paired_below, c, m, None, f"torque error ({label})",
                          _lowest(summary, c, m, "ours means"))
            add(f"CATALYST has the lowest torque error in {_CASE_NAME[c]} ({label})", ours, None)
    for c in cases:
        ours = paired(_paired_below, c, "fb_torque_pct", None, "FB torque [%]",
                         _lowest(summary, c, "fb_torque_pct", "ours means"))
        add(f"CATALYST has the lowest FB torque share in {_CASE_NAME[c]}", ours,
            _lowest(paper, c, "fb_torque_pct", "paper FB torque [%]"))
    for c in cases:
        ours = paired(_paired_above, c, "tracking_error", "cubic", "tracking error",
                         _below(summary, c, "tracking_error", "cubic", ["catalyst"], "ours means"))
        add(f"Cubic tracks better than CATALYST in {_CASE_NAME[c]}", ours,
            _below(paper, c, "tracking_error", "cubic", ["catalyst"], "paper tracking error"))
    for c in cases:
        ours = paired(_paired_below, c, "torque_error", ["spread", "ill_centered"],
                         "torque error", _below(summary, c, "torque_error", "catalyst",
                                                ["spread", "ill_centered"], "ours means"))
        add(f"CATALYST has a lower torque error than Spread / RoM covering and ill-centered in "
            f"{_CASE_NAME[c]}", ours,
            _below(paper, c, "torque_error", "catalyst", ["spread", "ill_centered"],
                   "paper torque error"))
    for m, label in readings:
        for c in cases:
            ours = paired(_paired_below, c, m, ["spread", "ill_centered"],
                          f"torque error ({label})",
                          _below(summary, c, m, "catalyst", ["spread", "ill_centered"],
                                 "ours means"))
            add(f"CATALYST has a lower torque error than Spread / RoM covering and ill-centered "
                f"in {_CASE_NAME[c]} ({label})", ours, None)
    for c in cases:
        if "torque_error_targeted" in summary.columns:
            ours = paired(_paired_below, c, "torque_error_targeted", None,
                             "torque error" + tj,
                             _lowest(summary, c, "torque_error_targeted", "ours means"))
        else:
            ours = (None, "ours: no targeted-joint column")
        add(f"CATALYST has the lowest torque error over the targeted joints{tj} in "
            f"{_CASE_NAME[c]}", ours, None)
    for c in cases:
        ours = _paired_margin(metrics, targeted_joints, summary, c)
        add(f"The lowest torque error in {_CASE_NAME[c]} is separated from the runner-up "
            "(paired, 95 %)", (ours[0], ours[1] + "; " + _margin(summary, c)[1]), None)
    return out


def _word(v) -> str:
    if isinstance(v, str):
        return v
    return "n/a" if v is None else "yes" if v else "no"


def render_verdicts(items: Sequence[Mapping]) -> str:
    """Markdown bullets: "- <claim>: yes/no/not separated/n/a (paper's table: yes/no/n/a) —
    <detail>"; ours is the paired verdict."""
    lines = []
    for it in items:
        for key in ("claim", "ours", "paper", "detail"):
            if key not in it:
                raise BadInput(f"verdict {dict(it)} lacks the key {key!r}")
        lines.append(f"- {it['claim']}: {_word(it['ours'])} paired (paper's table: "
                     f"{_word(it['paper'])}) — {it['detail']}")
    return "\n".join(lines) + ("\n" if lines else "")


NOT_TRAINED = "not collected"  # an n_components entry of a cell whose training run diverged


def c_used_note(n_components: Mapping[str, Sequence[int]], c_star: int, on_boundary: bool,
                c_range: Sequence[int]) -> str:
    """One line: the C each trained model used (per seed) and where Stage 1's C* sat in its range.

    n_components : dataset -> C of the trained model, one per seed (seed order); None for a
        model without mixture components (train.model=ls); NOT_TRAINED for a seed whose
        training run diverged (no model was trained).
    c_star : Stage 1's C*. on_boundary : Stage 1's flag (C* at the smallest or largest C swept).
    c_range : (c_min, c_max) of the Stage 1 sweep.
    """
    if len(c_range) != 2 or int(c_range[0]) > int(c_range[1]):
        raise BadInput(f"c_range ({list(c_range)}) must be (c_min, c_max) with c_min <= c_max")
    c_min, c_max = int(c_range[0]), int(c_range[1])
    if not c_min <= int(c_star) <= c_max:
        raise BadInput(f"c_star ({c_star}) lies outside c_range [{c_min}, {c_max}]")
    if not n_components:
        raise BadInput("n_components is empty")
    order = [d for d in LABELS if d in n_components] + sorted(
        d for d in n_components if d not in LABELS)
    parts = []
    for d in order:
        raw = [c for c in n_components[d] if c != NOT_TRAINED]
        missing = len(n_components[d]) - len(raw)
        if missing and not raw:
            parts.append(f"{LABELS.get(d, d)}: not collected (no model)")
            continue
        gone = f" ({missing} seed{'s' if missing > 1 else ''} not collected)" if missing else ""
        if raw and all(c is None for c in raw):   # train.model=ls: no mixture
            parts.append(f"{LABELS.get(d, d)}: no mixture components (parametric model){gone}")
            continue
        if any(c is None for c in raw):
            raise BadInput(f"n_components[{d!r}] ({raw}) mixes models with and without components")
        cs = [int(c) for c in raw]
        if not cs or any(c < 1 for c in cs):
            raise BadInput(f"n_components[{d!r}] ({raw}) must be positive ints")
        used = (f"{cs[0]}" + (f" (all {len(cs)} seeds)" if len(cs) > 1 else "")
                if len(set(cs)) == 1 else "/".join(map(str, cs)) + " over seeds")
        parts.append(f"{LABELS.get(d, d)} C = {used}{gone}")
    if on_boundary:
        end = "C_min" if int(c_star) == c_min else "C_max" if int(c_star) == c_max else "an end"
        where = (f"sat on the boundary ({end}) of its range [{c_min}, {c_max}], so the AIC "
                 "minimum may lie outside the range")
    elif c_min < int(c_star) < c_max:
        where = f"lies inside its range [{c_min}, {c_max}]"
    else:  # at an end but not flagged: C* was pinned by the config, not chosen by the AIC
        where = f"sits at an end of its range [{c_min}, {c_max}] but was not chosen by the AIC"
    return f"Components used: {'; '.join(parts)}. Stage 1's C* = {int(c_star)} {where}."

"""Table: Tables I and II, the per-joint table, the verdicts and the figures, beside the paper's.

Reads the evaluate artifacts of every dataset x case x seed, and, for the figures, Stage 1 and
the OPCET of the first seed together with its w_s sweep (Fig. 6).
"""

from __future__ import annotations

import re

import numpy as np
import pandas as pd

from catalyst_cli.stages.base import BuildContext, Job, Stage
from catalyst_cli.stages.common import read_states
from catalyst_cli.store.files import read_npz, read_parquet, write_parquet

METRIC_COLUMNS = ("reference", "joint", "torque_nrmse", "tracking_nrmse", "c_fb_pct")


class Table(Stage):
    name = "table"
    version = 1
    reads = ("table", "seeds")
    summary_fields = ("catalyst_case1_torque", "catalyst_case2_torque", "c_star")
    printed = "tables.md"

    def inputs(self, job: Job) -> dict[str, Job]:
        cfg = job.cfg
        first = cfg.seeds[0]
        deps = {"stage1": job.upstream("stage1")}
        for d in cfg.table.datasets:
            for c in cfg.table.cases:
                for s in cfg.seeds:
                    deps[f"evaluate:{d}:{c}:{s}"] = job.upstream(
                        "evaluate", f"trajectory={d}", f"evaluate={c}", f"seed={s}")
        if cfg.table.figures:
            deps["stage2:catalyst"] = job.upstream("stage2", "trajectory=catalyst",
                                                   f"seed={first}")
            for w in cfg.table.fig6_w_s:
                deps[f"stage2:w_s={w}"] = job.upstream("stage2", "trajectory=catalyst",
                                                       f"trajectory.w_s={w}", f"seed={first}")
        return deps

    def build(self, ctx: BuildContext) -> dict:
        from catalyst_cli import report

        cfg, out, inputs = ctx.cfg, ctx.out, ctx.inputs
        s1 = inputs["stage1"].meta["summary"]
        targeted = list(s1["q_joints"])
        frames, n_components = [], {}
        for name, built in inputs.items():
            if not name.startswith("evaluate:"):
                continue
            _, dataset, case, seed = name.split(":")
            frame = read_parquet(built.path / "metrics.parquet", METRIC_COLUMNS)
            frames.append(frame.assign(dataset=dataset, case=case, seed=int(seed)))
            if case == cfg.table.cases[0]:
                n_components.setdefault(dataset, []).append(built.meta["summary"]["n_components"])
        metrics = pd.concat(frames, ignore_index=True)
        write_parquet(metrics, out / "metrics_all.parquet")
        summary = report.summarise(metrics, targeted)
        n_seeds = len(cfg.seeds)
        d = cfg.table.decimals
        sections, headline = [], {}
        for case in cfg.table.cases:
            n = _table_number(case, cfg.table.cases)
            table = report.main_table(summary, case)
            table.to_csv(out / f"table{n}.csv", index=False)
            md = report.to_markdown(table, case, d, n_seeds=n_seeds, targeted_joints=targeted)
            (out / f"table{n}.md").write_text(md + "\n")
            (out / f"table{n}.tex").write_text(
                report.to_latex(table, case, d, n_seeds=n_seeds, targeted_joints=targeted) + "\n")
            sections.append(md)
            row = table[table.dataset == "catalyst"]
            if len(row):
                headline[f"catalyst_{case}_torque"] = float(row.torque_error.iloc[0])
        per_joint = report.per_joint_table(metrics)
        per_joint.to_csv(out / "per_joint.csv", index=False)
        per_joint_md = report.per_joint_markdown(per_joint, targeted, d)
        (out / "per_joint.md").write_text(per_joint_md + "\n")
        items = report.verdicts(summary, targeted)
        verdict_md = report.render_verdicts(items)
        (out / "verdicts.md").write_text(verdict_md + "\n")
        c_note = report.c_used_note(n_components, s1["c_star"], s1["c_star_on_boundary"],
                                    s1["c_range"])
        captions = self._figures(ctx, targeted) if cfg.table.figures else []
        text = "\n\n".join([*sections, "Per joint:\n\n" + per_joint_md, c_note,
                            "Verdicts:\n\n" + verdict_md])
        (out / "tables.md").write_text(text + "\n")  # what `catalyst table` prints
        (out / "REPORT.md").write_text(_report(text, captions, _artifacts(ctx)))
        return {**headline, "c_star": s1["c_star"], "n_seeds": n_seeds,
                "verdicts": {v["claim"]: v["ours"] for v in items}}

    def _figures(self, ctx: BuildContext, targeted: list[int]) -> list[tuple[str, str]]:
        from catalyst_cli import report
        from catalyst_cli.core.mixture import conditional_mean

        out, inputs = ctx.out, ctx.inputs
        s1 = inputs["stage1"]
        psi = read_npz(s1.path / "psi.npz", ("weights", "means", "covariances", "m_entries"))
        q_cols = [f"q{j}" for j in targeted]
        entries = [str(e) for e in psi["m_entries"]]
        samples = read_parquet(s1.path / "samples.parquet", q_cols + entries)
        qs, Ms = samples[q_cols].to_numpy(), samples[entries].to_numpy()
        dq = len(q_cols)

        def predict(Q):
            return conditional_mean(psi["weights"], psi["means"], psi["covariances"], Q, dq)

        captions = [("fig3a", report.fig3a(qs, Ms, entries, predict, psi["means"][:, :dq],
                                           s1.meta["summary"]["rmse"], out / "fig3a",
                                           q_names=q_cols))]
        aic = read_parquet(s1.path / "aic.parquet")
        captions.append(("fig5", report.fig5(aic.C.to_numpy(), aic.aic_joint.to_numpy(),
                                             aic.aic_regression.to_numpy(),
                                             s1.meta["summary"]["aic_criterion"],
                                             s1.meta["summary"]["c_star"], out / "fig5")))
        opcet = inputs["stage2:catalyst"]
        dof = len(ctx.cfg.robot.q_min)
        t, traj = read_states(opcet.path / "trajectory.parquet", dof, ("q",))
        captions.append(("fig3b", report.fig3b(t, traj["q"], ctx.cfg.robot.q_min,
                                               ctx.cfg.robot.q_max, out / "fig3b")))
        al = _alignment(opcet)
        captions.append(("fig3c", report.fig3c(
            traj["q"][:, np.asarray(targeted) - 1], al["targets"], al["fitted"], al["rmse"],
            out / "fig3c", al["fitted_target_init"], al["rmse_target_init"], q_names=q_cols)))
        panels = []
        for w in ctx.cfg.table.fig6_w_s:
            built = inputs[f"stage2:w_s={w}"]
            _, tr = read_states(built.path / "trajectory.parquet", dof, ("q",))
            a = _alignment(built)
            panels.append({"w_s": float(w), "q_dep": tr["q"][:, np.asarray(targeted) - 1],
                           "targets": a["targets"], "fitted": a["fitted"], "rmse": a["rmse"]})
        captions.append(("fig6", report.fig6(panels, None, out / "fig6", q_names=q_cols)))
        return captions


def _alignment(built) -> dict:
    arrays = read_npz(built.path / "alignment.npz", ("targets", "fitted", "fitted_target_init"))
    s = built.meta["summary"]
    return {**arrays, "rmse": s["align_rmse"], "rmse_target_init": s["align_rmse_target_init"]}


def _table_number(case: str, cases) -> int:
    m = re.fullmatch(r"case(\d+)", case)
    return int(m.group(1)) if m else list(cases).index(case) + 1


def _artifacts(ctx: BuildContext) -> list[dict]:
    """Every artifact the tables rest on, found through the recorded inputs, with wall times."""
    seen, todo, rows = set(), [b.meta for b in ctx.inputs.values()], []
    while todo:
        meta = todo.pop()
        if (meta["stage"], meta["key"]) in seen:
            continue
        seen.add((meta["stage"], meta["key"]))
        rows.append({"stage": meta["stage"], "key": meta["key"], "wall_s": meta["wall_s"],
                     "seed": meta["seed"]})
        for name, key in meta["inputs"].items():
            todo.append(ctx.store.verify(name.split(":")[0], key))
    order = {s: i for i, s in enumerate(("stage1", "stage2", "collect", "train", "evaluate"))}
    return sorted(rows, key=lambda r: (order.get(r["stage"], 9), r["key"]))


def _report(text: str, captions: list[tuple[str, str]], artifacts: list[dict]) -> str:
    lines = ["# CATALYST reproduction report", "", text, ""]
    if captions:
        lines += ["## Figures", ""]
        for name, caption in captions:
            lines += [f"![{name}]({name}.png)", "", f"{caption} ([PDF]({name}.pdf))", ""]
    lines += ["## Artifacts", "", "| stage | key | seed | wall time (s) |", "|---|---|---|---|"]
    lines += [f"| {a['stage']} | `{a['key']}` | {a['seed']} | {a['wall_s']:.1f} |"
              for a in artifacts]
    totals = {}
    for a in artifacts:
        totals[a["stage"]] = totals.get(a["stage"], 0.0) + a["wall_s"]
    lines += ["", "Total build time by stage (s, summed over artifacts, not wall clock): "
              + ", ".join(f"{s} {v:.1f}" for s, v in totals.items()), ""]
    return "\n".join(lines)


STAGE = Table()

"""Table: Tables I and II, the per-joint table, the verdicts and the figures, beside the paper's.

Reads the evaluate artifacts of every dataset x case x seed, and, for the figures, Stage 1 and
the OPCET of the first seed together with its w_s sweep (Fig. 6).
"""

from __future__ import annotations

import re

import numpy as np
import pandas as pd

from catalyst_cli.core import seeds
from catalyst_cli.errors import BadInput
from catalyst_cli.stages import diagnose
from catalyst_cli.config import parse
from catalyst_cli.pipeline.base import BuildContext, Job, Stage, experiment_name, git_state
from catalyst_cli.configured import PAPER_ROBOT, is_paper_arm, read_states
from catalyst_cli.store import catalog

# The paper's columns and verdicts are shown only for the paper's arm, recognised by the robot
# config's `name` (conf/robot/yaw_pitch_pitch.yaml): a robot of one's own has a name of its own.
METRIC_COLUMNS = ("reference", "joint", "torque_nrmse", "tracking_nrmse", "c_fb_pct",
                  "torque_rmse_nm", "fb_rms_nm", "torque_nrmse_fixed", "torque_range_fixed")


def not_converged(evaluate) -> bool:
    """Whether the model an evaluate artifact ran was fitted by an EM that did not converge."""
    return evaluate.meta["summary"].get("model_status") == "not_converged"


class Table(Stage):
    name = "table"
    version = 2  # 2: the fixed-range torque error and the N·m error in the tables and pairs
    reads = ("table", "seeds")
    summary_fields = ("catalyst_case1_torque", "catalyst_case2_torque", "c_star")
    printed = "tables.md"

    def config(self, cfg):
        # the robot's name decides whether the paper's columns and verdicts appear
        return {**super().config(cfg), "robot": cfg.robot.name}

    def inputs(self, job: Job) -> dict[str, Job]:
        cfg = job.cfg
        if cfg.dataset is not None:  # it would stand in for every dataset of the table
            raise BadInput(f"dataset={cfg.dataset} selects one imported log; the table compares "
                           "simulated datasets, so run train and evaluate on it instead")
        first = cfg.seeds[0]
        deps = {"stage1": job.upstream("stage1")}
        n_fits = cfg.train.n_fits
        for d in cfg.table.datasets:  # a dataset's own train group may set fewer (catalyst_plus)
            own = job.on_dataset("train", d)[0].cfg.train.n_fits
            if own != n_fits:
                raise BadInput(f"table.datasets: {d} trains {own} EM fit(s) per cell (its own train "
                               f"group) but this table averages train.n_fits={n_fits}; compare it "
                               "in the extended report (experiment=extended), which reads each "
                               "dataset's own count, or set train.n_fits for every dataset")
        unused = None
        for d in cfg.table.datasets:
            for c in cfg.table.cases:
                for s in cfg.seeds:
                    at = (f"evaluate={c}", f"seed={s}")
                    if n_fits == 1:
                        deps[f"evaluate:{d}:{c}:{s}"], dropped = job.on_dataset("evaluate", d, *at)
                    for f in range(n_fits) if n_fits > 1 else ():  # the cell averages them
                        deps[f"evaluate:{d}:{c}:{s}:{f}"], dropped = job.on_dataset(
                            "evaluate", d, *at, f"train.fit={f}")
                    unused = dropped if unused is None else unused & dropped
        if cfg.table.diagnostics:  # beyond the paper: off in its report
            deps.update(diagnose_inputs(job))
        if unused:
            raise BadInput(f"{', '.join(sorted(unused))}: no dataset of table.datasets "
                           f"({', '.join(cfg.table.datasets)}) has this trajectory key")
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
            _, dataset, case, seed, *fit = name.split(":")
            frame = catalog.load(built.path, "evaluate.metrics", extra=METRIC_COLUMNS)
            frames.append(frame.assign(dataset=dataset, case=case, seed=int(seed),
                                       fit=int(fit[0]) if fit else 0,
                                       not_converged=not_converged(built)))
            if case == cfg.table.cases[0] and int(fit[0] if fit else 0) == 0:
                s = built.meta["summary"]
                n_components.setdefault(dataset, []).append(
                    report.NOT_TRAINED if s.get("status") == "not_collected"
                    else s["n_components"])
        metrics = pd.concat(frames, ignore_index=True)
        catalog.save(out, "table.metrics_all", metrics)
        paper_arm = is_paper_arm(cfg)
        summary = report.summarise(metrics, targeted)
        n_seeds = len(cfg.seeds)
        d = cfg.table.decimals
        pairs, variance, paired_md = self._paired(cfg, metrics, targeted, out)
        sections, headline = [], {}
        for case in cfg.table.cases:
            n = _table_number(case, cfg.table.cases)
            table = report.main_table(summary, case)
            if not paper_arm:  # the paper's numbers are for its arm, not for this robot
                table = table.drop(columns=[c for c in table.columns if c.startswith("paper_")])
            catalog.save(out, "table.table_csv", table, n=n)
            md = report.to_markdown(table, case, d, n_seeds=n_seeds, targeted_joints=targeted)
            catalog.save(out, "table.table_md", md + "\n", n=n)
            catalog.save(out, "table.table_tex", report.to_latex(
                table, case, d, n_seeds=n_seeds, targeted_joints=targeted) + "\n", n=n)
            sections.append(md)
            if case in paired_md:
                sections.append(paired_md[case])
            row = table[table.dataset == "catalyst"]
            if len(row):
                headline[f"catalyst_{case}_torque"] = float(row.torque_error.iloc[0])
        per_joint = report.per_joint_table(metrics)
        catalog.save(out, "table.per_joint_csv", per_joint)
        per_joint_md = report.per_joint_markdown(per_joint, targeted, d)
        catalog.save(out, "table.per_joint_md", per_joint_md + "\n")
        items = report.verdicts(summary, targeted, pairs, metrics) if paper_arm else []
        verdict_md = (report.render_verdicts(items) if paper_arm else
                      f"None: the paper's claims are about its arm (robot {PAPER_ROBOT}, every "
                      f"joint free); this report is for robot {cfg.robot.name}"
                      f"{held_joints(cfg)}.")
        catalog.save(out, "table.verdicts", verdict_md + "\n")
        c_note = report.c_used_note(n_components, s1["c_star"], s1["c_star_on_boundary"],
                                    s1["c_range"])
        captions = self._figures(ctx, targeted, paper_arm) if cfg.table.figures else []
        text = "\n\n".join([*sections, "Per joint:\n\n" + per_joint_md, c_note,
                            report.variance_markdown(variance, cfg.train.n_fits),
                            "Verdicts:\n\n" + verdict_md])
        catalog.save(out, "table.tables", text + "\n")  # what `catalyst table` prints
        diag_text, diag_captions = diagnose.report_section(ctx)  # "" unless table.diagnostics
        artifacts = _artifacts(ctx)
        catalog.save(out, "table.report", _report(
            _provenance(ctx) + machines_markdown(artifacts),
            "\n\n".join(p for p in (text, diag_text) if p), captions + diag_captions,
            artifacts))
        return {**headline, "c_star": s1["c_star"], "n_seeds": n_seeds,
                "n_fits": int(cfg.train.n_fits), "split": cfg.evaluate.split,
                "verdicts": {v["claim"]: v["ours"] for v in items}}

    def _paired(self, cfg, metrics, targeted, out):
        """pairs.csv and variance.csv, and the paired Markdown table of each case."""
        from catalyst_cli import report

        rng = np.random.default_rng(np.random.SeedSequence([cfg.table.boot_seed, seeds.BOOT]))
        pairs = report.paired_comparisons(metrics, targeted, rng, n_boot=cfg.table.n_boot)
        catalog.save(out, "table.pairs", pairs)
        variance = report.variance_table(metrics, targeted)
        catalog.save(out, "table.variance", variance)
        md = {case: report.pairs_markdown(pairs, case, cfg.table.decimals)
              for case in dict.fromkeys(pairs["case"])}
        return pairs, variance, md

    def _figures(self, ctx: BuildContext, targeted: list[int], paper: bool
                 ) -> list[tuple[str, str]]:
        """The figures and their captions; ``paper``: quote the paper's numbers (its arm only)."""
        from catalyst_cli import report
        from catalyst_cli.core.mixture._condition import conditional_mean

        out, inputs = ctx.out, ctx.inputs
        s1 = inputs["stage1"]
        psi = catalog.load(s1.path, "stage1.psi")
        q_cols = [f"q{j}" for j in targeted]
        entries = [str(e) for e in psi["m_entries"]]
        samples = catalog.load(s1.path, "stage1.samples", extra=tuple(q_cols + entries))
        qs, Ms = samples[q_cols].to_numpy(), samples[entries].to_numpy()
        dq = len(q_cols)

        def predict(Q):
            return conditional_mean(psi["weights"], psi["means"], psi["covariances"], Q, dq)

        captions = [("fig3a", report.fig3a(qs, Ms, entries, predict, psi["means"][:, :dq],
                                           s1.meta["summary"]["rmse"], out / "fig3a",
                                           q_names=q_cols, paper=paper))]
        aic = catalog.load(s1.path, "stage1.aic")
        captions.append(("fig5", report.fig5(aic.C.to_numpy(), aic.aic_joint.to_numpy(),
                                             aic.aic_regression.to_numpy(),
                                             s1.meta["summary"]["aic_criterion"],
                                             s1.meta["summary"]["c_star"], out / "fig5",
                                             paper=paper)))
        opcet = inputs["stage2:catalyst"]
        dof = len(ctx.cfg.robot.q_min)
        t, traj = read_states(catalog.path(opcet.path, "stage2.trajectory"), dof, ("q",))
        captions.append(("fig3b", report.fig3b(t, traj["q"], ctx.cfg.robot.q_min,
                                               ctx.cfg.robot.q_max, out / "fig3b")))
        al = _alignment(opcet)
        captions.append(("fig3c", report.fig3c(
            traj["q"][:, np.asarray(targeted) - 1], al["targets"], al["fitted"], al["rmse"],
            out / "fig3c", al["fitted_target_init"], al["rmse_target_init"], q_names=q_cols,
            paper=paper)))
        panels = []
        for w in ctx.cfg.table.fig6_w_s:
            built = inputs[f"stage2:w_s={w}"]
            _, tr = read_states(catalog.path(built.path, "stage2.trajectory"), dof, ("q",))
            a = _alignment(built)
            panels.append({"w_s": float(w), "q_dep": tr["q"][:, np.asarray(targeted) - 1],
                           "targets": a["targets"], "fitted": a["fitted"], "rmse": a["rmse"]})
        captions.append(("fig6", report.fig6(panels, None, out / "fig6", q_names=q_cols,
                                             paper=paper)))
        return captions


def _alignment(built) -> dict:
    arrays = catalog.load(built.path, "stage2.alignment")
    s = built.meta["summary"]
    return {**arrays, "rmse": s["align_rmse"], "rmse_target_init": s["align_rmse_target_init"]}


def diagnose_inputs(job: Job) -> dict[str, Job]:
    """The diagnose artifacts of a report's support-diagnostics section: one per
    dataset x case x seed of ``table`` (the PPLM on the job's plant). The extended report
    always has the section; the paper's only with ``table.diagnostics``."""
    cfg = job.cfg
    return {f"diagnose:{d}:{c}:{s}": job.on_dataset("diagnose", d, f"evaluate={c}",
                                                     f"seed={s}")[0]
            for d in cfg.table.datasets for c in cfg.table.cases for s in cfg.seeds}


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
                     "seed": meta["seed"], "created": meta["created"],
                     "machine": machine_line(meta.get("versions", {}).get("machine"))})
        for name, key in meta["inputs"].items():
            todo.append(ctx.store.verify(name.split(":")[0], key))
    order = {s: i for i, s in enumerate(("stage1", "stage2", "collect", "train", "evaluate",
                                         "diagnose"))}
    return sorted(rows, key=lambda r: (order.get(r["stage"], 9), r["key"]))


def machine_line(record: dict | None) -> str:
    """One line naming what made an artifact's numbers: CPU, each BLAS with its kernel, NumPy's
    dispatched SIMD and the build's threads (meta.json ``versions.machine``)."""
    if not record:
        return "unrecorded (built before machines were recorded)"
    blas = ", ".join(f"{b['vendor']} {b['version']} {b['kernel']}" for b in record["blas"])
    simd = " ".join(record["numpy_simd"]["dispatched"]) or "baseline only"
    return (f"{record['cpu']}; BLAS {blas}; NumPy SIMD {simd}; {record['threads']} "
            "thread(s)")


def machines_markdown(artifacts: list[dict]) -> list[str]:
    """REPORT.md's provenance lines on the machines: one per distinct machine line, with how
    many of the report's artifacts it built."""
    counts: dict[str, int] = {}
    for a in artifacts:
        counts[a["machine"]] = counts.get(a["machine"], 0) + 1
    return [f"- Machine ({n} of {len(artifacts)} artifacts): {line}"
            for line, n in sorted(counts.items(), key=lambda kv: (-kv[1], kv[0]))]


def held_joints(cfg) -> str:
    """What follows the robot's name wherever the report names it: ' with joint 1 held at 0 rad'
    for a robot with held joints (robot.locked_joints; another arm than its files'), else ''."""
    held = cfg.robot.get("locked_joints") or {}
    if not held:
        return ""
    joints, angles = ", ".join(map(str, held)), ", ".join(f"{float(a):g}" for a in held.values())
    return f" with joint{'s' if len(held) > 1 else ''} {joints} held at {angles} rad"


def seeds_line(seed_list) -> str:
    """How many seeds ran, then which: "1 (seed 1)", "3 (0, 1, 2)" (a lone "1" reads as a count
    whether it is one)."""
    listed = [str(s) for s in seed_list]
    which = f"seed {listed[0]}" if len(listed) == 1 else ", ".join(listed)
    return f"{len(listed)} ({which})"


# Where and how wide a run executes, not what it computes: no key reads them, so the report (one
# payload per key) leaves them out, and launcher=slurm writes the REPORT.md launcher=local does.
RUN_SETTINGS = ("launcher", "n_jobs")


def _computing(overrides) -> list[str]:
    return [o for o, p in zip(overrides, parse(overrides))
            if p.get_key_element().lstrip("+~").split(".")[0] not in RUN_SETTINGS]


def _provenance(ctx: BuildContext) -> list[str]:
    """What the report came from: the run that built this table artifact."""
    cfg, git = ctx.cfg, git_state()
    dirty = {None: "unknown (no git checkout)", True: "yes (uncommitted changes)",
             False: "no"}[git["dirty"]]
    computing = _computing(ctx.job.overrides)
    paper = ("yes" if is_paper_arm(cfg) else
             "no: no paper columns or verdicts, and no paper numbers in the captions")
    return [f"- Experiment: `{experiment_name(ctx.job.overrides)}`",
            f"- Robot: `{cfg.robot.name}`{held_joints(cfg)} (the paper's arm: {paper})",
            f"- Seeds: {seeds_line(cfg.seeds)}",
            f"- Overrides: {' '.join(f'`{o}`' for o in computing) or '(none)'}",
            f"- Commit: `{git['commit'] or 'unknown'}`; dirty: {dirty}"]


def _report(provenance: list[str], text: str, captions: list[tuple[str, str]],
            artifacts: list[dict], title: str = "CATALYST reproduction report") -> str:
    lines = [f"# {title}", "", *provenance, "", text, ""]
    if captions:
        lines += ["## Figures", ""]
        for name, caption in captions:
            lines += [f"![{name}]({name}.png)", "", f"{caption} ([PDF]({name}.pdf))", ""]
    lines += ["## Artifacts", "", "| stage | key | seed | wall time (s) |", "|---|---|---|---|"]
    lines += [f"| {a['stage']} | `{a['key']}` | {a['seed']} | {a['wall_s']:.1f} |"
              for a in artifacts]
    if artifacts:
        from catalyst_cli.report.render import build_times

        lines += ["", "Build time by stage: summed over its artifacts, and on the wall clock (the "
                  "artifacts this report rests on; the table's own build not included):", "",
                  build_times(artifacts), ""]
    return "\n".join(lines)


STAGE = Table()

"""Write docs/reliability.md from the figures the test suite counted.

    python tests/reliability_report.py           # after `make test` and/or `make test-full`

Reads outputs/reliability/default.json (`make test`) and outputs/reliability/full.json
(`make test-full`), which tests/conftest.py writes at the end of a run of all three of
test_cli.py, test_e2e.py and test_reliability.py.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
PROJECT = HERE.parent
sys.path.insert(0, str(HERE))

PROFILES = (("default", "`make test`"), ("full", "`make test-full` (with the slow soak)"))


def _get(run, category, name):
    return int(run["totals"].get(category, {}).get(name, 0)) if run else None


def _rows(runs):
    def row(label, fn):
        if fn is None:  # a section heading
            return [label, *[""] * len(runs)]
        return [label, *[("–" if r is None else str(fn(r))) for r in runs]]

    def total(r, *pairs):
        return sum(_get(r, c, n) for c, n in pairs)

    kill_stages = lambda r: ", ".join(  # noqa: E731
        s for s in ("stage1", "stage2", "collect", "train", "evaluate", "table", "report")
        if _get(r, "kill", f"in_build_{s}")) or "–"
    return [
        row("**Kills** (SIGKILL of the whole process group, then resume)", None),
        row("kill points tried", lambda r: _get(r, "kill", "kill_points")),
        row("… that landed inside a build (a temporary folder was being filled)",
            lambda r: _get(r, "kill", "in_build")),
        row("stages whose build was interrupted", kill_stages),
        row("leftover folders removed by `catalyst gc`",
            lambda r: _get(r, "kill", "leftovers_removed")),
        row("leftover folders after `catalyst gc`",
            lambda r: _get(r, "kill", "leftovers_after_gc")),
        row("Ctrl-C (SIGINT) during a build: exit 130, one `error:` line, no leftover",
            lambda r: f"{_get(r, 'kill', 'interrupts_clean')} of {_get(r, 'kill', 'interrupts')}"
            if "interrupts_clean" in r["totals"].get("kill", {}) else "–"),
        row("sweeps whose workers outlived a SIGKILL of the parent alone (they finish the point "
            "they hold, publish it whole, then idle until loky's timeout)",
            lambda r: _get(r, "kill", "orphans_alive") if "orphans_alive" in
            r["totals"].get("kill", {}) else "–"),
        row("**Concurrency** (processes started together on one store)", None),
        row("scenarios", lambda r: _get(r, "concurrency", "scenarios")),
        row("processes", lambda r: _get(r, "concurrency", "processes")),
        row("keys the processes competed for", lambda r: _get(r, "concurrency", "keys")),
        row("keys built more than once", lambda r: _get(r, "concurrency", "built_more_than_once")),
        row("processes that failed or hung", lambda r: _get(r, "concurrency", "failed_processes")),
        row("**Corruption** (truncate, overwrite or delete a payload or meta.json)", None),
        row("corruptions injected", lambda r: _get(r, "corruption", "corruptions")),
        row("… named in a warning by the next command", lambda r: _get(r, "corruption",
                                                                        "detected")),
        row("… rebuilt bit for bit", lambda r: _get(r, "corruption", "rebuilt_identical")),
        row("**Bad input** (overrides, robot files, hand-edited payloads)", None),
        row("bad inputs tried", lambda r: _get(r, "bad_input", "tried")),
        row("… refused cleanly (exit 2, one `error:` line naming it, nothing written)",
            lambda r: _get(r, "bad_input", "refused_cleanly")),
        row("… not yet refused cleanly (known gaps, listed below)",
            lambda r: _get(r, "bad_input", "known_failures")),
        row("… of which wrote an artifact before the refusal", lambda r: _get(r, "bad_input",
                                                                               "wrote")),
        row("… accepted (exit 0)", lambda r: _get(r, "bad_input", "accepted")),
        row("**Outcome**", None),
        row("artifact comparisons with an uninterrupted reference run",
            lambda r: total(r, ("kill", "compared"), ("concurrency", "compared"),
                            ("corruption", "compared"))),
        row("artifacts lost", lambda r: total(r, ("kill", "lost"), ("concurrency", "lost"),
                                              ("corruption", "lost"))),
        row("artifacts silently wrong (damaged or different under their key, or damage read "
            "without a warning)",
            lambda r: total(r, ("kill", "damaged"), ("kill", "wrong"),
                            ("concurrency", "damaged"), ("concurrency", "wrong"),
                            ("corruption", "wrong"), ("bad_input", "accepted"))),
    ]


def _run_line(name, label, run) -> str:
    if run is None:
        return f"- {label}: not run yet."
    d = run["durations_s"]
    outcomes = list(run["outcomes"].values())
    passed = sum(o == "passed" for o in outcomes)
    xfail = sum(o == "xfailed" for o in outcomes)
    failed = len(outcomes) - passed - xfail
    return (f"- {label}: finished {run['finished']}, {run['cpus']} cores, "
            f"{run['workers'] or 1} pytest workers, load average "
            f"{run['load_start'][0]:.1f} at the start and {run['load_end'][0]:.1f} at the end "
            f"(other jobs shared the machine). Test time summed over the workers: "
            + ", ".join(f"{k} {v:.0f} s" for k, v in d.items())
            + f". Tests of these files: {passed} passed, {xfail} expected failures, "
            f"{failed} failed."
            + (" The source changed during this run, so comparisons with its references do "
               "not hold; rerun." if run.get("source_changed_during_session") else ""))


def render(runs: dict) -> str:
    from reliability_cases import HAND_EDITS, OVERRIDES, ROBOT_EDITS

    ordered = [runs.get(name) for name, _ in PROFILES]
    header = ["figure", *[label for _, label in PROFILES]]
    lines = [
        "# Reliability",
        "",
        "Researchers leave sweeps running overnight, kill them, run two at once and edit",
        "configs by hand. The test suite checks that none of this leaves a wrong or",
        "half-written artifact that looks valid, and counts what it tried. Every number below",
        "was counted by the suite itself (`tests/test_reliability.py`, `tests/test_cli.py`,",
        "`tests/test_e2e.py`); `python tests/reliability_report.py` rewrites this page from",
        "the last runs of those files.",
        "",
        "| " + " | ".join(header) + " |",
        "|" + "|".join(["---"] + ["---:"] * (len(header) - 1)) + "|",
    ]
    lines += ["| " + " | ".join(r) + " |" for r in _rows(ordered)]
    lines += ["", "Runs:", ""]
    lines += [_run_line(name, label, runs.get(name)) for name, label in PROFILES]
    lines += [
        "",
        "## What the tests do",
        "",
        "- **Kills.** A real `catalyst` process (its whole process group, sweep workers",
        "  included) gets SIGKILL at a random point: while a chosen stage is building, or at",
        "  any time. After every kill, every folder where an artifact would sit must verify",
        "  (`Store.status` is `ok`) and equal the artifact of an uninterrupted run; then the",
        "  same command is run again to completion and must give exactly the reference",
        "  artifacts, and `catalyst gc` must remove every temporary folder. The default suite",
        "  kills one chain once in each stage (stage1, stage2, collect, train, evaluate, table)",
        "  and a parallel sweep; the soak kills every stage command, the OPCET, a sweep and",
        "  the whole `catalyst reproduce` at many seeded points, and kills only a sweep's",
        "  parent.",
        "  Ctrl-C (SIGINT to the process group) during a build must exit 130 with one",
        "  `error:` line and remove the temporary folder on the way out.",
        "- **Concurrency.** Two and four processes on the same command, and overlapping",
        "  sweeps, start together on one store. A probe logs every publication: each key is",
        "  built exactly once, every process finishes (waits are bounded) and every artifact",
        "  equals the reference.",
        "- **Corruption.** A payload file or meta.json of each stage's artifact is truncated,",
        "  overwritten in place or deleted. The next command that needs it must name the",
        "  artifact and the damage in one warning, rebuild it, and give the reference bytes",
        "  downstream, so a damaged artifact is never read as data.",
        f"- **Bad input.** {len(OVERRIDES)} overrides (unknown keys and groups, wrong types,",
        "  out-of-range values, inconsistent limits), broken robot files (malformed, empty,",
        "  non-positive-definite inertia, a joint without range, wrong number of joints) and",
        f"  {len(HAND_EDITS)} hand-edited payloads (missing columns, NaNs, too few rows, with the",
        "  checksum in meta.json rewritten to match) must each give exit 2, one `error:` line",
        "  naming the problem, and no new artifact. An edit of the robot file must change the",
        "  key of every stage whose build reads it, and of no other.",
        "",
        "Payloads are compared by sha256. Two contents are timing, not data, and are taken",
        "out before comparing: the `fit_s` column of Stage 1's `aic.parquet` (seconds per fit,",
        "by the interface) and the build times in `REPORT.md`. Everything else, the PDF and PNG",
        "figures included, is bitwise reproducible.",
        "",
        "## Known gaps",
        "",
    ]
    reasons = []
    for case in [*OVERRIDES, *HAND_EDITS, *ROBOT_EDITS]:
        for mark in getattr(case, "marks", ()):
            reason = mark.kwargs.get("reason")
            if reason and reason not in reasons:
                reasons.append(reason)
    if reasons:
        lines += ["Cases the suite expects to fail until the stage module named is fixed (each is "
                  "an `xfail(strict=True)` test, so a fix shows up as a failure to remove the "
                  "mark):", "", *[f"- {r}" for r in reasons]]
    else:
        lines += ["None: every bad input in the tables is refused cleanly. A gap found later is "
                  "added as an `xfail(strict=True)` case naming the stage module to fix."]
    lines += [
        "",
        "## Limits of these checks",
        "",
        "- `meta.json` has no checksum of its own. Damage that leaves it valid JSON with every",
        "  field (say, a hand edit of a summary value that a later stage reads, such as",
        "  Stage 1's `c_star`) is not detected by the store.",
        "- Keys hold each stage's schema version, not the code. A code change that alters",
        "  results without a version bump serves the old artifacts; the suite's comparisons",
        "  assume the code does not change during a run (it checks a fingerprint of the source",
        "  and says so when it did).",
        "- A process that finds another one building the key it needs waits on the lock",
        "  without a message and without a time limit (a crashed builder releases the lock",
        "  at once; a stopped one does not).",
    ]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--figures", type=Path, default=PROJECT / "outputs" / "reliability")
    parser.add_argument("--out", type=Path, default=PROJECT / "docs" / "reliability.md")
    args = parser.parse_args(argv)
    runs = {}
    for name, _ in PROFILES:
        path = args.figures / f"{name}.json"
        if path.is_file():
            runs[name] = json.loads(path.read_text())
    if not runs:
        print(f"no figures under {args.figures}; run `make test` first", file=sys.stderr)
        return 1
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(render(runs))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The `catalyst` command line. Thin: it parses, then hands over to stages/ and store/."""

from __future__ import annotations

import contextlib
import difflib
import json
import os
import shlex
import sys
from pathlib import Path
from typing import List, Optional

import typer
import yaml

from catalyst_cli.errors import (SIGTERM_EXIT, BadInput, CatalystError, sigterm_interrupts,
                                 sigterm_received)
from catalyst_cli.progress import Reporter


def _flags_untyped(command, ctx) -> None:
    """typer's help prints a value type beside every option, ``<bool>`` beside a flag too,
    though a flag takes no value: an empty metavar prints nothing there."""
    for param in command.get_params(ctx):
        if getattr(param, "is_flag", False) and param.metavar is None:
            param.metavar = ""


class _Command(typer.core.TyperCommand):
    def format_help(self, ctx, formatter):
        _flags_untyped(self, ctx)
        return super().format_help(ctx, formatter)


class _Group(typer.core.TyperGroup):
    def format_help(self, ctx, formatter):
        _flags_untyped(self, ctx)
        return super().format_help(ctx, formatter)


# Where things are is chosen by the working directory and the environment, not by an option: a
# sweep's workers and a cluster's jobs inherit the environment, so they find the same store.
WHERE = ("Where: artifacts go to the store ./outputs of the working directory; set "
         "CATALYST_OUTPUTS=DIR to use another. Your configs are read from ./conf of the working "
         "directory, or --config-dir DIR (or CATALYST_CONFIG_DIR=DIR), before the package's "
         "own.")
app = typer.Typer(cls=_Group, add_completion=False, no_args_is_help=True,
                  pretty_exceptions_enable=False, epilog=WHERE,
                  help="CATALYST: physics-guided training data for GMM/GMR robot dynamics models.")
# What a user tries, to choose the store, before finding CATALYST_OUTPUTS.
STORE_OPTIONS = ("--root", "--out", "--store", "--output", "--outputs", "--output-dir")

OVERRIDES = typer.Argument(None, help="Hydra overrides, e.g. stage1.c_max=30 trajectory=cubic")
MULTIRUN = typer.Option(False, "-m", "--multirun", help="Sweep: a=1,2,3 runs every point.")
FORCE = typer.Option(False, "--force", help="Rebuild this stage even if it is cached.")
QUIET = typer.Option(False, "--quiet", help="No progress output.")
DEBUG = typer.Option(False, "--debug", help="Show tracebacks.")
JSON = typer.Option(False, "--json", help="Print JSON, for scripts.")
STAGE = typer.Argument(..., help="A stage: stage1, stage2, collect, train, evaluate, "
                                  "diagnose, table or models.")
CONFIG_DIR = typer.Option(
    None, "--config-dir", metavar="DIR",
    help="Your config folder, searched before the package's own (default: ./conf if it exists). "
         "Robot paths in it are relative to its parent. Works before or after the command.")


# -- progress and interruption -------------------------------------------------------------------
class Interrupted(CatalystError):
    """Ctrl-C (SIGINT) or SIGTERM during a command."""

    exit_code = 130

    def __init__(self, message: str):
        super().__init__(message)
        self.exit_code = _interrupted_code()


def _interrupted_code() -> int:
    return SIGTERM_EXIT if sigterm_received() else 130


def interrupted_message(finished: int | None) -> str:
    """What an interruption leaves: finished artifacts are published and kept; a build in
    progress only ever wrote into a temporary folder, which is removed (or left for `gc`)."""
    if finished is None:
        kept = "finished artifacts are kept"
    elif finished == 0:
        kept = "no artifact had finished"
    else:
        kept = f"{finished} finished artifact{'s are' if finished > 1 else ' is'} kept"
    how = " (SIGTERM)" if sigterm_received() else ""
    return f"interrupted{how}; {kept}; anything still building was discarded"


@contextlib.contextmanager
def _reporting(quiet: bool):
    """The command's Reporter; its bars are gone before the last line or an error is printed.

    On Ctrl-C the finished artifacts are counted from the store, not from what the driver
    heard: pool workers finish and publish the builds they hold (a SIGINT to the driver alone
    leaves them running), and each of those gets its line too."""
    reporter = Reporter(quiet=quiet)
    try:
        with reporter:
            yield reporter
    except KeyboardInterrupt as exc:
        reporter.close()
        raise Interrupted(interrupted_message(reporter.settle(_published))) from exc


def _published(stage: str, key: str) -> dict | None:
    """The meta.json of a whole artifact of the command's store (every file matches its
    checksum), or None."""
    from catalyst_cli.store import CorruptArtifact, Store

    try:
        return Store().verify(stage, key)
    except (FileNotFoundError, CorruptArtifact):
        return None


def _run_stage(stage: str, overrides, multirun: bool, force: bool, quiet: bool) -> None:
    from catalyst_cli.commands import run_stage

    with _reporting(quiet) as reporter:
        run_stage(stage, tuple(overrides or ()), multirun=multirun, force=force,
                  reporter=reporter)


def _stage_command(stage: str, doc: str) -> None:
    def command(overrides: Optional[List[str]] = OVERRIDES, multirun: bool = MULTIRUN,
                force: bool = FORCE, quiet: bool = QUIET, debug: bool = DEBUG) -> None:
        _run_stage(stage, overrides, multirun, force, quiet)

    command.__doc__ = doc
    app.command(stage)(command)


for _name, _doc in [
    ("stage1", "Stage 1: optimal local-model centres from the CAD inertia matrix (Algorithm 1)."),
    ("stage2", "Stage 2: a training trajectory (OPCET, spread, ill_centered, chirp, cubic)."),
    ("collect", "Run a trajectory on the plant under computed-torque control; record the data."),
    ("train", "Fit the PPLM (GMM/GMR) on a collected dataset."),
    ("evaluate", "Use the PPLM as feedforward in joint tracking (Case 1 or 2)."),
    ("table", "Tables I and II, figures and the report, beside the paper's values."),
    ("models", "The models table (experiment=extended): PPLM, LS, CAD only and oracle."),
    ("regimes", "The regime map (experiment=regimes): where physics-guided data helps."),
]:
    _stage_command(_name, _doc)


# Support diagnostics: like a stage command, but the trajectory must be named, since
# the diagnosis is of one dataset's model (the default trajectory would pass silently).
@app.command("diagnose")
def diagnose(overrides: Optional[List[str]] = OVERRIDES, multirun: bool = MULTIRUN,
             force: bool = FORCE, quiet: bool = QUIET, debug: bool = DEBUG) -> None:
    """Where the model's test states lie against its training states, the predictive std beside
    the error, and figures (trajectory=NAME evaluate=case1|case2)."""
    if not any(o.split("=", 1)[0].lstrip("+") == "trajectory" for o in overrides or ()):
        raise BadInput("diagnose needs trajectory=NAME (e.g. trajectory=catalyst)")
    _run_stage("diagnose", overrides, multirun, force, quiet)


REPRODUCE_OVERRIDES = typer.Argument(
    None, help="Hydra overrides, e.g. experiment=tiny seed=3 stage1.c_max=30")
REPRODUCE_FORCE = typer.Option(
    False, "--force", help="Rebuild every artifact the report needs, upstream ones included "
    "(not only the table).")


@app.command()
def reproduce(overrides: Optional[List[str]] = REPRODUCE_OVERRIDES,
              force: bool = REPRODUCE_FORCE, quiet: bool = QUIET, debug: bool = DEBUG) -> None:
    """Every stage the tables need, for every seed, then the tables, figures and the report in
    outputs/report/<experiment>-<robot>-<table key>/ (outputs/report/latest: the newest).

    seed=S runs one seed, seeds=0,1 several; trajectory.K=V changes every training dataset whose
    trajectory has K (trajectory.w_s: the OPCETs). trajectory= and evaluate= are refused (exit 2):
    reproduce sets both itself; choose with table.datasets=[...] and table.cases=[...].
    """
    from catalyst_cli.commands import reproduce as run

    with _reporting(quiet) as reporter:
        run(tuple(overrides or ()), force=force, reporter=reporter)


@app.command("config")
def config_(stage: str = STAGE, overrides: Optional[List[str]] = OVERRIDES,
            debug: bool = DEBUG) -> None:
    """The resolved config that STAGE reads; the last line is its key."""
    from catalyst_cli.commands import stage_config

    section, inputs, key = stage_config(stage, tuple(overrides or ()))
    typer.echo(yaml.safe_dump(section, sort_keys=False).rstrip())
    if inputs:
        typer.echo(yaml.safe_dump({"inputs": inputs}, sort_keys=False).rstrip())
    typer.echo(f"key: {key}")


@app.command("ls")
def ls(stage: Optional[str] = typer.Argument(None, help="Only this stage's artifacts "
                                             "(default: every stage)."),
       as_json: bool = JSON, debug: bool = DEBUG) -> None:
    """One row per artifact: stage, key, created, summary."""
    from catalyst_cli.commands import LIST_HEADER, list_rows, list_table

    if as_json:
        typer.echo(json.dumps(list_rows(stage), indent=2))
        return
    rows = [[r[f] for f in LIST_HEADER] for r in list_table(stage)]
    widths = [max(len(str(x)) for x in col) for col in zip(LIST_HEADER, *rows)]
    for row in [list(LIST_HEADER), *rows]:
        typer.echo("  ".join(str(x).ljust(w) for x, w in zip(row, widths)).rstrip())


@app.command()
def show(key: str = typer.Argument(..., help="The artifact's key, as `catalyst ls` "
                                   "lists it."),
         as_json: bool = typer.Option(False, "--json", help="Exactly the meta.json, as JSON."),
         debug: bool = DEBUG) -> None:
    """The artifact's meta.json (its config, inputs, code, summary), printed as YAML; --json
    prints it as JSON instead."""
    from catalyst_cli.commands import show_meta

    meta = show_meta(key)
    typer.echo(json.dumps(meta, indent=2, sort_keys=True) if as_json
               else yaml.safe_dump(meta, sort_keys=False).rstrip())


@app.command()
def status(stage: Optional[str] = typer.Argument(
        None, help="The stage to plan for (default: the table, i.e. what reproduce needs)."),
        overrides: Optional[List[str]] = OVERRIDES, debug: bool = DEBUG) -> None:
    """What a command would build, reuse, or rebuild because code changed, without building.

    One line per artifact it needs, upstream first: stage, key, state (cached | build |
    rebuild (code changed) | ...), and the overrides that artifact adds; then the counts.
    """
    from catalyst_cli.commands import artifact_status

    if stage is not None and "=" in stage:  # `catalyst status seed=3`: overrides, no stage
        overrides, stage = [stage, *(overrides or [])], None
    rows = artifact_status(stage, tuple(overrides or ()))
    for r in rows:
        failed = f"[failed last time: {r['failed']}]" if r["failed"] else ""
        typer.echo(" ".join(x for x in (f"{r['stage']:<9} {r['key']}  {r['state']:<24}",
                                        r["overrides"], failed) if x).rstrip())
    counts: dict[str, int] = {}
    for r in rows:
        counts[r["state"]] = counts.get(r["state"], 0) + 1
    n_failed = sum(1 for r in rows if r["failed"])
    typer.echo(", ".join([f"{n} {state}" for state, n in counts.items()]
                         + ([f"{n_failed} failed last time"] if n_failed else [])))


@app.command()
def path(stage: str = STAGE, overrides: Optional[List[str]] = OVERRIDES,
         debug: bool = DEBUG) -> None:
    """The folder of STAGE's artifact for these overrides, whether or not it is built yet
    (stdout: the path; stderr says when it is not built or damaged)."""
    from catalyst_cli.commands import artifact_path

    folder, state = artifact_path(stage, tuple(overrides or ()))
    typer.echo(str(folder))
    if state == "missing":
        typer.echo(f"note: not built yet; `catalyst {stage}` with these overrides builds it",
                   err=True)
    elif state != "ok":
        typer.echo(f"note: damaged ({state}); `catalyst {stage}` with these overrides rebuilds "
                   f"it", err=True)


@app.command()
def gc(dry_run: bool = typer.Option(False, "--dry-run", help="List what would be removed; "
                                    "remove nothing."), old_code: bool = typer.Option(
        False, "--old-code", help="Also remove the artifacts that other code built."),
        debug: bool = DEBUG) -> None:
    """Remove temporary leftovers, damaged, stale and orphaned artifacts. Artifacts that other
    code built are listed apart and removed only with --old-code."""
    from catalyst_cli.commands import collect_garbage

    found = collect_garbage(dry_run=dry_run, old_code=old_code)
    if not any(removed for _, _, removed in found):
        typer.echo("nothing to remove")
    for path_, why, removed in found:
        if removed:
            typer.echo(f"{'would remove' if dry_run else 'removed'} {path_} ({why})")
    kept = [(p, why) for p, why, removed in found if not removed]
    if kept:
        typer.echo(f"built by other code, kept ({len(kept)}; --old-code removes them):")
        for path_, why in kept:
            typer.echo(f"  {path_} ({why})")


# -- Real robots: a trajectory out to the hardware, logged data back in -------------------------
# (catalyst_cli/export.py, stages/imported.py)
@app.command("export")
def export(overrides: Optional[List[str]] = OVERRIDES,
           fmt: Optional[str] = typer.Option(
               None, "--format", help="csv or parquet (default: --out's suffix, else csv); a "
               "suffix naming the other format is refused."),
           out: Optional[str] = typer.Option(None, "--out", help="File with a suffix "
                                             "(x.csv), or folder (one that exists, or DIR/ "
                                             "with a trailing slash) for the default name "
                                             "trajectory-<name>-<key>.<format>; a name with "
                                             "neither is refused."),
           quiet: bool = QUIET, debug: bool = DEBUG) -> None:
    """A training trajectory (Stage 2, built if missing) at its sampling rate, units in the
    column names, for a real robot's controller to play back."""
    from catalyst_cli.commands import validated_job
    from catalyst_cli.export import choose_format, export_trajectory
    from catalyst_cli.store import Store

    fmt = choose_format(fmt, out)
    job = validated_job("stage2", tuple(overrides or ()))
    built, path, info = export_trajectory(Store(), job, fmt, out, Reporter(quiet=quiet))
    typer.echo(f"stage2 {built.meta['key']} {'cached' if built.cached else 'built'} "
               f"{built.seconds:.2f}s {built.path}")
    typer.echo(f"exported trajectory={info['name']}: {info['rows']} rows at "
               f"{info['rate_hz']:.6g} Hz ({info['duration_s']:.6g} s) -> {path}")


IMPORT_OVERRIDES = typer.Argument(
    None, help="Hydra overrides, carried into the printed train command, e.g. experiment=tiny "
    "dataset_cutoff_hz=15")


@app.command("import-dataset")
def import_dataset(path: str = typer.Argument(..., help="CSV or Parquet log (told apart by "
                                              "content) with columns t, q<j>, and tau_applied<j> "
                                              "and/or tau<j>; qd<j>, qdd<j> optional. Bare names "
                                              "(q1) or export's, with the unit."),
                   overrides: Optional[List[str]] = IMPORT_OVERRIDES,
                   robot: Optional[str] = typer.Option(None, "--robot",
                                                       help="conf/robot/<NAME>.yaml."),
                   quiet: bool = QUIET, debug: bool = DEBUG) -> None:
    """Register logged hardware data as a collect artifact; train on it with dataset=<id> (the
    printed command carries the overrides forward)."""
    from catalyst_cli.commands import import_dataset as run
    from catalyst_cli.store import Store

    ident, built, given = run(Store(), path, robot, Reporter(quiet=quiet),
                              tuple(overrides or ()))
    summary = built.meta["summary"]
    typer.echo(f"dataset {ident}: {summary['rows']} rows at {summary['rate_hz']:.6g} Hz from "
               f"{summary['source']}")
    derived = summary.get("derived") or []
    if derived:
        typer.echo(f"derived {' and '.join(derived)} from q (zero-phase low-pass at "
                   f"{summary['derivative_cutoff_hz']:g} Hz, then differences)")
    typer.echo(f"train on it with: catalyst train {' '.join(map(shlex.quote, given))}")
    typer.echo(f"collect {built.meta['key']} {'cached' if built.cached else 'built'} "
               f"{built.seconds:.2f}s {built.path}")


# -- the user's config folder (--config-dir) and robots (new-robot) --------------------------------
def _version(value: bool) -> None:
    if not value:
        return
    from catalyst_cli.commands import version_text

    typer.echo(version_text())
    raise typer.Exit()


@app.callback()
def _options(config_dir: Optional[Path] = CONFIG_DIR,
             version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                          help="Print the version, the commit and the key "
                                               "libraries, then exit.")) -> None:
    # main() takes --config-dir out of the arguments wherever it stands; this declares it for
    # --help only.
    return None


def _take_config_dir(argv: list[str]) -> tuple[list[str], str | None]:
    """``argv`` without ``--config-dir DIR`` (or ``--config-dir=DIR``), and DIR."""
    rest, found = [], None
    args = iter(argv)
    for arg in args:
        if arg == "--config-dir":
            found = next(args, None)
            if found is None:
                raise BadInput("--config-dir needs a directory")
        elif arg.startswith("--config-dir="):
            found = arg.split("=", 1)[1]
        else:
            rest.append(arg)
    if found is not None and not Path(found).expanduser().is_dir():
        raise BadInput(f"--config-dir {found}: no such directory")
    return rest, found


@app.command("new-robot")
def new_robot(name: str = typer.Argument(..., help="The new robot's name."),
              source: str = typer.Option("yaw_pitch_pitch", "--from", metavar="ROBOT",
                                         help="The robot whose files to start from."),
              debug: bool = DEBUG) -> None:
    """Start a robot of your own: ./robots/NAME/ (copies of ROBOT's files, a README) and
    ./conf/robot/NAME.yaml (or beside --config-dir). Refuses to overwrite."""
    from catalyst_cli.config.new_robot import new_robot as make

    for path in make(name, source):
        typer.echo(f"wrote {path}")
    typer.echo(f"next: edit them, then `catalyst reproduce experiment=tiny robot={name}`")


for _info in app.registered_commands:  # every command's help without <bool> beside its flags
    if _info.cls in (None, typer.core.TyperCommand):
        _info.cls = _Command


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    try:
        argv, config_dir = _take_config_dir(argv)
    except BadInput as exc:
        return _fail(exc, exc.exit_code, debug)
    with sigterm_interrupts():  # SIGTERM takes Ctrl-C's way out
        return _with_config_dir(argv, config_dir, debug)


def _with_config_dir(argv: list[str], config_dir: str | None, debug: bool) -> int:
    if config_dir is None:
        return _main(argv, debug)
    from catalyst_cli.config.compose import CONFIG_DIR_ENV

    before = os.environ.get(CONFIG_DIR_ENV)
    # an environment variable, so that sweep workers see it too
    os.environ[CONFIG_DIR_ENV] = str(Path(config_dir).expanduser().resolve())
    try:
        return _main(argv, debug)
    finally:
        if before is None:
            os.environ.pop(CONFIG_DIR_ENV, None)
        else:
            os.environ[CONFIG_DIR_ENV] = before


def _main(argv: list[str], debug: bool) -> int:
    try:
        code = app(args=argv, prog_name="catalyst", standalone_mode=False)
    except CatalystError as exc:
        return _fail(_explained(argv, exc), exc.exit_code, debug)
    except typer.Exit as exc:
        return exc.exit_code
    except typer.Abort:
        typer.echo(f"error: {interrupted_message(None)}", err=True)
        return _interrupted_code()
    except typer.TyperException as exc:  # usage errors: an unknown option, a missing argument
        # `catalyst` alone prints the help and raises a usage error with no message
        message = exc.format_message() or "no command given; the commands are listed above"
        if getattr(exc, "option_name", None) in STORE_OPTIONS:
            message = (f"no option {exc.option_name}: the store is ./outputs of the working "
                       f"directory; set CATALYST_OUTPUTS=DIR to choose another")
        return _fail(BadInput(message), 2, debug)
    except KeyboardInterrupt:
        typer.echo(f"error: {interrupted_message(None)}", err=True)
        return _interrupted_code()
    except Exception as exc:  # an unexpected failure still gets one line
        return _fail(exc, 1, debug, prefix=f"{type(exc).__name__}: ")
    if code == 130:  # typer turns a KeyboardInterrupt (Ctrl-C) into a silent exit 130
        typer.echo(f"error: {interrupted_message(None)}", err=True)
        return _interrupted_code()
    return code if isinstance(code, int) else 0


# Stage commands whose settings live in a section of another name: Stage 2 builds the trajectory
# its `trajectory` group describes (one file per trajectory), so `stage2.K` is never a key.
SECTION_OF = {"stage2": "trajectory"}
# The forms a list-valued key accepts, where a scalar was given (OmegaConf would say "AnyNode is
# not a ListConfig"). report_overrides (reproduce.py) reads the sweep forms as lists.
LIST_FORMS = {"seeds": "seeds=[0,1,2] (reproduce also reads seeds=0,1,2 and "
                       "'seeds=range(0,10)', and seed=3 as one seed)"}


def _explained(argv: list[str], exc: CatalystError) -> CatalystError:
    """A config error reworded where the project can say more than Hydra or OmegaConf: which
    override is wrong and what would be accepted. Done here rather than in config/, which
    every artifact's code hash covers."""
    exc = _named_syntax_error(argv, exc)
    if not isinstance(exc, BadInput):
        return exc
    for better in (_misplaced_section, _not_a_list):
        found = better(argv, exc)
        if found is not None:
            found.__cause__ = exc  # --debug still shows where it came from
            return found
    return exc


def _overrides_in(argv: list[str]) -> list[tuple[str, str, str]]:
    """(argument, key without +/~, value as typed) of each override in ``argv``."""
    out = []
    for arg in argv:
        if arg.startswith("-") or "=" not in arg:
            continue
        key, _, value = arg.partition("=")
        out.append((arg, key.lstrip("+~"), value))
    return out


def _misplaced_section(argv: list[str], exc: BadInput) -> BadInput | None:
    """``stage2.w_ss=1``: Hydra says only that the root has no ``stage2`` (and that stage1 is
    close); name the section that holds Stage 2's settings, and the key there if one is close."""
    text = str(exc)
    for arg, key, _ in _overrides_in(argv):
        head, _, leaf = key.partition(".")
        section = SECTION_OF.get(head)
        if section is None or not (text.startswith(f"{head}: no such key")
                                   or text == f"unknown config section {head!r}"):
            continue
        near = []
        if leaf:
            from catalyst_cli.config import compose

            rest = tuple(a for a, _, _ in _overrides_in(argv) if a != arg)
            try:
                keys = [str(k) for k in compose(rest)[section].keys()]
            except (CatalystError, KeyError):
                keys = []
            near = difflib.get_close_matches(leaf.split(".")[0], keys, n=3, cutoff=0.6)
        guess = f" (did you mean {' or '.join(f'{section}.{k}' for k in near)}?)" if near else ""
        return BadInput(f"{key}: no such key; Stage 2's settings are under {section}{guess}; "
                        f"`catalyst config stage2` lists them")
    return None


def _not_a_list(argv: list[str], exc: BadInput) -> BadInput | None:
    """``seeds=abc``: a scalar where a list belongs; show the forms the key accepts."""
    cause = exc.__cause__
    if cause is None or "is not a ListConfig" not in str(cause):
        return None
    for arg, key, value in _overrides_in(argv):
        if str(exc).startswith(f"invalid config {key}: "):
            forms = LIST_FORMS.get(key, f"{key}=[{value}]")
            return BadInput(f"{arg}: {key} takes a list: {forms}")
    return None


def _named_syntax_error(argv: list[str], exc: CatalystError) -> CatalystError:
    """An override Hydra cannot parse, reworded to name that override and, where it can, what
    is open. Done here rather than in config/, which every artifact's code hash covers."""
    from hydra.errors import OverrideParseException

    if not isinstance(exc.__cause__, OverrideParseException) or "quote it" in str(exc):
        return exc
    from catalyst_cli.config.compose import parse

    for arg in argv:
        if arg.startswith("-") or "=" not in arg:
            continue
        try:
            parse([arg])
        except BadInput as own:
            # a quote left open first: the brackets after it are part of the string
            unclosed = [f"unclosed {q} quote" for q in "'\"" if arg.count(q) % 2] + [
                f"'{o}' is never closed" for o, c in ("[]", "{}", "()") if arg.count(o) > arg.count(c)]
            said = unclosed[0] if unclosed else str(own).removeprefix(
                f"Error parsing override {arg!r}").lstrip("; ")
            named = BadInput(f"{arg}: {said}")
            named.__cause__ = exc  # --debug still shows Hydra's traceback
            return named
    return exc


def _fail(exc: BaseException, code: int, debug: bool, prefix: str = "") -> int:
    if debug:
        import traceback

        traceback.print_exception(exc, file=sys.stderr)
    message = " ".join(str(exc).split()) or type(exc).__name__
    typer.echo(f"error: {prefix}{message}", err=True)
    return code


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

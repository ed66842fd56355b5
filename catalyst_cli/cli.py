"""The `catalyst` command line. Thin: it parses, then hands over to stages/ and store/."""

from __future__ import annotations

import json
import sys
from typing import List, Optional

import typer
import yaml

from catalyst_cli.errors import BadInput, CatalystError
from catalyst_cli.progress import Reporter

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="CATALYST: physics-guided training data for GMM/GMR robot dynamics models.")

OVERRIDES = typer.Argument(None, help="Hydra overrides, e.g. stage1.c_max=30 trajectory=cubic")
MULTIRUN = typer.Option(False, "-m", "--multirun", help="Sweep: a=1,2,3 runs every point.")
FORCE = typer.Option(False, "--force", help="Rebuild this stage even if it is cached.")
QUIET = typer.Option(False, "--quiet", help="No progress output.")
DEBUG = typer.Option(False, "--debug", help="Show tracebacks.")


def _run_stage(stage: str, overrides, multirun: bool, force: bool, quiet: bool) -> None:
    from catalyst_cli.commands import run_stage

    run_stage(stage, tuple(overrides or ()), multirun=multirun, force=force,
              reporter=Reporter(quiet=quiet))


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
]:
    _stage_command(_name, _doc)


# Support diagnostics (issue 17): like a stage command, but the trajectory must be named, since
# the diagnosis is of one dataset's model (the default trajectory would pass silently).
@app.command("diagnose")
def diagnose(overrides: Optional[List[str]] = OVERRIDES, multirun: bool = MULTIRUN,
             force: bool = FORCE, quiet: bool = QUIET, debug: bool = DEBUG) -> None:
    """Where the model's test states lie against its training states, the predictive std beside
    the error, and figures (trajectory=NAME evaluate=case1|case2)."""
    if not any(o.split("=", 1)[0].lstrip("+") == "trajectory" for o in overrides or ()):
        raise BadInput("diagnose needs trajectory=NAME (e.g. trajectory=catalyst)")
    _run_stage("diagnose", overrides, multirun, force, quiet)


@app.command()
def reproduce(overrides: Optional[List[str]] = OVERRIDES, force: bool = FORCE,
              quiet: bool = QUIET, debug: bool = DEBUG) -> None:
    """Every stage the tables need, for every seed, then the tables, figures and outputs/report/."""
    from catalyst_cli.commands import reproduce as run

    run(tuple(overrides or ()), force=force, reporter=Reporter(quiet=quiet))


@app.command("config")
def config_(stage: str, overrides: Optional[List[str]] = OVERRIDES,
            debug: bool = DEBUG) -> None:
    """The resolved config that STAGE reads; the last line is its key."""
    from catalyst_cli.commands import stage_config

    section, inputs, key = stage_config(stage, tuple(overrides or ()))
    typer.echo(yaml.safe_dump(section, sort_keys=False).rstrip())
    if inputs:
        typer.echo(yaml.safe_dump({"inputs": inputs}, sort_keys=False).rstrip())
    typer.echo(f"key: {key}")


@app.command("ls")
def ls(stage: Optional[str] = typer.Argument(None), as_json: bool = typer.Option(
        False, "--json"), debug: bool = DEBUG) -> None:
    """One row per artifact: stage, key, created, summary."""
    from catalyst_cli.commands import list_rows

    rows = list_rows(stage)
    if as_json:
        typer.echo(json.dumps(rows, indent=2))
        return
    for r in rows:
        typer.echo(f"{r['stage']:<9} {r['key']}  {r['created']:<25}  {r['summary']}")


@app.command()
def show(key: str, as_json: bool = typer.Option(False, "--json"), debug: bool = DEBUG) -> None:
    """The artifact's meta.json."""
    from catalyst_cli.commands import show_meta

    meta = show_meta(key)
    typer.echo(json.dumps(meta, indent=2, sort_keys=True) if as_json
               else yaml.safe_dump(meta, sort_keys=False).rstrip())


@app.command()
def gc(dry_run: bool = typer.Option(False, "--dry-run"), debug: bool = DEBUG) -> None:
    """Remove temporary leftovers and artifacts no config reaches."""
    from catalyst_cli.commands import collect_garbage

    for path, why in collect_garbage(dry_run=dry_run):
        typer.echo(f"{'would remove' if dry_run else 'removed'} {path} ({why})")


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    debug = "--debug" in argv
    try:
        code = app(args=argv, prog_name="catalyst", standalone_mode=False)
    except CatalystError as exc:
        return _fail(exc, exc.exit_code, debug)
    except typer.Exit as exc:
        return exc.exit_code
    except typer.Abort:
        typer.echo("error: interrupted", err=True)
        return 130
    except typer.TyperException as exc:  # usage errors: an unknown option, a missing argument
        # `catalyst` alone prints the help and raises a usage error with no message
        message = exc.format_message() or "no command given; the commands are listed above"
        return _fail(BadInput(message), 2, debug)
    except KeyboardInterrupt:
        typer.echo("error: interrupted; no artifact was published", err=True)
        return 130
    except Exception as exc:  # an unexpected failure still gets one line
        return _fail(exc, 1, debug, prefix=f"{type(exc).__name__}: ")
    if code == 130:  # typer turns a KeyboardInterrupt (Ctrl-C) into a silent exit 130
        typer.echo("error: interrupted; no artifact was published", err=True)
    return code if isinstance(code, int) else 0


def _fail(exc: BaseException, code: int, debug: bool, prefix: str = "") -> int:
    if debug:
        import traceback

        traceback.print_exception(exc, file=sys.stderr)
    message = " ".join(str(exc).split()) or type(exc).__name__
    typer.echo(f"error: {prefix}{message}", err=True)
    return code


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

"""Progress on stderr, in one of three modes.

- ``bars``: stdout and stderr are a terminal. Live bars (rich): one for the artifacts the command
  builds (with an ETA), one per running build step (with an ETA where its total is known), and a
  line per finished artifact above them.
- ``lines``: no terminal (a pipe, ``nohup``, a log file). One line per finished artifact, so a
  long run shows life: ``[3/40] collect 99ef756624fd43c7 trajectory=chirp seed=0: built in
  4.21s, 37 left``.
- ``quiet``: ``--quiet``. Nothing but warnings.

Warnings reach stderr in every mode: they may change how results are read. stdout is left to the
commands (its last line is the INTERFACE.md contract).
"""

from __future__ import annotations

import contextlib
import sys
from typing import Callable, Iterator

from rich.console import Console
from rich.progress import (BarColumn, Progress, ProgressColumn, SpinnerColumn, Task, TextColumn,
                           TimeElapsedColumn)
from rich.text import Text


class _Count(ProgressColumn):
    """``3/40`` where the total is known, nothing where it is not."""

    def render(self, task: Task) -> Text:
        if task.total is None:
            return Text("")
        return Text(f"{task.completed:.0f}/{task.total:.0f}", style="progress.download")


class _Remaining(ProgressColumn):
    """The ETA where the total is known: the average time per step so far times the steps left
    (steadier than rich's 30 s window when one step takes minutes); nothing without a total."""

    def render(self, task: Task) -> Text:
        if task.total is None:
            return Text("")
        if not task.completed or task.elapsed is None:
            return Text("ETA -:--:--", style="progress.remaining")
        left = task.elapsed * max(task.total - task.completed, 0) / task.completed
        minutes, seconds = divmod(int(round(left)), 60)
        hours, minutes = divmod(minutes, 60)
        return Text(f"ETA {hours}:{minutes:02d}:{seconds:02d}", style="progress.remaining")


class Reporter:
    """What a command shows while it runs; see the module docstring for the modes."""

    def __init__(self, quiet: bool = False, mode: str | None = None):
        self._err = Console(stderr=True, soft_wrap=True, highlight=False)
        if quiet:
            mode = "quiet"
        elif mode is None:
            mode = "bars" if sys.stdout.isatty() and self._err.is_terminal else "lines"
        self.mode = mode
        self.quiet = mode == "quiet"
        self.finished = 0  # artifacts this command built so far
        self.announce = True  # a line per artifact (False in a launcher's task: the driver says)
        self._planned: int | None = None
        self._missing: dict[tuple[str, str], str] = {}  # planned and missing: (stage, key) -> label
        self._announced: set[tuple[str, str]] = set()
        self._progress: Progress | None = None
        self._overall = None
        self._open = 0

    # -- messages ---------------------------------------------------------------------------------
    def warn(self, message: str) -> None:
        """A warning always reaches stderr, quiet or not: it may change how results are read."""
        self._print(f"warning: {message}")

    def info(self, message: str) -> None:
        if not self.quiet:
            self._print(message)

    def _print(self, line: str) -> None:
        if self._progress is not None:  # above the live bars
            self._progress.console.print(line, markup=False, highlight=False)
        else:
            sys.stderr.write(line + "\n")
            sys.stderr.flush()

    # -- artifacts ---------------------------------------------------------------------------------
    def plan(self, n: int, description: str,
             missing: dict[tuple[str, str], str] | None = None) -> None:
        """This command will build ``n`` artifacts: the count behind "N left" and the top bar.

        ``missing``: (stage, key) -> label of those of them the store lacked when planned (not
        those rebuilt by --force). Another process may build one of them meanwhile, and a pool
        worker may publish one after an interruption; the store tells, so each is still
        announced and counted (``found``, ``settle``).
        """
        self._planned = n
        self._missing = dict(missing or {})
        if self.mode == "bars" and n > 0:
            self._start()
            self._overall = self._progress.add_task(f"{description}: built", total=n)

    def built(self, stage: str, key: str, label: str, seconds: float) -> None:
        """One artifact was built and published."""
        self._announce(stage, key, label, f"built in {seconds:.2f}s")

    def expects(self, stage: str, key: str) -> bool:
        """Whether (stage, key) was planned as missing and is not announced yet."""
        return (stage, key) in self._missing and (stage, key) not in self._announced

    def found(self, stage: str, key: str, label: str, seconds: float) -> None:
        """A planned artifact turned out to be in the store when its turn came: another process
        built it meanwhile (this one waited ``seconds`` for it). Silent for any other."""
        if self.expects(stage, key):
            waited = f" (waited {seconds:.2f}s)" if seconds >= 0.005 else ""
            self._announce(stage, key, label, f"built by another process{waited}")

    def settle(self, published: Callable[[str, str], dict | None]) -> int:
        """After an interruption: announce every planned artifact that the store now holds
        whole but that was not announced (a pool worker finishes and publishes the build it
        holds after the driver stopped listening), and return how many planned artifacts are
        finished. ``published(stage, key)``: the artifact's meta.json if it is whole, else
        None."""
        for (stage, key), label in self._missing.items():
            if (stage, key) in self._announced:
                continue
            meta = published(stage, key)
            if meta is not None:
                self.built(stage, key, label, float(meta.get("wall_s") or 0.0))
        return self.finished

    def _announce(self, stage: str, key: str, label: str, what: str) -> None:
        self.finished += 1
        self._announced.add((stage, key))
        if self._overall is not None:
            self._progress.advance(self._overall, 1)
        if self.quiet or not self.announce:
            return
        where = f" {label}" if label else ""
        head, tail = "", ""
        if self._planned is not None:
            head = f"[{self.finished}/{self._planned}] "
            tail = f", {max(self._planned - self.finished, 0)} left"
        self._print(f"{head}{stage} {key}{where}: {what}{tail}")

    # -- steps inside one build -------------------------------------------------------------------
    @contextlib.contextmanager
    def task(self, description: str, total: float | None) -> Iterator[Callable[[float], None]]:
        """A bar for one step (a spinner and the elapsed time when ``total`` is None); yields
        ``advance(n)``. Drawn only in a terminal."""
        if self.mode != "bars":
            yield lambda n=1: None
            return
        self._start()
        task = self._progress.add_task(description, total=total)
        self._open += 1
        try:
            yield lambda n=1: self._progress.advance(task, n)
        finally:
            self._progress.remove_task(task)
            self._open -= 1
            if self._open == 0 and self._overall is None:
                self.close()

    def _start(self) -> None:
        if self._progress is None:
            self._progress = Progress(
                SpinnerColumn(), TextColumn("{task.description}"), BarColumn(), _Count(),
                TimeElapsedColumn(), _Remaining(), console=self._err, transient=True)
            self._progress.start()

    def close(self) -> None:
        """Stop the live bars (before an error line or the command's last line is printed)."""
        if self._progress is not None:
            self._progress.stop()
            self._progress, self._overall, self._open = None, None, 0

    def __enter__(self) -> "Reporter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def count(n: int, noun: str, plural: str | None = None) -> str:
    """``1 artifact``, ``2 artifacts``."""
    return f"{n} {noun if n == 1 else plural or noun + 's'}"


def describe(job) -> str:
    """What tells one artifact of a stage from another in a progress line: its trajectory, case
    and seed, where the stage has them (e.g. ``trajectory=chirp evaluate=case1 seed=0``); an
    imported log is ``dataset=<id>``."""
    if job.stage in ("stage1", "table", "models", "regimes"):
        return ""
    cfg = job.cfg
    if job.stage != "stage2" and cfg.get("dataset") is not None:  # an imported log: no trajectory
        parts = [f"dataset={cfg.dataset}"]
        if job.stage == "collect":  # its key has no seed: one log is one dataset
            return parts[0]
    else:
        parts = [f"trajectory={cfg.trajectory.name}"]
        if cfg.trajectory.family == "opcet":  # Fig. 6's sweep builds several of one name
            parts.append(f"w_s={cfg.trajectory.w_s:g}")
    if job.stage == "evaluate":
        parts.append(f"evaluate={cfg.evaluate.name}")
    if job.stage in ("train", "evaluate") and cfg.train.model != "pplm":  # the models beyond the paper's
        parts.append(f"train.model={cfg.train.model}")
    elif job.stage in ("train", "evaluate") and cfg.train.target != "paper":  # a residual PPLM
        parts.append(f"train.target={cfg.train.target}")
    parts.append(f"seed={cfg.seed}")
    return " ".join(parts)


SILENT = Reporter(quiet=True)

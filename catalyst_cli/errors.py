"""The three kinds of failure the CLI reports, each with its exit status."""

import contextlib
import signal
import threading


class CatalystError(Exception):
    """Base class: a failure with a one-line message meant for the user."""

    exit_code = 1


class BadInput(CatalystError, ValueError):
    """Bad input: an invalid override or config, an unreadable robot or data file (exit 2)."""

    exit_code = 2


class RuntimeFailure(CatalystError, RuntimeError):
    """A run that started from valid input but failed (a dead worker, a lock held too long, a
    stage not yet built). A diverging simulation is not one: it is a published result."""

    exit_code = 1


# -- SIGTERM: what SLURM's time limit and `timeout` send ----------------------------------------
# Python's default for SIGTERM is to die at once: no message, the temporary folder of a build in
# progress left behind, joblib's worker semaphores leaked. Raised as KeyboardInterrupt instead, it
# takes Ctrl-C's way out (cleanup, the "interrupted" line), and the exit status says which signal.
SIGTERM_EXIT = 143  # 128 + 15, what a shell reports for a process SIGTERM ended


class _Received:
    sigterm = False


def _interrupt(signum, frame):
    _Received.sigterm = True
    raise KeyboardInterrupt("SIGTERM")


@contextlib.contextmanager
def sigterm_interrupts():
    """Within the block, SIGTERM raises KeyboardInterrupt (``sigterm_received()`` then says so).
    Only where SIGTERM is at its default and in the main thread (signals are delivered there):
    a handler someone else set is kept."""
    if (threading.current_thread() is not threading.main_thread()
            or signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL):
        yield
        return
    _Received.sigterm = False
    signal.signal(signal.SIGTERM, _interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)


def sigterm_received() -> bool:
    """Whether the interruption being handled came from SIGTERM rather than Ctrl-C."""
    return _Received.sigterm

"""The three kinds of failure the CLI reports, each with its exit status."""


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

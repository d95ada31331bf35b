"""Errors of the headless runs layer."""

from evolution.evaluation.protocol import EvaluatorUnavailable  # noqa: F401  (declared where a backend refuses)
from evolution.strategies.marks import NoPicks  # noqa: F401  (declared where aesthetic breeding refuses)


class UserError(Exception):
    """A problem with what the user asked for; the CLI prints it as one line and exits 1."""


class RunBusy(RuntimeError):
    """Another live process owns this run."""


class AlreadyRunning(RuntimeError):
    """This runner's generation loop is already running: a second start is refused."""


class StoreWriteError(UserError):
    """The store cannot take a write (disk full, read-only): the run stops, what is committed stays."""

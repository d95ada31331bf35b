"""Errors of the headless runs layer."""


class UserError(Exception):
    """A problem with what the user asked for; the CLI prints it as one line and exits 1."""


class RunBusy(RuntimeError):
    """Another live process owns this run."""


class AlreadyRunning(RuntimeError):
    """This runner's generation loop is already running: a second start is refused."""


class NoPicks(Exception):
    """Aesthetic mode (SPEC §7) with nothing picked yet: the next generation cannot be bred."""


class StoreWriteError(UserError):
    """The store cannot take a write (disk full, read-only): the run stops, what is committed stays."""

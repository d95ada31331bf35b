"""Why the lab refuses a request: domain errors, no HTTP in sight.

The web layer maps each kind to a status code (:mod:`app.web.errors`); the viewer shows the
message. A broken body file is :class:`sim.errors.BodyFileError` (with line and column).
"""


class LabError(Exception):
    """A request the lab cannot honour; the message says why, in one line."""


class NotFound(LabError):
    """No such run, generation or individual."""


class Conflict(LabError):
    """The request does not fit the lab's state (e.g. a mark on a run that is not current)."""


class InvalidRequest(LabError):
    """The request itself is malformed (a body name, a body too large, an unknown choice)."""


class Starting(LabError):
    """The lab has no run yet."""

"""Errors a user's body file can cause, reported as ``FILE:LINE:COLUMN: message``."""

from __future__ import annotations


class BodyFileError(ValueError):
    """A syntax or semantic error in a body file (docs/design.md §2).

    ``line`` and ``column`` are 1-based and point at the offending token (or just past
    the end of the line when something is missing). ``message`` names what was expected
    and what was found.
    """

    def __init__(self, filename: str, line: int, column: int, message: str):
        self.filename = filename
        self.line = line
        self.column = column
        self.message = message
        super().__init__(f"{filename}:{line}:{column}: {message}")

"""Errors of the app layer that reach the user as one readable line."""


class UserError(Exception):
    """A problem with what the user asked for; the CLI prints it as one line and exits 1."""

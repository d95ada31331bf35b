"""The API's dependencies: the lab every route reaches, and the guard of every change.

``CHANGES`` is the dependency list of every state-changing route: the token check of the
lab's :class:`~app.lab.access.AccessPolicy` (Host and Origin are checked before any route,
by :class:`~app.web.guard.AccessGuard`).
"""

from __future__ import annotations

from fastapi import Depends, Header, HTTPException, Query, Request

from ..lab import Lab


def get_lab(request: Request) -> Lab:
    return request.app.state.lab


def require_token(request: Request, x_evolab_token: str | None = Header(None),
                  token: str | None = Query(None)) -> None:
    """A no-op unless the server was started with ``--token``; then the header
    ``X-Evolab-Token`` or ``?token=`` must carry it (compared as bytes, in constant time)."""
    # a header arrives as latin-1 text: its raw bytes are the UTF-8 of a non-ASCII token
    given = x_evolab_token.encode("latin-1") if x_evolab_token else token
    if not request.app.state.policy.token_ok(given):
        raise HTTPException(401, "this lab requires its token for changes: header X-Evolab-Token or ?token=")


CHANGES = [Depends(require_token)]

"""The API's dependencies: the lab every route reaches, and the guard of every change.

``CHANGES`` is the dependency list of every state-changing route: the one place where a
request is checked before it may change the lab (today the token; the place for Origin
and Host checks).
"""

from __future__ import annotations

import secrets

from fastapi import Depends, Header, HTTPException, Query, Request

from ..lab import Lab


def get_lab(request: Request) -> Lab:
    return request.app.state.lab


def require_token(request: Request, x_evolab_token: str | None = Header(None),
                  token: str | None = Query(None)) -> None:
    """A no-op unless the server was started with ``--token``; then the header
    ``X-Evolab-Token`` or ``?token=`` must carry it (compared as bytes, in constant time)."""
    expected = request.app.state.token
    if expected is None:
        return
    given = x_evolab_token or token
    if not given or not secrets.compare_digest(given.encode("utf-8"), expected.encode("utf-8")):
        raise HTTPException(401, "this lab requires its token for changes: header X-Evolab-Token or ?token=")


CHANGES = [Depends(require_token)]

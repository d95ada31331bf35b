"""The FastAPI app on a lab: the routers, the error mapping, the static page at ``/``.

Every request first passes the lab's :class:`~app.lab.access.AccessPolicy` in the
:class:`~app.web.guard.AccessGuard` (foreign ``Host`` or cross-site change → 403, a body
over ``MAX_REQUEST_BYTES`` → 413). ``/docs`` is served with local Swagger UI assets
(``fastapi-offline``), so it works without internet.

The page ships inside the package (``app/web/static/``: the repository's ``static/``
directory, linked in the checkout and copied into a wheel as package data), found with
:mod:`importlib.resources`.
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

from fastapi import FastAPI
from fastapi_offline import FastAPIOffline
from fastapi.responses import FileResponse
from fastapi.staticfiles import StaticFiles

from ..lab import Lab
from ..lab.access import AccessPolicy
from . import errors
from .guard import AccessGuard
from .routers import body, health, preference, run, runs, selection

STATIC = Path(str(files(__package__) / "static"))
MAX_REQUEST_BYTES = 256 * 1024  # a body file is at most 64 KiB; JSON-escaped it stays well below


def create_app(lab: Lab, token: str | None = None, viser_url: str | None = None,
               policy: AccessPolicy | None = None) -> FastAPI:
    """The app; ``policy`` defaults to a loopback lab's (any port, the given token)."""
    if policy is None:
        policy = AccessPolicy.for_bind("127.0.0.1", (), token)
    app = FastAPIOffline(title="evolab", version=lab.version,
                  description="An evolution lab after Hakl (2003): runs, generations, individuals, human selection,"
                              " the body file.")
    app.state.lab = lab
    app.state.policy = policy
    app.state.viser_url = viser_url
    for r in (health, run, runs, body, selection, preference):
        app.include_router(r.router)
    errors.install(app)
    app.add_middleware(AccessGuard, policy=policy, max_body=MAX_REQUEST_BYTES)

    @app.get("/", include_in_schema=False)
    def index():
        return FileResponse(STATIC / "index.html")

    app.mount("/static", StaticFiles(directory=STATIC), name="static")
    return app

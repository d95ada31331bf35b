"""The FastAPI app on a lab: the routers, the error mapping, the static page at ``/``.

The page ships inside the package (``app/web/static/``: the repository's ``static/``
directory, linked in the checkout and copied into a wheel as package data), found with
:mod:`importlib.resources`.
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

from fastapi import FastAPI
from fastapi.responses import FileResponse
from fastapi.staticfiles import StaticFiles

from ..lab import Lab
from . import errors
from .routers import body, health, run, runs, selection

STATIC = Path(str(files(__package__) / "static"))


def create_app(lab: Lab, token: str | None = None, viser_url: str | None = None) -> FastAPI:
    app = FastAPI(title="evolab", version=lab.version,
                  description="An evolution lab after Hakl (2003): runs, generations, individuals, human selection,"
                              " the body file.")
    app.state.lab = lab
    app.state.token = token
    app.state.viser_url = viser_url
    for r in (health, run, runs, body, selection):
        app.include_router(r.router)
    errors.install(app)

    @app.get("/", include_in_schema=False)
    def index():
        return FileResponse(STATIC / "index.html")

    app.mount("/static", StaticFiles(directory=STATIC), name="static")
    return app

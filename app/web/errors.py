"""The lab's refusals as HTTP: one status per kind of domain error, a readable ``detail``.

A broken body file is a 422 whose detail carries ``line``, ``column`` and the
``FILE:LINE:COLUMN: message`` text; a malformed request a 422 naming the field; never a 500
for anything a client sent. Anything unexpected is a bug: its traceback is logged
(``evolab.web``), counted in ``app.state.internal_errors`` (the tests assert it stays 0) and
answered 500 with a readable one-line message.
"""

from __future__ import annotations

import logging

from fastapi import FastAPI
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse

from sim.errors import BodyFileError

from ..lab import Conflict, InvalidRequest, LabError, NotFound, Starting

STATUS: dict[type[LabError], int] = {NotFound: 404, Conflict: 409, InvalidRequest: 422, Starting: 503}


def status_of(exc: LabError) -> int:
    return next((STATUS[k] for k in type(exc).__mro__ if k in STATUS), 400)


log = logging.getLogger("evolab.web")


def install(app: FastAPI) -> None:
    app.state.internal_errors = 0

    @app.exception_handler(LabError)
    def _lab_error(request, exc: LabError):
        return JSONResponse({"detail": str(exc)}, status_code=status_of(exc))

    @app.exception_handler(BodyFileError)
    def _body_error(request, exc: BodyFileError):
        return JSONResponse({"detail": {"message": str(exc), "line": exc.line, "column": exc.column,
                                        "error": exc.message}}, status_code=422)

    @app.exception_handler(RequestValidationError)
    def _validation(request, exc: RequestValidationError):
        parts = []
        for err in exc.errors():
            loc = ".".join(str(p) for p in err.get("loc", ()) if p != "body")
            parts.append(f"{loc}: {err.get('msg')}" if loc else str(err.get("msg")))
        errors = [{"loc": list(e.get("loc", ())), "msg": str(e.get("msg")), "type": str(e.get("type"))}
                  for e in exc.errors()]
        return JSONResponse({"detail": "; ".join(parts) or "invalid request", "errors": errors}, status_code=422)

    @app.exception_handler(Exception)
    def _unexpected(request, exc: Exception):
        app.state.internal_errors += 1
        log.error("%s %s failed", request.method, request.url.path, exc_info=exc)
        return JSONResponse({"detail": f"internal error: {type(exc).__name__}: {exc}"}, status_code=500)

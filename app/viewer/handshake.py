"""A check in front of the Viser websocket's handshake (viser 1.1.1 has none of its own).

viser serves its client page and its websocket from one ``websockets`` server whose
``serve(...)`` call is made inside ``ViserServer.__init__`` (the constructor waits until
the port is bound). :func:`guarded_viser_server` builds the server while
``websockets.asyncio.server.serve`` is wrapped, so that its ``process_request`` hook first
asks the lab's :class:`~app.lab.access.AccessPolicy`: a request naming another host
(DNS rebinding) or a websocket handshake from a page of another origin is answered
``403 Forbidden`` and never reaches viser. The wrapper is installed only for the duration
of the constructor, under a lock, and the construction fails loudly if viser did not go
through it (a viser upgrade that changed this must not leave the lab unguarded).
"""

from __future__ import annotations

import http
import threading

import websockets.asyncio.server as ws_server

from ..lab.access import AccessPolicy

_PATCH_LOCK = threading.Lock()
CHECKED = ("Host", "Origin", "Referer", "Upgrade")


class UnguardedServer(RuntimeError):
    """viser did not start its server through ``websockets.asyncio.server.serve``."""


def _guard(policy: AccessPolicy, inner):
    def process_request(connection, request):
        h = request.headers
        doubled = [n for n in CHECKED if len(h.get_all(n)) > 1]  # websockets' get() raises on these
        if doubled:
            return connection.respond(http.HTTPStatus.FORBIDDEN, f"more than one {doubled[0]} header\n")
        is_ws = (h.get("Upgrade") or "").lower() == "websocket"
        why = policy.refusal(h, state_changing=is_ws)
        if why is not None:
            return connection.respond(http.HTTPStatus.FORBIDDEN, why + "\n")
        return inner(connection, request) if inner is not None else None

    return process_request


def guarded_viser_server(policy: AccessPolicy, **kwargs):
    """``viser.ViserServer(**kwargs)`` whose every request passes ``policy`` first."""
    import viser

    original = ws_server.serve
    used = []

    def serve(*args, **kw):
        kw["process_request"] = _guard(policy, kw.get("process_request"))
        used.append(True)
        return original(*args, **kw)

    with _PATCH_LOCK:
        ws_server.serve = serve
        try:
            server = viser.ViserServer(**kwargs)
        finally:
            ws_server.serve = original
    if not used:
        server.stop()
        raise UnguardedServer("viser's websocket server could not be guarded (a viser version this lab does not"
                              " know?); refusing to serve an unguarded lab")
    return server

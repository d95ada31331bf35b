"""The API's front door: an ASGI middleware enforcing the lab's
:class:`~app.lab.access.AccessPolicy` before any route runs.

* every request must name one of the lab's hosts (``Host``; DNS rebinding) → else 403;
* a state-changing request (any method but GET, HEAD, OPTIONS) from a page of another
  origin (``Origin``, or ``Referer`` without it) → 403, token or not — so a page the user
  happens to visit cannot pause, step or restart a lab on localhost;
* a request body larger than ``max_body`` bytes → 413 (checked on ``Content-Length`` and
  while the body streams in, so a chunked upload cannot get past it).

Refusals are JSON ``{"detail": "..."}`` like every other API error.
"""

from __future__ import annotations

import json

from ..lab.access import AccessPolicy

SAFE_METHODS = ("GET", "HEAD", "OPTIONS")


class _Headers:
    """Case-insensitive ``get`` over an ASGI scope's raw headers."""

    def __init__(self, raw):
        self._d = {}
        for k, v in raw:
            self._d.setdefault(k.decode("latin-1").lower(), v.decode("latin-1"))

    def get(self, name: str, default=None):
        return self._d.get(name.lower(), default)


class _TooLarge(Exception):
    pass


async def _send_json(send, status: int, detail: str) -> None:
    body = json.dumps({"detail": detail}).encode("utf-8")
    await send({"type": "http.response.start", "status": status,
                "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode())]})
    await send({"type": "http.response.body", "body": body})


class AccessGuard:
    """``app.add_middleware(AccessGuard, policy=..., max_body=...)``."""

    def __init__(self, app, policy: AccessPolicy, max_body: int = 256 * 1024):
        self.app = app
        self.policy = policy
        self.max_body = int(max_body)

    async def __call__(self, scope, receive, send):
        if scope["type"] not in ("http", "websocket"):
            return await self.app(scope, receive, send)
        headers = _Headers(scope.get("headers", ()))
        changing = scope["type"] == "websocket" or scope.get("method", "GET").upper() not in SAFE_METHODS
        why = self.policy.refusal(headers, changing)
        if why is not None:
            if scope["type"] == "websocket":
                await send({"type": "websocket.close", "code": 1008})
                return
            return await _send_json(send, 403, why)
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        length = headers.get("content-length")
        if length is not None:
            try:
                too_large = int(length) > self.max_body
            except ValueError:
                return await _send_json(send, 400, f"Content-Length must be a number, found {length!r}")
            if too_large:
                return await _send_json(send, 413, f"request body too large: {length} bytes"
                                                   f" (at most {self.max_body})")
        seen = 0
        started = False

        async def limited_receive():
            nonlocal seen
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > self.max_body:
                    raise _TooLarge()
            return message

        async def tracking_send(message):
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
            await send(message)

        try:
            await self.app(scope, limited_receive, tracking_send)
        except _TooLarge:
            if not started:
                await _send_json(send, 413, f"request body too large (at most {self.max_body} bytes)")

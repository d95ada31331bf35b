"""Who may change the lab: the one access policy both doors (the HTTP API and the Viser
websocket) enforce.

* **Host** (DNS rebinding): a request must name one of the lab's own hosts in its ``Host``
  header — the loopback names when the lab binds loopback, the bound address too when it
  binds another one. A lab bound to a wildcard address (``0.0.0.0``, ``::``) cannot know
  every name it is reached by: there every host is accepted unless ``extra_hosts`` are
  given, and the token protects the changes.
* **Origin** (cross-site requests): a browser sends the page's origin with every
  state-changing request and every websocket handshake. It must be one of the lab's own
  origins: ``http://HOST:PORT`` for an allowed host and one of the lab's ports (the API's
  and the viewer's). A request without ``Origin`` falls back on ``Referer``; one with
  neither is not from a browser page and passes (curl, scripts, tests). ``Origin: null``
  (sandboxed frames, ``file://`` pages) never passes.
* **Token**: when set, every change needs it; compared as UTF-8 bytes in constant time
  (``secrets.compare_digest`` raises on non-ASCII ``str``).
"""

from __future__ import annotations

import ipaddress
import secrets
from dataclasses import dataclass
from urllib.parse import urlsplit

LOOPBACK_NAMES = ("127.0.0.1", "localhost", "::1")
WILDCARDS = ("0.0.0.0", "::", "")


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _split_host(value: str) -> tuple[str, int | None] | None:
    """``host[:port]`` (IPv6 in brackets) → (lower-case host without brackets, port)."""
    try:
        parts = urlsplit("//" + value.strip())
        host, port = parts.hostname, parts.port
    except ValueError:
        return None
    if not host:
        return None
    return host.lower(), port


@dataclass(frozen=True)
class AccessPolicy:
    """The hosts, ports and token of one lab (``for_bind`` builds it from the server's options)."""

    hosts: frozenset[str] | None  # None: any host (wildcard bind without extra hosts)
    ports: frozenset[int]
    token: bytes | None = None

    @classmethod
    def for_bind(cls, host: str, ports, token: str | None = None, extra_hosts=()) -> "AccessPolicy":
        bind = host.strip("[]").lower()
        names: set[str] | None = set(LOOPBACK_NAMES) | {h.strip("[]").lower() for h in extra_hosts}
        if bind in WILDCARDS:
            names = names if extra_hosts else None
        else:
            names.add(bind)
        return cls(None if names is None else frozenset(names), frozenset(int(p) for p in ports),
                   token.encode("utf-8") if token else None)

    # ---- the checks ---------------------------------------------------------------------
    def host_allowed(self, host_header: str | None) -> bool:
        """The ``Host`` header names this lab (one of its hosts, with one of its ports or none)."""
        if host_header is None:
            return False
        split = _split_host(host_header)
        if split is None:
            return False
        host, port = split
        if port is not None and port not in self.ports:
            return False
        return self.hosts is None or host in self.hosts

    def origin_allowed(self, origin: str) -> bool:
        """An ``Origin`` (or the origin of a ``Referer``) is one of this lab's own."""
        try:
            parts = urlsplit(origin.strip())
            scheme, host, port = parts.scheme, parts.hostname, parts.port
        except ValueError:
            return False
        if scheme not in ("http", "https") or not host:
            return False
        port = port if port is not None else (443 if scheme == "https" else 80)
        if port not in self.ports:
            return False
        return self.hosts is None or host.lower() in self.hosts

    def refusal(self, headers, state_changing: bool) -> str | None:
        """Why a request with these headers (a mapping with case-insensitive ``get``) is
        refused, or None. Every request must name an allowed host; a state-changing one
        (and every websocket handshake) must not come from another origin."""
        if not self.host_allowed(headers.get("host")):
            return f"host {headers.get('host')!r} is not this lab's (DNS rebinding protection)"
        if not state_changing:
            return None
        origin = headers.get("origin")
        if origin is not None:
            if origin.strip() == "null" or not self.origin_allowed(origin):
                return f"requests from origin {origin!r} may not change this lab"
            return None
        referer = headers.get("referer")
        if referer is not None and not self.origin_allowed(referer):
            return "requests from another site may not change this lab"
        return None

    def token_ok(self, given: str | bytes | None) -> bool:
        """True if no token is set, or ``given`` is it (bytes, constant time)."""
        if self.token is None:
            return True
        if given is None:
            return False
        raw = given.encode("utf-8") if isinstance(given, str) else bytes(given)
        return secrets.compare_digest(raw, self.token)

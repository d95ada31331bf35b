"""The lab's doors: Host and Origin checks on the HTTP API and the Viser websocket, body
size limits, tokens compared as bytes."""

from __future__ import annotations

import http.client

import pytest
from fastapi import FastAPI, Request
from fastapi.testclient import TestClient

from app.lab.access import AccessPolicy, is_loopback
from app.web.guard import AccessGuard
from support import free_port, scaled

API, VIEWER = 8000, 8080


def loopback_policy(token=None):
    return AccessPolicy.for_bind("127.0.0.1", (API, VIEWER), token)


# ---- the policy ---------------------------------------------------------------------------
def test_loopback_names():
    assert is_loopback("127.0.0.1") and is_loopback("localhost") and is_loopback("::1")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.4") and not is_loopback("example.com")


@pytest.mark.parametrize("host,ok", [
    ("127.0.0.1:8000", True), ("localhost:8080", True), ("[::1]:8000", True), ("LOCALHOST:8000", True),
    ("127.0.0.1", True),  # no port: the browser's default, still this host
    ("evil.example:8000", False),  # DNS rebinding: an attacker's name resolving to 127.0.0.1
    ("127.0.0.1:9999", False), ("", False), (None, False), ("127.0.0.1:notaport", False),
])
def test_host_check(host, ok):
    assert loopback_policy().host_allowed(host) is ok


@pytest.mark.parametrize("origin,ok", [
    ("http://127.0.0.1:8000", True), ("http://localhost:8080", True), ("http://[::1]:8080", True),
    ("http://evil.example:8000", False), ("https://evil.example", False), ("http://127.0.0.1:9999", False),
    ("null", False), ("file://", False), ("ftp://127.0.0.1:8000", False),
])
def test_origin_check(origin, ok):
    p = loopback_policy()
    headers = {"host": "127.0.0.1:8000", "origin": origin}
    assert (p.refusal(headers, state_changing=True) is None) is ok
    assert p.refusal(headers, state_changing=False) is None  # reading is not a change


def test_referer_stands_in_for_a_missing_origin():
    p = loopback_policy()
    assert p.refusal({"host": "127.0.0.1:8000", "referer": "http://evil.example/page"}, True) is not None
    assert p.refusal({"host": "127.0.0.1:8000", "referer": "http://127.0.0.1:8080/"}, True) is None
    assert p.refusal({"host": "127.0.0.1:8000"}, True) is None  # curl, scripts: no page involved


def test_wildcard_bind_accepts_any_host_but_still_checks_origins():
    p = AccessPolicy.for_bind("0.0.0.0", (API, VIEWER), "tok")
    assert p.host_allowed("192.168.1.4:8000") and p.host_allowed("lab.example:8080")
    assert p.refusal({"host": "lab.example:8000", "origin": "http://lab.example:8080"}, True) is None
    assert p.refusal({"host": "lab.example:8000", "origin": "http://lab.example:9999"}, True) is not None
    q = AccessPolicy.for_bind("0.0.0.0", (API, VIEWER), "tok", extra_hosts=["lab.example"])
    assert q.host_allowed("lab.example:8000") and not q.host_allowed("other.example:8000")


def test_a_specific_bind_address_is_one_of_the_hosts():
    p = AccessPolicy.for_bind("10.1.2.3", (API,), "tok")
    assert p.host_allowed("10.1.2.3:8000") and p.host_allowed("127.0.0.1:8000")
    assert not p.host_allowed("10.1.2.4:8000")


def test_tokens_compare_as_bytes_non_ascii_included():
    p = loopback_policy("grüße-🔑")
    assert p.token_ok("grüße-🔑")
    assert not p.token_ok("grusse") and not p.token_ok("") and not p.token_ok(None)
    assert not p.token_ok("ü")  # non-ASCII str would raise in secrets.compare_digest on str
    assert loopback_policy(None).token_ok(None)  # no token set: nothing to check


# ---- the HTTP guard -------------------------------------------------------------------------
@pytest.fixture
def guarded():
    app = FastAPI()
    app.add_middleware(AccessGuard, policy=loopback_policy(), max_body=1000)

    @app.get("/read")
    def read():
        return {"ok": True}

    @app.post("/change")
    async def change(request: Request):
        return {"got": len(await request.body())}

    return TestClient(app, base_url="http://127.0.0.1:8000")


def test_same_origin_and_scripts_get_through(guarded):
    assert guarded.get("/read").json() == {"ok": True}
    assert guarded.post("/change", content=b"abc").json() == {"got": 3}
    r = guarded.post("/change", content=b"abc", headers={"Origin": "http://127.0.0.1:8000"})
    assert r.status_code == 200
    r = guarded.post("/change", headers={"Origin": "http://localhost:8080"})  # the Viser page's origin
    assert r.status_code == 200


def test_a_foreign_page_cannot_change_anything(guarded):
    for headers in ({"Origin": "http://evil.example"}, {"Origin": "null"},
                    {"Referer": "http://evil.example/attack.html"}):
        r = guarded.post("/change", headers=headers)
        assert r.status_code == 403, headers
        assert "may not change this lab" in r.json()["detail"]
    # a bodyless cross-origin POST (what a plain <form> or fetch(no-cors) sends) too
    assert guarded.post("/change", headers={"Origin": "http://evil.example", "Content-Length": "0"}).status_code == 403


def test_dns_rebinding_is_refused_on_reads_too(guarded):
    r = guarded.get("/read", headers={"Host": "evil.example:8000"})
    assert r.status_code == 403 and "DNS rebinding" in r.json()["detail"]


def test_request_bodies_are_limited(guarded):
    r = guarded.post("/change", content=b"x" * 1001)
    assert r.status_code == 413 and "at most 1000" in r.json()["detail"]

    def chunks():  # no Content-Length: the limit is enforced while the body streams in
        for _ in range(5):
            yield b"y" * 400

    r = guarded.post("/change", content=chunks())
    assert r.status_code == 413
    assert guarded.post("/change", content=b"x" * 1000).json() == {"got": 1000}


# ---- the Viser websocket ---------------------------------------------------------------------
@pytest.fixture
def viser_server():
    from app.viewer.handshake import guarded_viser_server

    port = free_port()
    policy = AccessPolicy.for_bind("127.0.0.1", (port, API))
    server = guarded_viser_server(policy, host="127.0.0.1", port=port, verbose=False)
    assert server.get_port() == port
    yield server
    server.stop()


def _get(port: int, host_header: str) -> int:
    c = http.client.HTTPConnection("127.0.0.1", port, timeout=scaled(10))
    try:
        c.request("GET", "/", headers={"Host": host_header})
        return c.getresponse().status
    finally:
        c.close()


def test_viser_refuses_a_foreign_origin_and_accepts_its_own(viser_server):
    from websockets.exceptions import InvalidStatus
    from websockets.sync.client import connect

    port = viser_server.get_port()
    uri = f"ws://127.0.0.1:{port}"
    with pytest.raises(InvalidStatus) as e:
        connect(uri, origin="http://evil.example", subprotocols=["viser-v1.1.1"], open_timeout=scaled(10))
    assert e.value.response.status_code == 403
    with pytest.raises(InvalidStatus) as e:
        connect(uri, origin="null", subprotocols=["viser-v1.1.1"], open_timeout=scaled(10))
    assert e.value.response.status_code == 403
    with connect(uri, origin=f"http://127.0.0.1:{port}", subprotocols=["viser-v1.1.1"], open_timeout=scaled(10)) as ws:
        assert ws.subprotocol == "viser-v1.1.1"  # the handshake reached viser
    with connect(uri, origin=f"http://localhost:{API}", subprotocols=["viser-v1.1.1"], open_timeout=scaled(10)):
        pass  # the lab's API page is one of the lab's own origins


def test_viser_refuses_a_rebound_host_and_serves_its_page(viser_server):
    port = viser_server.get_port()
    assert _get(port, f"127.0.0.1:{port}") == 200
    assert _get(port, f"localhost:{port}") == 200
    assert _get(port, f"evil.example:{port}") == 403


def test_the_patch_is_gone_after_construction(viser_server):
    import websockets.asyncio.server as ws_server

    assert ws_server.serve.__module__.startswith("websockets")

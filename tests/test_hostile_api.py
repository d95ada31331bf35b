"""Hostile input on the API of a real lab (TestClient): validation = what runs (no orphan runs),
strict ids and integers (422, never 500), non-ASCII tokens, request size limits (413),
offline /docs, and a hypothesis test that sends generated JSON and path parameters to
every endpoint of the OpenAPI and gets 2xx/4xx only."""

from __future__ import annotations

import json
import re
import string
from urllib.parse import quote

import pytest
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from app.lab import Lab, LabOptions
from app.lab.access import AccessPolicy
from app.runs.bodies import load_body
from app.runs.store import Store
from app.web.app import create_app
from support import REPO, degenerate_body, wait_until

SMALL = load_body(REPO / "bodies" / "small.body")
NO_JOINTS = "basesegment 0\nsegment 0\nsegmentType 0\nsegmentDimension 1.0, 1.0, 1.0\nsegmentPosition 0.0, 1.0, 0.0\n"
TOKEN = "pässwörd-✓"


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    store = Store(tmp_path_factory.mktemp("hostile"))
    lab = Lab(store, LabOptions(body_name=SMALL.name, body_text=SMALL.source, preset="smoke", backend="serial",
                                seed=3, start_paused=True, probe_timeout=4.0))
    lab.start()
    yield lab
    lab.shutdown()
    store.close()


def _client(lab, token=None):
    app = create_app(lab, policy=AccessPolicy.for_bind("127.0.0.1", (8000, 8080), token))
    return app, TestClient(app, base_url="http://127.0.0.1:8000", raise_server_exceptions=False)


@pytest.fixture
def client(lab):
    app, c = _client(lab)
    with c:
        yield c
    assert app.state.internal_errors == 0, "a request answered 500"


def test_a_body_that_cannot_run_is_refused_before_anything_changes(client, lab):
    before = client.get("/api/run").json()
    runs = len(client.get("/api/runs").json())
    r = client.put("/api/body", json={"name": "nojoints", "text": NO_JOINTS})  # one rule: the parser's
    assert r.status_code == 422 and r.json()["detail"]["line"] >= 1 and "joint" in r.json()["detail"]["message"]
    r = client.post("/api/body/validate", json={"name": "nojoints", "text": NO_JOINTS})
    assert r.status_code == 422
    r = client.put("/api/body", json={"name": "degenerate", "text": degenerate_body()})  # probe overruns
    assert r.status_code == 422 and "did not finish within 4 s" in r.json()["detail"]
    after = client.get("/api/run").json()
    assert after["id"] == before["id"] and after["status"] == before["status"]
    assert len(client.get("/api/runs").json()) == runs  # no orphan run


def test_restart_takes_the_probes_null_evaluation(client, lab):
    r = client.post("/api/run/restart", json={"seed": 11})
    assert r.status_code == 200, r.text
    new = r.json()["run_id"]
    wait_until(lambda: client.get("/api/run").json()["id"] == new, 30, what="the new run")
    run = client.get("/api/run").json()
    assert run["null_fitness"] is not None and lab.null_evaluation().frames is not None


@pytest.mark.parametrize("method,path,body", [
    ("POST", "/api/selection", {"individual": "99999999999999999999-1", "action": "favour"}),
    ("POST", "/api/selection", {"generation": 2 ** 64, "index": 0, "action": "favour"}),
    ("POST", "/api/selection", {"generation": True, "index": 0, "action": "favour"}),
    ("POST", "/api/selection", {"generation": -1, "index": 0, "action": "favour"}),
    ("POST", "/api/selection", {"generation": 0, "index": "0", "action": "favour"}),
    ("POST", "/api/run/restart", {"seed": True}),
    ("POST", "/api/run/restart", {"seed": 2 ** 70}),
    ("POST", "/api/run/restart", {"seed": 1.5}),
    ("GET", f"/api/runs/{2 ** 64}/generations", None),
    ("GET", f"/api/runs/1/generations/{2 ** 64}/individuals", None),
    ("GET", "/api/runs/1/generations/-1/individuals", None),
    ("GET", f"/api/runs/1/export?generation={2 ** 64}", None),
])
def test_out_of_range_and_non_strict_numbers_are_422(client, method, path, body):
    before = client.get("/api/run").json()["id"]
    r = client.request(method, path, json=body)
    assert r.status_code == 422, (path, body, r.text)
    assert isinstance(r.json()["detail"], str) and r.json()["detail"]
    assert client.get("/api/run").json()["id"] == before


def test_non_ascii_tokens_work_as_bytes(lab):
    app, c = _client(lab, TOKEN)
    with c:
        assert c.post("/api/run/pause").status_code == 401
        assert c.post("/api/run/pause", headers={"X-Evolab-Token": "wrong".encode()}).status_code == 401
        assert c.post("/api/run/pause", headers={"X-Evolab-Token": TOKEN.encode("utf-8")}).status_code == 200
        assert c.post("/api/run/pause", params={"token": TOKEN}).status_code == 200
        assert c.post("/api/run/pause", params={"token": "pässwörd"}).status_code == 401
    assert app.state.internal_errors == 0


def test_request_bodies_are_size_limited(client):
    r = client.put("/api/body", content=b'{"text": "' + b"x" * (300 * 1024) + b'"}',
                   headers={"Content-Type": "application/json"})
    assert r.status_code == 413 and "too large" in r.json()["detail"]


def test_docs_need_no_internet(client):
    html = client.get("/docs").text
    urls = re.findall(r"""(?:src|href)\s*=\s*["']([^"']+)["']""", html) + re.findall(r"url:\s*'([^']+)'", html)
    assert urls, html
    assert all(not u.startswith(("http://", "https://", "//")) for u in urls), urls
    for u in urls:
        if u.startswith("/"):
            assert client.get(u).status_code == 200, u


def test_an_unexpected_exception_is_a_logged_readable_500(lab, caplog):
    app, c = _client(lab)

    @app.get("/api/boom")
    def boom():
        raise RuntimeError("kaput")

    with c:
        r = c.get("/api/boom")
    assert r.status_code == 500 and r.json()["detail"] == "internal error: RuntimeError: kaput"
    assert app.state.internal_errors == 1 and "GET /api/boom failed" in caplog.text


# ---- generated requests to every endpoint --------------------------------------------------
JSON = st.recursive(st.none() | st.booleans() | st.integers(-2 ** 70, 2 ** 70) | st.floats(allow_nan=False)
                    | st.text(max_size=30),
                    lambda kids: st.lists(kids, max_size=4) | st.dictionaries(st.text(max_size=10), kids, max_size=4),
                    max_leaves=10)
FIELDS = st.sampled_from(["individual", "generation", "index", "run_id", "action", "seed", "preset", "variant",
                          "mode", "name", "text"])
BODIES = JSON | st.dictionaries(FIELDS, JSON, max_size=4)
PARAM = st.one_of(st.integers(-2 ** 70, 2 ** 70).map(str), st.text(string.printable, min_size=1, max_size=25))
RESTARTS = ("/api/run/restart", "/api/body")  # a valid body restarts the run (seconds each): fewer examples


def _endpoints(app):
    out = []
    for path, ops in app.openapi()["paths"].items():
        for method in ops:
            out.append((method.upper(), path))
    return out


@settings(max_examples=100, deadline=None, suppress_health_check=list(HealthCheck))
@given(data=st.data())
def test_generated_requests_never_get_a_500(lab, data):
    app, c = _client(lab)
    endpoints = _endpoints(app)
    assert len(endpoints) >= 10
    method, path = data.draw(st.sampled_from(endpoints))
    filled = re.sub(r"\{[^}]+\}", lambda m: quote(data.draw(PARAM), safe=""), path)
    body = data.draw(BODIES) if method in ("POST", "PUT") else None
    if path in RESTARTS and data.draw(st.integers(0, 4)) != 0:
        body = data.draw(JSON)  # mostly not an object: refused without a restart
    with c:
        r = c.request(method, filled, content=json.dumps(body) if body is not None else None,
                      headers={"Content-Type": "application/json"})
    assert r.status_code < 500, (method, filled, body, r.status_code, r.text)
    assert app.state.internal_errors == 0


def test_the_showcase_fall_is_simulated_in_a_child_process_exactly(lab):
    import numpy as np

    from sim.controllers import NoneController
    from sim.episode import Episode
    from sim.rollout import run

    cfg_physics = lab.physics()
    frames = lab.null_fall(0.1)
    ep = Episode(lab.current_body(), cfg_physics)
    every = max(1, int(round(0.1 / cfg_physics.control_dt)))
    expected = ep.poses_from_positions(run(ep, NoneController(), record_every=every).positions)
    assert frames.shape == expected.shape and np.array_equal(frames, expected)


def test_the_showcase_fall_has_a_time_limit(tmp_path):
    from app.lab import InvalidRequest

    store = Store(tmp_path)
    lab = Lab(store, LabOptions(body_name=SMALL.name, body_text=SMALL.source, preset="smoke", backend="serial",
                                start_paused=True, probe_timeout=0.01))
    with pytest.raises(InvalidRequest):  # even the small body's probe cannot start in 10 ms
        lab.start()
    assert store.list_runs() == []  # nothing stored for a run that was refused
    store.close()


def test_a_null_ai_that_blows_up_is_refused_before_anything_changes(client, lab, monkeypatch):
    """The blow-up is injected into a real probe's result (no small body is known to diverge
    with its motors off); the refusal path is the lab's own."""
    import app.lab.checks as checks
    from evolution.evaluation.fitness import Outcome

    real = checks.probe

    def blowing_up(ctx, timeout):
        result = real(ctx, timeout)
        result.null_evaluation.outcome = Outcome.FAILED
        return result

    monkeypatch.setattr(checks, "probe", blowing_up)
    before, runs = client.get("/api/run").json()["id"], len(client.get("/api/runs").json())
    r = client.post("/api/run/restart", json={"seed": 5})
    assert r.status_code == 422 and "blows up" in r.json()["detail"]
    assert client.get("/api/run").json()["id"] == before and len(client.get("/api/runs").json()) == runs

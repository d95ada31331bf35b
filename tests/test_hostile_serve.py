"""Hostile input on a real `evolab serve`: foreign Origin / Host on both ports (403), the
degenerate body applied while /api/health keeps answering, one server per data directory,
a stored run that cannot be resumed is skipped with one line."""

from __future__ import annotations

import http.client
import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import websockets.exceptions
import websockets.sync.client

from app.runs.config import RunConfig
from app.runs.store import Store
from support import REPO, degenerate_body, free_port, scaled

SMALL = (REPO / "bodies" / "small.body").read_text()


class Serve:
    def __init__(self, data: Path, *extra: str):
        self.port, self.vport = free_port(), free_port()
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "app.cli", "serve", "--body", "small", "--preset", "smoke", "--data", str(data),
             "--port", str(self.port), "--viser-port", str(self.vport), "--workers", "1", "--paused", *extra],
            cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
        deadline = time.monotonic() + scaled(90)
        while True:
            if self.proc.poll() is not None:
                out, err = self.proc.communicate()
                raise AssertionError(f"evolab serve exited {self.proc.returncode}: {out} {err}")
            try:
                if self.request("GET", "/api/health", timeout=scaled(1))[0] == 200:
                    return
            except OSError:
                pass
            if time.monotonic() > deadline:
                self.stop()
                raise AssertionError("evolab serve did not come up")
            time.sleep(0.05)

    def request(self, method, path, body=None, headers=None, port=None, timeout=60.0):
        c = http.client.HTTPConnection("127.0.0.1", port or self.port, timeout=timeout)
        try:
            data = json.dumps(body).encode() if body is not None else None
            h = {"Content-Type": "application/json"} if data is not None else {}
            h.update(headers or {})
            c.request(method, path, body=data, headers=h)
            r = c.getresponse()
            raw = r.read()
            try:
                return r.status, json.loads(raw)
            except ValueError:
                return r.status, raw.decode("utf-8", "replace")
        finally:
            c.close()

    def stop(self):
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGINT)
            try:
                self.proc.wait(30)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait(10)
        return self.proc.communicate()


@pytest.fixture
def serve(tmp_path):
    s = Serve(tmp_path / "data")
    yield s
    out, err = s.stop()
    # no request answered 500: each would be logged as "METHOD PATH failed" with its traceback
    assert not re.search(r"^[A-Z]+ /\S* failed$", err, re.M), err


def test_foreign_origin_and_host_are_refused_on_the_api_port(serve):
    # a page of another site cannot change the lab, not even with a bodyless POST
    for headers in ({"Origin": "http://evil.example"}, {"Origin": "null"},
                    {"Referer": "http://evil.example/attack.html"}):
        status, body = serve.request("POST", "/api/run/pause", headers=headers)
        assert status == 403 and "may not change this lab" in body["detail"], (headers, body)
    # DNS rebinding: a name of the attacker's that resolves to 127.0.0.1
    status, body = serve.request("GET", "/api/run", headers={"Host": f"evil.example:{serve.port}"})
    assert status == 403 and "DNS rebinding" in body["detail"]
    # the lab's own pages still work (API page and Viser page origins)
    for origin in (f"http://127.0.0.1:{serve.port}", f"http://localhost:{serve.vport}"):
        status, _ = serve.request("POST", "/api/run/pause", headers={"Origin": origin})
        assert status == 200, origin
    assert serve.request("GET", "/api/run")[0] == 200


def test_foreign_origin_and_host_are_refused_on_the_viser_port(serve):
    url = f"ws://127.0.0.1:{serve.vport}"
    with pytest.raises(websockets.exceptions.InvalidStatus) as e:
        websockets.sync.client.connect(url, origin="http://evil.example", open_timeout=scaled(10)).close()
    assert e.value.response.status_code == 403
    with pytest.raises(websockets.exceptions.InvalidStatus) as e:
        websockets.sync.client.connect(url, additional_headers={"Host": "evil.example"}, open_timeout=scaled(10)).close()
    assert e.value.response.status_code == 403
    status, _ = serve.request("GET", "/", headers={"Host": f"evil.example:{serve.vport}"}, port=serve.vport)
    assert status == 403
    # the lab's own page may connect
    ws = websockets.sync.client.connect(url, origin=f"http://127.0.0.1:{serve.vport}", open_timeout=scaled(10))
    ws.close()
    assert serve.request("GET", "/", port=serve.vport)[0] == 200


def test_health_answers_while_the_degenerate_body_is_refused(tmp_path):
    s = Serve(tmp_path / "data", "--probe-timeout", "4")
    try:
        before = s.request("GET", "/api/run")[1]
        result = {}

        def apply():
            result["r"] = s.request("PUT", "/api/body", {"name": "degenerate", "text": degenerate_body()},
                                    timeout=120)

        t = threading.Thread(target=apply)
        t.start()
        during = 0  # health answers received while the body was still being applied (its probe runs 4 s)
        while t.is_alive():
            assert s.request("GET", "/api/health", timeout=scaled(5))[0] == 200
            during += t.is_alive()
            time.sleep(0.05)
        t.join()
        # a server busy with the apply would answer once, after it
        assert during >= 3, f"/api/health answered {during} times while a body was being applied"
        status, body = result["r"]
        assert 400 <= status < 500 and "did not finish within" in body["detail"], body
        after = s.request("GET", "/api/run")[1]
        assert after["id"] == before["id"] and after["body"] == before["body"]  # the current run goes on
        runs = s.request("GET", "/api/runs")[1]
        assert [r["id"] for r in runs] == [before["id"]]  # no orphan run
    finally:
        s.stop()


def test_a_second_serve_on_the_same_data_refuses_naming_the_pid(serve, tmp_path):
    port, vport = free_port(), free_port()
    r = subprocess.run([sys.executable, "-m", "app.cli", "serve", "--body", "small", "--data", str(tmp_path / "data"),
                        "--port", str(port), "--viser-port", str(vport)], cwd=REPO, capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 1
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and f"process {serve.proc.pid}" in lines[0] and "one server per data directory" in lines[0]


def test_serve_skips_a_stored_run_it_cannot_resume(tmp_path):
    data = tmp_path / "data"
    store = Store(data)
    bad = store.create_run(RunConfig.from_preset("degenerate", degenerate_body(), "smoke", "sin", 0))
    store.close()
    s = Serve(data, "--probe-timeout", "3")
    try:
        run = s.request("GET", "/api/run")[1]
        assert run["id"] != bad and run["body"] == "small"
    finally:
        out, err = s.stop()
    line = [ln for ln in err.splitlines() if f"run {bad}" in ln]
    assert len(line) == 1 and "cannot resume" in line[0] and "marked failed" in line[0], err
    store = Store(data)
    assert store.get_run(bad).status == "failed"
    store.close()

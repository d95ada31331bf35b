"""Helpers for the browser tests: a real ``evolab serve`` subprocess, Debian's headless
Chromium through Playwright, screenshot statistics (Pillow) and the page-side JavaScript
that projects a scene instance to the screen.

No fixed sleeps for readiness: everything polls a condition with a deadline.
"""

from __future__ import annotations

import io
import json
import os
import signal
import subprocess
import sys
from contextlib import contextmanager
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
from PIL import Image

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--enable-unsafe-swiftshader",
    "--use-gl=angle",
    "--use-angle=swiftshader",
]
VIEWPORT = {"width": 1280, "height": 800}

from support import REPO, free_port, scaled, slowdown, wait_until  # noqa: E402,F401  (re-exported for the browser tests)
from app.viewer.framing import PANEL_FRACTION  # noqa: E402
from sim.parser import load_body  # noqa: E402

PANEL_LEFT = round(VIEWPORT["width"] * (1 - PANEL_FRACTION))  # viser's GUI panel covers the canvas right of this
SMALL_SEGMENTS = len(load_body(REPO / "bodies" / "small.body").segments)
HUMANOID_SEGMENTS = len(load_body(REPO / "bodies" / "humanoid.body").segments)


class LabServer:
    """``evolab serve`` on free ports in a temporary data directory, with a JSON client."""

    def __init__(self, data: Path, body: str = "small", preset: str = "smoke", extra: tuple[str, ...] = ()):
        self.data = Path(data)
        self.port = free_port()
        self.viser_port = free_port()
        while self.viser_port == self.port:
            self.viser_port = free_port()
        self.api = f"http://127.0.0.1:{self.port}"
        self.viser_url = f"http://127.0.0.1:{self.viser_port}"
        exe = Path(sys.executable).with_name("evolab")
        cmd = [str(exe) if exe.exists() else sys.executable, *([] if exe.exists() else ["-m", "app.cli"]),
               "serve", "--preset", preset, "--body", body, "--data", str(self.data), "--port", str(self.port),
               "--viser-port", str(self.viser_port), *extra]
        self.log_path = self.data / "serve.log"
        self.data.mkdir(parents=True, exist_ok=True)
        self._log = open(self.log_path, "w")
        self.proc = subprocess.Popen(cmd, cwd=REPO, stdout=self._log, stderr=subprocess.STDOUT)

    def __enter__(self) -> "LabServer":
        return self

    def __exit__(self, *exc) -> None:
        """Stop the server and print the end of its log (pytest shows it for a failed test)."""
        self.stop()
        print(self.log()[-2000:])

    def log(self) -> str:
        try:
            return self.log_path.read_text()[-4000:]
        except OSError:
            return ""

    def wait_healthy(self, timeout: float = 60.0) -> dict:
        def ok():
            if self.proc.poll() is not None:
                raise RuntimeError(f"evolab serve exited with {self.proc.returncode}:\n{self.log()}")
            return self.get("/api/health")

        try:
            return wait_until(ok, timeout, 0.1, "GET /api/health")
        except RuntimeError as e:
            raise AssertionError(str(e)) from None

    # ---- HTTP --------------------------------------------------------------------------
    def request(self, method: str, path: str, body=None, timeout: float = 60.0):
        data = None if body is None else json.dumps(body).encode()
        req = urllib.request.Request(self.api + path, data=data, method=method,
                                     headers={"Content-Type": "application/json"})
        if method != "GET" and data is None:
            req.data = b""
        try:
            with urllib.request.urlopen(req, timeout=timeout) as r:
                return json.loads(r.read())
        except urllib.error.HTTPError as e:
            raise AssertionError(f"{method} {path}: HTTP {e.code}: {e.read().decode(errors='replace')}") from None

    def get(self, path: str):
        return self.request("GET", path)

    def post(self, path: str, body=None):
        return self.request("POST", path, body)

    def put(self, path: str, body=None):
        return self.request("PUT", path, body)

    def run(self) -> dict:
        return self.get("/api/run")

    def generations(self, run_id: int) -> list[dict]:
        return self.get(f"/api/runs/{run_id}/generations")

    def wait_idle(self, timeout: float = 60.0) -> dict:
        """Wait until no generation is in flight (paused, finished or waiting)."""
        return wait_until(lambda: (lambda r: r if r["status"] in ("paused", "finished", "stopped") else None)(
            self.run()), timeout, 0.1, "the run to be idle")

    def paused_with_generation_0(self) -> dict:
        """Pause the current run once its generation 0 is complete (stepping it if the run
        was paused before it began: ``--paused``); the run, idle."""
        self.post("/api/run/pause")  # a generation in flight completes, then the run waits
        run = self.wait_idle()
        if not self.generations(run["id"]):
            self.post("/api/run/step")
            wait_until(lambda: self.generations(run["id"]), 60, what="generation 0")
            run = self.wait_idle()
        return run

    def stop(self, timeout: float = 30.0) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(10)
        self._log.close()


# ---- screenshots ----------------------------------------------------------------------------
@contextmanager
def serve_small(data: Path, *extra: str):
    """``evolab serve`` of the small body on the ``smoke`` preset, healthy and paused with
    its generation 0 complete."""
    with LabServer(data, body="small", preset="smoke", extra=extra) as srv:
        srv.wait_healthy()
        srv.paused_with_generation_0()
        yield srv


def decode_png(data: bytes) -> np.ndarray:
    """(height, width, 3) uint8 RGB pixels of a PNG (Pillow)."""
    with Image.open(io.BytesIO(data)) as im:
        return np.asarray(im.convert("RGB"))


def region_stats(png: bytes, box: tuple[int, int, int, int], step: int = 2) -> dict:
    """Distinct colours and the share of pixels unlike the region's most common colour
    (the background) in ``box`` = (x0, y0, x1, y1), sampling every ``step`` pixels."""
    px = decode_png(png)
    h, w = px.shape[:2]
    x0, y0, x1, y1 = max(0, box[0]), max(0, box[1]), min(w, box[2]), min(h, box[3])
    sample = px[y0:y1:step, x0:x1:step].reshape(-1, 3).astype(int)
    colors, counts = np.unique(sample, axis=0, return_counts=True)
    bg = colors[np.argmax(counts)]
    far = np.abs(sample - bg).sum(axis=1) > 60
    return {"distinct": len(colors), "background": tuple(int(v) for v in bg), "non_background": float(far.mean()),
            "samples": len(sample), "size": (w, h)}


# ---- page-side JavaScript ------------------------------------------------------------------
PROJECT_JS = """([name, index]) => {
  // Screen position (CSS px) of instance `index` of the batched mesh `name`, projected with
  // the page's own three.js camera; viser's root node maps its z-up world into three's y-up.
  const tree = window.__viserSceneTree.getState();
  const node = tree[name];
  if (!node || !node.message) return null;
  const P = node.message.props.batched_positions;
  const f = P instanceof Float32Array ? P : new Float32Array(P.buffer, P.byteOffset, P.byteLength / 4);
  if (3 * index + 2 >= f.length) return null;
  const m = window.__viserMutable, cam = m.camera;
  const V = cam.position.constructor, Q = cam.quaternion.constructor;
  const v = new V(f[3 * index], f[3 * index + 1], f[3 * index + 2]);
  const w = tree[''].wxyz;
  v.applyQuaternion(new Q(w[1], w[2], w[3], w[0]));
  cam.updateMatrixWorld();
  v.project(cam);
  const r = m.canvas.getBoundingClientRect();
  return {x: r.left + (v.x + 1) / 2 * r.width, y: r.top + (1 - v.y) / 2 * r.height, depth: v.z,
          canvas: [r.left, r.top, r.width, r.height]};
}"""

COLOR_JS = """([name, index]) => {
  // The colour (r, g, b) of instance `index` of the batched mesh `name`.
  const node = window.__viserSceneTree.getState()[name];
  const C = node && node.message && node.message.props.batched_colors;
  return C ? Array.from(C.slice(3 * index, 3 * index + 3)) : null;
}"""

HALO_JS = """([name, track]) => {
  // How far (m) the selection's outline in mesh `name` ('/lab/halo/box' for '/lab/box') lies
  // from track `track`'s segments in the same frame: null without an outline.
  const tree = window.__viserSceneTree.getState();
  const halo = tree['/lab/halo/' + name.split('/').pop()], body = tree[name];
  if (!halo || !halo.message || !body || !body.message) return null;
  const f = (P) => P instanceof Float32Array ? P : new Float32Array(P.buffer, P.byteOffset, P.byteLength / 4);
  const H = f(halo.message.props.batched_positions), B = f(body.message.props.batched_positions);
  const n = H.length / 3;
  let worst = 0;
  for (let j = 0; j < n; j++)
    for (let a = 0; a < 3; a++) worst = Math.max(worst, Math.abs(H[3 * j + a] - B[3 * (track * n + j) + a]));
  return worst;
}"""

def outlined(page, track: int, mesh: str = "/lab/box") -> bool:
    """Whether the page draws the selection's outline around track ``track`` (same frame)."""
    worst = page.evaluate(HALO_JS, [mesh, track])
    return worst is not None and worst < 1e-6


INSTANCES_JS = """(name) => {
  const node = window.__viserSceneTree && window.__viserSceneTree.getState()[name];
  if (!node || !node.message) return 0;
  const P = node.message.props.batched_positions;
  return P.byteLength / 12;
}"""

LABELS_JS = """() => {
  const tree = window.__viserSceneTree ? window.__viserSceneTree.getState() : {};
  return Object.keys(tree).filter(k => k.startsWith('/lab/labels/') && tree[k].message)
    .map(k => tree[k].message.props.text);
}"""

UPLOTS_JS = """() => Object.values((window.__viserTestpoints || {}).uplots || {}).map(t => ({
  series: t.chart.series.map(s => s.label),
  data: t.chart.data.map(a => Array.from(a || [])),
}))"""


def launch_chromium(playwright):
    if not os.path.exists(CHROMIUM):
        raise RuntimeError(f"{CHROMIUM} not found (apt-get install chromium)")
    return playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True)


@contextmanager
def chromium():
    """Debian's headless Chromium driven by Playwright, closed afterwards."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        browser = launch_chromium(pw)
        try:
            yield browser
        finally:
            browser.close()


def open_lab(browser, url: str, timeout_ms: int = 30_000):
    """A new page at ``url`` (the lab's viewer) in the tests' viewport, waited for until its
    canvas is there and viser says *Connected*; ``page.errors`` collects its page errors."""
    pg = browser.new_page(viewport=VIEWPORT)
    pg.set_default_timeout(scaled(30.0) * 1000)  # Playwright's 30 s, on this machine
    timeout_ms = int(timeout_ms * slowdown())
    pg.errors = []
    pg.on("pageerror", lambda e: pg.errors.append(str(e)))
    pg.goto(url)
    pg.wait_for_selector("canvas", timeout=timeout_ms)
    pg.get_by_text("Connected").first.wait_for(timeout=timeout_ms)
    return pg


def chart(page, label: str) -> dict | None:
    """The uPlot chart that has a series called ``label``: its series names (the legend's
    labels without their ": VALUE"), ``labels`` as shown, and its data."""
    for c in page.evaluate(UPLOTS_JS):
        names = [str(s).split(": ", 1)[0] for s in c["series"]]
        if label in names:
            return {**c, "series": names, "labels": c["series"]}
    return None


def open_tab(page, name: str) -> None:
    page.get_by_role("tab", name=name, exact=True).click()


def click_button(page, name: str) -> None:
    page.get_by_role("button", name=name, exact=True).click()


def field(page, label: str, kind: str = "textarea"):
    """The input (``textarea`` or ``input``) of the GUI element labelled ``label``."""
    row = page.locator("div.mantine-Flex-root").filter(has=page.locator(f"label:text-is('{label}')"))
    return row.locator(kind).first


def dismiss_notifications(page) -> None:
    """Close viser's 'software WebGL' notice so screenshots show the scene."""
    for b in page.locator(".mantine-Notification-root button").all():
        try:
            b.click(timeout=scaled(1) * 1000)
        except Exception:
            pass


def settle(page, seconds: float = 1.5) -> None:
    """Let software WebGL draw a few frames of what just arrived (before a screenshot)."""
    page.wait_for_timeout(scaled(seconds) * 1000)


def screenshot(page, name: str, tmp_path) -> None:
    """Write ``name`` to $EVOLAB_SCREENSHOTS (e.g. ``docs``, the README's pictures) or to the
    test's temporary directory (so a normal run leaves the clone clean); check it is the
    whole page and not blank."""
    def cleared():
        dismiss_notifications(page)
        return page.locator(".mantine-Notification-root").count() == 0

    wait_until(cleared, 10, 0.3, "viser's notifications to close")
    folder = os.environ.get("EVOLAB_SCREENSHOTS")
    out = (REPO / folder if folder else tmp_path) / name
    out.parent.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(out))
    stats = region_stats(out.read_bytes(), (0, 60, PANEL_LEFT, VIEWPORT["height"]))
    assert stats["size"] == (VIEWPORT["width"], VIEWPORT["height"]) and stats["distinct"] > 40, stats


@contextmanager
def lab_page(url: str, timeout_ms: int = 90_000):
    """A module's page: Chromium started, the lab at ``url`` opened (generous: the machine
    may be busy), closed at the end."""
    with chromium() as browser:
        pg = open_lab(browser, url, timeout_ms=timeout_ms)
        yield pg
        pg.close()

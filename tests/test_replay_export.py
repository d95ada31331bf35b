"""Shareable replays: app/viewer/replay_export.py writes a directory that
plays a real DART recording in a browser from a plain static file server."""

from __future__ import annotations

import json
import subprocess
import sys
import urllib.request

import msgspec
import numpy as np
import pytest
import zstandard

from app.viewer.replay_export import PLAYBACK_URL, ReplayTrack, client_build_dir, export_replay, record_replay
from sim.controllers import NoneController
from sim.episode import Episode
from sim.parser import load_body
from sim.rollout import run
from sim.settings import PhysicsSettings
from sim.world import segment_geometry
from support import REPO, free_port, wait_until

RED, BLUE = (220, 40, 40), (40, 90, 220)


def decode_recording(data: bytes) -> dict:
    """The .viser format as viser 1.1.1 writes it (infra/_infra.py StateSerializer.serialize):
    8-byte inner size, zstd of [8-byte msgpack length | msgpack | aligned binary buffers]."""
    size = int.from_bytes(data[:8], "little")
    inner = zstandard.ZstdDecompressor().decompress(data[8:], max_output_size=size)
    n = int.from_bytes(inner[:8], "little")
    return msgspec.msgpack.decode(inner[8:8 + n])


@pytest.fixture(scope="module")
def fall():
    """A real passive fall of bodies/small.body: 30 frames of DART poses (every 2nd step)."""
    body = load_body(REPO / "bodies" / "small.body")
    physics = PhysicsSettings(episode_steps=60)
    ep = Episode(body, physics)
    r = run(ep, NoneController(), 60, record_every=2)
    frames = ep.poses_from_positions(r.positions)
    assert frames.shape == (31, 4, 7)
    assert np.abs(frames[-1, :, :3] - frames[0, :, :3]).max() > 0.05  # it really moves
    return body, physics, frames, r.frame_dt


@pytest.fixture(scope="module")
def exported(fall, tmp_path_factory):
    body, physics, frames, dt = fall
    out = tmp_path_factory.mktemp("replay")
    tracks = [ReplayTrack(frames, (0.0, -0.6, 0.0), RED, "falls"), ReplayTrack(frames[:12], (0.0, 0.6, 0.0), BLUE)]
    return export_replay(out, segment_geometry(body, physics), tracks, dt, meta={"run": 1, "generation": 0}), frames


def test_the_directory_holds_recording_client_and_index(exported):
    e, frames = exported
    d = e.directory
    assert (d / "viser-client" / "index.html").read_bytes() == (client_build_dir() / "index.html").read_bytes()
    assert e.recording == d / "replay.viser" and e.recording.stat().st_size == e.recording_bytes
    assert PLAYBACK_URL in e.index.read_text() and e.url == PLAYBACK_URL
    assert "window.__VISER_EMBED_DATA__" in e.standalone.read_text()
    info = json.loads((d / "replay.json").read_text())
    assert info["frames"] == len(frames) and info["meta"] == {"run": 1, "generation": 0}
    assert [t["frames"] for t in info["tracks"]] == [len(frames), 12]


def test_the_recording_replays_every_frame_on_its_time(exported, fall):
    e, frames = exported
    dt = fall[3]
    rec = decode_recording(e.recording.read_bytes())
    import viser

    assert rec["viserVersion"] == viser.__version__
    assert rec["durationSeconds"] == pytest.approx(len(frames) * dt + 0.5)
    times = [t for t, _ in rec["messages"]]
    assert times == sorted(times)
    updates = [(t, m) for t, m in rec["messages"] if m["type"] == "SceneNodeUpdateMessage"
               and m["name"] == "/replay/box" and "batched_positions" in m["updates"]]
    assert len(updates) == len(frames) - 1  # frame 0 is in the mesh's creation message
    assert [round(t / dt) for t, _ in updates] == list(range(1, len(frames)))
    kinds = {m["type"] for _, m in rec["messages"]}
    assert {"BatchedMeshesMessage", "GridMessage", "LabelMessage", "SetCameraPositionMessage"} <= kinds


def test_bad_tracks_are_clear_errors(fall):
    body, physics, frames, dt = fall
    geom = segment_geometry(body, physics)
    with pytest.raises(ValueError, match="shape"):
        record_replay(geom, [ReplayTrack(frames[:, :3])], dt)
    with pytest.raises(ValueError, match="at least one"):
        record_replay(geom, [], dt)
    bad = frames.copy()
    bad[3, 1, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        record_replay(geom, [ReplayTrack(bad)], dt)
    with pytest.raises(ValueError, match="frame_dt"):
        record_replay(geom, [ReplayTrack(frames)], 0.0)


# ---- in a browser, from `python -m http.server` -------------------------------------------
@pytest.fixture(scope="module")
def static_server(exported):
    e, _ = exported
    port = free_port()
    proc = subprocess.Popen([sys.executable, "-m", "http.server", str(port), "--bind", "127.0.0.1",
                             "--directory", str(e.directory)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    url = f"http://127.0.0.1:{port}/"
    try:
        wait_until(lambda: urllib.request.urlopen(url, timeout=2).status == 200, 20, what="python -m http.server")
        yield url
    finally:
        proc.terminate()
        proc.wait(10)


def colored_share(png: bytes, color: tuple[int, int, int]) -> float:
    """Share of pixels whose hue is clearly that of ``color`` (one channel dominant)."""
    from browser_support import decode_png

    a = decode_png(png)[::2, ::2, :3].astype(int)
    k = int(np.argmax(color))
    others = [i for i in range(3) if i != k]
    mask = (a[..., k] > a[..., others[0]] + 50) & (a[..., k] > a[..., others[1]] + 50)
    return float(mask.mean())


@pytest.mark.browser
def test_the_exported_replay_plays_in_a_browser(static_server):
    from browser_support import VIEWPORT, chromium, dismiss_notifications

    with chromium() as browser:
        page = browser.new_page(viewport=VIEWPORT)
        errors: list[str] = []
        page.on("pageerror", lambda exc: errors.append(str(exc)))
        page.goto(static_server)  # index.html redirects to the client with ?playbackPath=
        wait_until(lambda: "playbackPath=" in page.url, 20, what="the redirect to the client")
        page.wait_for_selector("canvas", timeout=30_000)
        canvas = page.locator("canvas").first
        dismiss_notifications(page)
        # not blank: both bodies are drawn in their colours
        shot = wait_until(lambda: (lambda s: s if colored_share(s, RED) > 0.001 and colored_share(s, BLUE) > 0.001
                                   else None)(canvas.screenshot()), 60, 0.3, "the bodies on the canvas")
        dismiss_notifications(page)
        # it animates: a later screenshot differs (the red body falls; the loop is 1.1 s)
        later = wait_until(lambda: (lambda s: s if s != shot else None)(canvas.screenshot()), 30, 0.3,
                           "a different frame")
        assert later != shot
        # and the playback clock advances the recorded poses (not only the camera settling)
        pos_js = """() => { const t = window.__viserSceneTree && window.__viserSceneTree.getState();
            const n = t && t['/replay/box']; if (!n || !n.message) return null;
            const P = n.message.props.batched_positions;
            const f = P instanceof Float32Array ? P : new Float32Array(P.buffer, P.byteOffset, P.byteLength / 4);
            return Array.from(f.slice(0, 3)); }"""
        first = wait_until(lambda: page.evaluate(pos_js), 20, what="the scene tree")
        wait_until(lambda: page.evaluate(pos_js) != first, 20, 0.1, "the poses to change")
        assert not errors, errors


def test_a_lab_tableau_exports_as_shown_and_zips(fall, tmp_path):
    """What a lab view shows (duck-typed like app.viewer.scene.Tableau) exports with its own
    offsets, colours and label positions; the zip holds the whole directory."""
    import io
    import zipfile
    from types import SimpleNamespace

    from app.viewer.replay_export import export_tableau, zip_directory

    body, physics, frames, dt = fall
    tab = SimpleNamespace(kind="population", geometry=segment_geometry(body, physics), frames=[frames, frames[:5]],
                          offsets=np.array([[0.0, -0.5, 0.0], [0.0, 0.5, 0.0]]),
                          colors=np.array([RED, BLUE], np.uint8), labels=[("#0 1.234", np.array([0.0, -0.5, 1.2]))],
                          frame_dt=dt, run_id=4, generation=2)
    e = export_tableau(tmp_path / "tab", tab, standalone=False)
    assert e.info["meta"] == {"kind": "population", "run": 4, "generation": 2}
    assert [t["offset"] for t in e.info["tracks"]] == [[0.0, -0.5, 0.0], [0.0, 0.5, 0.0]]
    rec = decode_recording(e.recording.read_bytes())
    (label,) = [m for _, m in rec["messages"] if m["type"] == "LabelMessage"]
    assert label["props"]["text"] == "#0 1.234" and label["name"] == "/replay/labels/0"
    (at,) = [m["position"] for _, m in rec["messages"] if m["type"] == "SetPositionMessage"
             and m["name"] == "/replay/labels/0"]
    assert at == pytest.approx([0.0, -0.5, 1.2])
    names = zipfile.ZipFile(io.BytesIO(zip_directory(e.directory))).namelist()
    assert set(names) == {"index.html", "replay.viser", "replay.json", "viser-client/index.html"}


def test_a_tableau_on_other_ground_exports_its_terrain(fall, tmp_path):
    """Off flat ground the exported replay draws the boxes the lab's tableau carries
    (app.viewer.tableaux.lay_terrain), as one batched mesh, the grid just below the lowest."""
    from dataclasses import replace
    from types import SimpleNamespace

    from app.viewer.replay_export import export_tableau
    from app.viewer.tableaux import lay_terrain

    body, physics, frames, dt = fall
    rough = replace(physics, terrain="steps:0.05:3")
    tab = SimpleNamespace(kind="population", geometry=segment_geometry(body, rough), frames=[frames],
                          offsets=np.zeros((1, 3)), colors=np.array([RED], np.uint8), labels=[], frame_dt=dt)
    lay_terrain(tab, body, rough)
    assert tab.terrain is not None and len(tab.terrain) > 1
    e = export_tableau(tmp_path / "steps", tab, standalone=False)
    assert e.info["terrain_boxes"] == len(tab.terrain)
    rec = decode_recording(e.recording.read_bytes())
    assert [m["type"] for _, m in rec["messages"] if m.get("name") == "/terrain"][0] == "BatchedMeshesMessage"
    (at,) = [m["position"] for _, m in rec["messages"] if m["type"] == "SetPositionMessage" and m["name"] == "/ground"]
    lowest = float((tab.terrain[:, 2] - 0.5 * np.abs(tab.terrain[:, 9])).min())
    assert lowest < 0.0 and at[2] == pytest.approx(lowest - 0.005, abs=1e-6)
    flat = export_tableau(tmp_path / "flat", SimpleNamespace(**{**vars(tab), "terrain": None}), standalone=False)
    assert flat.info["terrain_boxes"] == 0
    rec = decode_recording(flat.recording.read_bytes())
    assert not [m for _, m in rec["messages"] if m.get("name") == "/terrain"]
    (at,) = [m["position"] for _, m in rec["messages"] if m["type"] == "SetPositionMessage" and m["name"] == "/ground"]
    assert at[2] == 0.0

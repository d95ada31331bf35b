"""Shareable replays: recorded DART episodes as a directory that plays in
a browser from any static file server — no evolab, no Python state.

The scene is built the way the lab draws it (:mod:`app.viewer.meshes`: one batched mesh per
shape group, per-instance pose, scale and colour, a ground grid, z up) on a throw-away
``viser.ViserServer`` bound to a free loopback port (viser 1.1.1 records only what a server
sends: ``ViserServer.get_scene_serializer()`` returns a ``StateSerializer`` that captures
every scene message, and ``insert_sleep`` advances the recording's clock). One frame of
poses per ``frame_dt`` of recording time, then ``StateSerializer.serialize()`` gives the
``.viser`` bytes (zstd-compressed msgpack).

Playback (read from viser 1.1.1's client, ``client/src/App.tsx`` and ``FilePlayback.tsx``):
the built client (``viser/client/build``) looks at the URL's ``playbackPath`` parameter; when
present it ``fetch()``es that URL (relative URLs resolve against the page), decodes the
recording and replays its messages on their timestamps, looping once the clock passes the
recording's duration, with a play/pause bar and a speed selector. Other parameters it reads:
``darkMode``, ``hideViserLogo``, ``initialCameraPosition`` / ``LookAt`` / ``Up`` (``x,y,z``),
``initialCameraFov`` / ``Near`` / ``Far``. The initial camera is also recorded in the file
(``server.initial_camera``), so the bare ``?playbackPath=`` URL frames the bodies.

The exported directory::

    index.html          redirects to viser-client/index.html?playbackPath=../replay.viser
    replay.viser        the recording
    viser-client/       viser's built static client, copied from the installed package
    standalone.html     (optional) the client with the recording inlined as base64, as
                        viser's own ``StateSerializer.as_html()`` builds it: opens from disk
    replay.json         what the recording holds (frames, seconds, tracks, viser version)

Serve it with ``python -m http.server -d DIR`` and open ``http://host:port/``.
"""

from __future__ import annotations

import base64
import contextlib
import json
import shutil
import socket
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .meshes import add_terrain, shape_groups, terrain_floor
from .style import TERRAIN_COLOR

__all__ = ["ReplayTrack", "ExportedReplay", "record_replay", "export_replay", "export_tableau", "zip_directory",
           "client_build_dir", "PLAYBACK_URL"]

RECORDING = "replay.viser"
CLIENT_DIR = "viser-client"
#: Where the exported directory's index.html sends the browser (relative to the directory).
PLAYBACK_URL = f"{CLIENT_DIR}/index.html?playbackPath=../{RECORDING}"
DEFAULT_COLOR = (70, 130, 200)


@dataclass(frozen=True)
class ReplayTrack:
    """One body's recorded poses (F, S, 7) float32 (xyz + wxyz per segment, tree order, as
    :meth:`sim.episode.Episode.poses_from_positions` gives), drawn translated by ``offset``."""

    frames: np.ndarray
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    color: tuple[int, int, int] = DEFAULT_COLOR
    label: str | None = None


@dataclass(frozen=True)
class ExportedReplay:
    directory: Path
    recording: Path
    index: Path
    standalone: Path | None
    url: str  # relative to the directory: the page that plays the recording
    frames: int
    seconds: float
    recording_bytes: int
    info: dict = field(default_factory=dict)


def client_build_dir() -> Path:
    """viser's built static client inside the installed package (``viser/client/build``)."""
    import viser

    d = Path(viser.__file__).resolve().parent / "client" / "build"
    if not (d / "index.html").is_file():
        raise RuntimeError(f"viser's built client is missing ({d / 'index.html'}); reinstall viser")
    return d


def _free_loopback_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _check_tracks(geometry: list, tracks: list[ReplayTrack]) -> int:
    if not tracks:
        raise ValueError("a replay needs at least one track")
    s = len(geometry)
    for i, t in enumerate(tracks):
        f = np.asarray(t.frames)
        if f.ndim != 3 or f.shape[1:] != (s, 7) or f.shape[0] < 1:
            raise ValueError(f"track {i}: frames must have shape (F >= 1, {s}, 7), got {f.shape}")
        if not np.all(np.isfinite(f)):
            raise ValueError(f"track {i}: frames contain NaN or infinity")
    return max(int(np.asarray(t.frames).shape[0]) for t in tracks)


def _bounds(geometry: list, tracks: list[ReplayTrack]) -> tuple[np.ndarray, np.ndarray]:
    """Box (lo, hi) around every pose of every track, segments padded by their largest size."""
    pad = max(float(np.max(np.asarray(size, float))) for _, size in geometry) / 2.0
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    for t in tracks:
        p = np.asarray(t.frames, float)[:, :, :3].reshape(-1, 3) + np.asarray(t.offset, float)
        lo = np.minimum(lo, p.min(axis=0) - pad)
        hi = np.maximum(hi, p.max(axis=0) + pad)
    lo[2] = min(lo[2], 0.0)
    return lo, hi


def _camera(lo: np.ndarray, hi: np.ndarray) -> tuple[tuple, tuple]:
    """Looking at the bodies from the front (+x) and a little to their right and above."""
    c = (lo + hi) / 2.0
    size = float(max(hi[1] - lo[1], hi[0] - lo[0], hi[2], 1.0))
    d = 1.05 * size + 0.4
    look = (float(c[0]), float(c[1]), float(0.4 * hi[2]))
    pos = (float(c[0] + d), float(c[1] - 0.4 * d), float(0.4 * hi[2] + 0.4 * d))
    return pos, look


def record_replay(geometry: list, tracks: list[ReplayTrack], frame_dt: float, *, hold_seconds: float = 0.5,
                  ground: bool = True, labels: list[tuple[str, np.ndarray]] | None = None,
                  terrain: np.ndarray | None = None) -> tuple[bytes, dict]:
    """The ``.viser`` recording of ``tracks`` replaying side by side (shorter tracks hold their
    last pose), one pose update per ``frame_dt`` s, the last pose held ``hold_seconds`` before
    the loop restarts. ``geometry`` is :func:`sim.world.segment_geometry` of the body.
    ``labels`` [(text, xyz)] replace the tracks' own labels (which float above each track).
    ``terrain`` (T, 10) — centre, wxyz, size of each box, as a tableau holds it (None or empty:
    flat ground) — is drawn as the lab's stage draws it, the grid just below its lowest box.
    Returns (bytes, info)."""
    import viser

    if not (frame_dt > 0):
        raise ValueError(f"frame_dt must be positive, got {frame_dt!r}")
    n_frames = _check_tracks(geometry, tracks)
    groups = shape_groups(geometry)
    n = len(tracks)
    # (F, N, S, 7): every track padded with its last pose and translated by its offset
    stacked = np.empty((n_frames, n, len(geometry), 7), np.float32)
    for i, t in enumerate(tracks):
        f = np.asarray(t.frames, np.float32)
        stacked[: len(f), i] = f
        stacked[len(f):, i] = f[-1]
        stacked[:, i, :, :3] += np.asarray(t.offset, np.float32)
    colors = np.array([t.color for t in tracks], np.uint8).reshape(n, 3)
    lo, hi = _bounds(geometry, tracks)

    # viser prints its banner and "Server stopped" with rich on stdout: keep stdout clean for
    # callers that print JSON there (evolab export-replay --json)
    with contextlib.redirect_stdout(sys.stderr):
        return _record(viser, geometry, groups, stacked, colors, tracks, lo, hi, n_frames, frame_dt, hold_seconds,
                       ground, labels, None if terrain is None or not len(terrain) else np.asarray(terrain, np.float32))


def _record(viser, geometry, groups, stacked, colors, tracks, lo, hi, n_frames, frame_dt, hold_seconds, ground,
            labels, terrain):
    n = len(tracks)
    server = viser.ViserServer(host="127.0.0.1", port=_free_loopback_port(), verbose=False)
    try:
        scene = server.scene
        scene.set_up_direction("+z")
        serializer = server.get_scene_serializer()
        pos, look = _camera(lo, hi)
        server.initial_camera.position = pos
        server.initial_camera.look_at = look
        floor = 0.0
        if terrain is not None:
            add_terrain(scene, terrain, TERRAIN_COLOR)
            floor = terrain_floor(terrain)
        if ground:
            c = (lo + hi) / 2.0
            scene.add_grid("/ground", width=float(max(4.0, hi[0] - lo[0] + 3.0)),
                           height=float(max(4.0, hi[1] - lo[1] + 3.0)), plane="xy", cell_size=0.25,
                           section_size=1.0, position=(float(c[0]), float(c[1]), floor),
                           plane_color=(236, 239, 241), plane_opacity=0.6)
        meshes = []
        for g in groups:
            sub = stacked[:, :, g.segments]  # (F, N, Sg, 7)
            p = np.ascontiguousarray(sub[..., :3].reshape(n_frames, -1, 3))
            q = np.ascontiguousarray(sub[..., 3:].reshape(n_frames, -1, 4))
            h = scene.add_batched_meshes_simple(
                f"/replay/{g.key}", g.vertices, g.faces, batched_wxyzs=q[0], batched_positions=p[0],
                batched_scales=None if g.scales is None else np.tile(g.scales, (n, 1)),
                batched_colors=np.repeat(colors, len(g.segments), axis=0), flat_shading=g.flat_shading,
                lod="off", cast_shadow=True, receive_shadow=True)
            meshes.append((h, p, q))
        if labels is None:
            labels = []
            for i, t in enumerate(tracks):
                if t.label:
                    top = stacked[0, i, :, :3].astype(float)
                    labels.append((t.label, (top[:, 0].mean(), top[:, 1].mean(), hi[2] + 0.1)))
        for i, (text, at) in enumerate(labels):
            scene.add_label(f"/replay/labels/{i}", str(text), position=tuple(float(v) for v in at),
                            anchor="bottom-center", font_screen_scale=0.8)
        for k in range(1, n_frames):
            serializer.insert_sleep(frame_dt)
            with server.atomic():
                for h, p, q in meshes:
                    h.batched_positions = p[k]
                    h.batched_wxyzs = q[k]
        serializer.insert_sleep(frame_dt + max(0.0, hold_seconds))
        data = serializer.serialize()
    finally:
        server.stop()
    info = {
        "frames": n_frames,
        "frame_dt": float(frame_dt),
        "seconds": n_frames * float(frame_dt) + max(0.0, hold_seconds),
        "tracks": [{"label": t.label, "frames": int(np.asarray(t.frames).shape[0]),
                    "offset": [float(v) for v in t.offset], "color": [int(v) for v in t.color]} for t in tracks],
        "segments": len(geometry),
        "terrain_boxes": 0 if terrain is None else len(terrain),
        "viser": viser.__version__,
        "camera": {"position": pos, "look_at": look},
    }
    return data, info


def _standalone_html(client_index: Path, data: bytes) -> str:
    """viser's own embedding (``StateSerializer.as_html``): the client page with the
    recording as ``window.__VISER_EMBED_DATA__``, which the client plays without fetching."""
    html = client_index.read_text()
    inject = (f'<script>window.__VISER_EMBED_DATA__="{base64.b64encode(data).decode("ascii")}";'
              "window.__VISER_EMBED_CONFIG__={darkMode:false};</script>")
    i = html.index("</head>")
    return html[:i] + inject + html[i:]


INDEX_HTML = """<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>{title}</title>
<meta http-equiv="refresh" content="0; url={url}">
<script>location.replace({url_js});</script></head>
<body><p><a href="{url}">Play the replay</a> (viser's static client playing {recording}).</p></body></html>
"""


def export_replay(out_dir, geometry: list, tracks: list[ReplayTrack], frame_dt: float, *,
                  title: str = "evolab replay", standalone: bool = True, meta: dict | None = None,
                  hold_seconds: float = 0.5, labels: list[tuple[str, np.ndarray]] | None = None,
                  terrain: np.ndarray | None = None) -> ExportedReplay:
    """Write the replay directory (see the module docstring) and return what was written.
    ``out_dir`` may exist; the files this writes are replaced, nothing else is touched."""
    out = Path(out_dir)
    build = client_build_dir()
    data, info = record_replay(geometry, tracks, frame_dt, hold_seconds=hold_seconds, labels=labels, terrain=terrain)
    out.mkdir(parents=True, exist_ok=True)
    client = out / CLIENT_DIR
    if client.exists():
        shutil.rmtree(client)
    shutil.copytree(build, client)
    rec = out / RECORDING
    rec.write_bytes(data)
    index = out / "index.html"
    index.write_text(INDEX_HTML.format(title=title.replace("<", "&lt;"), url=PLAYBACK_URL,
                                       url_js=json.dumps(PLAYBACK_URL), recording=RECORDING))
    alone = None
    if standalone:
        alone = out / "standalone.html"
        alone.write_text(_standalone_html(build / "index.html", data))
    info = {**info, "title": title, "recording": RECORDING, "url": PLAYBACK_URL, **({"meta": meta} if meta else {})}
    (out / "replay.json").write_text(json.dumps(info, indent=2) + "\n")
    return ExportedReplay(directory=out, recording=rec, index=index, standalone=alone, url=PLAYBACK_URL,
                          frames=info["frames"], seconds=info["seconds"], recording_bytes=len(data), info=info)


def export_tableau(out_dir, tab, **kw) -> ExportedReplay:
    """Export what a lab view shows (:class:`app.viewer.scene.Tableau`: ``geometry``,
    ``frames``, ``offsets``, ``colors``, ``labels`` [(text, xyz)], ``frame_dt``, ``terrain``) —
    the generation's replay loop or the elite's showcase, as on screen, on its ground."""
    tracks = [ReplayTrack(np.asarray(f), tuple(float(v) for v in off), tuple(int(c) for c in col))
              for f, off, col in zip(tab.frames, tab.offsets, tab.colors)]
    meta = {"kind": getattr(tab, "kind", None), "run": getattr(tab, "run_id", None),
            "generation": getattr(tab, "generation", None), **kw.pop("meta", {})}
    return export_replay(out_dir, tab.geometry, tracks, tab.frame_dt or 0.02, labels=list(tab.labels), meta=meta,
                         terrain=getattr(tab, "terrain", None), **kw)


def zip_directory(directory) -> bytes:
    """The exported directory as one zip (for a *download replay* button): unpack it and
    serve it with any static file server."""
    import io
    import zipfile

    d = Path(directory)
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        for p in sorted(d.rglob("*")):
            if p.is_file():
                z.write(p, p.relative_to(d).as_posix())
    return buf.getvalue()


def source_tableau(src):
    """The tableau a lab view would show for a :class:`app.lab.ReplaySource`: the
    generation's replay loop, or the elite's showcase next to the null-AI's fall."""
    from . import tableaux

    if src.kind == "showcase":
        return tableaux.showcase(src.run_id, src.generation, src.elite, src.stats, src.body, src.physics,
                                 src.null_frames)
    return tableaux.population(src.live, src.physics)


def export_source(out_dir, src) -> ExportedReplay:
    """Export a :class:`app.lab.ReplaySource` (``evolab export-replay``, *download replay*)."""
    return export_tableau(out_dir, source_tableau(src), title=f"evolab run {src.run_id} generation {src.generation}"
                          + (" elite" if src.kind == "showcase" else ""))


def replay_zip(src) -> tuple[str, bytes]:
    """(file name, zip bytes) of an exported :class:`app.lab.ReplaySource`, for a download."""
    import tempfile

    with tempfile.TemporaryDirectory(prefix="evolab-replay-") as tmp:
        out = export_source(Path(tmp) / "replay", src)
        data = zip_directory(out.directory)
    name = f"evolab-run{src.run_id}-gen{src.generation}" + ("-elite" if src.kind == "showcase" else "") + ".zip"
    return name, data

"""Helpers the tests share: free ports, polling a condition with a deadline (never a fixed
sleep) scaled by the machine's measured speed, and a real ``evolab serve`` in its own
process group."""

import json
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from contextlib import contextmanager
from functools import lru_cache
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


REFERENCE_STEPS_PER_S = 7000.0  # bare DART, humanoid physics steps per second on the machine the deadlines were set on


@lru_cache(maxsize=None)
def slowdown() -> float:
    """How much slower than the reference this machine is now (≥ 1), measured once per test
    session by stepping the bare DART world of the humanoid (1 000 physics steps, the best of
    three); ``EVOLAB_TEST_SLOWDOWN`` overrides it. Every deadline of the suite is multiplied by
    it, so a test's verdict never depends on the machine's speed or load."""
    given = os.environ.get("EVOLAB_TEST_SLOWDOWN")
    if given:
        return max(1.0, float(given))
    from sim.parser import load_body

    return max(1.0, REFERENCE_STEPS_PER_S / bare_dart_rate(load_body(REPO / "bodies" / "humanoid.body")))


def bare_dart_rate(body) -> float:
    """Bare DART physics steps/s of ``body`` now: 1 000 ``world.step(False)`` with zero SERVO
    commands, the best of three (what the suite's deadlines and the benchmarks scale by)."""
    import numpy as np

    from sim.episode import Episode

    ep = Episode(body)
    world, skel = ep.bw.world, ep.bw.skeleton
    best = float("inf")
    for _ in range(3):
        ep.reset()
        skel.setCommands(np.zeros(skel.getNumDofs()))
        t0 = time.perf_counter()
        for _ in range(1000):
            world.step(False)
        best = min(best, time.perf_counter() - t0)
    return 1000.0 / best


def scaled(seconds: float) -> float:
    """A deadline of ``seconds`` on the reference machine, on this one."""
    return seconds * slowdown()


def wait_until(fn, timeout: float = 30.0, interval: float = 0.1, what: str = "condition"):
    """Poll ``fn()`` until it returns a truthy value (returned) or the deadline passes; the
    deadline is ``timeout`` seconds of the reference machine (:func:`scaled`)."""
    timeout = scaled(timeout)
    deadline = time.monotonic() + timeout
    last_exc = None
    while time.monotonic() < deadline:
        try:
            v = fn()
            if v:
                return v
        except Exception as e:  # keep polling; report the last error on timeout
            last_exc = e
        time.sleep(interval)
    raise AssertionError(f"timed out after {timeout:.0f} s waiting for {what}" + (f" (last error: {last_exc!r})"
                                                                                   if last_exc else ""))


def get(url: str, timeout: float | None = None):
    """The JSON answer of a GET (timeout: 5 s scaled by the machine's slowdown)."""
    with urllib.request.urlopen(url, timeout=scaled(5.0) if timeout is None else timeout) as r:
        return json.loads(r.read())


def spawn_serve(data: Path, *extra) -> tuple[subprocess.Popen, int, int]:
    """``evolab serve`` on the small body (smoke preset, 2 workers) in its own process
    group, not waited for: (process, API port, viser port)."""
    port, vport = free_port(), free_port()
    proc = subprocess.Popen(
        [sys.executable, "-m", "app.cli", "serve", "--body", "small", "--preset", "smoke", "--data", str(data),
         "--port", str(port), "--viser-port", str(vport), "--workers", "2", *extra],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
    return proc, port, vport


def start_serve(data: Path, *extra) -> tuple[subprocess.Popen, str, int]:
    """:func:`spawn_serve`, once its API answers: (process, API base URL, viser port)."""
    proc, port, vport = spawn_serve(data, *extra)
    base = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + scaled(90)
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise AssertionError(f"evolab serve exited: {proc.stdout.read()}")
        try:
            get(base + "/api/health", 1)
            return proc, base, vport
        except OSError:
            time.sleep(0.05)
    proc.kill()
    raise AssertionError("evolab serve did not come up")


def kill_group(proc):
    """SIGKILL a process started with ``start_new_session`` and everything in its group."""
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(10)


def degenerate_body(n: int = 63) -> str:
    """A valid body that is miserable to simulate: ``n`` boxes hinged at one point of the
    base, all overlapping, so every step makes thousands of contacts (~10 s per control
    step here)."""
    lines = ["basesegment 0", "segment", "segmentID 0", "segmentType 0", "segmentDimension 1.0, 1.0, 1.0",
             "segmentPosition 0.0, 1.0, 0.0", "segmentChildren"]
    for i in range(1, n + 1):
        lines += ["  child", f"    childID {i}", "    jointType 1", "    jointPosition 0.0, 1.0, 0.0",
                  "    jointAxis 1.0, 0.0, 0.0", "    jointConstraint -90, 90"]
    for i in range(1, n + 1):
        lines += ["segment", f"segmentID {i}", "segmentType 0", "segmentDimension 0.5, 0.5, 0.5",
                  "segmentPosition 0.0, -0.5, 0.0"]
    return "\n".join(lines) + "\n"


def newest_run_done(db_path) -> int:
    """``generations_done`` of the newest run in a store, read on a read-only connection that
    takes no lock a stopped writer could be holding (0 while there is no run yet)."""
    import sqlite3
    from pathlib import Path

    if not Path(db_path).exists():
        return 0
    db = sqlite3.connect(f"file:{db_path}?mode=ro", uri=True, timeout=5)
    try:
        row = db.execute("SELECT generations_done FROM runs ORDER BY id DESC LIMIT 1").fetchone()
        return row[0] if row else 0
    except sqlite3.OperationalError:  # the schema is not there yet
        return 0
    finally:
        db.close()


def evolab(*args, check: bool = True, timeout: float = 300):
    """Run the ``evolab`` command line (``python -m app.cli``) from the checkout; with
    ``check``, a non-zero exit fails the test with its stderr."""
    import subprocess
    import sys
    from pathlib import Path

    repo = Path(__file__).resolve().parent.parent
    r = subprocess.run([sys.executable, "-m", "app.cli", *[str(a) for a in args]], capture_output=True, text=True,
                       cwd=repo, timeout=timeout)
    if check and r.returncode != 0:
        raise AssertionError(f"evolab {' '.join(map(str, args))} failed ({r.returncode}):\n{r.stderr}")
    return r


def kill_9_mid_run_then_resume(tmp_path, args: list, generations: int, seen: int) -> tuple[dict, dict]:
    """``evolab run ARGS --json`` to its end (the reference), then again in another data
    directory, killed with SIGKILL (the run and its workers) once ``seen`` generations are
    complete — looked at only while the process group is stopped (SIGSTOP), so what is seen is
    what is killed — then ``evolab resume`` with the run's backend and workers. Checks that the
    killed run was stored interrupted where it was seen, with whole generations only; returns
    the reference's and the resumed run's JSON. ``args`` must give ``--generations GENERATIONS``,
    ``--backend process`` and ``--workers 2``."""
    from app.runs.store import Store

    reference = json.loads(evolab("run", *args, "--data", tmp_path / "ref").stdout)
    data = tmp_path / "killed"
    repo = Path(__file__).resolve().parent.parent
    proc = subprocess.Popen([sys.executable, "-m", "app.cli", "run", *[str(a) for a in args], "--data", str(data)],
                            cwd=repo, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + scaled(120)
        done = 0
        while time.monotonic() < deadline:
            os.killpg(proc.pid, signal.SIGSTOP)
            done = newest_run_done(data / "evolab.sqlite")
            if done >= seen:
                break
            os.killpg(proc.pid, signal.SIGCONT)
            time.sleep(0.02)
        assert seen <= done < generations, f"the run was seen at {done} complete generations"
        os.killpg(proc.pid, signal.SIGKILL)  # the run and its workers, mid-run
        proc.wait(10)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    s = Store(data)
    rec = s.list_runs()[0]
    assert rec.status == "running" and rec.generations_done == done  # interrupted where seen, nothing finished
    assert len(s.generations(rec.id)) == done  # whole generations only
    s.close()
    resumed = json.loads(evolab("resume", rec.id, "--data", data, "--backend", "process", "--workers", 2,
                                "--json").stdout)
    return reference, resumed


def stats_without_time(gens) -> list[dict]:
    """Generation statistics (dicts, or records with ``to_dict``) without their wall-clock
    ``seconds``: what must be identical between two runs of one seed."""
    return [{k: v for k, v in (g if isinstance(g, dict) else g.to_dict()).items() if k != "seconds"} for g in gens]


class FakeCamera:
    """A client's camera as a ClientView uses it: position, look_at, on_update."""

    def __init__(self):
        self.position = self.look_at = None
        self.callbacks = []

    def on_update(self, cb):
        self.callbacks.append(cb)
        return cb


class _PrefixedScene:
    """The server's scene with every node this client adds under its own prefix (two fake
    clients on one server must not replace each other's nodes)."""

    def __init__(self, scene, prefix: str):
        self._scene, self._prefix = scene, prefix

    def __getattr__(self, name):
        fn = getattr(self._scene, name)
        if name.startswith("add_"):
            return lambda path, *a, **kw: fn(self._prefix + path, *a, **kw)
        return fn


class FakeClient:
    """What a :class:`~app.viewer.client.ClientView` needs of a viser client, drawing on the
    server's own scene and GUI: in-process viewer tests, no browser (``view.connect(FakeClient(server))``)."""

    def __init__(self, server, client_id: int = 7):
        self.client_id = client_id
        self.scene = _PrefixedScene(server.scene, f"/client{client_id}")
        self.gui, self.atomic = server.gui, server.atomic
        self.camera = FakeCamera()
        self.notes: list[str] = []

    def add_notification(self, title, body, **kw):
        self.notes.append(title)


@contextmanager
def api_client(lab):
    """FastAPI's test client on the web app of ``lab``; on leaving, checks that no request
    answered 500 (the app counts its internal errors)."""
    from fastapi.testclient import TestClient

    from app.web.app import create_app

    app = create_app(lab, viser_url="http://127.0.0.1:1")
    with TestClient(app, base_url="http://127.0.0.1", raise_server_exceptions=False) as c:
        yield c
    assert app.state.internal_errors == 0, "a request of this test answered 500"


def completed(client, n: int = 1, idle: tuple[str, ...] = ("paused",)) -> dict:
    """Drive a paused run to ``n`` completed generations with /api/run/step; the run as it
    then is (each step waited for until the run is in one of the ``idle`` states again)."""
    run = client.get("/api/run").json()
    while run["generation"] < n:
        before = run["generation"]
        assert client.post("/api/run/step").status_code == 200

        def stepped():
            r = client.get("/api/run").json()
            return r if r["generation"] == before + 1 and r["status"] in idle else None

        run = wait_until(stepped, 60.0, what=f"generation {before} to complete")
    return run


@contextmanager
def small_lab(data, start: bool = True, body: str = "small", first_generation: bool = False, **options):
    """A Lab on a bundled body (default the small one; smoke preset, serial backend, started
    paused) on a store in ``data``, started unless ``start`` is false, stepped through its
    generation 0 when ``first_generation``; ``options`` are further LabOptions (seed, variant,
    ...). Shut down and its store closed on leaving."""
    from pathlib import Path

    from app.lab import Lab, LabOptions
    from app.runs.store import Store
    from sim.parser import load_body

    b = load_body(Path(__file__).resolve().parent.parent / "bodies" / f"{body}.body")
    store = Store(data)
    lab = Lab(store, LabOptions(body_name=b.name, body_text=b.source, preset="smoke", backend="serial",
                                start_paused=True, **options))
    try:
        if start or first_generation:
            run_id = lab.start()
            if first_generation:
                lab.step()
                wait_until(lambda: lab.generations(run_id), 120, what="generation 0")
        yield lab
    finally:
        lab.shutdown()
        store.close()


def box_corners(positions, wxyzs, sizes):
    """(instances, 8, 3): the corners of boxes centred at ``positions`` (…, 3), turned by
    the unit quaternions ``wxyzs`` (…, 4), of full sizes ``sizes`` (S, 3) repeated over the
    instances (a body's segments, body after body, as the stage draws them)."""
    import numpy as np

    pos = np.asarray(positions, float).reshape(-1, 3)
    quat = np.asarray(wxyzs, float).reshape(-1, 4)
    half = np.tile(np.asarray(sizes, float) / 2.0, (len(pos) // len(sizes), 1))
    signs = np.array([[a, b, c] for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)], float)
    v = signs[None, :, :] * half[:, None, :]  # (I, 8, 3) in each box's frame
    w, q = quat[:, None, :1], np.broadcast_to(quat[:, None, 1:], v.shape)
    t = 2 * np.cross(q, v)
    return pos[:, None, :] + v + w * t + np.cross(q, t)


def old_store_with_one_head(data) -> None:
    """A store as main 8c37aa8 wrote it (no metrics, style or lineage columns) in ``data``,
    holding one head: run 1, generation 0, fitness 1.5."""
    import sqlite3

    from app.runs.migrations import _1_initial

    con = sqlite3.connect(Path(data) / "evolab.sqlite")
    con.executescript("""CREATE TABLE heads (run_id INTEGER NOT NULL, generation INTEGER NOT NULL,
        idx INTEGER NOT NULL, origin TEXT NOT NULL, genome_key TEXT NOT NULL, fitness REAL NOT NULL,
        outcome TEXT NOT NULL, steps INTEGER NOT NULL, wall_seconds REAL NOT NULL, prev_best REAL,
        PRIMARY KEY (run_id, generation, idx));
        CREATE TABLE genomes (key TEXT PRIMARY KEY, length INTEGER NOT NULL, data BLOB NOT NULL);
        INSERT INTO genomes VALUES ('k', 1, x'0000000000000000');
        INSERT INTO heads VALUES (1, 0, 0, 'initial', 'k', 1.5, 'completed', 10, 0.1, NULL);""")
    _1_initial(con)  # the rest of that schema's tables (a store has them all)
    con.commit()
    con.close()


def watching(hub, lab, *client_ids: int):
    """Tabs (``FakeClient`` ids, default one tab, id 1) connected to the viewer ``hub``, then
    ``lab`` started and its generation 0 complete: their views (one view for one id)."""
    views = [hub.connect(FakeClient(hub.server, i)) for i in (client_ids or (1,))]
    lab.start()
    one_generation(lab)
    return views[0] if len(views) == 1 else views


def one_generation(lab) -> None:
    """Step a paused lab one generation and wait until it is complete and its events delivered."""
    n = lab.snapshot().generation
    lab.step()
    wait_until(lambda: lab.snapshot().generation == n + 1 and lab.snapshot().status in ("paused", "finished"), 120,
               what=f"generation {n}")
    lab.flush_events()


@contextmanager
def lab_view(lab):
    """The lab's Viser viewer (:class:`app.viewer.view.LabView`) on a fresh loopback server, closed after."""
    import viser

    from app.viewer.view import LabView

    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    view = LabView(server, lab)
    try:
        yield view
    finally:
        view.close()
        server.stop()

"""``evolab serve``: the composition root. One process, one command — evolution in the
background, the Viser lab and the FastAPI app, wired to one :class:`~app.lab.Lab` on one
store. Resumes the newest unfinished run in the data directory (the one the user was last
on: a run replaced by a restart is marked stopped and is older) or starts one on the
defaults (humanoid, ``walk``: the cpg walker under CMA-ES, what a newcomer should see first). Ctrl-C or SIGTERM stops cleanly: everything
completed is committed, the store closed with its WAL checkpointed (the ``.sqlite`` file
alone is then the store); the generation in flight is recomputed, identically, on resume.

The terminal says what it started (a new or resumed run, body, preset, variant, workers),
the lab's URL to open and how to stop, then one line per completed generation
(:class:`Terminal`, a listener of the lab's events); warnings go to stderr.
"""

from __future__ import annotations

import contextlib
import io
import socket
import sys
import threading

from evolution.evaluation.factory import BACKENDS
from evolution.settings import PRESETS, VARIANTS, preset
from sim.terrain import Terrain

from ..lab.access import AccessPolicy, is_loopback
from ..runs.errors import UserError
from .signals import STOP_SIGNALS, deferred_interrupt, terminate_as_interrupt


def _workers(n: int) -> str:
    return f"{n} worker" if n == 1 else f"{n} workers"


def _terrain(settings: dict | None) -> str:
    """", terrain slope:5" for a run off flat ground (the run line), else nothing."""
    t = ((settings or {}).get("physics") or {}).get("terrain", "flat")
    return "" if t == "flat" else f", terrain {t}"


def _num(v: float | None) -> str:
    return "-" if v is None else f"{v:.3f}"


class Terminal:
    """The lab's events as lines on ``stream``: a run (re)started, each completed
    generation (best, mean, null-AI, seconds), a run finished. Runs on the lab's event
    thread, never on the evolution thread."""

    def __init__(self, lab, stream=None):
        self.lab = lab
        self.stream = stream if stream is not None else sys.stdout
        self._finished: set[int] = set()
        self._run: int | None = None
        self._lock = threading.Lock()
        self._held: list[str] | None = []  # event lines wait until the opening lines are out

    def say(self, text: str) -> None:
        print(f"evolab: {text}", file=self.stream, flush=True)

    def _event_line(self, text: str) -> None:
        with self._lock:
            if self._held is not None:
                self._held.append(text)
                return
        self.say(text)

    def ready(self) -> None:
        """The opening lines are out: print what the events said meanwhile, then as they come."""
        with self._lock:
            held, self._held = self._held or [], None
        for line in held:
            self.say(line)

    def started(self, run_id: int, resumed: bool) -> None:
        """The opening line: which run, new or resumed, and what it evolves."""
        self._run = run_id
        self.say(self._run_line(run_id, resumed))

    def _run_line(self, run_id: int, resumed: bool) -> str:
        s = self.lab.snapshot()
        done = f", {s.generation} of {s.generations_target} generations complete" if resumed else ""
        parent = "" if s.parent_run is None or resumed else f" (from run {s.parent_run})"
        return (f"{'resumed' if resumed else 'new'} run {run_id}{parent}{done}: body {s.body}, preset {s.preset},"
                f" variant {s.variant}, seed {s.seed}{_terrain(s.settings)}, {_workers(self.lab.workers())}")

    def __call__(self, event) -> None:
        from ..lab import GenerationCompleted, RunChanged, StatusChanged

        if isinstance(event, GenerationCompleted):
            live, st = event.live, event.live.stats
            if st is None or event.restored:  # a resumed run's last generation was printed when it was made
                return
            null = self.lab.snapshot().null_fitness
            self._event_line(f"run {live.run_id} generation {live.generation}: best {st.best:.3f}  mean {st.mean:.3f}"
                             f"  null-AI {_num(null)}  {st.seconds:.1f} s")
        elif isinstance(event, RunChanged) and self._run is not None and event.run_id != self._run:
            self._run = event.run_id  # a restart, fork or resume from the lab or the API
            self._event_line(self._run_line(event.run_id, event.resumed))
        elif isinstance(event, StatusChanged) and event.run.status == "finished" and event.run.id not in self._finished:
            self._finished.add(event.run.id)
            self._event_line(f"run {event.run.id} finished: {event.run.generation} generations,"
                             f" best {_num(event.run.best)}")


def _port_free(host: str, port: int) -> bool:
    with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((host, port))
        except OSError:
            return False
    return True


def _check(args) -> None:
    if args.terrain is not None:
        try:
            Terrain.parse(args.terrain)
        except ValueError as e:
            raise UserError(str(e)) from None
    if not is_loopback(args.host) and not args.token:
        raise UserError(f"binding {args.host} (not loopback) requires --token; every state-changing call then needs it")
    for name, port in (("--port", args.port), ("--viser-port", args.viser_port)):
        if not (0 < port < 65536):
            raise UserError(f"{name} must be 1..65535, found {port}")
        if not _port_free(args.host, port):
            raise UserError(f"{name} {port} is already in use on {args.host}")
    if args.port == args.viser_port:
        raise UserError("--port and --viser-port must differ")


def serve(args) -> int:
    from ..runs.bodies import load_body
    from ..runs.datadir import DataDirLock, prepare

    # a Ctrl-C while the lab starts (modules loading, workers spawning, the run's probe) is
    # acted on once it has started: an interrupt inside those comes out as any exception
    with deferred_interrupt("evolab: stopping once started (Ctrl-C again to quit at once)", STOP_SIGNALS) as interrupted:
        _check(args)
        body = load_body(args.body)  # a broken default body: FILE:LINE:COLUMN, exit 1
        with DataDirLock(prepare(args.data)):  # one server per data directory (names the holder's PID)
            return _serve(args, body, interrupted)


def _serve(args, body, interrupted) -> int:
    import uvicorn

    from ..lab import Conflict, Lab, LabError, LabOptions
    from ..runs.store import Store
    from ..viewer.handshake import guarded_viser_server
    from ..viewer.view import LabView
    from ..web.app import create_app

    policy = AccessPolicy.for_bind(args.host, (args.port, args.viser_port), args.token)
    store = Store(args.data)
    lab = Lab(store, LabOptions(body_name=body.name, body_text=body.source, preset=args.preset,
                                variant=args.variant or preset(args.preset).variant or "sin", seed=args.seed,
                                workers=args.workers, backend=args.backend, ray_address=args.ray_address,
                                new_run=args.new, start_paused=args.paused, probe_timeout=args.probe_timeout,
                                terrain=args.terrain))
    with contextlib.redirect_stdout(io.StringIO()):  # viser's own banner: the terminal says the lab's URL below
        viser_server = guarded_viser_server(policy, host=args.host, port=args.viser_port, verbose=False)
    viser_server.gui.configure_theme(dark_mode=False, control_width="large")
    view = LabView(viser_server, lab, policy=policy)
    terminal = Terminal(lab)
    lab.subscribe(terminal)
    try:
        run_id = lab.start()
    except LabError as e:  # e.g. another live process runs the newest unfinished run
        lab.shutdown()
        view.close()
        viser_server.stop()
        store.close()
        raise UserError(f"{e} (or start a new run with --new)" if isinstance(e, Conflict) else str(e)) from None
    for line in lab.skipped:  # stored runs that cannot be resumed: one line each, and serve goes on
        print(f"evolab: {line}", file=sys.stderr, flush=True)
    host_shown = f"[{args.host}]" if ":" in args.host else args.host
    viser_url = f"http://{host_shown}:{args.viser_port}"
    api_url = f"http://{host_shown}:{args.port}"
    app = create_app(lab, viser_url=viser_url, policy=policy)
    config = uvicorn.Config(app, host=args.host, port=args.port, log_level="warning", access_log=False,
                            lifespan="off")  # no startup hooks; and Ctrl-C then ends without a traceback
    server = uvicorn.Server(config)
    if not interrupted:
        terminal.started(run_id, lab.resumed)
        terminal.say(f"store {store.path}")
        terminal.say(f"open the lab: {viser_url}")
        terminal.say(f"API {api_url}  (docs {api_url}/docs)")
        terminal.say("Ctrl-C to stop (completed generations are kept; the next serve resumes)")
        terminal.ready()
    interrupted.release()  # from here on uvicorn handles Ctrl-C (and re-raises it when it has stopped)
    try:
        if not interrupted:
            with terminate_as_interrupt():
                server.run()
    except KeyboardInterrupt:  # uvicorn re-raises the Ctrl-C (or SIGTERM) it handled: the normal way out
        pass
    finally:
        print("evolab: stopping; committed generations are safe", file=sys.stderr, flush=True)
        lab.shutdown()
        view.close()
        viser_server.stop()
        store.close()
    return 0


def cmd_serve(args) -> int:
    return serve(args)


def add_command(sub) -> None:
    sv = sub.add_parser("serve", help="the lab: evolution in the background, Viser UI and HTTP API")
    sv.add_argument("--body", default="humanoid", help="a body file, or a bundled name (humanoid, quadruped, small)")
    sv.add_argument("--preset", choices=list(PRESETS), default="walk",
                    help="default walk (a humanoid learning to walk); the thesis' own: interactive, thesis")
    sv.add_argument("--variant", choices=VARIANTS, default=None, help="default: the preset's (walk: cpg), else sin")
    sv.add_argument("--seed", type=int, default=0)
    sv.add_argument("--terrain", default=None, metavar="SPEC",
                    help="the ground of a new run: flat, slope:DEG (> 0 uphill ahead), steps:HEIGHT_M[:SEED] or"
                         " rough:AMPLITUDE_M[:SEED] (default: the preset's, else flat); a resumed run keeps its own")
    sv.add_argument("--data", default="runs")
    sv.add_argument("--workers", type=int, default=None)
    sv.add_argument("--backend", choices=BACKENDS, default="process")
    sv.add_argument("--ray-address", default=None)
    sv.add_argument("--host", default="127.0.0.1")
    sv.add_argument("--port", type=int, default=8000)
    sv.add_argument("--viser-port", type=int, default=8080)
    sv.add_argument("--token", default=None, help="required for non-loopback hosts; then every state-changing"
                                                  " API call needs it (header X-Evolab-Token or ?token=)")
    sv.add_argument("--new", action="store_true", help="start a new run even if an unfinished one exists")
    sv.add_argument("--paused", action="store_true", help="start with the run paused (step or resume it)")
    sv.add_argument("--probe-timeout", type=float, default=20.0,
                    help="seconds a new body's null-AI episode may take before the body is refused")
    sv.set_defaults(func=cmd_serve)

"""Try a run's simulation completely before it replaces anything: build its world and its
controller and run its null-AI episode (§8, Fig. 12), in a separate process with a time
limit.

The lab calls this before it stops the current run for a restart or a body edit, so a body
that parses but cannot be simulated (or one whose episode would take minutes, e.g. dozens
of segments jointed at one point making thousands of contacts) is refused with one
readable message and the current run goes on untouched. The work runs in a ``spawn``-ed
process, never in a request or GUI thread: dartpy does not release the GIL while it
steps, so an episode in the server process would stall every other request. A probe that
overruns its limit is killed.
"""

from __future__ import annotations

import multiprocessing as mp
import time
from dataclasses import dataclass

import numpy as np

from evolution.evaluation.episode import EpisodeEvaluator, EvalContext
from evolution.evaluation.pool import start_with_sigint_blocked
from evolution.individual import Evaluation

DEFAULT_TIMEOUT = 20.0  # s; the humanoid's null-AI probe takes ~2 s here, most of it start-up


class ProbeFailed(Exception):
    """The run cannot be simulated; the message says why, in one line."""


class ProbeTimeout(ProbeFailed):
    """The probe overran its time limit (and was killed)."""


@dataclass(frozen=True)
class ProbeResult:
    genome_length: int
    null_evaluation: Evaluation  # with drawable frames
    seconds: float


def _probe_main(conn, ctx: EvalContext) -> None:  # pragma: no cover - runs in the child
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides when the probe ends
    try:
        ev = EpisodeEvaluator(ctx)
        null = ev.null_fitness()
        conn.send(("ok", ev.genome_length, null))
    except Exception as e:
        conn.send(("error", f"{type(e).__name__}: {e}", None))
    finally:
        conn.close()


def _fall_main(conn, body_text: str, body_name: str, physics, frame_dt: float) -> None:  # pragma: no cover
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        from sim.controllers import NoneController
        from sim.episode import Episode
        from sim.parser import parse_body
        from sim.rollout import run

        every = max(1, int(round(frame_dt / physics.control_dt)))
        ep = Episode(parse_body(body_text, body_name), physics)
        r = run(ep, NoneController(), record_every=every)
        conn.send(("ok", ep.poses_from_positions(r.positions), None))
    except Exception as e:
        conn.send(("error", f"{type(e).__name__}: {e}", None))
    finally:
        conn.close()


def null_fall(body_text: str, body_name: str, physics, frame_dt: float,
              timeout: float = DEFAULT_TIMEOUT) -> np.ndarray:
    """The null-AI's whole episode (not stopped at the drop, §7.1.4), as drawable poses every
    ``frame_dt`` s, simulated in a child process with a time limit (the showcase's fall)."""
    return _in_child(_fall_main, (body_text, body_name, physics, frame_dt), timeout, "the null-AI's fall")[0]


def _replay_main(conn, config, genome, frame_dt: float, seconds: float | None,
                 pushes=()) -> None:  # pragma: no cover
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        from dataclasses import replace

        from evolution.controllers.factory import make_controller
        from sim.controllers import NoneController
        from sim.episode import Episode
        from sim.parser import parse_body
        from sim.rollout import run

        physics = config.physics
        if seconds is not None:
            physics = replace(physics, episode_steps=max(1, int(round(seconds / physics.control_dt))))
        body = parse_body(config.body_text, config.body_name)
        every = max(1, int(round(frame_dt / physics.control_dt)))
        ep = Episode(body, physics)
        ctl = make_controller(body, config.variant, physics, config.controller, genome)
        r = run(ep, ctl, record_every=every, pushes=pushes)
        frames = ep.poses_from_positions(r.positions)
        m = r.measurements
        summary = {"seconds": r.sim_seconds, "upright_s": None if m is None else m.upright_s,
                   "forward_m": None if m is None else m.forward_m}
        fall = run(ep, NoneController(), record_every=every)
        conn.send(("ok", (frames, ep.poses_from_positions(fall.positions)), summary))
    except Exception as e:
        conn.send(("error", f"{type(e).__name__}: {e}", None))
    finally:
        conn.close()


def genome_replay(config, genome: np.ndarray, frame_dt: float, seconds: float | None = None,
                  timeout: float = DEFAULT_TIMEOUT, pushes=()) -> tuple[np.ndarray, np.ndarray, dict]:
    """A genome's whole episode under ``config`` (``seconds`` long if given) and the null-AI's
    fall, both as drawable poses every ``frame_dt`` s, simulated in a child process with a
    time limit; plus what the replay achieved (``seconds``, ``upright_s``, ``forward_m``).
    ``pushes``: the training pushes its evaluation had (:attr:`GenomeFile.pushes`)."""
    (frames, fall), summary = _in_child(_replay_main, (config, genome, frame_dt, seconds, tuple(pushes)), timeout,
                                        "the genome's replay")
    return frames, fall, summary


def _pushed_main(conn, config, genome, frame_dt: float, pushes) -> None:  # pragma: no cover - in the child
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        from dataclasses import asdict

        from evolution.controllers.factory import make_controller
        from sim.episode import Episode
        from sim.parser import parse_body
        from sim.rollout import run

        physics = config.physics
        body = parse_body(config.body_text, config.body_name)
        every = max(1, int(round(frame_dt / physics.control_dt)))
        ep = Episode(body, physics)
        ctl = make_controller(body, config.variant, physics, config.controller, genome)
        r = run(ep, ctl, record_every=every, pushes=pushes)
        m = r.measurements
        summary = {"seconds": r.sim_seconds, "fell_at": r.fell_at, "blown_up": r.blown_up,
                   "upright_s": None if m is None else m.upright_s, "forward_m": None if m is None else m.forward_m,
                   "shoves": [asdict(sh) for sh in r.shoves]}
        conn.send(("ok", ep.poses_from_positions(r.positions), summary))
    except Exception as e:
        conn.send(("error", f"{type(e).__name__}: {e}", None))
    finally:
        conn.close()


def pushed_replay(config, genome: np.ndarray, frame_dt: float, pushes, timeout: float = DEFAULT_TIMEOUT
                  ) -> tuple[np.ndarray, dict]:
    """A genome's whole episode under ``config`` with ``pushes`` ((time s, dv m/s, degrees from
    the facing), ... : :func:`sim.rollout.run`, as ``evolab simulate --push``), as drawable
    poses every ``frame_dt`` s, simulated in a child process with a time limit; plus what it
    achieved (``seconds``, ``fell_at``, ``blown_up``, ``upright_s``, ``forward_m``) and each
    push as applied (``shoves``: :class:`sim.rollout.Shove` as dicts)."""
    return _in_child(_pushed_main, (config, genome, frame_dt, tuple(pushes)), timeout, "the pushed replay")


def _in_child(target, args, timeout: float, what: str):
    """``target(conn, *args)`` in a spawned process: its ``("ok", a, b)`` → (a, b), else ProbeFailed."""
    context = mp.get_context("spawn")
    parent, child = context.Pipe(duplex=False)
    proc = context.Process(target=target, args=(child, *args), daemon=True, name="evolab-probe")
    start_with_sigint_blocked(proc)
    child.close()
    try:
        if not parent.poll(timeout):
            raise ProbeTimeout(f"{what} did not finish within {timeout:.0f} s"
                               " (too many contacts or segments to simulate at a useful speed)")
        try:
            status, value, extra = parent.recv()
        except EOFError:
            proc.join(5)
            raise ProbeFailed(f"the simulation process died (exit code {proc.exitcode})") from None
        if status != "ok":
            raise ProbeFailed(f"the simulation cannot run this body: {value}")
        return value, extra
    finally:
        parent.close()
        if proc.is_alive():
            proc.kill()
        proc.join(5)


def probe(ctx: EvalContext, timeout: float = DEFAULT_TIMEOUT) -> ProbeResult:
    """Build the world and controller of ``ctx`` and run its null-AI episode in a child
    process; ProbeFailed (ProbeTimeout after ``timeout`` s) if that does not work."""
    t0 = time.perf_counter()
    length, null = _in_child(_probe_main, (ctx,), timeout, "the body's null-AI episode")
    return ProbeResult(int(length), null, time.perf_counter() - t0)


def _evaluations_main(conn, ctx: EvalContext, genomes, prev_bests, pushes) -> None:  # pragma: no cover - in the child
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        ev = EpisodeEvaluator(ctx)
        out = []
        for g, pb, p in zip(genomes, prev_bests, pushes):
            e = ev.attach_frames(ev.evaluate(np.asarray(g, dtype=np.float64), pb, record=True, pushes=p))
            out.append(e.frames)
        conn.send(("ok", out, None))
    except Exception as e:
        conn.send(("error", f"{type(e).__name__}: {e}", None))
    finally:
        conn.close()


def replay_evaluations(ctx: EvalContext, genomes: list[np.ndarray], prev_bests: list[float | None],
                       timeout: float = DEFAULT_TIMEOUT, pushes: list[tuple] | None = None) -> list[np.ndarray]:
    """Stored individuals' evaluations again, exactly as the run simulated them (the same
    early-out reference ``prev_best``, the same training ``pushes``, one tuple per genome),
    recorded as drawable poses: one child process for
    all of them, with a time limit (the ancestors view, for heads whose replay is not kept)."""
    pushes = [()] * len(genomes) if pushes is None else [tuple(p) for p in pushes]
    frames, _ = _in_child(_evaluations_main, (ctx, list(genomes), list(prev_bests), pushes), timeout,
                          f"the replay of {len(genomes)} stored individuals")
    return frames

"""Replays simulated again in a child process with a time limit (:mod:`app.runs.probe`): the
null-AI's fall, the bundled walker, a stored elite over its whole episode, a stored
individual's episode with a push (the showcase's *push it*), the material of *download
replay* and of the ancestors view (docs/design.md §8). A failed simulation is one
:class:`InvalidRequest` line (:func:`app.lab.checks.probe_refusals`)."""

from __future__ import annotations

import math

import numpy as np

from sim.episode import PUSH_DIRECTIONS
from sim.parser import parse_body

from ..runs import probe as probes
from ..runs.bodies import BUNDLED_WALKER
from ..runs.errors import UserError
from ..runs.export import export_genome
from ..runs.genome_file import GenomeFile, read_genome_file
from ..runs.probe import DEFAULT_TIMEOUT
from ..runs.store import Store, stored_pushes
from .checks import probe_refusals
from .errors import InvalidRequest, NotFound
from .queries import Queries, stored_run
from .state import LabState
from .views import AncestorReplay, Ancestors, LiveGeneration, PushedReplay, PushOutcome, Replay, ReplaySource

REPLAY_TIMEOUT = 120.0  # s for a genome's replay and the null-AI's fall (a 10 s humanoid episode takes ~4 s)

_RELATIONS = ("selected", "parent", "grandparent")
SHOWN_PARENTS = 2  # parents per individual in the ancestors view: a crossover's two, a CMA-ES sample's first two of μ
MAX_PUSH_MPS = 10.0  # the largest push the lab simulates (m/s; 3 m/s already throws a walker over)


class Replays:
    """The lab's child-process replays."""

    def __init__(self, state: LabState, queries: Queries):
        self.s, self.queries = state, queries

    def null_fall(self, frame_dt: float):
        cur = self.s.current
        if cur is None:
            return None
        cfg = cur.runner.config
        with probe_refusals():
            return probes.null_fall(cfg.body_text, cfg.body_name, cfg.physics, frame_dt, self.s.options.probe_timeout)

    def bundled_walker(self, frame_dt: float = 0.02) -> Replay:
        if not BUNDLED_WALKER.exists():
            raise NotFound(f"no bundled walker at {BUNDLED_WALKER}")
        try:
            gf = read_genome_file(str(BUNDLED_WALKER))
        except UserError as e:
            raise InvalidRequest(str(e)) from None
        cfg = gf.config
        return _genome_replay(f"the bundled walker ({cfg.variant}, {cfg.evolution.model}, run {gf.run_id}"
                              f" generation {gf.generation})", gf, frame_dt, None)

    def elite_full(self, run_id: int, generation: int, seconds: float | None = None,
                   frame_dt: float = 0.02) -> Replay:
        gf = self.queries.export(run_id, generation)  # NotFound: no such run or generation
        stopped = None if gf.steps is None else gf.steps * gf.config.physics.control_dt
        return _genome_replay(f"elite #{gf.index} of generation {generation}", gf, frame_dt, seconds, stopped)

    def push(self, run_id: int, generation: int, index: int, time_s: float, dv_mps: float,
             direction: str = "back") -> PushedReplay:
        """Individual ``generation-index`` of run ``run_id`` over its whole episode with one push
        of ``dv_mps`` towards ``direction`` (:data:`sim.episode.PUSH_DIRECTIONS`, of its facing
        then) at ``time_s``, in a child process (:func:`app.runs.probe.pushed_replay`: the
        episode ``evolab simulate --push`` runs). Poses every ``record_every`` control steps,
        as its stored replay; the push replaces the training pushes its evaluation had, if any
        (README "Walking"). An unknown direction, a negative or too large push or a time
        outside the episode: InvalidRequest; an unknown run, generation or individual: NotFound."""
        if direction not in PUSH_DIRECTIONS:
            raise InvalidRequest(f"unknown push direction {str(direction)[:40]!r}: choose one of"
                                 f" {', '.join(PUSH_DIRECTIONS)}")
        dv, t = float(dv_mps), float(time_s)
        if not (math.isfinite(dv) and 0.0 <= dv <= MAX_PUSH_MPS):
            raise InvalidRequest(f"a push is 0 … {MAX_PUSH_MPS:g} m/s, found {dv_mps}")
        try:
            gf = export_genome(self.s.store, run_id, generation, index)
        except LookupError as e:  # KeyError too: no such run
            raise NotFound(str(e).strip("'\"")) from None
        cfg = gf.config
        physics = cfg.physics
        whole = physics.episode_steps * physics.control_dt
        if not (math.isfinite(t) and 0.0 <= t < whole):
            raise InvalidRequest(f"the push time must be within the episode, 0 … {whole:g} s, found {time_s}")
        angle = PUSH_DIRECTIONS[direction]
        frame_dt = cfg.record_every * physics.control_dt
        with probe_refusals():
            frames, summary = probes.pushed_replay(cfg, gf.genome, frame_dt, [(t, dv, angle)], REPLAY_TIMEOUT)
        body = parse_body(cfg.body_text, cfg.body_name)
        shove = summary["shoves"][0] if summary["shoves"] else None  # None: the body blew up before it
        heading = push = None
        if shove is not None:
            heading, a = tuple(shove["heading"]), math.radians(angle)
            push = (dv * (heading[0] * math.cos(a) - heading[1] * math.sin(a)),
                    dv * (heading[0] * math.sin(a) + heading[1] * math.cos(a)), 0.0)
        fell = summary["fell_at"]
        at = shove["time"] if shove else round(t / physics.control_dt) * physics.control_dt
        then = (f"blew up (the simulation diverged) within {summary['seconds']:.1f} s" if summary["blown_up"]
                else f"fell at {fell:.1f} s" + (" (before the push)" if fell <= at else "") if fell is not None
                else f"stayed up {summary['seconds']:.1f} s")
        gens = self.s.store.generations(run_id)
        outcome = PushOutcome(
            run_id, generation, index, f"{generation}-{index}", direction, angle, dv, at, body.base, heading, push,
            tuple(shove["base_velocity_before"]) if shove else None, tuple(shove["base_velocity_after"]) if shove else None,
            summary["seconds"], fell, fell is None and not summary["blown_up"], summary["upright_s"],
            summary["forward_m"], summary["blown_up"], f"pushed {dv:.1f} m/s {direction} at {at:.1f} s: {then}")
        return PushedReplay(outcome, body, physics, np.asarray(frames), frame_dt, gf.fitness,
                            index == gens[generation].elite_index)

    def replay_source(self, run_id: int, generation: int | None = None, elite: bool = False) -> ReplaySource:
        return replay_source(self.s.store, run_id, generation, elite, self.s.options.probe_timeout)

    def ancestors(self, run_id: int, generation: int, index: int, depth: int = 2) -> Ancestors:
        """The individual and its ancestors ``depth`` generations back, each with at most
        :data:`SHOWN_PARENTS` parents (the first ones: dominant or ranked first), replayed."""
        store = self.s.store
        tree = self.queries.lineage(run_id, generation, index, depth)
        cfg = store.get_run(run_id).config
        nodes: list[tuple[str, dict, int]] = []  # (relation, lineage node, its run) for each ancestor once

        def walk(node: dict, level: int, run: int) -> None:
            r = node.get("run", run)
            if not node.get("seen"):
                nodes.append((_RELATIONS[level] if level < 3 else f"ancestor (-{level})", node, r))
            for p in node.get("parents", ())[:SHOWN_PARENTS]:
                walk(p, level + 1, r)

        walk(tree, 0, run_id)
        members: list[AncestorReplay | None] = [None] * len(nodes)
        todo: list[tuple[int, object, object]] = []  # (member, head, its run's config) to simulate again
        runs: dict[int, object] = {}
        cache: dict[tuple[int, int], list] = {}
        for k, (relation, node, r) in enumerate(nodes):
            g, i = node["generation"], node["index"]
            text = node.get("text") or ("not recorded" if node.get("missing") else f"run {r}")
            if r not in runs:
                runs[r] = store.get_run(r)
            other = runs[r]
            if (r, g) not in cache:  # each stored generation read once, however many ancestors it holds
                cache[r, g] = store.heads(r, g) if other is not None else []
            heads = cache[r, g]
            if not 0 <= i < len(heads):
                members[k] = AncestorReplay(relation, r, g, i, None, text, None, 0.0, why="not stored")
                continue
            h = heads[i]
            if other.config.body_text != cfg.body_text or other.config.variant != cfg.variant:
                members[k] = AncestorReplay(relation, r, g, i, h.fitness, text, None, 0.0,
                                            why=f"run {r} has another body or variant")
                continue
            traj = store.elite_trajectory(r, g)
            if traj is not None and traj.index == i:
                members[k] = AncestorReplay(relation, r, g, i, h.fitness, text, traj.frames, traj.frame_dt)
            else:
                todo.append((k, h, other.config))
        by_run: dict[int, list] = {}  # each run's own episodes (a fork may have changed the preset)
        for k, h, c in todo:
            by_run.setdefault(nodes[k][2], []).append((k, h, c))
        for group in by_run.values():
            c = group[0][2]
            with probe_refusals():
                frames = probes.replay_evaluations(c.eval_context(), [h.genome for _, h, _ in group],
                                                   [h.prev_best for _, h, _ in group], REPLAY_TIMEOUT,
                                                   [stored_pushes(h.metrics) for _, h, _ in group])
            dt = c.record_every * c.physics.control_dt
            for (k, h, _), fr in zip(group, frames):
                relation, node, r = nodes[k]
                members[k] = AncestorReplay(relation, r, node["generation"], node["index"], h.fitness,
                                            node.get("text", ""), fr, dt if fr is not None else 0.0, True,
                                            None if fr is not None else "its episode recorded nothing")
        return Ancestors(run_id, generation, index, parse_body(cfg.body_text, cfg.body_name), cfg.physics,
                         tuple(members))


def _genome_replay(title: str, gf: GenomeFile, frame_dt: float, seconds: float | None,
                   stopped_at: float | None = None) -> Replay:
    """A genome file's genome over its whole episode (``seconds`` long if given) next to the
    null-AI's fall, simulated in a child process."""
    cfg = gf.config
    with probe_refusals():
        frames, fall, summary = probes.genome_replay(cfg, gf.genome, frame_dt, seconds, REPLAY_TIMEOUT, gf.pushes)
    return Replay(title, parse_body(cfg.body_text, cfg.body_name), cfg.physics, frames, fall, frame_dt, gf.fitness,
                  summary["upright_s"], summary["forward_m"], summary["seconds"], stopped_at)


def replay_source(store: Store, run_id: int, generation: int | None, elite: bool,
                  timeout: float = DEFAULT_TIMEOUT) -> ReplaySource:
    """:meth:`app.lab.Lab.replay_source` on a store (``evolab export-replay`` uses it too)."""
    rec = stored_run(store, run_id)
    if rec.generations_done == 0:
        raise NotFound(f"run {run_id} has no complete generation yet")
    g = rec.generations_done - 1 if generation is None else generation
    if not 0 <= g < rec.generations_done:
        raise NotFound(f"run {run_id} has complete generations 0..{rec.generations_done - 1}, not {g}")
    cfg = rec.config
    body = parse_body(cfg.body_text, cfg.body_name)
    stats = store.generations(run_id)[g]
    if elite:
        traj = store.elite_trajectory(run_id, g)
        if traj is None:
            raise NotFound(f"run {run_id} generation {g} has no stored elite replay")
        with probe_refusals("the null-AI's fall: "):
            fall = probes.null_fall(cfg.body_text, cfg.body_name, cfg.physics, traj.frame_dt, timeout)
        return ReplaySource("showcase", run_id, g, body, cfg.physics, stats, elite=traj, null_frames=fall)
    heads = store.head_individuals(run_id, g)
    if not any(h.evaluation.frames is not None for h in heads):
        raise InvalidRequest(f"run {run_id} keeps the replays of every head for its latest generation"
                             f" ({rec.generations_done - 1}) only: take its elite's replay (--elite) for generation {g}")
    return ReplaySource("population", run_id, g, body, cfg.physics, stats,
                        live=LiveGeneration(run_id, g, tuple(heads), stats, body))

"""What the lab's queries return: frozen records, one declaration per shape.

The stored shapes (run summaries, generation statistics, actions, trajectories) are the
store's records, re-exported here so that the UIs import them from the lab alone; the
shapes below are the lab's own compositions. The HTTP API derives its response schemas
from these classes (:mod:`app.web.schemas`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from evolution.individual import Individual
from sim.body import Body

from ..runs.records import ActionRecord, GenerationStats, PreferenceRecord, RunSummary, Trajectory

__all__ = ["ActionRecord", "PairView", "PushOutcome", "PushedReplay", "PreferenceRecord", "PreferenceResult", "AncestorReplay", "Ancestors", "BodyView", "ForkView", "GenerationStats", "IndividualView",
           "LiveGeneration", "Progress", "Replay", "ReplaySource", "RunRow", "RunSnapshot", "RunSummary",
           "SelectionResult", "Trajectory"]


@dataclass(frozen=True)
class Progress:
    """Evaluations done / expected in the generation in flight (docs/design.md §8)."""

    done: int
    total: int


@dataclass(frozen=True)
class RunSnapshot:
    """The current run as the UIs show it (``status`` "starting" before there is one)."""

    id: int | None = None
    status: str = "starting"
    paused: bool = False
    mode: str = "fitness"
    generation: int = 0  # completed generations (numbered from 0: the last complete is generation - 1)
    in_flight: int | None = None  # the generation bred and being evaluated
    pausing_after: int | None = None  # a pause asked for: the run pauses once this generation completes
    progress: Progress | None = None
    best: float | None = None
    null_fitness: float | None = None
    body: str | None = None
    variant: str | None = None
    preset: str | None = None
    seed: int | None = None
    generations_target: int | None = None
    settings: dict | None = None
    parent_run: int | None = None
    error: str | None = None
    steer_weight: float | None = None  # the taste model's weight against fitness (0 … 1; docs/design.md §10)
    standing: tuple[str, ...] = ()  # "G-I" of the standing preferences (more / less like this) in force

    def status_line(self) -> "RunSnapshot":
        """What a status display shows (progress and the in-flight counter left out):
        the lab pushes a status event only when this changes."""
        return replace(self, in_flight=None, progress=None, settings=None)


@dataclass(frozen=True)
class RunRow:
    """A line of the run browser: a stored run's summary, its evolution model ("family",
    "ga", "cmaes") and the best fitness of any of its completed generations (None before
    the first)."""

    run: RunSummary
    model: str
    best: float | None


@dataclass(frozen=True)
class IndividualView:
    """A family head of a completed generation (§7.1.4) with its human marks (docs/design.md §7).

    ``mark`` is the mark pending for the next breeding (current run only); ``actions``
    every stored action on it. The walking measures (``upright_s``, ``forward_m``,
    ``gait``) and ``style`` (:class:`sim.measure.Style` as a dict) are None where they were
    not recorded."""

    id: str  # "GENERATION-INDEX"
    index: int
    origin: str
    fitness: float
    outcome: str
    steps: int
    wall_seconds: float
    elite: bool
    mark: str | None = None
    actions: tuple[str, ...] = ()
    upright_s: float | None = None
    forward_m: float | None = None
    gait: dict | None = None
    style: dict | None = None


@dataclass(frozen=True)
class PreferenceResult:
    """A stored pairwise answer ("A or B") and the generation whose breeding takes it."""

    preference_id: int
    run_id: int
    better: str  # "G-I"
    worse: str
    same: bool
    recorded: bool = True  # False: the same answer on that pair was already pending
    applies_at: int | None = None


@dataclass(frozen=True)
class PairView:
    """The next "A or B" question: two individuals of the last completed generation."""

    run_id: int
    generation: int
    a: str  # "G-I"
    b: str


@dataclass(frozen=True)
class SelectionResult:
    """A stored human action and the mark it leaves pending."""

    action_id: int | None  # None: nothing was recorded (a clear with no mark to clear)
    run_id: int
    generation: int
    index: int
    action: str
    mark: str | None
    recorded: bool = True  # False: the same action was already pending on it (marks are idempotent)
    applies_at: int | None = None  # the generation whose breeding takes it ("applies when generation N is bred")


@dataclass(frozen=True)
class BodyView:
    """A body file and what it describes."""

    name: str
    text: str
    segments: int | None = None
    joints: int | None = None
    dof: int | None = None

    @classmethod
    def of(cls, body: Body, text: str | None = None) -> "BodyView":
        return cls(body.name, body.source if text is None else text, len(body.segments), len(body.joints), body.dof)


@dataclass(frozen=True)
class LiveGeneration:
    """The latest completed generation of the current run, as the scene shows it."""

    run_id: int
    generation: int
    heads: tuple[Individual, ...]
    stats: GenerationStats | None
    body: Body
    marks: tuple[str | None, ...] = ()

    @property
    def elite_index(self) -> int | None:
        if self.stats is not None:
            return self.stats.elite_index
        if not self.heads:
            return None
        return max(range(len(self.heads)), key=lambda i: self.heads[i].fitness)


@dataclass(frozen=True)
class Replay:
    """A genome re-simulated for the showcase (e.g. the bundled walker): its body and
    physics, its poses and the null-AI's fall every ``frame_dt`` s, what it achieved."""

    title: str
    body: Body
    physics: object  # sim.settings.PhysicsSettings
    frames: object  # (F, S, 7) float32
    null_frames: object  # (F, S, 7) float32
    frame_dt: float
    fitness: float | None
    upright_s: float | None
    forward_m: float | None
    seconds: float
    stopped_at: float | None = None  # s: where the stored fitness evaluation stopped (§7.1.4), if it did


@dataclass(frozen=True)
class PushOutcome:
    """A stored individual's episode re-simulated with one push (:meth:`app.lab.Lab.push_replay`,
    as ``evolab simulate --push``): the push as applied — at ``time_s`` (the control step it
    fell on), ``dv_mps`` towards ``direction`` (``angle_deg`` from the facing ``heading``),
    world vector ``push_mps`` — to ``segment`` (the base segment's id in the body file), the
    base's world velocity just before and after it, and what followed: ``fell_at`` (s, the
    first drop below 75 %, §7.1.4; None: it stayed up the whole ``seconds``), ``upright_s``,
    ``forward_m``, ``blown_up``; ``text`` says it in one line."""

    run_id: int
    generation: int
    index: int
    id: str  # "GENERATION-INDEX"
    direction: str
    angle_deg: float
    dv_mps: float
    time_s: float
    segment: int
    heading: tuple[float, float, float] | None  # None (and the velocities): it blew up before the push
    push_mps: tuple[float, float, float] | None
    base_velocity_before: tuple[float, float, float] | None
    base_velocity_after: tuple[float, float, float] | None
    seconds: float
    fell_at: float | None
    stayed_up: bool
    upright_s: float | None
    forward_m: float | None
    blown_up: bool
    text: str


@dataclass(frozen=True)
class PushedReplay:
    """A pushed episode as the showcase draws it: the outcome, the body and physics, its
    poses (F, S, 7) every ``frame_dt`` s (tree order: the pushed base segment first)."""

    outcome: PushOutcome
    body: Body
    physics: object  # sim.settings.PhysicsSettings
    frames: object  # (F, S, 7) float32
    frame_dt: float
    fitness: float  # the individual's stored fitness (its unpushed evaluation)
    elite: bool


# ---- runs as a tree ------------------------------------------------------------
@dataclass(frozen=True)
class ForkView:
    """A fork made in the lab (:meth:`app.lab.Lab.fork`): the new run (now the current one),
    where it came from, what it kept, and one sentence saying so."""

    run_id: int
    parent_run: int
    parent_generation: int
    continues_checkpoint: bool  # reproduces the parent's later generations
    reused_evaluations: int
    remap: dict | None  # carried, new, dropped weights or cpg genes ... (GenomeMap / CpgGenomeMap .summary)
    message: str


@dataclass(frozen=True)
class ReplaySource:
    """What a *download replay* exports (:meth:`app.lab.Lab.replay_source`): a generation's
    heads with their replays (``kind`` "population") or its elite's trajectory next to the
    null-AI's fall ("showcase")."""

    kind: str
    run_id: int
    generation: int
    body: Body
    physics: object  # sim.settings.PhysicsSettings
    stats: GenerationStats
    live: LiveGeneration | None = None  # population: the heads, their frames attached
    elite: Trajectory | None = None  # showcase
    null_frames: object = None  # showcase: (F, S, 7) float32


@dataclass(frozen=True)
class AncestorReplay:
    """One individual of an ancestors view: who it is to the selected one (``relation``:
    "selected", "parent", "grandparent"), its id, fitness and how it came to be, and its
    replay (poses every ``frame_dt`` s: stored, or re-simulated; None if neither could be had,
    ``why`` says why)."""

    relation: str
    run_id: int
    generation: int
    index: int
    fitness: float | None
    text: str
    frames: object  # (F, S, 7) float32 or None
    frame_dt: float
    resimulated: bool = False
    why: str | None = None


@dataclass(frozen=True)
class Ancestors:
    """The selected individual and its recorded parents and grandparents, with replays."""

    run_id: int
    generation: int
    index: int
    body: Body
    physics: object  # sim.settings.PhysicsSettings
    members: tuple[AncestorReplay, ...]

"""The lab service: the one thing the UIs (web API, Viser viewer) import.

:class:`Lab` (:mod:`.service`) holds the current run and its loop, a thin façade over parts
with one job each (lifecycle, controls, queries, replays, forking); queries return the
frozen records of :mod:`.views`; listeners get the events of :mod:`.events` on their own
thread; refusals are the domain errors of :mod:`.errors`. The choice lists the UIs offer
are re-exported from where they are defined (``STYLE_KEYS``: the style measures of
:mod:`sim.measure` an individual's ``style`` holds, README *Style*; ``PUSH_DIRECTIONS``: the
directions of *push it*, :mod:`sim.episode`).
"""

from evolution.evaluation.factory import BACKENDS
from evolution.settings import MODELS, PRESETS, VARIANTS
from sim.episode import PUSH_DIRECTIONS
from sim.measure import STYLE_KEYS

from ..runs.config import ACTIONS, MODES, Action, Mode
from .body_input import BODY_NAME, MAX_BODY_BYTES, MAX_SEGMENTS
from .errors import Conflict, InvalidRequest, LabError, NotFound, Starting
from .replays import MAX_PUSH_MPS
from .events import GenerationCompleted, MarksChanged, ProgressMoved, RunChanged, StatusChanged
from .service import Lab
from .state import LabOptions
from .views import (ActionRecord, BodyView, GenerationStats, IndividualView, LiveGeneration, PairView,
                    PreferenceRecord, PreferenceResult, Progress, RunSnapshot, Replay, RunRow, RunSummary,
                    SelectionResult, Trajectory)
from .views import AncestorReplay, Ancestors, ForkView, PushedReplay, PushOutcome, ReplaySource

__all__ = [
    "ACTIONS", "BACKENDS", "BODY_NAME", "MAX_BODY_BYTES", "MAX_PUSH_MPS", "MAX_SEGMENTS", "MODELS", "MODES", "PRESETS",
    "PUSH_DIRECTIONS", "STYLE_KEYS", "VARIANTS",
    "Action", "ActionRecord", "BodyView", "Conflict", "GenerationCompleted", "GenerationStats", "IndividualView",
    "InvalidRequest", "Lab", "LabError", "LabOptions", "LiveGeneration", "MarksChanged", "Mode", "NotFound",
    "PairView", "PreferenceRecord", "PreferenceResult",
    "Progress", "ProgressMoved", "RunChanged", "RunRow", "RunSnapshot", "RunSummary", "SelectionResult", "Starting",
    "StatusChanged", "Trajectory", "Replay",
    "AncestorReplay", "Ancestors", "ForkView", "PushedReplay", "PushOutcome", "ReplaySource",
]

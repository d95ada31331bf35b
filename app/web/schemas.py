"""The API's shapes. Responses are the lab's frozen records themselves (FastAPI derives
their JSON schemas from the dataclasses); the few shapes of the API's own are below, and
the request bodies, whose choices are the lab's lists (never retyped).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, fields
from typing import Annotated, Literal

from fastapi import Path
from pydantic import BaseModel, Field, StrictInt

from ..lab import (ACTIONS, MAX_PUSH_MPS, MODELS, PRESETS, PUSH_DIRECTIONS, VARIANTS, Action, ActionRecord, BodyView,
                   ForkView, GenerationStats, IndividualView, Mode, PairView, PreferenceRecord, PreferenceResult,
                   PushOutcome, RunSnapshot, RunSummary, SelectionResult)

Preset = Literal[tuple(PRESETS)]  # type: ignore[valid-type]
Variant = Literal[VARIANTS]  # type: ignore[valid-type]
Model = Literal[MODELS]  # type: ignore[valid-type]
Direction = Literal[tuple(PUSH_DIRECTIONS)]  # type: ignore[valid-type]

__all__ = ["ACTIONS", "Ack", "ActionRecord", "BodyText", "BodyView", "ForkRequest", "ForkView", "GenerationStats",
           "Health", "IndividualView", "ModeRequest", "PairView", "PreferenceRecord", "PreferenceRequest",
           "PreferenceResult", "PushAnswer", "PushRequest", "PushTrajectory", "RestartRequest", "RunInfo", "RunSummary", "SelectionRequest", "SelectionResult",
           "SteeringRequest"]


# ---- numbers a client sends: strict, and within SQLite's 64-bit range (else 422, never 500) -----
SQLITE_MAX = 2 ** 63 - 1
Count = Annotated[StrictInt, Field(ge=0, le=SQLITE_MAX)]  # ids, generations, indices, seeds; no booleans
RunId = Annotated[int, Path(ge=0, le=SQLITE_MAX)]
GenerationNo = Annotated[int, Path(ge=0, le=SQLITE_MAX)]
INDIVIDUAL = re.compile(r"^([0-9]{1,18})-([0-9]{1,18})$")  # 'GENERATION-INDEX', each below SQLite's limit


# ---- responses of the API's own ---------------------------------------------------------
@dataclass(frozen=True)
class RunInfo(RunSnapshot):
    """The current run, and where its viewer is."""

    viser_url: str | None = None

    @classmethod
    def of(cls, snap: RunSnapshot, viser_url: str | None) -> "RunInfo":
        return cls(**{f.name: getattr(snap, f.name) for f in fields(snap)}, viser_url=viser_url)


@dataclass(frozen=True)
class Health:
    status: str
    version: str
    run_id: int | None


@dataclass(frozen=True)
class Ack:
    ok: bool = True
    run_id: int | None = None
    message: str | None = None


@dataclass(frozen=True)
class PushTrajectory:
    """A replay as poses: ``poses[f][s]`` = x, y, z (m, world) and w, x, y, z (orientation)
    of segment ``segments[s]`` (tree order, the base first) at ``f`` × ``frame_dt`` s."""

    frame_dt: float
    segments: list[int]
    poses: list[list[list[float]]]


@dataclass(frozen=True)
class PushAnswer:
    """*Push it*: the outcome (the push as applied, what followed) and the pushed replay."""

    outcome: PushOutcome
    trajectory: PushTrajectory


# ---- requests -----------------------------------------------------------------------------
class SelectionRequest(BaseModel):
    individual: str | None = Field(None, description="'GENERATION-INDEX', e.g. '3-5'")
    generation: Count | None = None
    index: Count | None = None
    run_id: Count | None = None
    action: Action


class BodyText(BaseModel):
    name: str | None = Field(None, description="letters, digits, '_', '.', '-' (at most 64)")
    text: str
    keep_population: bool = Field(False, description="apply & restart: keep the population, remapped")


TERRAIN = ("the ground (sim.terrain): flat, slope:DEG (> 0 uphill ahead), steps:HEIGHT_M[:SEED] or"
           " rough:AMPLITUDE_M[:SEED]; default: the current run's (with a preset: the preset's)")


class RestartRequest(BaseModel):
    preset: Preset | None = None
    variant: Variant | None = None
    seed: Count | None = None
    terrain: str | None = Field(None, max_length=64, description=TERRAIN)
    keep_population: bool = Field(False, description="start from the current generation, remapped")


class ForkRequest(BaseModel):
    """*Fork from here*: what to change; nothing = reproduce the parent."""

    generation: Count
    seed: Count | None = None
    variant: Variant | None = None
    preset: Preset | None = None
    model: Model | None = None
    body_name: str | None = Field(None, description="with body_text: an edited body (genomes remapped)")
    body_text: str | None = None
    generations: Count | None = Field(None, description="after the fork's first (default: the parent's rest)")
    terrain: str | None = Field(None, max_length=64, description="another ground (sim.terrain): the genomes are"
                                " simulated again; default: the parent's")


class ModeRequest(BaseModel):
    mode: Mode


class PreferenceRequest(BaseModel):
    better: str = Field(description="'GENERATION-INDEX' of the better one, e.g. '3-5'")
    worse: str = Field(description="'GENERATION-INDEX' of the other one (same generation)")
    same: bool = Field(False, description="judged alike: neither is better")
    run_id: Count | None = None


class SteeringRequest(BaseModel):
    weight: float = Field(ge=0.0, le=1.0, description="0 = fitness only, 1 = preferences only")


class PushRequest(BaseModel):
    time_s: float = Field(2.0, ge=0.0, allow_inf_nan=False, description="when, s from the episode's start")
    dv_mps: float = Field(1.0, ge=0.0, le=MAX_PUSH_MPS, allow_inf_nan=False, description="how hard: the base's"
                          " velocity change, m/s")
    direction: Direction = Field("back", description="of the way the body faces then")

"""Pairwise answers and the taste model's weight (docs/design.md §10)."""

from fastapi import APIRouter, Depends, HTTPException

from ...lab import Lab
from ..deps import CHANGES, get_lab
from ..schemas import INDIVIDUAL, Ack, PairView, PreferenceRequest, PreferenceResult, SteeringRequest

router = APIRouter(prefix="/api", tags=["preference"])


def _id(text: str, what: str) -> tuple[int, int]:
    m = INDIVIDUAL.match(text)
    if m is None:
        raise HTTPException(422, f"{what} must look like 'GENERATION-INDEX' (numbers of at most 18 digits),"
                                 f" found {text[:40]!r}")
    return int(m[1]), int(m[2])


@router.post("/preference", response_model=PreferenceResult, dependencies=CHANGES)
def preference(req: PreferenceRequest, lab: Lab = Depends(get_lab)):
    """"A or B": ``better`` judged better than ``worse`` (``same``: alike), both of one completed
    generation of the current run; idempotent (the same answer again: ``recorded`` false)."""
    return lab.prefer(req.run_id, _id(req.better, "better"), _id(req.worse, "worse"), req.same)


@router.get("/pair", response_model=PairView)
def pair(lab: Lab = Depends(get_lab)):
    """The next informative question: two individuals of the last completed generation."""
    return lab.next_pair()


@router.post("/run/steering", response_model=Ack, dependencies=CHANGES)
def steering(req: SteeringRequest, lab: Lab = Depends(get_lab)):
    """How much the taste model weighs against fitness from the next breeding on."""
    lab.set_steer_weight(req.weight)
    return Ack(run_id=lab.current_run_id, message=f"steering weight {req.weight:g}")

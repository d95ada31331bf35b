"""Human selection (docs/design.md §7): favour, elite, veto or clear an individual of the current run."""

from fastapi import APIRouter, Depends, HTTPException

from ...lab import Lab
from ..deps import CHANGES, get_lab
from ..schemas import INDIVIDUAL, SelectionRequest, SelectionResult

router = APIRouter(prefix="/api", tags=["selection"])


def _individual(req: SelectionRequest) -> tuple[int, int]:
    if req.individual is not None:
        m = INDIVIDUAL.match(req.individual)
        if m is None:
            raise HTTPException(422, f"individual must look like 'GENERATION-INDEX' (numbers of at most 18 digits),"
                                     f" found {req.individual[:40]!r}")
        return int(m[1]), int(m[2])
    if req.generation is None or req.index is None:
        raise HTTPException(422, "give 'individual' ('GENERATION-INDEX') or both 'generation' and 'index'")
    return req.generation, req.index


@router.post("/selection", response_model=SelectionResult, dependencies=CHANGES)
def selection(req: SelectionRequest, lab: Lab = Depends(get_lab)):
    """Mark an individual; idempotent (the same pending action again: ``recorded`` false);
    ``applies_at`` is the generation whose breeding takes it."""
    g, i = _individual(req)
    return lab.mark(req.run_id, g, i, req.action)

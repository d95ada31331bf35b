"""The stored runs: the list, each run's generations, individuals, actions and export."""

from fastapi import APIRouter, Depends, Query
from fastapi.responses import Response

from ...lab import Lab
from ..deps import get_lab
from ..schemas import SQLITE_MAX, ActionRecord, GenerationNo, GenerationStats, IndividualView, RunId, RunSummary

router = APIRouter(prefix="/api/runs", tags=["runs"])


@router.get("", response_model=list[RunSummary])
def runs(lab: Lab = Depends(get_lab)):
    """Every run in the store, newest first."""
    return lab.runs()


@router.get("/{run_id}/generations", response_model=list[GenerationStats])
def generations(run_id: RunId, lab: Lab = Depends(get_lab)):
    return lab.generations(run_id)


@router.get("/{run_id}/generations/{generation}/individuals", response_model=list[IndividualView])
def individuals(run_id: RunId, generation: GenerationNo, lab: Lab = Depends(get_lab)):
    """The family heads of a complete generation; ``mark`` is pending (current run only)."""
    return lab.individuals(run_id, generation)


@router.get("/{run_id}/actions", response_model=list[ActionRecord])
def actions(run_id: RunId, lab: Lab = Depends(get_lab)):
    """Every human action on the run (SPEC §7)."""
    return lab.actions(run_id)


@router.get("/{run_id}/export")
def export(run_id: RunId, generation: int | None = Query(None, ge=0, le=SQLITE_MAX), lab: Lab = Depends(get_lab)):
    """The genome file of a generation's elite (default: the last complete one)."""
    gf = lab.export(run_id, generation)
    name = f"run{run_id}-gen{gf.generation}-elite.genome.json"
    return Response(gf.to_json(), media_type="application/json",
                    headers={"Content-Disposition": f'attachment; filename="{name}"'})

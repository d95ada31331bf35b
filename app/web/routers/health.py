"""``GET /api/health``: the server is up; its code version; the current run."""

from fastapi import APIRouter, Depends

from ...lab import Lab
from ..deps import get_lab
from ..schemas import Health

router = APIRouter(prefix="/api", tags=["health"])


@router.get("/health", response_model=Health)
def health(lab: Lab = Depends(get_lab)):
    return Health(status="ok", version=lab.version, run_id=lab.current_run_id)

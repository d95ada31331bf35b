"""The body file: read it, validate an edit, apply an edit (a new run with it)."""

from fastapi import APIRouter, Depends

from ...lab import Lab
from ..deps import CHANGES, get_lab
from ..schemas import Ack, BodyText, BodyView

router = APIRouter(prefix="/api/body", tags=["body"])


@router.get("", response_model=BodyView)
def get_body(lab: Lab = Depends(get_lab)):
    return lab.body()


@router.post("/validate", response_model=BodyView, dependencies=CHANGES)
def validate_body(req: BodyText, lab: Lab = Depends(get_lab)):
    """Parse a body file; changes nothing. 422 with line and column on error."""
    return BodyView.of(lab.validate_body(req.text, req.name or "body"), req.text)


@router.put("", response_model=Ack, dependencies=CHANGES)
def put_body(req: BodyText, lab: Lab = Depends(get_lab)):
    """Apply & restart: a new run with this body (the old run stays in the store).
    422 with line and column on error; the current run keeps running."""
    run_id = lab.restart(body_text=req.text, body_name=req.name, keep_population=req.keep_population)
    name = lab.body().name  # an edited text under the current name is named anew ("humanoid-edited-1")
    return Ack(run_id=run_id, message=lab.fork_message(run_id) if req.keep_population else f"restarted with body {name}")

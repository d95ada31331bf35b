"""The current run: its state and its controls (pause, resume, step, mode, restart)."""

from fastapi import APIRouter, Depends, Request

from ...lab import Lab
from ..deps import CHANGES, get_lab
from ..schemas import Ack, ModeRequest, RestartRequest, RunInfo

router = APIRouter(prefix="/api/run", tags=["run"])


@router.get("", response_model=RunInfo)
def current_run(request: Request, lab: Lab = Depends(get_lab)):
    return RunInfo.of(lab.snapshot(), request.app.state.viser_url)


@router.post("/pause", response_model=Ack, dependencies=CHANGES)
def pause(lab: Lab = Depends(get_lab)):
    """Pause after the generation in flight."""
    lab.pause()
    return Ack(run_id=lab.current_run_id)


@router.post("/resume", response_model=Ack, dependencies=CHANGES)
def resume(lab: Lab = Depends(get_lab)):
    """Resume; a finished run goes on for another preset's worth of generations."""
    lab.resume()
    return Ack(run_id=lab.current_run_id)


@router.post("/step", response_model=Ack, dependencies=CHANGES)
def step(lab: Lab = Depends(get_lab)):
    """Run one generation (also while paused; in aesthetic mode: breed from the picks, 422
    "pick at least one individual first" without any, and nothing changes)."""
    lab.step()
    return Ack(run_id=lab.current_run_id)


@router.post("/mode", response_model=Ack, dependencies=CHANGES)
def mode(req: ModeRequest, lab: Lab = Depends(get_lab)):
    lab.set_mode(req.mode)
    return Ack(run_id=lab.current_run_id, message=f"mode {req.mode}")


@router.post("/restart", response_model=Ack, dependencies=CHANGES)
def restart(req: RestartRequest | None = None, lab: Lab = Depends(get_lab)):
    """A new run on the current body (the old one stays in the store); ``terrain`` the ground
    (default: the current run's; a preset given: the preset's); a bad one is 422 with the reason."""
    req = req or RestartRequest()
    run_id = lab.restart(preset=req.preset, variant=req.variant, seed=req.seed, keep_population=req.keep_population,
                         terrain=req.terrain)
    return Ack(run_id=run_id, message=lab.fork_message(run_id) if req.keep_population else "restarted")

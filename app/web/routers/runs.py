"""The stored runs: the list, each run's generations, individuals, lineage, actions, export,
*push it*, resume, fork."""

from fastapi import APIRouter, Depends, Path, Query
from fastapi.responses import Response

from ...lab import Lab
from ..deps import CHANGES, get_lab
from ..schemas import (SQLITE_MAX, Ack, ActionRecord, ForkRequest, ForkView, GenerationNo, GenerationStats, IndividualView,
                       PreferenceRecord, PushAnswer, PushRequest, PushTrajectory, RunId, RunSummary)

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


@router.get("/{run_id}/individuals/{individual}/lineage")
def lineage(run_id: RunId, individual: str = Path(pattern=r"^[0-9]{1,18}-[0-9]{1,18}$"),
            depth: int = Query(2, ge=0, le=8), lab: Lab = Depends(get_lab)):
    """The ancestor tree of individual ``g-i``: how it came to be (carried elite, lottery
    carry, crossover of A and B, fresh random, a family member that mimicked its head, a
    human pick), and its parents' and grandparents' (``depth``) likewise; a node not
    recorded is ``missing``, another run's (a fork's parent) names its ``run``."""
    g, i = (int(x) for x in individual.split("-"))
    return lab.lineage(run_id, g, i, depth)


@router.post("/{run_id}/individuals/{individual}/push", response_model=PushAnswer, dependencies=CHANGES)
def push(req: PushRequest, run_id: RunId, individual: str = Path(pattern=r"^[0-9]{1,18}-[0-9]{1,18}$"),
         lab: Lab = Depends(get_lab)):
    """*Push it*: individual ``g-i``'s whole episode simulated again (a child process, seconds)
    with a push of ``dv_mps`` towards ``direction`` of its facing at ``time_s``, as ``evolab
    simulate --push``; the outcome (``text``: "pushed 1.0 m/s back at 2.0 s: fell at 3.4 s",
    ``fell_at``, the base's velocity just before and after the push) and the pushed replay's
    poses. Changes nothing stored; a POST, so other sites' pages cannot make the lab simulate
    (and with ``--token`` it needs the token). 404 unknown individual, 422 bad input (a time
    beyond the episode, an unknown direction, a negative push)."""
    g, i = (int(x) for x in individual.split("-"))
    r = lab.push_replay(run_id, g, i, req.time_s, req.dv_mps, req.direction)
    return PushAnswer(r.outcome, PushTrajectory(r.frame_dt, list(r.body.order), r.frames.tolist()))


@router.get("/{run_id}/actions", response_model=list[ActionRecord])
def actions(run_id: RunId, lab: Lab = Depends(get_lab)):
    """Every human action on the run (docs/design.md §7)."""
    return lab.actions(run_id)


@router.get("/{run_id}/preferences", response_model=list[PreferenceRecord])
def preferences(run_id: RunId, lab: Lab = Depends(get_lab)):
    """Every pairwise answer on the run (docs/design.md §10)."""
    return lab.preferences(run_id)


@router.get("/{run_id}/export")
def export(run_id: RunId, generation: int | None = Query(None, ge=0, le=SQLITE_MAX), lab: Lab = Depends(get_lab)):
    """The genome file of a generation's elite (default: the last complete one)."""
    gf = lab.export(run_id, generation)
    name = f"run{run_id}-gen{gf.generation}-elite.genome.json"
    return Response(gf.to_json(), media_type="application/json",
                    headers={"Content-Disposition": f'attachment; filename="{name}"'})


@router.post("/{run_id}/resume", response_model=Ack, dependencies=CHANGES)
def resume(run_id: RunId, lab: Lab = Depends(get_lab)):
    """The run browser's *resume*: stored run ``run_id`` becomes the current run and goes on
    from its last completed generation (checkpoint and RNG state; a finished run for another
    preset's worth). 404 for an unknown run; 422 for a run that cannot start (its body no
    longer builds, its null-AI blows up), and the current run keeps going."""
    return Ack(run_id=lab.resume_run(run_id), message=f"run {run_id} resumed")


@router.post("/{run_id}/fork", response_model=ForkView, dependencies=CHANGES)
def fork(run_id: RunId, req: ForkRequest, lab: Lab = Depends(get_lab)):
    """*Fork from here*: a new run whose generation 0 is generation ``generation`` of this
    run; it becomes the current run. Nothing changed and no seed: it reproduces the
    parent's later generations; ``body_text`` / ``variant``: every genome is remapped
    (``remap`` says how many weights were carried); ``terrain``: another ground, every genome
    simulated again. 404 for an unknown run or generation,
    422 for a change that cannot be made (e.g. cpg genomes onto a network variant)."""
    return lab.fork(run_id, req.generation, seed=req.seed, variant=req.variant, body_text=req.body_text,
                    body_name=req.body_name, preset=req.preset, model=req.model, generations=req.generations,
                    terrain=req.terrain)

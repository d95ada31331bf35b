"""The HTTP API (FastAPI; OpenAPI at ``/docs``) and the static page at ``/``.

Every route reaches the lab through the ``get_lab`` dependency; state-changing routes also
depend on ``require_token`` (a no-op unless the server was started with ``--token``).
Bad input is a 4xx with a readable ``detail`` — a broken body file is a 422 whose detail
carries ``line``, ``column`` and the ``FILE:LINE:COLUMN: message`` text — never a 500.
"""

from __future__ import annotations

import secrets
from typing import Literal

from fastapi import APIRouter, Depends, FastAPI, Header, HTTPException, Query, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import FileResponse, JSONResponse, Response
from fastapi.staticfiles import StaticFiles
from pydantic import BaseModel, Field

from sim.errors import BodyFileError

from ..lab.service import MAX_BODY_BYTES, Lab, LabError
from ..runs.bodies import STATIC
from ..runs.version import code_version


# ---- models ------------------------------------------------------------------------
class Health(BaseModel):
    status: str
    version: str
    run_id: int | None


class Progress(BaseModel):
    done: int
    total: int


class RunInfo(BaseModel):
    id: int | None
    status: str
    paused: bool = False
    mode: str = "fitness"
    generation: int = 0
    in_flight: int | None = None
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
    viser_url: str | None = None


class RunSummary(BaseModel):
    id: int
    status: str
    generations_done: int
    generations_target: int
    body: str
    variant: str
    preset: str
    seed: int
    created: float
    updated: float
    parent_run: int | None
    null_fitness: float | None


class GenerationStats(BaseModel):
    generation: int
    best: float
    mean: float
    median: float
    dropped: float
    rejected: float
    failed: float = 0.0
    learned_by_mimicking: float
    evaluations: int
    seconds: float
    null_fitness: float | None = None
    prev_best: float | None = None
    elite_index: int
    mode: str = "fitness"


class IndividualInfo(BaseModel):
    id: str
    index: int
    origin: str
    fitness: float
    outcome: str
    steps: int
    wall_seconds: float
    elite: bool
    mark: str | None = Field(None, description="pending human mark (current generation of the current run)")
    actions: list[str] = Field(default_factory=list, description="every human action on this individual")


class SelectionRequest(BaseModel):
    individual: str | None = Field(None, description="'GENERATION-INDEX', e.g. '3-5'")
    generation: int | None = None
    index: int | None = None
    run_id: int | None = None
    action: Literal["favour", "elite", "veto", "clear"]


class SelectionResult(BaseModel):
    action_id: int
    run_id: int
    generation: int
    index: int
    action: str
    mark: str | None


class BodyText(BaseModel):
    name: str | None = Field(None, max_length=64, pattern=r"^[A-Za-z0-9_.\-]+$")
    text: str = Field(..., max_length=MAX_BODY_BYTES)


class BodyInfo(BaseModel):
    name: str
    text: str
    segments: int | None = None
    joints: int | None = None
    dof: int | None = None


class RestartRequest(BaseModel):
    preset: str | None = None
    variant: str | None = None
    seed: int | None = Field(None, ge=0, le=2**63 - 1)


class ModeRequest(BaseModel):
    mode: Literal["fitness", "aesthetic"]


class Ack(BaseModel):
    ok: bool = True
    run_id: int | None = None
    message: str | None = None


class ActionInfo(BaseModel):
    id: int
    generation: int
    index: int
    action: str
    created: float
    applied_generation: int | None


# ---- dependencies ------------------------------------------------------------------
def get_lab(request: Request) -> Lab:
    return request.app.state.lab


def require_token(request: Request, x_evolab_token: str | None = Header(None),
                  token: str | None = Query(None)) -> None:
    expected = request.app.state.token
    if expected is None:
        return
    given = x_evolab_token or token
    if not given or not secrets.compare_digest(given, expected):
        raise HTTPException(401, "this lab requires its token for changes: header X-Evolab-Token or ?token=")


def _body_error(e: BodyFileError) -> HTTPException:
    return HTTPException(422, {"message": str(e), "line": e.line, "column": e.column, "error": e.message})


def _run_or_404(lab: Lab, run_id: int):
    rec = lab.store.get_run(run_id)
    if rec is None:
        raise HTTPException(404, f"no run {run_id}")
    return rec


def _parse_individual(req: SelectionRequest) -> tuple[int, int]:
    if req.individual is not None:
        try:
            g, i = req.individual.split("-")
            return int(g), int(i)
        except ValueError:
            raise HTTPException(422, f"individual must look like 'GENERATION-INDEX', found {req.individual!r}")
    if req.generation is None or req.index is None:
        raise HTTPException(422, "give 'individual' ('GENERATION-INDEX') or both 'generation' and 'index'")
    return req.generation, req.index


# ---- routes --------------------------------------------------------------------------
api = APIRouter(prefix="/api")
changes = APIRouter(prefix="/api", dependencies=[Depends(require_token)])


@api.get("/health", response_model=Health)
def health(lab: Lab = Depends(get_lab)):
    return Health(status="ok", version=code_version(), run_id=lab.runner.run_id if lab.runner else None)


@api.get("/run", response_model=RunInfo)
def current_run(request: Request, lab: Lab = Depends(get_lab)):
    return RunInfo(**lab.run_info(), viser_url=request.app.state.viser_url)


@api.get("/runs", response_model=list[RunSummary])
def runs(lab: Lab = Depends(get_lab)):
    return [RunSummary(**r.summary()) for r in lab.store.list_runs()]


@api.get("/runs/{run_id}/generations", response_model=list[GenerationStats])
def generations(run_id: int, lab: Lab = Depends(get_lab)):
    _run_or_404(lab, run_id)
    return lab.store.generations(run_id)


@api.get("/runs/{run_id}/generations/{generation}/individuals", response_model=list[IndividualInfo])
def individuals(run_id: int, generation: int, lab: Lab = Depends(get_lab)):
    _run_or_404(lab, run_id)
    gens = lab.store.generations(run_id)
    if not 0 <= generation < len(gens):
        raise HTTPException(404, f"run {run_id} has no complete generation {generation}"
                                 f" (complete: 0..{len(gens) - 1})" if gens else f"run {run_id} has no complete generation yet")
    elite = gens[generation]["elite_index"]
    acts: dict[int, list[str]] = {}
    for a in lab.store.actions(run_id):
        if a["generation"] == generation:
            acts.setdefault(a["index"], []).append(a["action"])
    runner = lab.runner
    current = runner is not None and runner.run_id == run_id
    out = []
    for h in lab.store.heads(run_id, generation, with_genomes=False):
        i = h["index"]
        out.append(IndividualInfo(
            id=f"{generation}-{i}", index=i, origin=h["origin"], fitness=h["fitness"], outcome=h["outcome"],
            steps=h["steps"], wall_seconds=h["wall_seconds"], elite=i == elite,
            mark=runner.mark_of(generation, i) if current else None, actions=acts.get(i, []),
        ))
    return out


@api.get("/runs/{run_id}/actions", response_model=list[ActionInfo])
def actions(run_id: int, lab: Lab = Depends(get_lab)):
    _run_or_404(lab, run_id)
    return lab.store.actions(run_id)


@api.get("/runs/{run_id}/export")
def export(run_id: int, generation: int | None = None, lab: Lab = Depends(get_lab)):
    from ..runs.export import export_genome

    _run_or_404(lab, run_id)
    try:
        gf = export_genome(lab.store, run_id, generation)
    except LookupError as e:
        raise HTTPException(404, str(e))
    name = f"run{run_id}-gen{gf.generation}-elite.genome.json"
    return Response(gf.to_json(), media_type="application/json",
                    headers={"Content-Disposition": f'attachment; filename="{name}"'})


@api.get("/body", response_model=BodyInfo)
def get_body(lab: Lab = Depends(get_lab)):
    name, text = lab.body_text()
    b = lab.body
    return BodyInfo(name=name, text=text, segments=len(b.segments) if b else None,
                    joints=len(b.joints) if b else None, dof=b.dof if b else None)


@changes.post("/body/validate", response_model=BodyInfo)
def validate_body(req: BodyText, lab: Lab = Depends(get_lab)):
    """Parse a body file; changes nothing. 422 with line and column on error."""
    try:
        b = lab.validate_body(req.text, req.name or "body")
    except BodyFileError as e:
        raise _body_error(e)
    return BodyInfo(name=b.name, text=req.text, segments=len(b.segments), joints=len(b.joints), dof=b.dof)


@changes.put("/body", response_model=Ack)
def put_body(req: BodyText, lab: Lab = Depends(get_lab)):
    """Apply & restart: a new run with this body (the old run stays in the store).
    422 with line and column on error; the current run keeps running."""
    name = req.name or lab.body_text()[0]
    try:
        run_id = lab.restart(body_text=req.text, body_name=name)
    except BodyFileError as e:
        raise _body_error(e)
    return Ack(run_id=run_id, message=f"restarted with body {name}")


@changes.post("/selection", response_model=SelectionResult)
def selection(req: SelectionRequest, lab: Lab = Depends(get_lab)):
    g, i = _parse_individual(req)
    return lab.select(req.run_id, g, i, req.action)


@changes.post("/run/pause", response_model=Ack)
def pause(lab: Lab = Depends(get_lab)):
    lab.pause()
    return Ack(run_id=lab.runner.run_id)


@changes.post("/run/resume", response_model=Ack)
def resume(lab: Lab = Depends(get_lab)):
    lab.resume()
    return Ack(run_id=lab.runner.run_id)


@changes.post("/run/step", response_model=Ack)
def step(lab: Lab = Depends(get_lab)):
    """Run one generation (also while paused; in aesthetic mode: breed from the picks)."""
    lab.step()
    return Ack(run_id=lab.runner.run_id)


@changes.post("/run/mode", response_model=Ack)
def mode(req: ModeRequest, lab: Lab = Depends(get_lab)):
    lab.set_mode(req.mode)
    return Ack(run_id=lab.runner.run_id, message=f"mode {req.mode}")


@changes.post("/run/restart", response_model=Ack)
def restart(req: RestartRequest | None = None, lab: Lab = Depends(get_lab)):
    req = req or RestartRequest()
    run_id = lab.restart(preset=req.preset, variant=req.variant, seed=req.seed)
    return Ack(run_id=run_id, message="restarted")


# ---- app ------------------------------------------------------------------------------
def create_app(lab: Lab, token: str | None = None, viser_url: str | None = None) -> FastAPI:
    app = FastAPI(title="evolab", version=code_version(),
                  description="An evolution lab after Hakl (2003): runs, generations, individuals, human selection,"
                              " the body file.")
    app.state.lab = lab
    app.state.token = token
    app.state.viser_url = viser_url
    app.include_router(api)
    app.include_router(changes)

    @app.exception_handler(LabError)
    def _lab_error(request, exc: LabError):
        return JSONResponse({"detail": str(exc)}, status_code=exc.status)

    @app.exception_handler(RequestValidationError)
    def _validation(request, exc: RequestValidationError):
        parts = []
        for err in exc.errors():
            loc = ".".join(str(p) for p in err.get("loc", ()) if p != "body")
            parts.append(f"{loc}: {err.get('msg')}" if loc else str(err.get("msg")))
        errors = [{"loc": list(e.get("loc", ())), "msg": str(e.get("msg")), "type": str(e.get("type"))}
                  for e in exc.errors()]
        return JSONResponse({"detail": "; ".join(parts) or "invalid request", "errors": errors}, status_code=422)

    @app.exception_handler(Exception)
    def _unexpected(request, exc: Exception):  # pragma: no cover - last resort, still readable
        return JSONResponse({"detail": f"internal error: {type(exc).__name__}: {exc}"}, status_code=500)

    @app.get("/", include_in_schema=False)
    def index():
        return FileResponse(STATIC / "index.html")

    if STATIC.exists():
        app.mount("/static", StaticFiles(directory=STATIC), name="static")
    return app

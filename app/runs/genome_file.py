"""The genome file that ``evolab export`` writes and ``evolab simulate --genome`` replays.

Format ``evolab-genome/2``: one JSON object with the run's configuration (the one record of
:class:`~app.runs.config.RunConfig`: body name and text, variant, preset, seed, evolution,
physics, controller and fitness settings), where the individual comes from, the recorded
evaluation (fitness, outcome, steps and the comparative early-out's reference
``prev_best``, so that a replay stops exactly where the evaluation did), and the genome
itself as little-endian float64 bytes in base64 (``genome_b64``, ``genome_length``
values): bit-exact, unlike decimal text (a cpg or hybrid genome of an earlier, shorter
layout is read padded to today's, the same motion: the controller's ``upgrade``); ``pushes``, present only when the evaluation had
training pushes (README "Walking"), lists them as (time s, dv m/s, degrees), so a replay applies
them again. Files of format ``evolab-genome/1`` (flat body,
variant, physics, controller and ``fitness_rule`` keys) are still read.
:func:`genome_on` maps a file's genome onto another body (``simulate --genome`` on an edited
body, ``run --from-genome``).
"""

from __future__ import annotations

import base64
import json
from dataclasses import dataclass

import numpy as np

from evolution.controllers.factory import make_controller
from evolution.remap.plan import plan_remap
from evolution.remap.population import same_body
from sim.body import Body
from sim.parser import parse_body

from .config import RunConfig
from .errors import UserError

LAYOUT_VARIANTS = ("cpg", "hybrid")  # variants whose genome layout has grown: their controllers' upgrade
FORMAT = "evolab-genome/2"
OLD_FORMAT = "evolab-genome/1"


@dataclass(frozen=True)
class GenomeFile:
    genome: np.ndarray
    config: RunConfig
    fitness: float | None = None
    outcome: str | None = None
    steps: int | None = None
    prev_best: float | None = None
    run_id: int | None = None
    generation: int | None = None
    index: int | None = None
    pushes: tuple[tuple[float, float, float], ...] = ()  # the evaluation's training pushes

    # what a replay needs, by name
    body_name = property(lambda self: self.config.body_name)
    body_text = property(lambda self: self.config.body_text)
    variant = property(lambda self: self.config.variant)
    physics = property(lambda self: self.config.physics)
    controller = property(lambda self: self.config.controller)
    fitness_rule = property(lambda self: self.config.fitness)

    def to_json(self) -> str:
        g = np.ascontiguousarray(self.genome, dtype="<f8")
        return json.dumps(
            {
                "format": FORMAT,
                "run_id": self.run_id,
                "generation": self.generation,
                "index": self.index,
                "config": self.config.to_dict(),
                "fitness": self.fitness,
                "outcome": self.outcome,
                "steps": self.steps,
                "prev_best": self.prev_best,
                "genome_length": int(g.shape[0]),
                "genome_dtype": "<f8",
                "genome_b64": base64.b64encode(g.tobytes()).decode("ascii"),
                **({"pushes": [list(p) for p in self.pushes]} if self.pushes else {}),
            },
            indent=1,
        )


def _config_of(d: dict) -> RunConfig:
    if d["format"] == OLD_FORMAT:  # the flat keys of format 1
        return RunConfig.from_dict({"body_name": d["body_name"], "body_text": d["body_text"],
                                    "variant": d["variant"], "physics": d["physics"],
                                    "controller": d["controller"], "fitness": d["fitness_rule"]})
    return RunConfig.from_dict(d["config"])


def read_genome_file(path: str) -> GenomeFile:
    """Read and check a genome file; problems raise UserError with the reason."""
    try:
        with open(path, encoding="utf-8") as f:
            d = json.load(f)
    except OSError as e:
        raise UserError(f"cannot read genome file {path}: {e.strerror or e}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise UserError(f"{path} is not a genome file (not JSON: {e})") from None
    if not isinstance(d, dict) or d.get("format") not in (FORMAT, OLD_FORMAT):
        raise UserError(f"{path} is not a genome file (expected format {FORMAT!r})")
    try:
        raw = base64.b64decode(d["genome_b64"], validate=True)
        genome = np.frombuffer(raw, dtype="<f8").astype(np.float64)
        if genome.shape[0] != d["genome_length"]:
            raise ValueError(f"genome_length {d['genome_length']} but {genome.shape[0]} values")
        config = _config_of(d)
        if config.variant in LAYOUT_VARIANTS:
            genome = make_controller(parse_body(config.body_text, config.body_name), config.variant, config.physics,
                                     config.controller).upgrade(genome)
        return GenomeFile(genome=genome, config=config, fitness=d.get("fitness"), outcome=d.get("outcome"),
                          steps=d.get("steps"), prev_best=d.get("prev_best"), run_id=d.get("run_id"),
                          generation=d.get("generation"), index=d.get("index"),
                          pushes=tuple((float(t), float(dv), float(a)) for t, dv, a in d.get("pushes", ())))
    except (KeyError, TypeError, ValueError) as e:
        raise UserError(f"{path}: malformed genome file ({type(e).__name__}: {e})") from None


def genome_on(gf: GenomeFile, body: Body) -> tuple[np.ndarray, dict | None]:
    """The file's genome on ``body``: as it is on the body it was evolved on, else remapped
    (:func:`evolution.remap.plan.plan_remap`: shared joints keep their genes, new genes as a
    remap of its variant makes them: 0 for cpg and hybrid) with the remap's summary."""
    old = parse_body(gf.body_text, gf.body_name)
    if same_body(old, body):
        return gf.genome, None
    try:
        plan = plan_remap(old, body, gf.variant, gf.controller, gf.physics)
    except ValueError as e:
        raise UserError(str(e)) from None
    return plan.apply(gf.genome, np.random.default_rng(0)).genome, plan.summary()

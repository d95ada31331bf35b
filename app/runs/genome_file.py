"""The genome file that ``evolab export`` writes and ``evolab simulate --genome`` replays.

Format ``evolab-genome/1``: one JSON object with the body (name and full text), the
variant, the physics, controller and fitness settings, the recorded evaluation (fitness,
outcome, steps and the comparative early-out's reference ``prev_best``, so that a replay
stops exactly where the evaluation did), and the genome itself as little-endian float64
bytes in base64 (``genome_b64``, ``genome_length`` values): bit-exact, unlike decimal text.
"""

from __future__ import annotations

import base64
import json
from dataclasses import asdict, dataclass

import numpy as np

from evolution.fitness import FitnessRule
from evolution.settings import ControllerSettings
from sim.settings import PhysicsSettings

FORMAT = "evolab-genome/1"


@dataclass
class GenomeFile:
    genome: np.ndarray
    body_name: str
    body_text: str
    variant: str
    physics: PhysicsSettings
    controller: ControllerSettings
    fitness_rule: FitnessRule
    fitness: float | None = None
    outcome: str | None = None
    steps: int | None = None
    prev_best: float | None = None
    run_id: int | None = None
    generation: int | None = None
    index: int | None = None

    def to_json(self) -> str:
        g = np.ascontiguousarray(self.genome, dtype="<f8")
        return json.dumps(
            {
                "format": FORMAT,
                "run_id": self.run_id,
                "generation": self.generation,
                "index": self.index,
                "body_name": self.body_name,
                "body_text": self.body_text,
                "variant": self.variant,
                "physics": self.physics.to_dict(),
                "controller": asdict(self.controller),
                "fitness_rule": asdict(self.fitness_rule),
                "fitness": self.fitness,
                "outcome": self.outcome,
                "steps": self.steps,
                "prev_best": self.prev_best,
                "genome_length": int(g.shape[0]),
                "genome_dtype": "<f8",
                "genome_b64": base64.b64encode(g.tobytes()).decode("ascii"),
            },
            indent=1,
        )


def read_genome_file(path: str) -> GenomeFile:
    """Read and check a genome file; problems raise the CLI's UserError with the reason."""
    from .errors import UserError

    try:
        with open(path, encoding="utf-8") as f:
            d = json.load(f)
    except OSError as e:
        raise UserError(f"cannot read genome file {path}: {e.strerror or e}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise UserError(f"{path} is not a genome file (not JSON: {e})") from None
    if not isinstance(d, dict) or d.get("format") != FORMAT:
        raise UserError(f"{path} is not a genome file (expected format {FORMAT!r})")
    try:
        raw = base64.b64decode(d["genome_b64"], validate=True)
        genome = np.frombuffer(raw, dtype="<f8").astype(np.float64)
        if genome.shape[0] != d["genome_length"]:
            raise ValueError(f"genome_length {d['genome_length']} but {genome.shape[0]} values")
        return GenomeFile(
            genome=genome,
            body_name=d["body_name"],
            body_text=d["body_text"],
            variant=d["variant"],
            physics=PhysicsSettings.from_dict(d["physics"]),
            controller=ControllerSettings(**d["controller"]),
            fitness_rule=FitnessRule(**d["fitness_rule"]),
            fitness=d.get("fitness"),
            outcome=d.get("outcome"),
            steps=d.get("steps"),
            prev_best=d.get("prev_best"),
            run_id=d.get("run_id"),
            generation=d.get("generation"),
            index=d.get("index"),
        )
    except (KeyError, TypeError, ValueError) as e:
        raise UserError(f"{path}: malformed genome file ({type(e).__name__}: {e})") from None

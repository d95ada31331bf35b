"""The drift check on a stored fixture run ("CI runs it on a small stored
fixture run committed to the repository"): every elite of tests/fixtures/drift_small.json
(a real smoke run, made by tests/fixtures/make_drift_fixture.py) must replay bit for bit.

A failure means the simulation changed: a new DART or numpy, or a change to sim/ or
evolution/ that alters trajectories. The message gives each generation's first differing
step and today's fitness. If the change is intended, refresh the fixture with
``.venv/bin/python tests/fixtures/make_drift_fixture.py``.

On a CPU with other SIMD features than the fixture's (``platform_fingerprint()["cpu"]``;
a fixture without it was made on an unnamed one) numpy's and libm's vectorised functions
may round the last bit differently: there the replay must match the stored pose frames
(float32) exactly and the fitness to 1e-12, not the float64 trajectory bit for bit."""

import base64
import json
import zlib
from pathlib import Path

import numpy as np

from app.runs.verify import Verifier, eval_context
from app.runs.version import platform_fingerprint

FIXTURE = Path(__file__).resolve().parent / "fixtures" / "drift_small.json"


def load():
    d = json.loads(FIXTURE.read_text())
    c = d["context"]
    ctx = eval_context(d["body_text"], d["variant"], c["physics"], c["controller"], c["fitness"],
                       c.get("record_every", 2), d["body_name"])
    elites = []
    for e in d["elites"]:
        genome = np.frombuffer(base64.b64decode(e["genome"]), np.float64).copy()
        frames = np.frombuffer(zlib.decompress(base64.b64decode(e["frames_zlib"])), np.float32)
        elites.append((e, genome, frames.reshape(e["frames_shape"])))
    return d, ctx, elites


def test_every_stored_elite_replays_identically():
    d, ctx, elites = load()
    assert len(elites) == 3
    verifier = Verifier(ctx)
    reports = {e["generation"]: verifier.check(genome, e["prev_best"], recorded_hash=e["trajectory_hash"],
                                               recorded_fitness=e["fitness"], recorded_frames=frames)
               for e, genome, frames in elites}
    same_cpu = d["made_with"]["platform"].get("cpu") == platform_fingerprint()["cpu"]

    def drifts(r) -> bool:
        if same_cpu:
            return not r.identical
        return r.first_differing_step is not None or abs(r.fitness_now - r.fitness_recorded) > 1e-12 * abs(r.fitness_recorded)

    drifted = {g: (r.first_differing_step, r.fitness_recorded, r.fitness_now) for g, r in reports.items() if drifts(r)}
    assert not drifted, (
        f"elites replay differently (generation: first differing step, fitness recorded, now): {drifted}; "
        f"fixture made with {d['made_with']}, here {platform_fingerprint()}; refresh with tests/fixtures/make_drift_fixture.py if intended")
    assert all(r.frames_compared == e["frames_shape"][0] for (e, _, _), r in zip(elites, reports.values()))


def test_the_fixture_check_has_teeth():
    """One flipped bit in one stored frame is found at its step."""
    d, ctx, elites = load()
    e, genome, frames = elites[-1]
    frames = frames.copy()
    frames[9, 1, 2] = np.nextafter(frames[9, 1, 2], np.float32(np.inf))
    r = Verifier(ctx).check(genome, e["prev_best"], recorded_frames=frames, recorded_fitness=e["fitness"])
    assert not r.identical and r.first_differing_step == 9 * ctx.record_every
    assert abs(r.fitness_now - e["fitness"]) <= 1e-12 * abs(e["fitness"])

"""Drift checks: app/runs/verify.py re-simulates a stored elite."""

from dataclasses import asdict


import numpy as np
import pytest

from app.runs.verify import DriftReport, Verifier, eval_context, platform_fingerprint, trajectory_hash, verify_elite
from evolution.evaluation.episode import EpisodeEvaluator
from sim.settings import PhysicsSettings
from support import REPO

SMALL = (REPO / "bodies" / "small.body").read_text()
PHYSICS = PhysicsSettings(episode_steps=80)


@pytest.fixture(scope="module")
def stored():
    """An 'elite' as a run stores it: evaluated in its own evaluator (a world built apart
    from the verifier's), with its recorded coordinates, frames, hash and fitness."""
    ctx = eval_context(SMALL, "quant-joint", PHYSICS, body_name="small")
    ev_ = EpisodeEvaluator(ctx)
    genome = np.random.default_rng(0).standard_normal(ev_.genome_length) * 0.5
    ev = ev_.attach_frames(ev_.evaluate(genome, None))
    assert ev.positions.shape[0] > 20  # enough recorded frames for the tests below
    return ctx, genome, ev


@pytest.fixture(scope="module")
def verifier(stored):
    return Verifier(stored[0])


def test_a_fresh_evaluation_verifies_identical(stored, verifier):
    ctx, genome, ev = stored
    r = verifier.check(genome, None, recorded_hash=trajectory_hash(ev.positions), recorded_fitness=ev.fitness,
                       recorded_positions=ev.positions, recorded_frames=ev.frames)
    assert isinstance(r, DriftReport)
    assert r.identical and r.localised
    assert r.first_differing_step is None and r.first_differing_frame is None
    assert r.fitness_now == ev.fitness and r.fitness_delta == 0.0
    assert r.hash_now == r.hash_recorded and r.frames_compared == ev.positions.shape[0]
    assert r.platform == platform_fingerprint()
    assert r.to_dict()["identical"] is True


def test_the_settings_can_come_as_the_stored_dicts(stored):
    ctx, genome, ev = stored
    d = {"variant": ctx.variant, "physics": ctx.physics.to_dict(), "controller": asdict(ctx.controller),
         "fitness": asdict(ctx.fitness), "record_every": ctx.record_every}
    ctx2 = eval_context(SMALL, d["variant"], d["physics"], d["controller"], d["fitness"], d["record_every"], "small")
    assert ctx2 == ctx
    r = verify_elite(ctx2, genome, None, recorded_hash=trajectory_hash(ev.positions))
    assert r.identical and not r.localised and r.first_differing_step is None
    with pytest.raises(ValueError, match="unknown physics"):
        eval_context(SMALL, "quant-joint", {**d["physics"], "warp": 9})


@pytest.mark.parametrize("frame", [0, 7, 19])
def test_a_perturbed_recorded_trajectory_reports_the_first_differing_step(stored, verifier, frame):
    ctx, genome, ev = stored
    positions = ev.positions.copy()
    positions[frame, 3] = np.nextafter(positions[frame, 3], np.inf)  # one bit of one coordinate
    positions[frame + 2:, :] += 1.0  # later frames differ too: the first one counts
    r = verifier.check(genome, None, recorded_hash=trajectory_hash(positions), recorded_fitness=ev.fitness,
                       recorded_positions=positions)
    assert not r.identical
    assert r.first_differing_frame == frame
    assert r.first_differing_step == frame * ctx.record_every
    assert r.fitness_now == ev.fitness and r.hash_now != r.hash_recorded


def test_perturbed_frames_are_located_too(stored, verifier):
    ctx, genome, ev = stored
    frames = ev.frames.copy()
    frames[11, 2, 0] += 1e-3
    r = verifier.check(genome, None, recorded_frames=frames)
    assert not r.identical and r.first_differing_frame == 11 and r.first_differing_step == 11 * ctx.record_every


def test_a_shorter_recording_differs_where_it_ends(stored, verifier):
    ctx, genome, ev = stored
    r = verifier.check(genome, None, recorded_positions=ev.positions[:15])
    assert not r.identical and r.first_differing_frame == 15


def test_a_perturbed_genome_reports_a_different_fitness(stored, verifier):
    ctx, genome, ev = stored
    g = genome.copy()
    g[-30:] += 0.5  # output biases: another gait
    r = verifier.check(g, None, recorded_hash=trajectory_hash(ev.positions), recorded_fitness=ev.fitness,
                       recorded_positions=ev.positions)
    assert not r.identical
    assert r.fitness_now != ev.fitness and r.fitness_delta == r.fitness_now - ev.fitness
    assert r.first_differing_step is not None and r.first_differing_step > 0  # frame 0 is the rest pose
    assert r.hash_now != r.hash_recorded


def test_prev_best_is_part_of_the_replay(stored, verifier):
    """The comparative early-out (§7.1.4) depends on the previous generation's best: a replay
    with another prev_best than the stored one must not verify."""
    ctx, genome, ev = stored
    r = verifier.check(genome, 100.0 * ev.fitness, recorded_fitness=ev.fitness, recorded_positions=ev.positions)
    assert not r.identical and r.outcome_now == "rejected"


def test_trajectory_hash_covers_shape_and_every_bit():
    a = np.arange(12, dtype=np.float64)
    assert trajectory_hash(a.reshape(3, 4)) == trajectory_hash(a.reshape(3, 4).copy())
    assert trajectory_hash(a.reshape(3, 4)) != trajectory_hash(a.reshape(4, 3))
    b = a.copy()
    b[5] = np.nextafter(b[5], np.inf)
    assert trajectory_hash(a) != trajectory_hash(b)
    assert trajectory_hash(a.reshape(3, 4).T) == trajectory_hash(np.ascontiguousarray(a.reshape(3, 4).T))
    assert len(trajectory_hash(a)) == 32


def test_platform_fingerprint_names_the_engine():
    import dartpy

    fp = platform_fingerprint()
    assert fp["dartpy"] == dartpy.__version__ and fp["numpy"] == np.__version__
    assert {"python", "platform", "machine"} <= set(fp)


def test_nothing_to_compare_is_a_clear_error(stored, verifier):
    with pytest.raises(ValueError, match="nothing recorded"):
        verifier.check(stored[1], None)

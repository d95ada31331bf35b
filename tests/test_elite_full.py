"""The showcase's elite covers the whole episode: its genome re-simulated in a child
process past the point where its fitness evaluation stopped, identical up to there."""

from __future__ import annotations

import numpy as np
import pytest

from app.lab import NotFound
from support import small_lab


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    with small_lab(tmp_path_factory.mktemp("elite"), first_generation=True, seed=5) as lab:
        yield lab


def test_the_elite_is_re_simulated_over_the_whole_episode(lab):
    run_id = lab.current_run_id
    stored = lab.elite_trajectory(run_id, 0)
    physics = lab.physics()
    r = lab.elite_full(run_id, 0, frame_dt=stored.frame_dt)
    whole = physics.episode_steps * physics.control_dt
    assert r.frames.shape[0] == int(round(whole / stored.frame_dt)) + 1  # 0 .. the episode's end
    assert r.null_frames.shape == r.frames.shape
    assert r.stopped_at is not None and 0 < r.stopped_at <= whole + 1e-9
    k = stored.frames.shape[0]
    assert abs((k - 1) * stored.frame_dt - r.stopped_at) <= stored.frame_dt + 1e-9  # the stored replay ends there
    assert k < r.frames.shape[0]  # this elite dropped (at 0.79 s of 2 s): its evaluation stopped early
    assert np.array_equal(r.frames[:k], stored.frames)  # the same DART episode up to the stop
    gens = lab.generations(run_id)
    assert r.fitness == pytest.approx(gens[0].best)


def test_a_longer_replay_and_an_unknown_generation(lab):
    run_id = lab.current_run_id
    r = lab.elite_full(run_id, 0, seconds=3.0, frame_dt=0.1)
    assert r.frames.shape[0] == 31 and r.seconds == pytest.approx(3.0)
    with pytest.raises(NotFound):
        lab.elite_full(run_id, 99)

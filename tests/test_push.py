"""*Push it* in the lab and the API: a stored individual's whole episode re-simulated in DART
with a push (``Lab.push_replay``, ``POST /api/runs/{id}/individuals/{g-i}/push``, the episode
``evolab simulate --push`` runs). A push of 0 is the plain replay bit for bit; a push changes
the base's velocity by dv in the direction asked (of the body's facing) at its time, the poses
until then are the plain ones and later differ; bad input is a readable 4xx; the route is a
guarded change. One real run of the humanoid (``cpg``, smoke preset: 2 s episodes), paused."""

from __future__ import annotations

import math

import numpy as np
import pytest
from fastapi.testclient import TestClient

from app.lab import PUSH_DIRECTIONS, InvalidRequest, NotFound
from app.web.app import create_app
from sim.parser import load_body
from support import REPO, api_client, small_lab

HUMANOID = load_body(REPO / "bodies" / "humanoid.body")


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    with small_lab(tmp_path_factory.mktemp("push"), body="humanoid", first_generation=True, variant="cpg",
                   seed=3) as lab:
        yield lab


@pytest.fixture
def client(lab):
    with api_client(lab) as c:
        yield c


def elite(lab) -> tuple[int, int]:
    run_id = lab.current_run_id
    return run_id, lab.generations(run_id)[0].elite_index


def pushed(client, run_id: int, individual: str, **body):
    return client.post(f"/api/runs/{run_id}/individuals/{individual}/push", json=body)


def turned(v, degrees: float) -> np.ndarray:
    """Horizontal vector ``v`` turned ``degrees`` counter-clockwise seen from above."""
    a = math.radians(degrees)
    return np.array([v[0] * math.cos(a) - v[1] * math.sin(a), v[0] * math.sin(a) + v[1] * math.cos(a), 0.0])


def test_a_push_of_nothing_is_the_plain_replay(lab, client):
    run_id, e = elite(lab)
    stored = lab.elite_trajectory(run_id, 0)
    plain = lab.elite_full(run_id, 0, frame_dt=stored.frame_dt)  # the showcase's whole-episode replay
    r = pushed(client, run_id, f"0-{e}", time_s=1.0, dv_mps=0.0, direction="back")
    assert r.status_code == 200, r.text
    out, traj = r.json()["outcome"], r.json()["trajectory"]
    poses = np.array(traj["poses"], np.float32)
    assert traj["frame_dt"] == pytest.approx(stored.frame_dt) and traj["segments"] == list(HUMANOID.order)
    assert np.array_equal(poses, plain.frames)  # bit for bit
    assert np.array_equal(poses[:len(stored.frames)], stored.frames)  # and the stored replay, as far as it goes
    assert out["base_velocity_before"] == out["base_velocity_after"] and out["dv_mps"] == 0.0
    assert out["stayed_up"] and out["fell_at"] is None and out["text"] == "pushed 0.0 m/s back at 1.0 s: stayed up 2.0 s"


def test_a_big_push_back_changes_the_episode_from_the_push_on(lab, client):
    run_id, e = elite(lab)
    plain = lab.push_replay(run_id, 0, e, 0.5, 0.0)
    r = pushed(client, run_id, f"0-{e}", time_s=0.5, dv_mps=3.0, direction="back")
    assert r.status_code == 200, r.text
    out = r.json()["outcome"]
    poses = np.array(r.json()["trajectory"]["poses"], np.float32)
    assert out["id"] == f"0-{e}" and out["time_s"] == pytest.approx(0.5) and out["angle_deg"] == 180.0
    assert out["segment"] == HUMANOID.base  # the base segment is the one pushed
    change = np.subtract(out["base_velocity_after"], out["base_velocity_before"])
    back = -np.array(out["heading"])  # backwards: against the way it faces
    assert change == pytest.approx(3.0 * back, abs=1e-6) and np.linalg.norm(change) == pytest.approx(3.0)
    assert out["push_mps"] == pytest.approx(list(3.0 * back), abs=1e-9)
    k = round(0.5 / plain.frame_dt)  # the frame at the push: recorded before it acted
    assert poses.shape == plain.frames.shape
    assert np.array_equal(poses[:k + 1], plain.frames[:k + 1])
    assert np.abs(poses[k + 1:, 0, :3] - plain.frames[k + 1:, 0, :3]).max() > 0.3  # thrown elsewhere after it
    assert plain.outcome.stayed_up and not out["stayed_up"]  # it stood unpushed; 3 m/s throws it over
    assert 0.5 < out["fell_at"] < 2.0 and out["text"] == f"pushed 3.0 m/s back at 0.5 s: fell at {out['fell_at']:.1f} s"
    forward = np.array(out["heading"])
    x0 = plain.frames[k, 0, :2] @ forward[:2]
    assert (poses[-1, 0, :2] @ forward[:2]) - x0 < (plain.frames[-1, 0, :2] @ forward[:2]) - x0  # carried back


def test_each_direction_is_of_the_way_the_body_faces(lab):
    run_id, e = elite(lab)
    for name in ("left", "right", "forward"):
        o = lab.push_replay(run_id, 0, e, 0.3, 0.5, name).outcome
        change = np.subtract(o.base_velocity_after, o.base_velocity_before)
        assert change == pytest.approx(0.5 * turned(o.heading, PUSH_DIRECTIONS[name]), abs=1e-6), name
        assert o.direction == name and o.text.startswith(f"pushed 0.5 m/s {name} at 0.3 s: ")


def test_bad_pushes_are_refused_with_a_readable_message(lab, client):
    run_id, e = elite(lab)
    ok = f"0-{e}"
    cases = [  # (individual, body, status, words in the detail)
        (ok, {"direction": "up"}, 422, "direction"),
        (ok, {"dv_mps": -1.0}, 422, "dv_mps"),
        (ok, {"dv_mps": 11.0}, 422, "dv_mps"),
        (ok, {"time_s": -0.1}, 422, "time_s"),
        (ok, {"time_s": 2.0}, 422, "the push time must be within the episode, 0 … 2 s, found 2.0"),
        (ok, {"time_s": 30.0}, 422, "within the episode"),
        ("0-99", {}, 404, "generation 0 has no individual 99"),
        ("7-0", {}, 404, "generations 0..0, not 7"),
        ("x-1", {}, 422, "individual"),
    ]
    for individual, body, status, words in cases:
        r = pushed(client, run_id, individual, **{"time_s": 0.5, **body})
        assert r.status_code == status and words in str(r.json()["detail"]), (individual, body, r.text)
    assert pushed(client, 999, ok, time_s=0.5).status_code == 404
    with pytest.raises(InvalidRequest, match="unknown push direction 'up': choose one of forward, left, back, right"):
        lab.push_replay(run_id, 0, e, 0.5, 1.0, "up")
    with pytest.raises(InvalidRequest, match="a push is 0 … 10 m/s"):
        lab.push_replay(run_id, 0, e, 0.5, float("nan"))
    with pytest.raises(NotFound):
        lab.push_replay(run_id, 0, 99, 0.5, 1.0)
    schema = client.get("/openapi.json").json()["components"]["schemas"]["PushRequest"]["properties"]
    assert schema["direction"]["enum"] == list(PUSH_DIRECTIONS)  # the lab's list, not retyped


def test_the_push_is_a_guarded_change(lab, client):
    run_id, e = elite(lab)
    url = f"/api/runs/{run_id}/individuals/0-{e}/push"
    foreign = client.post(url, json={"time_s": 0.5}, headers={"Origin": "http://evil.example"})
    assert foreign.status_code == 403 and "may not change this lab" in foreign.json()["detail"]
    with TestClient(create_app(lab, token="s3cret"), base_url="http://127.0.0.1") as c:
        assert c.post(url, json={"time_s": 30.0}).status_code == 401
        # with the token it reaches the lab, which refuses a time beyond the episode
        assert c.post(url, json={"time_s": 30.0}, headers={"X-Evolab-Token": "s3cret"}).status_code == 422

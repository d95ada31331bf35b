"""Runs as a tree in the lab: Lab.fork / POST /api/runs/{id}/fork, apply & restart
keeping the population (remapped), download replay's source and zip, the ancestors'
replays. A real lab on the small body (smoke preset), started paused and driven by
``/api/run/step`` as in tests/test_api.py."""

import io
import zipfile

import numpy as np
import pytest

from app.lab import InvalidRequest, Lab, LabOptions, NotFound
from app.runs import probe as probes
from app.runs.store import Store
from app.viewer.replay_export import replay_zip
from sim.parser import load_body
import support
from support import REPO, api_client, wait_until

SMALL = load_body(REPO / "bodies" / "small.body")
SHORT_FOOT = SMALL.source.replace("segmentDimension 0.8, 0.3, 1.6", "segmentDimension 0.8, 0.3, 1.4")


@pytest.fixture
def store(tmp_path):
    s = Store(tmp_path)
    yield s
    s.close()


@pytest.fixture
def lab(store):
    lab = Lab(store, LabOptions(body_name=SMALL.name, body_text=SMALL.source, preset="smoke", backend="serial",
                                seed=7, variant="quant-joint", start_paused=True))
    lab.start()
    yield lab
    lab.shutdown()


@pytest.fixture
def client(lab):
    with api_client(lab) as c:
        yield c


def completed(client, n):
    return support.completed(client, n, idle=("paused", "finished"))


def finished(client, run_id):
    return wait_until(lambda: (r := client.get("/api/run").json())["id"] == run_id and r["status"] == "finished"
                      and r, 120.0, what=f"run {run_id} to finish")


def comparable(gens):
    return [{k: v for k, v in g.items() if k not in ("seconds", "generation")} for g in gens]


def test_fork_from_here_makes_the_current_run_and_reproduces_the_parent(client, store):
    parent = completed(client, 2)["id"]
    r = client.post(f"/api/runs/{parent}/fork", json={"generation": 0})
    assert r.status_code == 200, r.text
    f = r.json()
    assert f["parent_run"] == parent and f["parent_generation"] == 0 and f["continues_checkpoint"] is True
    assert f["reused_evaluations"] == 4 and f["remap"] is None and "reproduces" in f["message"]
    finished(client, f["run_id"])  # the fork is the current run now, and evolves
    runs = {x["id"]: x for x in client.get("/api/runs").json()}
    assert (runs[f["run_id"]]["parent_run"], runs[f["run_id"]]["parent_generation"]) == (parent, 0)
    assert runs[parent]["status"] == "stopped"  # the parent is kept, untouched
    kids = client.get(f"/api/runs/{f['run_id']}/generations").json()
    mine = client.get(f"/api/runs/{parent}/generations").json()
    assert len(kids) == 3 and comparable(kids[:2]) == comparable(mine)  # its generation k = parent's 0 + k


def test_fork_refusals_are_readable_and_change_nothing(client):
    parent = completed(client, 1)["id"]
    before = client.get("/api/runs").json()
    r = client.post("/api/runs/99/fork", json={"generation": 0})
    assert r.status_code == 404 and "no run 99" in r.json()["detail"]
    r = client.post(f"/api/runs/{parent}/fork", json={"generation": 5})
    assert r.status_code == 404 and "no complete generation 5" in r.json()["detail"]
    r = client.post(f"/api/runs/{parent}/fork", json={"generation": 0, "variant": "cpg"})
    assert r.status_code == 422 and "cannot remap" in r.json()["detail"]
    r = client.post(f"/api/runs/{parent}/fork", json={"generation": 0, "model": "cmaes"})
    assert r.status_code == 422 and "mu" in r.json()["detail"]
    r = client.post(f"/api/runs/{parent}/fork", json={"generation": 0, "model": "nope"})
    assert r.status_code == 422
    r = client.post(f"/api/runs/{parent}/fork", json={"generation": 0, "body_text": "segment 1\n  nonsense"})
    assert r.status_code == 422 and r.json()["detail"]["line"] == 1 and "expected" in r.json()["detail"]["message"]
    assert client.get("/api/runs").json() == before and client.get("/api/run").json()["id"] == parent


def test_a_fork_with_an_edited_body_remaps(client, store):
    parent = completed(client, 1)["id"]
    f = client.post(f"/api/runs/{parent}/fork", json={"generation": 0, "body_text": SHORT_FOOT,
                                                        "body_name": "short-foot", "generations": 1}).json()
    assert f["remap"]["carried"] > 0 and f["remap"]["new"] == 0 and "weights carried" in f["message"]
    finished(client, f["run_id"])
    assert store.get_run(f["run_id"]).config.body_text == SHORT_FOOT


def test_apply_and_restart_keeping_the_population(client, store, lab):
    parent = completed(client, 1)["id"]
    r = client.put("/api/body", json={"name": "short-foot", "text": SHORT_FOOT, "keep_population": True})
    assert r.status_code == 200, r.text
    ack = r.json()
    assert ack["run_id"] != parent and "weights carried, 0 new" in ack["message"]
    new = ack["run_id"]
    rec = store.get_run(new)
    assert (rec.parent_run, rec.parent_generation) == (parent, 0) and rec.config.body_text == SHORT_FOOT
    assert rec.generations_target == 1 + 3  # generation 0 (the remapped population) and a smoke preset's worth
    # a geometry-only edit carries every weight: the same genomes, simulated again on the new body
    assert [h.genome_key for h in store.heads(new, 0)] == [h.genome_key for h in store.heads(parent, 0)]
    assert lab.current_run_id == new and lab.fork_message(new) == ack["message"]
    assert lab.fork_message(parent) is None


def test_keeping_the_population_is_refused_clearly(client, lab):
    r = client.post("/api/run/restart", json={"keep_population": True})
    assert r.status_code == 422 and "no complete generation to keep" in r.json()["detail"]
    parent = completed(client, 1)["id"]
    r = client.post("/api/run/restart", json={"variant": "cpg", "keep_population": True})
    assert r.status_code == 422 and "cannot remap" in r.json()["detail"]
    assert lab.current_run_id == parent
    r = client.post("/api/run/restart", json={"seed": 3, "keep_population": True})  # nothing to remap: kept
    assert r.status_code == 200 and "4 evaluations kept" in r.json()["message"]


def test_the_replay_source_and_its_zip(client, lab):
    run = completed(client, 2)["id"]
    src = lab.replay_source(run)  # the latest generation: every head's replay
    assert src.kind == "population" and src.generation == 1 and len(src.live.heads) == 4
    assert all(h.evaluation.frames is not None for h in src.live.heads)
    with pytest.raises(InvalidRequest, match="latest generation"):
        lab.replay_source(run, 0)
    with pytest.raises(NotFound):
        lab.replay_source(run, 7)
    elite = lab.replay_source(run, 0, elite=True)
    assert elite.kind == "showcase" and elite.elite.frames.shape[0] > 1 and elite.null_frames.shape[0] > 1
    name, data = replay_zip(elite)
    assert name == f"evolab-run{run}-gen0-elite.zip"
    names = zipfile.ZipFile(io.BytesIO(data)).namelist()
    assert {"index.html", "replay.json", "replay.viser"} <= set(names)
    assert any(n.startswith("viser-client/") for n in names)


def test_stored_evaluations_replay_bit_for_bit_in_a_child_process(client, store):
    run = completed(client, 1)["id"]
    heads = store.head_individuals(run, 0)  # the latest generation keeps every head's frames
    ctx = store.get_run(run).config.eval_context()
    frames = probes.replay_evaluations(ctx, [h.genome for h in heads], [h.evaluation.prev_best for h in heads])
    assert all(np.array_equal(f, h.evaluation.frames) for f, h in zip(frames, heads))


def test_the_ancestors_come_with_their_replays(client, lab):
    run = completed(client, 3)["id"]
    tree = client.get(f"/api/runs/{run}/individuals/2-0/lineage").json()
    anc = lab.ancestors(run, 2, 0)
    rel = [m.relation for m in anc.members]
    assert rel[0] == "selected" and (anc.members[0].generation, anc.members[0].index) == (2, 0)
    assert rel.count("parent") == len(tree["parents"]) >= 1
    assert rel.count("grandparent") == sum(len(p.get("parents", ())) for p in tree["parents"]
                                           if not p.get("seen"))
    for m in anc.members:
        assert m.frames is not None and m.frames.shape[1:] == (len(SMALL.segments), 7) and m.frame_dt > 0, m
    assert any(m.resimulated for m in anc.members)
    with pytest.raises(NotFound):
        lab.ancestors(run, 2, 9)


def test_the_ancestors_of_a_forks_individual_reach_into_its_parent_run(client, lab):
    parent = completed(client, 2)["id"]
    f = client.post(f"/api/runs/{parent}/fork", json={"generation": 1, "generations": 1}).json()
    finished(client, f["run_id"])
    anc = lab.ancestors(f["run_id"], 1, 0)
    others = [m for m in anc.members if m.run_id == parent]
    assert others and all(m.generation == 1 and m.frames is not None for m in others)  # the parent's heads
    assert {m.relation for m in others} == {"grandparent"}


def test_the_current_runs_controls_answer_while_a_fork_is_made(client, lab, monkeypatch):
    """A fork's first population (its generation 0 simulated when the body or variant
    changed: seconds on the humanoid) is made outside the lifecycle lock: pause and mode
    answer meanwhile, and the switch to the fork comes after."""
    import threading

    from app.lab import forking

    parent = completed(client, 1)["id"]
    gate, entered = threading.Event(), threading.Event()
    real = forking.fork_run

    def slow_fork_run(*a, **kw):
        entered.set()
        assert gate.wait(60)
        return real(*a, **kw)

    monkeypatch.setattr(forking, "fork_run", slow_fork_run)
    result = {}
    t = threading.Thread(target=lambda: result.update(view=lab.fork(parent, 0, seed=3)))
    t.start()
    assert entered.wait(30)
    done = threading.Event()
    threading.Thread(target=lambda: (lab.pause(), lab.set_mode("aesthetic"), done.set()), daemon=True).start()
    assert done.wait(10), "pause and mode waited for the fork"
    assert lab.current_run_id == parent  # not switched yet
    gate.set()
    t.join(60)
    assert result["view"].parent_run == parent and lab.current_run_id == result["view"].run_id


@pytest.fixture
def walk_lab(tmp_path):
    store = Store(tmp_path / "walk")
    lab = Lab(store, LabOptions(body_name=SMALL.name, body_text=SMALL.source, preset="walk", backend="serial",
                                seed=3, variant="cpg", start_paused=True))
    lab.start()
    yield lab, store
    lab.shutdown()
    store.close()


def test_keeping_the_population_under_walk_remaps_the_cpg_genes(walk_lab):
    lab, store = walk_lab
    with api_client(lab) as client:
        parent = completed(client, 1)["id"]
        r = client.put("/api/body", json={"name": "short-foot", "text": SHORT_FOOT, "keep_population": True})
        assert r.status_code == 200, r.text
        ack = r.json()
        assert ack["run_id"] != parent and "genes carried, 0 new, 0 dropped" in ack["message"]
        rec = store.get_run(ack["run_id"])
        assert rec.config.variant == "cpg" and rec.config.evolution.model == "cmaes"
        assert rec.fork["remap"]["unit"] == "genes" and rec.config.body_text == SHORT_FOOT
        # a geometry edit carries every gene: the same genomes, simulated on the new body
        assert [h.genome_key for h in store.heads(ack["run_id"], 0)] == [h.genome_key for h in store.heads(parent, 0)]

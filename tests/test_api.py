"""The HTTP API with FastAPI's test client against a real lab (small body, smoke preset).

Every test gets its own lab on its own store, started paused: generations happen only when
a test asks for them with ``/api/run/step``, so no test depends on another's order or on
how fast the machine evolves."""

import json

import pytest
from fastapi.testclient import TestClient

from app.web.app import create_app
from sim.parser import load_body
from support import REPO, api_client, completed, small_lab

SMALL = load_body(REPO / "bodies" / "small.body")



@pytest.fixture
def lab(tmp_path):
    with small_lab(tmp_path, seed=7) as lab:
        yield lab


@pytest.fixture
def client(lab):
    with api_client(lab) as c:
        yield c


def test_health(client):
    r = client.get("/api/health")
    assert r.status_code == 200 and r.json()["status"] == "ok" and r.json()["run_id"] is not None


def test_run_info(client):
    run = completed(client)
    assert run["body"] == "small" and run["preset"] == "smoke" and run["seed"] == 7 and run["variant"] == "sin"
    assert run["settings"]["evolution"]["families"] == 4
    assert run["best"] > 0 and run["null_fitness"] > 0 and run["viser_url"].startswith("http://")


def test_runs_and_generations_and_individuals(client):
    run = completed(client)
    runs = client.get("/api/runs").json()
    assert runs[0]["id"] == run["id"]
    gens = client.get(f"/api/runs/{run['id']}/generations").json()
    assert len(gens) >= 1 and {"best", "mean", "dropped", "rejected", "learned_by_mimicking"} <= set(gens[0])
    inds = client.get(f"/api/runs/{run['id']}/generations/0/individuals").json()
    assert len(inds) == 4 and sum(i["elite"] for i in inds) == 1
    assert inds[0]["id"] == "0-0" and inds[0]["outcome"] in ("completed", "dropped", "rejected", "stopped-late",
                                                              "failed")
    # the walking measures of every head and the generation's best and elite
    for i in inds:
        assert 0.0 < i["upright_s"] <= 2.0 and isinstance(i["forward_m"], float)
        assert set(i["gait"]) == {"touchdowns", "cadence_hz", "mean_stride_m", "airborne_fraction"}
    assert gens[0]["best_upright_s"] >= max(i["upright_s"] for i in inds)  # the best of every evaluation
    elite = next(i for i in inds if i["elite"])
    assert gens[0]["elite_upright_s"] == elite["upright_s"] and gens[0]["elite_forward_m"] == elite["forward_m"]
    assert client.get("/api/runs/999/generations").status_code == 404
    assert client.get(f"/api/runs/{run['id']}/generations/999/individuals").status_code == 404
    assert client.get("/api/runs/abc/generations").status_code == 422


def test_selection_good_and_bad(client, lab):
    run = completed(client)
    g = run["generation"] - 1
    r = client.post("/api/selection", json={"individual": f"{g}-1", "action": "favour"})
    assert r.status_code == 200, r.text
    assert r.json()["mark"] == "favour"  # pending: the run is paused, nothing is bred meanwhile
    acts = client.get(f"/api/runs/{run['id']}/actions").json()
    assert any(a["generation"] == g and a["index"] == 1 and a["action"] == "favour" for a in acts)
    inds = client.get(f"/api/runs/{run['id']}/generations/{g}/individuals").json()
    assert "favour" in inds[1]["actions"]
    r = client.post("/api/selection", json={"generation": g, "index": 2, "action": "veto"})
    assert r.status_code == 200
    assert client.post("/api/selection", json={"individual": f"{g}-1", "action": "kiss"}).status_code == 422
    r = client.post("/api/selection", json={"individual": f"{g}-77", "action": "favour"})
    assert r.status_code == 404 and "no individual 77" in r.json()["detail"]
    r = client.post("/api/selection", json={"individual": "zz", "action": "favour"})
    assert r.status_code == 422 and "GENERATION-INDEX" in r.json()["detail"]
    assert client.post("/api/selection", json={"action": "favour"}).status_code == 422
    assert client.post("/api/selection", content="not json", headers={"content-type": "application/json"}
                       ).status_code == 422
    r = client.post("/api/selection", json={"individual": f"{g}-1", "action": "clear", "run_id": 424242})
    assert r.status_code == 409


def test_body_get_validate_and_bad_put_keeps_the_run(client):
    before = completed(client)
    body = client.get("/api/body").json()
    assert body["name"] == "small" and body["text"] == SMALL.source and body["segments"] == len(SMALL.segments)
    lines = body["text"].splitlines()
    line = next(i for i, ln in enumerate(lines, 1) if ln.lstrip().startswith("segmentDimension"))
    col = lines[line - 1].index("segmentDimension") + 1
    lines[line - 1] = lines[line - 1].replace("segmentDimension", "segmentDimensoin")
    broken = "\n".join(lines) + "\n"
    for method in ("validate", "put"):
        if method == "validate":
            r = client.post("/api/body/validate", json={"text": broken})
        else:
            r = client.put("/api/body", json={"text": broken})
        assert r.status_code == 422
        d = r.json()["detail"]
        assert (d["line"], d["column"]) == (line, col)
        assert f":{line}:{col}:" in d["message"] and "segmentDimensoin" in d["message"]
    assert client.post("/api/body/validate", json={"text": body["text"]}).status_code == 200
    after = client.get("/api/run").json()
    assert after["id"] == before["id"] and after["error"] is None
    assert client.put("/api/body", json={"text": "x" * 70000}).status_code == 422  # over the size limit
    assert client.put("/api/body", json={"name": "../evil", "text": body["text"]}).status_code == 422
    advanced = completed(client, before["generation"] + 1)  # the run keeps advancing
    assert advanced["id"] == before["id"]


def test_pause_resume_step_mode(client, lab):
    completed(client)
    assert client.post("/api/run/pause").status_code == 200
    assert client.get("/api/run").json()["paused"] is True
    assert client.post("/api/run/mode", json={"mode": "aesthetic"}).status_code == 200
    assert client.get("/api/run").json()["mode"] == "aesthetic"
    assert client.post("/api/run/mode", json={"mode": "whim"}).status_code == 422
    assert client.post("/api/run/mode", json={"mode": "fitness"}).status_code == 200
    assert client.post("/api/run/step").status_code == 200
    assert client.post("/api/run/resume").status_code == 200
    assert client.get("/api/run").json()["paused"] is False


def test_export(client):
    run = completed(client)
    r = client.get(f"/api/runs/{run['id']}/export")
    assert r.status_code == 200 and "attachment" in r.headers["content-disposition"]
    gf = json.loads(r.content)
    assert gf["format"] == "evolab-genome/2" and gf["config"]["body_name"] == "small" and gf["genome_length"] > 0
    assert client.get("/api/runs/999/export").status_code == 404
    assert client.get(f"/api/runs/{run['id']}/export?generation=555").status_code == 404


def test_restart_and_put_body(client, lab):
    old = completed(client)
    assert client.post("/api/run/restart", json={"preset": "bogus"}).status_code == 422
    assert client.post("/api/run/restart", json={"variant": "bogus"}).status_code == 422
    assert client.post("/api/run/restart", json={"seed": -1}).status_code == 422
    assert client.post("/api/run/restart", json={"seed": 2**63}).status_code == 422
    assert client.get("/api/run").json()["id"] == old["id"]
    r = client.post("/api/run/restart", json={"variant": "quant-joint", "seed": 11})
    assert r.status_code == 200
    new = client.get("/api/run").json()
    assert new["id"] == r.json()["run_id"] != old["id"] and new["variant"] == "quant-joint" and new["seed"] == 11
    assert new["parent_run"] == old["id"]
    text = client.get("/api/body").json()["text"]
    shorter = text.replace(SMALL.source.splitlines()[0], SMALL.source.splitlines()[0] + " (edited)", 1)
    r = client.put("/api/body", json={"text": shorter})
    assert r.status_code == 200
    cur = client.get("/api/run").json()
    assert cur["id"] == r.json()["run_id"] and cur["parent_run"] == new["id"]
    assert client.get("/api/body").json()["text"] == shorter
    ids = [x["id"] for x in client.get("/api/runs").json()]
    assert old["id"] in ids and new["id"] in ids  # old runs stay in the store
    # an edited text under the old name gets a name of its own, shown in /api/run and the run list
    assert client.get("/api/body").json()["name"] == cur["body"] == "small-edited-1"
    assert r.json()["message"] == "restarted with body small-edited-1"
    again = shorter.replace(" (edited)", " (edited twice)", 1)
    assert client.put("/api/body", json={"text": again}).status_code == 200
    assert client.get("/api/run").json()["body"] == "small-edited-2"  # an edit of an edit: the next number
    assert client.put("/api/body", json={"text": again}).status_code == 200
    assert client.get("/api/run").json()["body"] == "small-edited-2"  # the same text: the same name
    assert client.put("/api/body", json={"name": "longlegs", "text": shorter}).status_code == 200
    assert client.get("/api/run").json()["body"] == "longlegs"  # a name given is kept
    assert [x["body"] for x in client.get("/api/runs").json()][:4] == ["longlegs", "small-edited-2",
                                                                       "small-edited-2", "small-edited-1"]


def test_an_edited_body_is_named_after_its_base_with_the_next_free_number():
    from app.lab.body_input import edited_name

    assert edited_name("humanoid", "b", "humanoid", "a", []) == "humanoid-edited-1"
    assert edited_name("humanoid", "a", "humanoid", "a", []) == "humanoid"  # unchanged text
    assert edited_name("mine", "b", "humanoid", "a", []) == "mine"  # renamed by the person
    taken = ["humanoid", "humanoid-edited-1", "humanoid-edited-4", "small-edited-7"]
    assert edited_name("humanoid-edited-1", "c", "humanoid-edited-1", "b", taken) == "humanoid-edited-5"
    assert edited_name("x" * 64, "b", "x" * 64, "a", []) == ("x" * 64 + "-edited-1")[-64:]


def test_unknown_routes_are_404_and_docs_exist(client):
    assert client.get("/api/nothing").status_code == 404
    assert client.get("/openapi.json").status_code == 200
    assert client.get("/docs").status_code == 200
    page = client.get("/")
    assert page.status_code == 200 and "evolab" in page.text and "/docs" in page.text


def test_token_guards_state_changes(lab):
    with TestClient(create_app(lab, token="s3cret"), base_url="http://127.0.0.1") as c:
        assert c.get("/api/run").status_code == 200  # reading needs no token
        assert c.post("/api/run/pause").status_code == 401
        assert c.post("/api/run/pause", headers={"X-Evolab-Token": "wrong"}).status_code == 401
        assert c.post("/api/run/pause", headers={"X-Evolab-Token": "s3cret"}).status_code == 200
        assert c.post("/api/run/resume?token=s3cret").status_code == 200
        assert c.put("/api/body", json={"text": "x"}).status_code == 401


def test_the_schemas_are_the_labs_records_and_choices(client):
    """Response schemas come from the lab's frozen records; request choices from the lists
    where they are defined (never retyped)."""
    from dataclasses import fields

    from app.lab import ACTIONS, MODES, PRESETS, VARIANTS, GenerationStats, IndividualView, RunSnapshot

    spec = client.get("/openapi.json").json()
    schemas = spec["components"]["schemas"]
    for record in (GenerationStats, IndividualView):
        assert set(schemas[record.__name__]["properties"]) == {f.name for f in fields(record)}
    assert set(schemas["RunInfo"]["properties"]) == {f.name for f in fields(RunSnapshot)} | {"viser_url"}
    assert {"best_upright_s", "best_forward_m", "elite_upright_s", "elite_forward_m", "elite_gait"} <= set(
        schemas["GenerationStats"]["properties"])

    def enum(model, field):
        prop = schemas[model]["properties"][field]
        options = prop.get("anyOf", [prop])
        return next(o["enum"] for o in options if "enum" in o)

    assert enum("SelectionRequest", "action") == list(ACTIONS)
    assert enum("ModeRequest", "mode") == list(MODES)
    assert enum("RestartRequest", "variant") == list(VARIANTS)
    assert enum("RestartRequest", "preset") == list(PRESETS)

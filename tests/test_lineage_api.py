"""Lineage recorded by real runs: every head stores where it came from, and
``GET /api/runs/{id}/individuals/{g-i}/lineage`` returns its ancestor tree."""


import numpy as np
import pytest
from fastapi.testclient import TestClient

from app.lab import Lab, LabOptions
from app.runs.config import RunConfig
from app.runs.fork import fork_run
from app.runs.headless import run_headless
from app.runs.store import Store
from app.web.app import create_app
from sim.parser import load_body
from support import REPO

SMALL = load_body(REPO / "bodies" / "small.body")


@pytest.fixture(scope="module")
def stored(tmp_path_factory):
    """Run 1: three generations of the small body; run 2: its fork at generation 2."""
    store = Store(tmp_path_factory.mktemp("lineage"))
    cfg = RunConfig.from_preset(SMALL.name, SMALL.source, "smoke", "quant-joint", seed=1, generations=3)
    run_id = store.create_run(cfg)
    assert run_headless(store, run_id, cfg) == "finished"
    fork_run(store, run_id, 2, generations=0)
    yield store, run_id
    store.close()


def test_every_head_records_its_origin_with_stored_parents(stored):
    store, run = stored
    gens = store.generations(run)
    for g in range(3):
        heads = store.heads(run, g)
        assert all(h.lineage is not None for h in heads)
        if g == 0:
            assert {h.lineage["kind"] for h in heads} == {"initial"}
            continue
        prev = store.heads(run, g - 1)
        kinds = [h.lineage["kind"] for h in heads]
        assert kinds[0] == "elite" and heads[0].lineage["parents"] == [[g - 1, gens[g - 1].elite_index]]
        for h in heads:
            o = h.lineage
            assert all(pg == g - 1 and 0 <= pi < len(prev) for pg, pi in o["parents"])
            if o["kind"] in ("elite", "carried") and not o["member"]:  # an unchanged copy of its parent
                assert np.array_equal(h.genome, prev[o["parents"][0][1]].genome)
            if o["kind"] == "child":
                assert len(o["parents"]) == 2
            assert o["mimicked"] <= o["member"]
        # a head that stayed the family's start individual kept its origin word; a member says so
        assert all((h.origin == "member") == h.lineage["member"] for h in heads)
    fork = store.heads(2, 0)
    assert [h.lineage for h in fork] == [{"kind": "forked", "parents": [[2, i]], "member": False,
                                          "mimicked": False, "run": run} for i in range(len(fork))]


def test_the_lineage_endpoint_returns_the_ancestor_tree(stored):
    store, run = stored
    lab = Lab(store, LabOptions(body_name=SMALL.name, body_text=SMALL.source, preset="smoke", backend="serial",
                                seed=7, start_paused=True))
    app = create_app(lab, viser_url="http://127.0.0.1:1")
    with TestClient(app, base_url="http://127.0.0.1", raise_server_exceptions=False) as c:
        tree = c.get(f"/api/runs/{run}/individuals/2-0/lineage").json()
        assert tree["generation"] == 2 and tree["index"] == 0 and tree["id"] == "2-0"
        assert tree["origin"] == store.heads(run, 2)[0].lineage and "carried over" in tree["text"]
        parent = tree["parents"][0]
        assert parent["generation"] == 1 and parent["fitness"] == store.heads(run, 1)[parent["index"]].fitness
        assert all("parents" in p for p in tree["parents"])  # grandparents listed
        assert all(gp["generation"] == 0 and gp["parents"] == [] for p in tree["parents"] for gp in p["parents"])
        shallow = c.get(f"/api/runs/{run}/individuals/2-0/lineage?depth=0").json()
        assert shallow["parents"] == []
        fork = c.get("/api/runs/2/individuals/0-1/lineage").json()
        assert fork["origin"]["kind"] == "forked" and fork["parents"] == [{"generation": 2, "index": 1, "run": run}]
        rows = {r["id"]: r for r in c.get("/api/runs").json()}  # the tree: each run's parent
        assert (rows[2]["parent_run"], rows[2]["parent_generation"]) == (run, 2)
        assert (rows[run]["parent_run"], rows[run]["parent_generation"]) == (None, None)
        assert c.get(f"/api/runs/{run}/individuals/2-99/lineage").status_code == 404
        assert c.get(f"/api/runs/{run}/individuals/9-0/lineage").status_code == 404
        assert c.get("/api/runs/999/individuals/0-0/lineage").status_code == 404
        assert c.get(f"/api/runs/{run}/individuals/x-1/lineage").status_code == 422
        assert c.get(f"/api/runs/{run}/individuals/2-0/lineage?depth=99").status_code == 422
    assert app.state.internal_errors == 0
    lab.shutdown()


def test_a_cmaes_sample_names_the_heads_its_mean_was_recombined_from(tmp_path):
    """CMA-ES (docs/design.md §6): every sample of generation g ≥ 1 has the told heads of
    g − 1 with positive recombination weights (μ = λ/2) as parents, ranked first first: with
    no marks, the fitter half in order of fitness; the lineage endpoint walks them."""
    store = Store(tmp_path)
    cfg = RunConfig.from_preset(SMALL.name, SMALL.source, "smoke", "quant-joint", seed=2, generations=3, model="cmaes")
    run = store.create_run(cfg)
    assert run_headless(store, run, cfg) == "finished"
    lam = cfg.evolution.families
    assert {h.lineage["kind"] for h in store.heads(run, 0)} == {"initial"}
    for g in (1, 2):
        prev = store.heads(run, g - 1)
        fitter = sorted(range(lam), key=lambda i: -prev[i].fitness)[: lam // 2]
        for h in store.heads(run, g):
            assert h.lineage["kind"] == "sample" and h.lineage["parents"] == [[g - 1, i] for i in fitter]
    lab = Lab(store, LabOptions(body_name=SMALL.name, body_text=SMALL.source, preset="smoke", backend="serial",
                                start_paused=True))
    try:
        tree = lab.lineage(run, 2, 3)
        assert "a CMA-ES sample around the mean recombined from" in tree["text"]
        assert [(p["generation"], p["index"]) for p in tree["parents"]] == [tuple(x) for x in
                                                                             store.heads(run, 2)[3].lineage["parents"]]
        assert all(p["origin"]["kind"] == "sample" or p.get("seen") for p in tree["parents"])
        anc = lab.ancestors(run, 2, 3)  # the view: the first two parents of each (shared ones once), replayed
        assert [m.relation for m in anc.members] == ["selected", "parent", "grandparent", "grandparent", "parent"]
        first = tree["parents"][0]
        assert (anc.members[1].generation, anc.members[1].index) == (first["generation"], first["index"])
    finally:
        lab.shutdown()
        store.close()

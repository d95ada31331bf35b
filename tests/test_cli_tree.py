"""Runs as a tree through the CLI: ``evolab fork``, ``verify``, ``export-replay``
and the parent in ``evolab runs --json``, on real smoke runs of bodies/small.body."""

import json
import shutil
import sqlite3
import sys

import numpy as np
import pytest
from support import REPO, evolab

SMALL = REPO / "bodies" / "small.body"
EVOLAB = [sys.executable, "-m", "app.cli"]
SERIAL = ("--backend", "serial")


def comparable(gens):
    return [{k: v for k, v in g.items() if k not in ("seconds", "generation")} for g in gens]


@pytest.fixture(scope="module")
def parent(tmp_path_factory):
    """Run 1: two generations of the small body (quant-joint, seed 1)."""
    data = tmp_path_factory.mktemp("tree")
    out = json.loads(evolab("run", "--body", SMALL, "--preset", "smoke", "--variant", "quant-joint", "--seed", 1,
                            "--generations", 2, *SERIAL, "--data", data, "--json").stdout)
    assert out["run_id"] == 1 and len(out["generations"]) == 2
    return data, out


def copy_of(data, tmp_path):
    shutil.copytree(data, tmp_path / "data")
    return tmp_path / "data"


def test_fork_with_nothing_changed_reproduces_the_parent(parent, tmp_path):
    data = copy_of(parent[0], tmp_path)
    fork = json.loads(evolab("fork", 1, "--generation", 1, "--generations", 1, *SERIAL, "--data", data,
                             "--json").stdout)
    assert set(fork) == {"run_id", "status", "parent", "continues_checkpoint", "reused_evaluations", "remap",
                         "generations"}
    assert fork["parent"] == {"run": 1, "generation": 1} and fork["continues_checkpoint"] is True
    assert fork["remap"] is None and fork["reused_evaluations"] == 4 and fork["status"] == "finished"
    more = json.loads(evolab("resume", 1, "--generations", 1, *SERIAL, "--data", data, "--json").stdout)
    assert len(more["generations"]) == 3 and len(fork["generations"]) == 2
    assert comparable(fork["generations"]) == comparable(more["generations"][1:])
    runs = {r["id"]: r for r in json.loads(evolab("runs", "--data", data, "--json").stdout)}
    assert (runs[fork["run_id"]]["parent_run"], runs[fork["run_id"]]["parent_generation"]) == (1, 1)
    assert runs[1]["parent_run"] is None and runs[1]["parent_generation"] is None
    assert "1@1" in evolab("runs", "--data", data).stdout


def test_fork_of_an_earlier_generation_without_a_seed_reproduces_the_parent(parent, tmp_path):
    data = copy_of(parent[0], tmp_path)
    fork = json.loads(evolab("fork", 1, "--generation", 0, *SERIAL, "--data", data, "--json").stdout)
    assert fork["continues_checkpoint"] is True and len(fork["generations"]) == 2  # the parent had 1 left
    assert comparable(fork["generations"]) == comparable(parent[1]["generations"])


def test_fork_with_a_seed_diverges_and_with_an_edited_body_remaps(parent, tmp_path):
    data = copy_of(parent[0], tmp_path)
    seeded = json.loads(evolab("fork", 1, "--generation", 0, "--seed", 9, "--generations", 1, *SERIAL,
                               "--data", data, "--json").stdout)
    assert seeded["continues_checkpoint"] is False and seeded["reused_evaluations"] == 4
    assert comparable(seeded["generations"][:1]) == comparable(parent[1]["generations"][:1])
    assert comparable(seeded["generations"][1:]) != comparable(parent[1]["generations"][1:2])
    edited = tmp_path / "short-foot.body"
    text = SMALL.read_text()
    edited.write_text(text.replace("segmentDimension 0.8, 0.3, 1.6", "segmentDimension 0.8, 0.3, 1.4"))
    assert edited.read_text() != text
    remapped = json.loads(evolab("fork", 1, "--generation", 1, "--body", edited, "--generations", 1, *SERIAL,
                                 "--data", data, "--json").stdout)
    r = remapped["remap"]
    assert r["carried"] > 0 and r["new"] == 0 and remapped["reused_evaluations"] == 0
    assert remapped["generations"][0]["best"] != parent[1]["generations"][1]["best"]  # simulated on the new body
    assert len(remapped["generations"]) == 2


def test_fork_errors_are_one_line(parent, tmp_path):
    data = copy_of(parent[0], tmp_path)
    r = evolab("fork", 1, "--generation", 0, "--model", "cmaes", "--data", data, check=False)
    assert r.returncode == 1 and "needs at least mu" in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    r = evolab("fork", 7, "--generation", 0, "--data", data, check=False)
    assert r.returncode == 1 and "no run 7" in r.stderr
    r = evolab("fork", 1, "--generation", 5, "--seed", 1, "--data", data, check=False)
    assert r.returncode == 1 and "complete generations 0..1, not 5" in r.stderr
    r = evolab("fork", 1, "--generation", 1, "--variant", "cpg", "--data", data, check=False)
    assert r.returncode == 1 and "cannot remap variant" in r.stderr
    assert len(json.loads(evolab("runs", "--data", data, "--json").stdout)) == 1  # nothing stored


def test_verify_reports_identical_replays_and_finds_a_changed_one(parent, tmp_path):
    data = copy_of(parent[0], tmp_path)
    ok = evolab("verify", 1, "--data", data, "--json")
    out = json.loads(ok.stdout)
    assert out["identical"] is True and out["run_id"] == 1 and "dartpy" in out["platform"]
    assert out["recorded_platform"] == out["platform"]  # stored with the run (migration 4), same machine
    assert [g["generation"] for g in out["generations"]] == [0, 1]
    assert all(g["identical"] and g["first_differing_step"] is None and g["fitness_now"] == g["fitness_recorded"]
               for g in out["generations"])
    assert all(g["hash_identical"] is True and g["hash_recorded"] == g["hash_now"] and len(g["hash_now"]) == 32
               and g["recorded_platform"] == out["platform"] for g in out["generations"])
    assert "all 2 elites replay identically" in ok.stderr
    # one stored frame of generation 1's elite changed: verify finds it at its step
    db = sqlite3.connect(data / "evolab.sqlite")
    shape, blob = db.execute("SELECT shape, frames FROM trajectories WHERE run_id=1 AND generation=1"
                             " AND kind='elite'").fetchone()
    frames = np.frombuffer(blob, np.float32).reshape(json.loads(shape)).copy()
    frames[10, 0, 2] += 0.001
    db.execute("UPDATE trajectories SET frames=? WHERE run_id=1 AND generation=1 AND kind='elite'",
               (frames.tobytes(),))
    db.commit()
    db.close()
    bad = evolab("verify", 1, "--data", data, check=False)
    assert bad.returncode == 1
    assert "generation    1: DIFFERS from step 20" in bad.stdout and "generation    0: identical" in bad.stdout
    assert "1 of 2 elites replay differently (first: generation 1, step 20)" in bad.stdout
    # a stored hash that is not today's (e.g. recorded on another DART): found without the frames
    db = sqlite3.connect(data / "evolab.sqlite")
    db.execute("UPDATE trajectories SET frames=?, hash='feed' WHERE run_id=1 AND generation=1 AND kind='elite'",
               (blob,))
    db.commit()
    db.close()
    out = json.loads(evolab("verify", 1, "--data", data, "--json", check=False).stdout)
    g1 = out["generations"][1]
    assert out["identical"] is False and g1["identical"] is False and g1["hash_identical"] is False
    assert g1["first_differing_step"] is None and g1["hash_recorded"] == "feed"
    assert g1["fitness_now"] == g1["fitness_recorded"]
    r = evolab("verify", 3, "--data", data, check=False)
    assert r.returncode == 1 and "no run 3" in r.stderr


def test_export_replay_writes_a_playable_directory(parent, tmp_path):
    data = parent[0]
    evolab("export-replay", 1, "--out", tmp_path / "loop", "--data", data)
    info = json.loads((tmp_path / "loop" / "replay.json").read_text())
    assert info["meta"]["kind"] == "population" and info["meta"]["generation"] == 1 and info["frames"] > 10
    assert (tmp_path / "loop" / "replay.viser").stat().st_size > 1000
    assert (tmp_path / "loop" / "viser-client" / "index.html").exists()
    evolab("export-replay", 1, "--generation", 0, "--elite", "--out", tmp_path / "elite", "--data", data)
    info = json.loads((tmp_path / "elite" / "replay.json").read_text())
    assert info["meta"]["kind"] == "showcase" and info["meta"]["generation"] == 0
    r = evolab("export-replay", 1, "--generation", 0, "--out", tmp_path / "no", "--data", data, check=False)
    assert r.returncode == 1 and "(--elite) for generation 0" in r.stderr and not (tmp_path / "no").exists()

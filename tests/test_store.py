"""The store: schema versions and migrations, a store written by main 8c37aa8 opening and
resuming, reads on their own connection, and the one dict form of a run's configuration."""

from __future__ import annotations

import json
import shutil
import sqlite3
import threading
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pytest

from app.runs import migrations
from app.runs.config import RunConfig
from app.runs.genome_file import read_genome_file
from app.runs.migrations import VERSION, StoreTooNew, columns
from app.runs.headless import run_headless
from app.runs.runner import Runner
from app.runs.store import DB_NAME, Store
from evolution.evaluation.serial import SerialEvaluator
from sim.parser import load_body
from support import REPO, scaled

FIXTURE = REPO / "tests" / "fixtures" / "store-8c37aa8.sqlite"
SMALL = load_body(REPO / "bodies" / "small.body")


def old_store(tmp_path) -> Path:
    d = tmp_path / "old"
    d.mkdir()
    shutil.copy(FIXTURE, d / DB_NAME)
    return d


WALKING_KEYS = ("best_upright_s", "best_forward_m", "elite_upright_s", "elite_forward_m", "elite_gait",
                "elite_style", "upright_style")


def without_time(gens):
    """Statistics to compare: all but the wall time and the walking and style measurements,
    which a store of 8c37aa8 never had (its generations and heads read them back as None)."""
    return [{k: v for k, v in asdict(g).items() if k != "seconds" and k not in WALKING_KEYS} for g in gens]


def test_the_fixture_is_a_store_before_schema_versions():
    db = sqlite3.connect(f"file:{FIXTURE}?mode=ro", uri=True)
    try:
        assert db.execute("PRAGMA user_version").fetchone()[0] == 0
        assert "note" in columns(db, "runs")  # the column main 8c37aa8 declared and never wrote
        assert db.execute("SELECT count(*) FROM generations").fetchone()[0] == 4
    finally:
        db.close()


def test_a_store_of_main_8c37aa8_opens_migrated_and_resumes_exactly(tmp_path):
    store = Store(old_store(tmp_path))
    try:
        assert store.migrated_from == 0
        assert store._db.execute("PRAGMA user_version").fetchone()[0] == VERSION
        assert "note" not in columns(store._db, "runs")
        runs = store.list_runs()
        assert [(r.id, r.status, r.generations_done, r.generations_target, r.variant, r.parent_run)
                for r in runs] == [(2, "stopped", 2, 4, "quant-joint", 1), (1, "finished", 2, 2, "sin", None)]
        assert store.newest_unfinished().id == 2
        rec = store.get_run(2)
        fresh_config = RunConfig.from_preset(SMALL.name, SMALL.source, "smoke", "quant-joint", 5, 4)
        assert rec.config == fresh_config  # the settings record reads back whole
        assert [(a.generation, a.index, a.action, a.applied_generation) for a in store.actions(2)] == [
            (0, 1, "veto", None), (1, 2, "favour", None)]
        old_gens = store.generations(2)
        assert [g.generation for g in old_gens] == [0, 1] and old_gens[0].best_upright_s is None

        assert run_headless(store, 2) == "finished"
        resumed = store.generations(2)
        assert [g.generation for g in resumed] == [0, 1, 2, 3]
        assert all(a.applied_generation == 2 for a in store.actions(2))
    finally:
        store.close()

    # the same run made today, uninterrupted, with the same human actions at the same time
    fresh = Store(tmp_path / "fresh")
    try:
        rid = fresh.create_run(fresh_config)
        with SerialEvaluator(fresh_config.eval_context()) as ev:
            r = Runner(fresh, rid, ev)
            r.run(2)
            r.mark(0, 1, "veto")
            r.mark(1, 2, "favour")
            r.run(2)
        # the old store was made on another machine: on a CPU with other SIMD features the
        # last bits may differ (tests/test_drift_fixture.py), so the numbers agree to 1e-9 there;
        # bit-exact resume on one machine is tests/test_cmaes.py's and test_resume's
        assert without_time(fresh.generations(rid)) == [{k: pytest.approx(v, rel=1e-9, abs=1e-12)
                                                        if isinstance(v, float) else v for k, v in g.items()}
                                                       for g in without_time(resumed)]
    finally:
        fresh.close()


def test_migrations_are_one_appended_function_each(tmp_path, monkeypatch):
    store = Store(tmp_path)
    assert store.migrated_from == 0  # a new store goes through every migration
    store.close()
    again = Store(tmp_path)
    assert again.migrated_from == VERSION  # and nothing is applied twice
    again.close()

    def _next_heads_example(db):
        db.execute("ALTER TABLE heads ADD COLUMN example TEXT")

    monkeypatch.setattr(migrations, "MIGRATIONS", migrations.MIGRATIONS + (_next_heads_example,))
    monkeypatch.setattr(migrations, "VERSION", VERSION + 1)
    grown = Store(tmp_path)
    try:
        assert grown.migrated_from == VERSION
        assert grown._db.execute("PRAGMA user_version").fetchone()[0] == VERSION + 1
        assert columns(grown._db, "heads")[-1] == "example"
        rid = grown.create_run(RunConfig.from_preset(SMALL.name, SMALL.source, "smoke", "sin", 0, 1))
        run_headless(grown, rid)
        heads = grown.heads(rid, 0)  # rows are read by column name: a new column changes nothing
        assert len(heads) == 4 and all(h.metrics["upright_s"] > 0 for h in heads)
    finally:
        grown.close()


def test_a_store_from_a_newer_evolab_is_refused(tmp_path):
    Store(tmp_path).close()
    db = sqlite3.connect(tmp_path / DB_NAME)
    db.execute(f"PRAGMA user_version = {VERSION + 1}")
    db.close()
    with pytest.raises(StoreTooNew):
        Store(tmp_path)


def test_a_failed_migration_leaves_the_store_at_the_version_it_has(tmp_path, monkeypatch):
    def _3_broken(db):
        db.execute("ALTER TABLE heads ADD COLUMN half_done TEXT")
        raise RuntimeError("interrupted")

    Store(tmp_path).close()
    monkeypatch.setattr(migrations, "MIGRATIONS", migrations.MIGRATIONS + (_3_broken,))
    monkeypatch.setattr(migrations, "VERSION", VERSION + 1)
    with pytest.raises(RuntimeError, match="interrupted"):
        Store(tmp_path)
    db = sqlite3.connect(tmp_path / DB_NAME)
    try:
        assert db.execute("PRAGMA user_version").fetchone()[0] == VERSION
        assert "half_done" not in columns(db, "heads")  # rolled back with it
    finally:
        db.close()


def test_reads_do_not_wait_behind_a_write(tmp_path):
    store = Store(tmp_path)
    try:
        rid = store.create_run(RunConfig.from_preset(SMALL.name, SMALL.source, "smoke"))
        writing, release = threading.Event(), threading.Event()

        def long_commit():
            with store.transaction() as db:
                db.execute("UPDATE runs SET status='running' WHERE id=?", (rid,))
                writing.set()
                release.wait(scaled(60))

        t = threading.Thread(target=long_commit)
        t.start()
        try:
            assert writing.wait(10)
            runs = store.list_runs()  # the writer holds the write connection's lock all along
            # the last committed state, read while the writer still waits for ``release``: a read
            # queued behind the writer would return only after its commit ("running")
            assert runs[0].status == "created" and t.is_alive() and not release.is_set()
        finally:
            release.set()
            t.join()
        assert store.list_runs()[0].status == "running"
    finally:
        store.close()


def test_the_run_config_has_one_dict_form():
    cfg = RunConfig.from_preset(SMALL.name, SMALL.source, "smoke", "qual-joint", 12, 7, "ga")
    d = cfg.to_dict()
    assert RunConfig.from_dict(json.loads(json.dumps(d))) == cfg
    assert set(d) == {"body_name", "body_text", "variant", "preset", "seed", "evolution", "physics", "controller",
                      "fitness", "record_every"}
    assert cfg.settings() == {k: d[k] for k in ("evolution", "physics", "controller", "fitness", "record_every")}
    with pytest.raises(ValueError, match="unknown run settings: colour"):
        RunConfig.from_dict({**d, "colour": "red"})
    with pytest.raises(ValueError, match="unknown physics settings"):
        RunConfig.from_dict({**d, "physics": {**d["physics"], "warp": 9}})
    for bad in (-1, 2**63, 1.5, True):
        with pytest.raises(ValueError, match="seed"):
            RunConfig.from_preset(SMALL.name, SMALL.source, "smoke", seed=bad)


def test_a_genome_file_of_format_1_still_reads(tmp_path):
    import base64

    cfg = RunConfig.from_preset(SMALL.name, SMALL.source, "smoke", "quant-vector")
    genome = np.linspace(-1, 1, 11)
    old = {"format": "evolab-genome/1", "run_id": 3, "generation": 1, "index": 2, "body_name": "small",
           "body_text": SMALL.source, "variant": "quant-vector", "physics": asdict(cfg.physics),
           "controller": asdict(cfg.controller), "fitness_rule": asdict(cfg.fitness), "fitness": 0.5,
           "outcome": "dropped", "steps": 80, "prev_best": 0.25, "genome_length": 11, "genome_dtype": "<f8",
           "genome_b64": base64.b64encode(genome.astype("<f8").tobytes()).decode()}
    path = tmp_path / "old.json"
    path.write_text(json.dumps(old))
    gf = read_genome_file(str(path))
    assert np.array_equal(gf.genome, genome) and gf.variant == "quant-vector" and gf.physics == cfg.physics
    assert (gf.fitness_rule, gf.prev_best, gf.generation, gf.index) == (cfg.fitness, 0.25, 1, 2)
    again = tmp_path / "new.json"
    again.write_text(gf.to_json())
    back = read_genome_file(str(again))
    assert json.loads(again.read_text())["format"] == "evolab-genome/2"
    assert back.config == gf.config and np.array_equal(back.genome, genome)


def test_an_old_stores_latest_checkpoint_moves_into_the_per_generation_table(tmp_path):
    """Migration 6: ``checkpoints`` (latest generation only) becomes ``strategy_states`` (one
    zlib-compressed state per generation); the latest state reads back unchanged, and the
    generations stored before have none (a fork of them needs a seed)."""
    from app.runs.fork import fork_run

    raw = sqlite3.connect(f"file:{FIXTURE}?mode=ro", uri=True)
    try:
        (g, text), = raw.execute("SELECT generation, state FROM checkpoints WHERE run_id=2").fetchall()
    finally:
        raw.close()
    store = Store(old_store(tmp_path))
    try:
        tables = {r[0] for r in store._db.execute("SELECT name FROM sqlite_master WHERE type='table'")}
        assert "checkpoints" not in tables and "strategy_states" in tables
        assert store.checkpoint(2) == (g, json.loads(text)) and store.checkpoint(2, g) == (g, json.loads(text))
        assert store.checkpoint(2, g - 1) is None and len(store.checkpoint_sizes(2)) == 1
        with pytest.raises(ValueError, match="fork it with --seed"):
            fork_run(store, 2, g - 1)
        # a trajectory stored before migration 7 has no hash: verify then compares frames alone
        assert store.elite_trajectory(2, g).hash is None and store.elite_trajectory(2, g).platform is None
    finally:
        store.close()

"""The SQLite store of runs (stdlib ``sqlite3``, WAL): everything a run needs to be explained,
replayed and resumed.

One file, ``<data>/evolab.sqlite``. Per run: settings, body text, seed, code version;
per generation: statistics, every head's genome and evaluation, the elite's recorded
trajectory; the latest generation's head trajectories (for the lab's scene); the
checkpoint to resume from (RNG state, pending human marks); every human action.

A generation is committed in one transaction (:meth:`Store.commit_generation`), so after a
``kill -9`` at any moment the store holds whole generations only, and the checkpoint is
that of the last of them.
"""

from __future__ import annotations

import json
import os
import sqlite3
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from evolution.fitness import Outcome
from evolution.individual import Evaluation, Individual
from sim.measure import Gait

DB_NAME = "evolab.sqlite"

SCHEMA = """
CREATE TABLE IF NOT EXISTS runs (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    created REAL NOT NULL,
    updated REAL NOT NULL,
    status TEXT NOT NULL,
    body_name TEXT NOT NULL,
    body_text TEXT NOT NULL,
    variant TEXT NOT NULL,
    preset TEXT NOT NULL,
    seed INTEGER NOT NULL,
    settings TEXT NOT NULL,
    code_version TEXT NOT NULL,
    generations_target INTEGER NOT NULL,
    generations_done INTEGER NOT NULL DEFAULT 0,
    null_fitness REAL,
    parent_run INTEGER,
    owner_pid INTEGER,
    note TEXT
);
CREATE TABLE IF NOT EXISTS generations (
    run_id INTEGER NOT NULL,
    generation INTEGER NOT NULL,
    stats TEXT NOT NULL,
    PRIMARY KEY (run_id, generation)
);
CREATE TABLE IF NOT EXISTS genomes (
    key TEXT PRIMARY KEY,
    length INTEGER NOT NULL,
    data BLOB NOT NULL
);
CREATE TABLE IF NOT EXISTS heads (
    run_id INTEGER NOT NULL,
    generation INTEGER NOT NULL,
    idx INTEGER NOT NULL,
    origin TEXT NOT NULL,
    genome_key TEXT NOT NULL,
    fitness REAL NOT NULL,
    outcome TEXT NOT NULL,
    steps INTEGER NOT NULL,
    wall_seconds REAL NOT NULL,
    prev_best REAL,
    metrics TEXT,                  -- JSON: upright_s, forward_m, gait (NULL in older stores)
    PRIMARY KEY (run_id, generation, idx)
);
CREATE TABLE IF NOT EXISTS trajectories (
    run_id INTEGER NOT NULL,
    generation INTEGER NOT NULL,
    idx INTEGER NOT NULL,
    kind TEXT NOT NULL,            -- 'elite' (kept) or 'head' (latest generation only)
    frame_dt REAL NOT NULL,
    shape TEXT NOT NULL,
    frames BLOB NOT NULL,
    PRIMARY KEY (run_id, generation, idx, kind)
);
CREATE TABLE IF NOT EXISTS checkpoints (
    run_id INTEGER PRIMARY KEY,
    generation INTEGER NOT NULL,
    state TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS actions (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    run_id INTEGER NOT NULL,
    generation INTEGER NOT NULL,
    idx INTEGER NOT NULL,
    action TEXT NOT NULL,
    created REAL NOT NULL,
    applied_generation INTEGER
);
"""

UNFINISHED = ("running", "paused", "stopped", "created")


@dataclass
class RunRecord:
    id: int
    created: float
    updated: float
    status: str
    body_name: str
    body_text: str
    variant: str
    preset: str
    seed: int
    settings: dict
    code_version: str
    generations_target: int
    generations_done: int
    null_fitness: float | None
    parent_run: int | None
    owner_pid: int | None
    note: str | None

    def summary(self) -> dict:
        return {
            "id": self.id,
            "status": self.status,
            "generations_done": self.generations_done,
            "generations_target": self.generations_target,
            "body": self.body_name,
            "variant": self.variant,
            "preset": self.preset,
            "seed": self.seed,
            "created": self.created,
            "updated": self.updated,
            "parent_run": self.parent_run,
            "null_fitness": self.null_fitness,
        }


def encode_frames(frames: np.ndarray) -> tuple[str, bytes]:
    f = np.ascontiguousarray(frames, dtype=np.float32)
    return json.dumps(list(f.shape)), f.tobytes()


def decode_frames(shape: str, blob: bytes) -> np.ndarray:
    return np.frombuffer(blob, dtype=np.float32).reshape(json.loads(shape)).copy()


class Store:
    """Thread-safe access to one data directory's database (one connection, one lock)."""

    def __init__(self, data_dir: str | os.PathLike):
        self.dir = Path(data_dir)
        self.dir.mkdir(parents=True, exist_ok=True)
        self.path = self.dir / DB_NAME
        self._lock = threading.RLock()
        self._db = sqlite3.connect(self.path, check_same_thread=False, isolation_level=None, timeout=30)
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.execute("PRAGMA synchronous=NORMAL")
        self._db.execute("PRAGMA foreign_keys=ON")
        with self._lock:
            self._db.executescript(SCHEMA)
            cols = {r[1] for r in self._db.execute("PRAGMA table_info(heads)")}
            if "metrics" not in cols:  # a store written before per-evaluation metrics
                self._db.execute("ALTER TABLE heads ADD COLUMN metrics TEXT")

    def close(self) -> None:
        with self._lock:
            self._db.close()

    # ---- low level ----------------------------------------------------------------
    def _q(self, sql: str, args=()) -> list[sqlite3.Row]:
        with self._lock:
            cur = self._db.execute(sql, args)
            return cur.fetchall()

    class _Tx:
        def __init__(self, store):
            self.store = store

        def __enter__(self):
            self.store._lock.acquire()
            self.store._db.execute("BEGIN IMMEDIATE")
            return self.store._db

        def __exit__(self, exc_type, exc, tb):
            try:
                self.store._db.execute("COMMIT" if exc_type is None else "ROLLBACK")
            finally:
                self.store._lock.release()
            return False

    def transaction(self):
        return Store._Tx(self)

    # ---- runs -----------------------------------------------------------------------
    def create_run(
        self,
        *,
        body_name: str,
        body_text: str,
        variant: str,
        preset: str,
        seed: int,
        settings: dict,
        code_version: str,
        generations_target: int,
        parent_run: int | None = None,
    ) -> int:
        now = time.time()
        with self.transaction() as db:
            cur = db.execute(
                "INSERT INTO runs (created, updated, status, body_name, body_text, variant, preset, seed,"
                " settings, code_version, generations_target, parent_run) VALUES (?,?,?,?,?,?,?,?,?,?,?,?)",
                (now, now, "created", body_name, body_text, variant, preset, seed, json.dumps(settings),
                 code_version, generations_target, parent_run),
            )
            return int(cur.lastrowid)

    _RUN_COLS = (
        "id, created, updated, status, body_name, body_text, variant, preset, seed, settings, code_version,"
        " generations_target, generations_done, null_fitness, parent_run, owner_pid, note"
    )

    def _run(self, row) -> RunRecord:
        r = list(row)
        r[9] = json.loads(r[9])
        return RunRecord(*r)

    def get_run(self, run_id: int) -> RunRecord | None:
        rows = self._q(f"SELECT {self._RUN_COLS} FROM runs WHERE id=?", (run_id,))
        return self._run(rows[0]) if rows else None

    def list_runs(self) -> list[RunRecord]:
        """Newest first."""
        return [self._run(r) for r in self._q(f"SELECT {self._RUN_COLS} FROM runs ORDER BY id DESC")]

    def newest_unfinished(self) -> RunRecord | None:
        for r in self.list_runs():
            if r.status in UNFINISHED and r.generations_done < r.generations_target:
                return r
        return None

    def set_status(self, run_id: int, status: str, owner_pid: int | None = None, note: str | None = None) -> None:
        with self.transaction() as db:
            db.execute(
                "UPDATE runs SET status=?, updated=?, owner_pid=?, note=COALESCE(?, note) WHERE id=?",
                (status, time.time(), owner_pid, note, run_id),
            )

    def set_target(self, run_id: int, target: int) -> None:
        with self.transaction() as db:
            db.execute("UPDATE runs SET generations_target=?, updated=? WHERE id=?", (target, time.time(), run_id))

    def set_null_fitness(self, run_id: int, value: float) -> None:
        with self.transaction() as db:
            db.execute("UPDATE runs SET null_fitness=? WHERE id=?", (value, run_id))

    # ---- generations ------------------------------------------------------------------
    def commit_generation(
        self,
        run_id: int,
        generation: int,
        stats: dict,
        heads: list[Individual],
        elite_index: int,
        checkpoint: dict,
        applied_actions: list[int] = (),
    ) -> None:
        """Everything about one completed generation, atomically."""
        with self.transaction() as db:
            db.execute(
                "INSERT INTO generations (run_id, generation, stats) VALUES (?,?,?)",
                (run_id, generation, json.dumps(stats)),
            )
            for i, h in enumerate(heads):
                ev = h.evaluation
                g = np.ascontiguousarray(h.genome, dtype=np.float64)
                db.execute(
                    "INSERT OR IGNORE INTO genomes (key, length, data) VALUES (?,?,?)",
                    (h.key, g.shape[0], g.tobytes()),
                )
                db.execute(
                    "INSERT INTO heads (run_id, generation, idx, origin, genome_key, fitness, outcome, steps,"
                    " wall_seconds, prev_best, metrics) VALUES (?,?,?,?,?,?,?,?,?,?,?)",
                    (run_id, generation, i, h.origin, h.key, ev.fitness, ev.outcome.value, ev.steps,
                     ev.wall_seconds, ev.prev_best, json.dumps(ev.metrics())),
                )
            db.execute("DELETE FROM trajectories WHERE run_id=? AND kind='head'", (run_id,))
            for i, h in enumerate(heads):
                ev = h.evaluation
                if ev.frames is None:
                    continue
                shape, blob = encode_frames(ev.frames)
                kinds = ["head"] + (["elite"] if i == elite_index else [])
                for kind in kinds:
                    db.execute(
                        "INSERT INTO trajectories (run_id, generation, idx, kind, frame_dt, shape, frames)"
                        " VALUES (?,?,?,?,?,?,?)",
                        (run_id, generation, i, kind, ev.frame_dt, shape, blob),
                    )
            db.execute(
                "INSERT OR REPLACE INTO checkpoints (run_id, generation, state) VALUES (?,?,?)",
                (run_id, generation, json.dumps(checkpoint)),
            )
            for aid in applied_actions:
                db.execute("UPDATE actions SET applied_generation=? WHERE id=?", (generation, aid))
            db.execute(
                "UPDATE runs SET generations_done=?, updated=? WHERE id=?", (generation + 1, time.time(), run_id)
            )

    def generations(self, run_id: int) -> list[dict]:
        rows = self._q("SELECT generation, stats FROM generations WHERE run_id=? ORDER BY generation", (run_id,))
        return [{"generation": g, **json.loads(s)} for g, s in rows]

    def checkpoint(self, run_id: int) -> tuple[int, dict] | None:
        rows = self._q("SELECT generation, state FROM checkpoints WHERE run_id=?", (run_id,))
        return (rows[0][0], json.loads(rows[0][1])) if rows else None

    def heads(self, run_id: int, generation: int, with_genomes: bool = True) -> list[dict]:
        rows = self._q(
            "SELECT h.idx, h.origin, h.genome_key, h.fitness, h.outcome, h.steps, h.wall_seconds, h.prev_best,"
            " h.metrics," + (" g.data" if with_genomes else " NULL")
            + " FROM heads h JOIN genomes g ON g.key = h.genome_key"
            " WHERE h.run_id=? AND h.generation=? ORDER BY h.idx",
            (run_id, generation),
        )
        out = []
        for idx, origin, key, fit, outcome, steps, wall, prev, metrics, data in rows:
            d = {
                "index": idx,
                "origin": origin,
                "genome_key": key,
                "fitness": fit,
                "outcome": outcome,
                "steps": steps,
                "wall_seconds": wall,
                "prev_best": prev,
                "metrics": json.loads(metrics) if metrics else None,  # upright_s, forward_m, gait
            }
            if with_genomes:
                d["genome"] = np.frombuffer(data, dtype=np.float64).copy()
            out.append(d)
        return out

    def head_individuals(self, run_id: int, generation: int) -> list[Individual]:
        """The heads of a stored generation as Individuals (frames attached where stored)."""
        frames = {
            idx: (dt, decode_frames(shape, blob))
            for idx, dt, shape, blob in self._q(
                "SELECT idx, frame_dt, shape, frames FROM trajectories WHERE run_id=? AND generation=? AND kind='head'",
                (run_id, generation),
            )
        }
        out = []
        for d in self.heads(run_id, generation):
            dt, fr = frames.get(d["index"], (0.0, None))
            m = d["metrics"] or {}
            ev = Evaluation(d["fitness"], Outcome(d["outcome"]), d["steps"], d["wall_seconds"], d["prev_best"], fr, dt,
                            upright_s=m.get("upright_s", 0.0), forward_m=m.get("forward_m", 0.0),
                            gait=Gait.from_dict(m.get("gait")))
            out.append(Individual(d["genome"], ev, d["origin"]))
        return out

    def trajectory(self, run_id: int, generation: int, idx: int | None = None, kind: str = "elite"):
        """(index, frame_dt, frames) of a stored trajectory, or None."""
        if idx is None:
            rows = self._q(
                "SELECT idx, frame_dt, shape, frames FROM trajectories WHERE run_id=? AND generation=? AND kind=?",
                (run_id, generation, kind),
            )
        else:
            rows = self._q(
                "SELECT idx, frame_dt, shape, frames FROM trajectories"
                " WHERE run_id=? AND generation=? AND kind=? AND idx=?",
                (run_id, generation, kind, idx),
            )
        if not rows:
            return None
        idx, dt, shape, blob = rows[0]
        return idx, dt, decode_frames(shape, blob)

    # ---- human actions ----------------------------------------------------------------
    def add_action(self, run_id: int, generation: int, idx: int, action: str) -> int:
        with self.transaction() as db:
            cur = db.execute(
                "INSERT INTO actions (run_id, generation, idx, action, created) VALUES (?,?,?,?,?)",
                (run_id, generation, idx, action, time.time()),
            )
            return int(cur.lastrowid)

    def actions(self, run_id: int) -> list[dict]:
        rows = self._q(
            "SELECT id, generation, idx, action, created, applied_generation FROM actions WHERE run_id=? ORDER BY id",
            (run_id,),
        )
        return [
            {"id": a, "generation": g, "index": i, "action": act, "created": c, "applied_generation": ap}
            for a, g, i, act, c, ap in rows
        ]

"""The run store: one SQLite database per data directory (``DIR/evolab.sqlite``, WAL).

Per run: its :class:`~app.runs.config.RunConfig` (body text, settings, seed), the code
version, its status; per completed generation, in ONE transaction: the statistics, every
head's genome and evaluation, the elite's recorded trajectory (kept, with its hash and the
platform that stored it), the heads' trajectories (latest generation only), the checkpoint
(the strategy state, RNG included: kept for every generation, zlib-compressed, so a fork
from any generation continues exactly) and the human actions it applied. After a kill at any moment the store holds whole generations only.

Two connections: writes go through one read-write connection (one lock); reads through
their own read-only connection, so a query never waits behind a generation's commit (WAL
lets a reader see the last committed state while a writer commits). Rows are mapped by
column name into the frozen records of :mod:`app.runs.records`. The schema is versioned:
:mod:`app.runs.migrations`.

The file is the store. A new one is made whole in a temporary file and moved into place, so
``evolab.sqlite`` is never a half-made store; a file that is not a store is refused before
anything writes to it (:func:`app.runs.datadir.check_database`). :meth:`Store.close`
checkpoints the WAL into the database file (``wal_checkpoint(TRUNCATE)``): after a clean
stop the ``.sqlite`` file alone holds every commit; after a kill the next open recovers the
WAL as SQLite does. ``synchronous=FULL``: every commit is on disk (the WAL synced) when it
returns, so a completed generation survives a power loss, not only a crash of evolab.
"""

from __future__ import annotations

import json
import os
import sqlite3
import threading
import time
import zlib
from contextlib import contextmanager
from pathlib import Path
from urllib.parse import quote

import numpy as np

from evolution.evaluation.fitness import Outcome
from evolution.individual import Evaluation, Individual
from sim.measure import Gait, Style

from .config import IDENTITY_KEYS, RunConfig
from .datadir import check_database, creating, prepare, side_files
from .migrations import compress_state, migrate
from .records import ActionRecord, GenerationStats, HeadRecord, PreferenceRecord, RunRecord, RunSummary, Trajectory
from .version import code_version, platform_fingerprint

DB_NAME = "evolab.sqlite"
SYNCHRONOUS = "FULL"


def encode_frames(frames: np.ndarray) -> tuple[str, bytes]:
    f = np.ascontiguousarray(frames, dtype=np.float32)
    return json.dumps(list(f.shape)), f.tobytes()


def decode_frames(shape: str, blob: bytes) -> np.ndarray:
    return np.frombuffer(blob, dtype=np.float32).reshape(json.loads(shape)).copy()


def _connect(target: str, uri: bool = False) -> sqlite3.Connection:
    db = sqlite3.connect(target, uri=uri, check_same_thread=False, isolation_level=None, timeout=30)
    db.row_factory = sqlite3.Row
    return db


def _create(path: Path) -> None:
    """A new, empty store at ``path`` (missing or 0 bytes): the schema made in a temporary
    file beside it, checkpointed, synced, then moved into place (callers hold
    :func:`~app.runs.datadir.creating`, so any other temporary file there is a dead one's)."""
    for stale in path.parent.glob(f".{path.name}.new-*"):
        stale.unlink(missing_ok=True)
    tmp = path.with_name(f".{path.name}.new-{os.getpid()}")
    db = _connect(str(tmp))
    try:
        db.execute("PRAGMA journal_mode=WAL")
        migrate(db)
        db.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    finally:
        db.close()  # the last connection: SQLite removes its -wal and -shm
    for side in side_files(tmp):
        side.unlink(missing_ok=True)
    fd = os.open(tmp, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
    os.replace(tmp, path)
    fd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


class Store:
    """Thread-safe access to one data directory's database (a context manager: closed on leaving)."""

    def __init__(self, data_dir: str | os.PathLike):
        self.dir = prepare(data_dir)  # a file, unwritable, read-only: DataDirError, one line
        self.path = self.dir / DB_NAME
        created = False
        if not check_database(self.path):  # not a store, or a newer one: DataDirError, one line, untouched
            with creating(self.dir):
                if not check_database(self.path):  # still none: another process did not make it meanwhile
                    _create(self.path)
                    created = True
        self._whole: bool | None = None  # after close: whether the file alone is the store
        self._lock = threading.RLock()  # the write connection
        self._read_lock = threading.Lock()  # the read connection
        self._db = _connect(str(self.path))
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.execute(f"PRAGMA synchronous={SYNCHRONOUS}")
        self._db.execute("PRAGMA foreign_keys=ON")
        with self._lock:
            self.migrated_from = 0 if created else migrate(self._db)
        self._reader = _connect(f"file:{quote(str(self.path.resolve()))}?mode=ro", uri=True)

    def close(self) -> bool:
        """Checkpoint the WAL into the database file and close; True if the file alone now
        holds the whole store (False if another process kept a read open on it for longer
        than the busy timeout, 30 s: then the last one to close checkpoints). Closing twice
        is closing once."""
        with self._read_lock:
            self._reader.close()
        with self._lock:
            if self._whole is None:
                try:
                    self._whole = not self._db.execute("PRAGMA wal_checkpoint(TRUNCATE)").fetchone()[0]
                except sqlite3.Error:  # e.g. the disk is full: the WAL stays, the next open recovers it
                    self._whole = False
                self._db.close()
            return self._whole

    def __enter__(self) -> "Store":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ---- low level ------------------------------------------------------------------
    @contextmanager
    def _reading(self):
        """One consistent snapshot on the read-only connection."""
        with self._read_lock:
            self._reader.execute("BEGIN")
            try:
                yield self._reader
            finally:
                self._reader.execute("COMMIT")

    def _q(self, sql: str, args=()) -> list[sqlite3.Row]:
        with self._reading() as db:
            return db.execute(sql, args).fetchall()

    @contextmanager
    def transaction(self):
        with self._lock:
            self._db.execute("BEGIN IMMEDIATE")
            try:
                yield self._db
            except BaseException:
                self._db.execute("ROLLBACK")
                raise
            self._db.execute("COMMIT")

    # ---- runs -------------------------------------------------------------------------
    def create_run(self, config: RunConfig, parent_run: int | None = None, parent_generation: int | None = None,
                   fork: dict | None = None) -> int:
        """A new run (status ``created``), stored with the code version that creates it; a
        fork also with the parent's generation and what it kept."""
        d = config.to_dict()
        ident = [d[k] for k in IDENTITY_KEYS]
        now = time.time()
        with self.transaction() as db:
            cur = db.execute(
                f"INSERT INTO runs (created, updated, status, {', '.join(IDENTITY_KEYS)}, settings, code_version,"
                " generations_target, parent_run, parent_generation, fork, platform) VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?,?,?)",
                (now, now, "created", *ident, json.dumps(config.settings()), code_version(),
                 config.evolution.generations, parent_run, parent_generation,
                 None if fork is None else json.dumps(fork), json.dumps(platform_fingerprint())),
            )
            return int(cur.lastrowid)

    @staticmethod
    def _record(r: sqlite3.Row) -> RunRecord:
        config = RunConfig.from_dict({**{k: r[k] for k in IDENTITY_KEYS}, **json.loads(r["settings"])})
        return RunRecord(r["id"], r["created"], r["updated"], r["status"], config, r["code_version"],
                         r["generations_target"], r["generations_done"], r["null_fitness"], r["parent_run"],
                         r["owner_pid"], r["parent_generation"], json.loads(r["fork"]) if r["fork"] else None,
                         json.loads(r["platform"]) if r["platform"] else None)

    @staticmethod
    def _summary(r: sqlite3.Row) -> RunSummary:
        return RunSummary(r["id"], r["status"], r["generations_done"], r["generations_target"], r["body_name"],
                          r["variant"], r["preset"], r["seed"], r["created"], r["updated"], r["parent_run"],
                          r["null_fitness"], r["parent_generation"])

    def get_run(self, run_id: int) -> RunRecord | None:
        rows = self._q("SELECT * FROM runs WHERE id=?", (run_id,))
        return self._record(rows[0]) if rows else None

    def run_summary(self, run_id: int) -> RunSummary | None:
        rows = self._q("SELECT * FROM runs WHERE id=?", (run_id,))
        return self._summary(rows[0]) if rows else None

    def list_runs(self) -> list[RunSummary]:
        """Newest first."""
        return [self._summary(r) for r in self._q("SELECT * FROM runs ORDER BY id DESC")]

    def body_names(self) -> list[str]:
        """Every stored run's body name, once each."""
        return [r[0] for r in self._q("SELECT DISTINCT body_name FROM runs")]

    def run_overview(self) -> list[tuple[RunSummary, str, float | None]]:
        """(summary, model, best fitness of any generation or None) of every run, newest
        first: the run browser's rows in two queries, whatever the number of runs."""
        best = dict(self._q("SELECT run_id, MAX(json_extract(stats, '$.best')) FROM generations GROUP BY run_id"))
        return [(self._summary(r), self._record(r).config.evolution.model, best.get(r["id"]))
                for r in self._q("SELECT * FROM runs ORDER BY id DESC")]

    def newest_unfinished(self) -> RunSummary | None:
        return next((r for r in self.list_runs() if r.unfinished), None)

    def set_status(self, run_id: int, status: str, owner_pid: int | None = None) -> None:
        with self.transaction() as db:
            db.execute("UPDATE runs SET status=?, updated=?, owner_pid=? WHERE id=?",
                       (status, time.time(), owner_pid, run_id))

    def set_target(self, run_id: int, target: int) -> None:
        with self.transaction() as db:
            db.execute("UPDATE runs SET generations_target=?, updated=? WHERE id=?", (target, time.time(), run_id))

    def set_null_fitness(self, run_id: int, value: float) -> None:
        with self.transaction() as db:
            db.execute("UPDATE runs SET null_fitness=? WHERE id=?", (value, run_id))

    # ---- generations --------------------------------------------------------------------
    def commit_generation(
        self,
        run_id: int,
        stats: GenerationStats,
        heads: list[Individual],
        elite_index: int,
        checkpoint: dict,
        applied_actions: list[int] = (),
        lineage: list[dict] | None = None,
        applied_preferences: list[int] = (),
    ) -> None:
        """Everything about one completed generation, atomically (``lineage``: each head's
        origin, :meth:`evolution.lineage.Origin.to_dict`)."""
        generation = stats.generation
        record = stats.to_dict()
        del record["generation"]
        with self.transaction() as db:
            db.execute("INSERT INTO generations (run_id, generation, stats) VALUES (?,?,?)",
                       (run_id, generation, json.dumps(record)))
            for i, h in enumerate(heads):
                ev = h.evaluation
                g = np.ascontiguousarray(h.genome, dtype=np.float64)
                db.execute("INSERT OR IGNORE INTO genomes (key, length, data) VALUES (?,?,?)",
                           (h.key, g.shape[0], g.tobytes()))
                db.execute(
                    "INSERT INTO heads (run_id, generation, idx, origin, genome_key, fitness, outcome, steps,"
                    " wall_seconds, prev_best, metrics, lineage, style) VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?)",
                    (run_id, generation, i, h.origin, h.key, ev.fitness, ev.outcome.value, ev.steps,
                     ev.wall_seconds, ev.prev_best, json.dumps(ev.metrics()),
                     None if lineage is None else json.dumps(lineage[i]),
                     None if ev.style is None else json.dumps(ev.style.to_dict())),
                )
            db.execute("DELETE FROM trajectories WHERE run_id=? AND kind='head'", (run_id,))
            platform = json.dumps(platform_fingerprint())
            for i, h in enumerate(heads):
                ev = h.evaluation
                if ev.frames is None:
                    continue
                shape, blob = encode_frames(ev.frames)
                for kind in ["head"] + (["elite"] if i == elite_index else []):
                    db.execute(
                        "INSERT INTO trajectories (run_id, generation, idx, kind, frame_dt, shape, frames, hash,"
                        " platform) VALUES (?,?,?,?,?,?,?,?,?)",
                        (run_id, generation, i, kind, ev.frame_dt, shape, blob, ev.trajectory_hash, platform),
                    )
            db.execute("INSERT OR REPLACE INTO strategy_states (run_id, generation, state) VALUES (?,?,?)",
                       (run_id, generation, compress_state(json.dumps(checkpoint))))
            for aid in applied_actions:
                db.execute("UPDATE actions SET applied_generation=? WHERE id=?", (generation, aid))
            for pid in applied_preferences:
                db.execute("UPDATE preferences SET applied_generation=? WHERE id=?", (generation, pid))
            db.execute("UPDATE runs SET generations_done=?, updated=? WHERE id=?",
                       (generation + 1, time.time(), run_id))

    def generations(self, run_id: int) -> list[GenerationStats]:
        rows = self._q("SELECT generation, stats FROM generations WHERE run_id=? ORDER BY generation", (run_id,))
        return [GenerationStats.from_dict({"generation": r["generation"], **json.loads(r["stats"])}) for r in rows]

    def checkpoint(self, run_id: int, generation: int | None = None) -> tuple[int, dict] | None:
        """(generation, strategy state) after the run's latest completed generation (resume),
        or after ``generation`` (a fork from it); None if not stored."""
        if generation is None:
            rows = self._q("SELECT generation, state FROM strategy_states WHERE run_id=?"
                           " ORDER BY generation DESC LIMIT 1", (run_id,))
        else:
            rows = self._q("SELECT generation, state FROM strategy_states WHERE run_id=? AND generation=?",
                           (run_id, generation))
        return (rows[0]["generation"], json.loads(zlib.decompress(rows[0]["state"]))) if rows else None

    def checkpoint_sizes(self, run_id: int) -> list[int]:
        """Stored (compressed) bytes of each generation's checkpoint, in generation order."""
        return [r[0] for r in self._q("SELECT length(state) FROM strategy_states WHERE run_id=? ORDER BY generation",
                                      (run_id,))]

    _HEAD_SQL = ("SELECT h.idx, h.origin, h.genome_key, h.fitness, h.outcome, h.steps, h.wall_seconds, h.prev_best,"
                 " h.metrics, h.lineage, h.style{} FROM heads h{} WHERE h.run_id=? AND h.generation=? ORDER BY h.idx")

    @staticmethod
    def _head(r: sqlite3.Row, with_genome: bool) -> HeadRecord:
        genome = np.frombuffer(r["data"], dtype=np.float64).copy() if with_genome else None
        metrics = json.loads(r["metrics"]) if r["metrics"] else None
        lineage = json.loads(r["lineage"]) if r["lineage"] else None
        style = json.loads(r["style"]) if r["style"] else None
        return HeadRecord(r["idx"], r["origin"], r["genome_key"], r["fitness"], r["outcome"], r["steps"],
                          r["wall_seconds"], r["prev_best"], genome, metrics, lineage, style)

    def find_head(self, run_id: int, genome_key: str, before: int) -> tuple[int, int] | None:
        """(generation, index) of the newest stored head of a run before generation
        ``before`` with this genome, or None."""
        rows = self._q("SELECT generation, idx FROM heads WHERE run_id=? AND genome_key=? AND generation<?"
                       " ORDER BY generation DESC, idx LIMIT 1", (run_id, genome_key, before))
        return (rows[0]["generation"], rows[0]["idx"]) if rows else None

    def heads(self, run_id: int, generation: int, with_genomes: bool = True) -> list[HeadRecord]:
        sql = (self._HEAD_SQL.format(", g.data", " JOIN genomes g ON g.key = h.genome_key") if with_genomes
               else self._HEAD_SQL.format("", ""))
        return [self._head(r, with_genomes) for r in self._q(sql, (run_id, generation))]

    def head_individuals(self, run_id: int, generation: int, frames: bool = True) -> list[Individual]:
        """The heads of a stored generation as Individuals (with ``frames``, their replays
        attached where stored; without, only genomes and evaluations are read)."""
        with self._reading() as db:
            frames = {
                r["idx"]: (r["frame_dt"], decode_frames(r["shape"], r["frames"]), r["hash"])
                for r in db.execute("SELECT idx, frame_dt, shape, frames, hash FROM trajectories"
                                    " WHERE run_id=? AND generation=? AND kind='head'", (run_id, generation))
            } if frames else {}
            sql = self._HEAD_SQL.format(", g.data", " JOIN genomes g ON g.key = h.genome_key")
            heads = [self._head(r, True) for r in db.execute(sql, (run_id, generation))]
        out = []
        for h in heads:
            dt, fr, digest = frames.get(h.index, (0.0, None, None))
            m = h.metrics or {}
            ev = Evaluation(h.fitness, Outcome(h.outcome), h.steps, h.wall_seconds, h.prev_best, fr, dt,
                            upright_s=m.get("upright_s", 0.0), forward_m=m.get("forward_m", 0.0),
                            gait=Gait.from_dict(m.get("gait")), trajectory_hash=digest,
                            style=Style.from_dict(h.style), pushes=stored_pushes(m))
            out.append(Individual(h.genome, ev, h.origin))
        return out

    def elite_trajectory(self, run_id: int, generation: int) -> Trajectory | None:
        """A generation's stored elite trajectory (kept for every generation), or None."""
        rows = self._q("SELECT idx, frame_dt, shape, frames, hash, platform FROM trajectories"
                       " WHERE run_id=? AND generation=? AND kind='elite'", (run_id, generation))
        if not rows:
            return None
        r = rows[0]
        return Trajectory(r["idx"], r["frame_dt"], decode_frames(r["shape"], r["frames"]), r["hash"],
                          json.loads(r["platform"]) if r["platform"] else None)

    # ---- human actions ------------------------------------------------------------------
    def add_action(self, run_id: int, generation: int, idx: int, action: str) -> int:
        with self.transaction() as db:
            cur = db.execute("INSERT INTO actions (run_id, generation, idx, action, created) VALUES (?,?,?,?,?)",
                             (run_id, generation, idx, action, time.time()))
            return int(cur.lastrowid)

    def add_preference(self, run_id: int, generation: int, better: int, worse: int, same: bool) -> int:
        with self.transaction() as db:
            cur = db.execute("INSERT INTO preferences (run_id, generation, better_idx, worse_idx, same, created)"
                             " VALUES (?,?,?,?,?,?)", (run_id, generation, better, worse, int(same), time.time()))
            return int(cur.lastrowid)

    def preferences(self, run_id: int) -> list[PreferenceRecord]:
        rows = self._q("SELECT id, generation, better_idx, worse_idx, same, created, applied_generation"
                       " FROM preferences WHERE run_id=? ORDER BY id", (run_id,))
        return [PreferenceRecord(r["id"], r["generation"], r["better_idx"], r["worse_idx"], bool(r["same"]),
                                 r["created"], r["applied_generation"]) for r in rows]

    def actions(self, run_id: int) -> list[ActionRecord]:
        rows = self._q("SELECT id, generation, idx, action, created, applied_generation FROM actions"
                       " WHERE run_id=? ORDER BY id", (run_id,))
        return [ActionRecord(r["id"], r["generation"], r["idx"], r["action"], r["created"], r["applied_generation"])
                for r in rows]


def stored_pushes(metrics: dict | None) -> tuple[tuple[float, float, float], ...]:
    """The training pushes a stored evaluation ran with (its ``metrics``' ``pushes``; ``()``
    without: every run without training pushes, and those stored before they existed)."""
    return tuple((float(t), float(dv), float(a)) for t, dv, a in (metrics or {}).get("pushes", ()))

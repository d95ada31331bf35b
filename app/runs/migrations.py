"""The store's schema as an ordered list of migrations (SQLite ``PRAGMA user_version``).

A database at version *v* has had ``MIGRATIONS[:v]`` applied; opening it applies the rest,
each in its own transaction together with the new version number, so a crash leaves the
store at a version it really has. Version 0 is also what every store written before this
list existed reports (main 8c37aa8 and older): their tables are exactly migration 1's,
which creates them only if they do not exist.

To change the schema, append one function ``def _N_what(db): ...`` to ``MIGRATIONS`` (never
edit or reorder a released one), e.g. a nullable JSON column::

    def _3_heads_metrics(db):
        db.execute("ALTER TABLE heads ADD COLUMN metrics TEXT")

A store whose version is newer than this list is refused (``StoreTooNew``) rather than
written by code that does not know its tables.
"""

from __future__ import annotations

import sqlite3
import zlib
from typing import Callable

from .errors import UserError


class StoreTooNew(UserError):
    """The database was written by a newer evolab (its schema version is unknown here)."""


TABLES = frozenset({"runs", "generations", "genomes", "heads", "trajectories", "actions"})
"""The tables a store has at every schema version (0 included): how a store is told from
another program's SQLite file."""


def columns(db: sqlite3.Connection, table: str) -> list[str]:
    return [r[1] for r in db.execute(f"PRAGMA table_info({table})")]


def _script(db: sqlite3.Connection, sql: str) -> None:
    """Statement by statement (``executescript`` would commit the migration's transaction)."""
    for statement in sql.split(";\n"):
        if statement.strip():
            db.execute(statement)


def _1_initial(db: sqlite3.Connection) -> None:
    """The schema of main 8c37aa8."""
    _script(db, """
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
""")


def _2_drop_runs_note(db: sqlite3.Connection) -> None:
    """``runs.note`` was never written."""
    if "note" in columns(db, "runs"):
        db.execute("ALTER TABLE runs DROP COLUMN note")


def _3_heads_metrics(db: sqlite3.Connection) -> None:
    """Per-evaluation measurements of every head (JSON: ``upright_s``, ``forward_m``,
    ``gait``); NULL for heads stored before them."""
    if "metrics" not in columns(db, "heads"):
        db.execute("ALTER TABLE heads ADD COLUMN metrics TEXT")


def _4_runs_fork(db: sqlite3.Connection) -> None:
    """Runs as a tree: a fork's origin, the parent's generation it started from
    (``parent_run`` is migration 1's) and what it kept (JSON: ``reused_evaluations``,
    ``continues_checkpoint``, ``remap``), NULL for runs that are not forks; and the platform
    a run was created on (JSON: dartpy, numpy, python, OS, machine), NULL before."""
    have = columns(db, "runs")
    if "platform" not in have:
        db.execute("ALTER TABLE runs ADD COLUMN platform TEXT")
    if "parent_generation" not in have:
        db.execute("ALTER TABLE runs ADD COLUMN parent_generation INTEGER")
    if "fork" not in have:
        db.execute("ALTER TABLE runs ADD COLUMN fork TEXT")


def _5_heads_lineage(db: sqlite3.Connection) -> None:
    """Where every head came from (JSON: ``evolution.lineage.Origin.to_dict``);
    NULL for heads stored before, and for strategies without parents (CMA-ES)."""
    if "lineage" not in columns(db, "heads"):
        db.execute("ALTER TABLE heads ADD COLUMN lineage TEXT")


def compress_state(text: str) -> bytes:
    """A strategy state (JSON text) as stored: zlib, level 9 (:func:`_6_strategy_states`)."""
    return zlib.compress(text.encode(), 9)


def _6_strategy_states(db: sqlite3.Connection) -> None:
    """A checkpoint per completed generation (to fork from any generation and
    reproduce the parent's later ones): ``strategy_states`` keeps the strategy state (RNG
    included, JSON, zlib-compressed) of every generation; it replaces ``checkpoints``, which
    kept the latest one only (copied over)."""
    db.execute("CREATE TABLE IF NOT EXISTS strategy_states (run_id INTEGER NOT NULL, generation INTEGER NOT NULL,"
               " state BLOB NOT NULL, PRIMARY KEY (run_id, generation))")
    tables = {r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type='table'")}
    if "checkpoints" in tables:
        for run_id, generation, state in db.execute("SELECT run_id, generation, state FROM checkpoints").fetchall():
            db.execute("INSERT OR REPLACE INTO strategy_states (run_id, generation, state) VALUES (?,?,?)",
                       (run_id, generation, compress_state(state)))
        db.execute("DROP TABLE checkpoints")


def _7_trajectories_hash(db: sqlite3.Connection) -> None:
    """Drift checks: every stored trajectory keeps the hash of the
    generalised coordinates it was drawn from (:func:`sim.trajectory.trajectory_hash`) and
    the platform of the process that stored it (JSON,
    :func:`app.runs.version.platform_fingerprint`: DART version, numpy, OS, CPU); NULL before."""
    have = columns(db, "trajectories")
    if "hash" not in have:
        db.execute("ALTER TABLE trajectories ADD COLUMN hash TEXT")
    if "platform" not in have:
        db.execute("ALTER TABLE trajectories ADD COLUMN platform TEXT")


def _8_heads_style(db: sqlite3.Connection) -> None:
    """How every head moved (JSON: ``sim.measure.Style.to_dict``: knee flexion, arm swing and
    hang, stride, cadence, step width, trunk lean, foot clearance, lateral drift, heading,
    speed); NULL for heads stored before it was measured."""
    if "style" not in columns(db, "heads"):
        db.execute("ALTER TABLE heads ADD COLUMN style TEXT")


def _9_preferences(db: sqlite3.Connection) -> None:
    """Pairwise answers ("A or B", docs/design.md §10): individual ``better_idx`` of ``generation``
    judged better than ``worse_idx`` (``same`` = 1: judged alike), and the generation whose
    breeding first took it."""
    _script(db, """
CREATE TABLE IF NOT EXISTS preferences (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    run_id INTEGER NOT NULL REFERENCES runs(id),
    generation INTEGER NOT NULL,
    better_idx INTEGER NOT NULL,
    worse_idx INTEGER NOT NULL,
    same INTEGER NOT NULL DEFAULT 0,
    created REAL NOT NULL,
    applied_generation INTEGER
);
CREATE INDEX IF NOT EXISTS preferences_run ON preferences (run_id, id)
""")


MIGRATIONS: tuple[Callable[[sqlite3.Connection], None], ...] = (
    _1_initial,
    _2_drop_runs_note,
    _3_heads_metrics,
    _4_runs_fork,
    _5_heads_lineage,
    _6_strategy_states,
    _7_trajectories_hash,
    _8_heads_style,
    _9_preferences,
)
VERSION = len(MIGRATIONS)


def migrate(db: sqlite3.Connection) -> int:
    """Bring ``db`` (autocommit connection) to :data:`VERSION`; returns the version it had."""
    start = db.execute("PRAGMA user_version").fetchone()[0]
    if start > VERSION:
        raise StoreTooNew(f"this store has schema version {start}; this evolab knows up to {VERSION}"
                          " (a newer evolab wrote it)")
    while True:
        db.execute("BEGIN IMMEDIATE")  # one process migrates; the others then see its version
        try:
            v = db.execute("PRAGMA user_version").fetchone()[0]
            if v >= VERSION:
                db.execute("COMMIT")
                return start
            MIGRATIONS[v](db)
            db.execute(f"PRAGMA user_version = {v + 1}")
            db.execute("COMMIT")
        except BaseException:
            db.execute("ROLLBACK")
            raise

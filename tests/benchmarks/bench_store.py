"""What the store's durability and single-file guarantees cost: a generation's commit with
``synchronous=NORMAL`` and ``FULL``, closing (the WAL checkpointed into the file), the
read-only check every open makes, and ``evolab backup``.

    python tests/benchmarks/bench_store.py [--generations 60] [--dir DIR]

Each generation committed is a walk-preset generation at its largest: 16 heads, each with
the bundled walker's full 10 s recording (re-simulated once, then stored under 16 genomes),
the elite's trajectory, and a CMA-ES checkpoint. NORMAL and FULL commit to two stores in
turn, generation by generation, so both see the same disk at the same moments. The
directory should be on the disk a data directory would be on (default: a temporary one).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

from app.runs.backup import backup  # noqa: E402
from app.runs.bodies import BUNDLED_WALKER  # noqa: E402
from app.runs.datadir import check_database  # noqa: E402
from app.runs.genome_file import read_genome_file  # noqa: E402
from app.runs.records import GenerationStats  # noqa: E402
from app.runs.store import DB_NAME, Store  # noqa: E402
from evolution.evaluation.episode import EpisodeEvaluator  # noqa: E402
from evolution.genome import GenomeSpace  # noqa: E402
from evolution.individual import Individual  # noqa: E402
from evolution.strategies.factory import make_strategy  # noqa: E402
from evolution.strategies.marks import Marks  # noqa: E402


def _timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--generations", type=int, default=60)
    ap.add_argument("--dir", default=None)
    args = ap.parse_args()
    root = Path(args.dir or tempfile.mkdtemp(prefix="bench-store-"))
    walker = read_genome_file(str(BUNDLED_WALKER))
    cfg = walker.config
    ev = EpisodeEvaluator(cfg.eval_context())
    evaluation = ev.attach_frames(ev.evaluate(walker.genome, None, True))
    strategy = make_strategy(cfg.evolution, GenomeSpace.of(ev.controller, cfg.evolution))
    _, state = strategy.generation(strategy.init(0), None, Marks(), "fitness")
    rng = np.random.default_rng(0)
    print(f"one head: {evaluation.frames.nbytes / 1e6:.2f} MB of frames ({evaluation.frames.shape}), genome"
          f" {walker.genome.shape[0]}")

    stores = {}
    for mode in ("NORMAL", "FULL"):
        stores[mode] = Store(root / mode.lower())  # FULL, as every store; the other one set on its connection
        stores[mode]._db.execute(f"PRAGMA synchronous={mode}")
        assert stores[mode]._db.execute("PRAGMA synchronous").fetchone()[0] == {"NORMAL": 1, "FULL": 2}[mode]
    runs = {m: s.create_run(cfg) for m, s in stores.items()}
    commit = {m: [] for m in stores}
    for g in range(args.generations):
        heads = [Individual(walker.genome + rng.normal(0, 0.01, walker.genome.shape), evaluation, "child")
                 for _ in range(16)]
        stats = GenerationStats(g, evaluation.fitness, evaluation.fitness, evaluation.fitness, 0.0, 0.0, 0.0, 16,
                                1.0, 0)
        for m, s in stores.items():
            commit[m].append(_timed(lambda: s.commit_generation(runs[m], stats, heads, 0, {**state, "g": g})))
    size = (root / "full" / DB_NAME).stat().st_size + (root / "full" / (DB_NAME + "-wal")).stat().st_size
    for m in stores:
        c = sorted(commit[m])
        print(f"commit, synchronous={m:6}: median {statistics.median(c) * 1e3:7.1f} ms, 90th percentile"
              f" {c[int(0.9 * len(c))] * 1e3:7.1f} ms ({args.generations} generations)")
    wal = (root / "full" / (DB_NAME + "-wal")).stat().st_size
    closing = _timed(stores["FULL"].close)
    stores["NORMAL"].close()
    print(f"store: {size / 1e6:.1f} MB; close with wal_checkpoint(TRUNCATE): {closing:.2f} s"
          f" (WAL of {wal / 1e6:.1f} MB before)")
    check = min(_timed(lambda: check_database(root / "full" / DB_NAME)) for _ in range(3))
    print(f"read-only check before an open (header, quick_check, tables): {check:.2f} s")
    b = backup(root / "full", root / "backup")
    print(f"backup: {b.bytes / 1e6:.1f} MB in {b.seconds:.2f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""The run browser's rows on a large store (every tab redraws them on each
run, generation and status event).

    python tests/benchmarks/bench_run_browser.py [--runs 200] [--generations 100]

One real run (small body, smoke preset, 1 generation, serial) is evolved into a temporary
store; its row and its generation are then copied in SQL to ``--runs`` runs of
``--generations`` generations each (the rows' contents do not matter to the queries, only
their number). Prints the median time of ``Lab.run_rows`` (``Store.run_overview``: two
queries) and of the per-run way it replaced (``list_runs``, then ``get_run`` and
``generations`` for each run), with the same rows from both.
"""

from __future__ import annotations

import argparse
import sqlite3
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

from app.lab import Lab, LabOptions  # noqa: E402
from app.lab.views import RunRow  # noqa: E402
from app.runs.store import Store  # noqa: E402


def per_run(store: Store) -> list[RunRow]:
    """The rows as they were made before Store.run_overview: three queries per run."""
    rows = []
    for s in store.list_runs():
        best = max((g.best for g in store.generations(s.id) if g.best is not None), default=None)
        rows.append(RunRow(s, store.get_run(s.id).config.evolution.model, best))
    return rows


def timed(fn, repeats: int) -> float:
    out = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return statistics.median(out)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--generations", type=int, default=100)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        subprocess.run([sys.executable, "-m", "app.cli", "run", "--body", "small", "--preset", "smoke",
                        "--generations", "1", "--backend", "serial", "--data", d, "--json"],
                       cwd=REPO, check=True, capture_output=True)
        db = sqlite3.connect(Path(d) / "evolab.sqlite")
        cols = [r[1] for r in db.execute("PRAGMA table_info(runs)")]
        row = list(db.execute("SELECT * FROM runs WHERE id=1").fetchone())
        stats = db.execute("SELECT stats FROM generations WHERE run_id=1").fetchone()[0]
        db.execute("DELETE FROM generations WHERE run_id=1")
        for k in range(1, args.runs + 1):
            if k > 1:
                row[cols.index("id")] = k
                db.execute(f"INSERT INTO runs VALUES ({','.join('?' * len(cols))})", row)
            db.executemany("INSERT INTO generations VALUES (?, ?, ?)", [(k, g, stats) for g in range(args.generations)])
        db.commit()
        db.close()
        store = Store(d)
        body = (REPO / "bodies" / "small.body").read_text()
        lab = Lab(store, LabOptions(body_name="small", body_text=body, preset="smoke", backend="serial",
                                    start_paused=True))
        assert lab.run_rows() == per_run(store)
        now, before = timed(lab.run_rows, args.repeats), timed(lambda: per_run(store), args.repeats)
        store.close()
    print(f"{args.runs} runs of {args.generations} generations: Lab.run_rows {now * 1e3:.1f} ms"
          f" (two queries); per run, three queries each: {before * 1e3:.1f} ms ({before / now:.0f}x)")
    return 0


if __name__ == "__main__":
    sys.exit(main())

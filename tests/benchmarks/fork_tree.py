"""A fork tree on the humanoid: a run, a fork with another variant
and a fork with an edited body (a shorter neck), with their best-fitness curves.

    python tests/benchmarks/fork_tree.py [--data DIR] [--preset interactive] [--before 4] [--after 4]
                                         [--backend process] [--workers 2] [--json]

The parent (quant-joint, seed 1) runs ``--before`` generations; both forks start from its
last one (generation before − 1): one with ``--variant quant-vector``, one on the humanoid
with the neck 0.2 instead of 0.3 half-units tall (every weight carried). Then the parent
and both forks evolve ``--after`` more generations. A fourth run forks the parent at
generation 1 with nothing changed and no seed, after the parent finished: it must
reproduce the parent's later generations exactly (every generation's checkpoint is kept).
Prints each run's parent and its best fitness per generation (a fork's generation k is
the parent's generation G + k), and the stored checkpoint bytes per generation.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

from app.runs.fork import fork_run  # noqa: E402
from app.runs.config import RunConfig  # noqa: E402
from app.runs.headless import run_headless  # noqa: E402
from app.runs.store import Store  # noqa: E402


def shorter_neck(text: str) -> str:
    a = text.index("# neck\n")
    b = text.index("\n# ", a + 1) + 1
    neck = (text[a:b].replace("segmentDimension 1.0,  0.3,  1.0", "segmentDimension 1.0,  0.2,  1.0")
            .replace("segmentPosition  0.0, -0.4,  0.0", "segmentPosition  0.0, -0.3,  0.0")
            .replace("jointPosition  0.0,  0.4,  0.5", "jointPosition  0.0,  0.3,  0.5"))
    assert neck != text[a:b]
    return text[:a] + neck + text[b:]


def drive(store, run_id, args, generations=None):
    run_headless(store, run_id, backend=args.backend, workers=args.workers, generations=generations)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--data")
    ap.add_argument("--preset", default="interactive")
    ap.add_argument("--before", type=int, default=4)
    ap.add_argument("--after", type=int, default=4)
    ap.add_argument("--backend", default="process")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    data = args.data or tempfile.mkdtemp(prefix="fork-tree-")
    store = Store(data)
    text = (REPO / "bodies" / "humanoid.body").read_text()
    cfg = RunConfig.from_preset("humanoid", text, args.preset, "quant-joint", seed=1,
                                generations=args.before + args.after)
    parent = store.create_run(cfg)
    drive(store, parent, args, args.before)
    g = args.before - 1
    variant = fork_run(store, parent, g, variant="quant-vector", generations=args.after)
    body = fork_run(store, parent, g, body_text=shorter_neck(text), body_name="humanoid-short-neck",
                    generations=args.after)
    drive(store, parent, args, args.after)
    drive(store, variant.run_id, args)
    drive(store, body.run_id, args)
    same = fork_run(store, parent, 1)  # nothing changed, no seed, from an earlier generation
    drive(store, same.run_id, args)
    out = []
    for run_id, what, f in ((parent, "parent", None), (variant.run_id, "fork: variant quant-vector", variant),
                            (body.run_id, "fork: shorter neck", body),
                            (same.run_id, "fork: nothing changed, no seed", same)):
        rec = store.get_run(run_id)
        out.append({"run": run_id, "what": what, "parent_run": rec.parent_run,
                    "parent_generation": rec.parent_generation, "variant": rec.config.variant,
                    "body": rec.config.body_name, "remap": f.remap if f else None,
                    "best": [round(s.best, 4) for s in store.generations(run_id)],
                    "seconds": [round(s.seconds, 1) for s in store.generations(run_id)],
                    "checkpoint_bytes": store.checkpoint_sizes(run_id)})
    p_stats = [s.to_dict() for s in store.generations(parent)][1:]
    s_stats = [s.to_dict() for s in store.generations(same.run_id)]
    keep = lambda d: {k: v for k, v in d.items() if k not in ("seconds", "generation")}  # noqa: E731
    reproduced = [keep(a) for a in p_stats] == [keep(b) for b in s_stats]
    store.close()
    if args.json:
        print(json.dumps({"data": data, "runs": out, "reproduced": reproduced}, indent=1))
        return 0
    print(f"data: {data}")
    for r in out:
        fork = f" (fork of run {r['parent_run']} at generation {r['parent_generation']})" if r["parent_run"] else ""
        carried = f", remap carried {r['remap']['carried']}/{r['remap']['carried'] + r['remap']['new']}" \
            if r["remap"] else ""
        print(f"run {r['run']}: {r['what']}{fork}, {r['body']}, {r['variant']}{carried}")
        print("   best per generation: " + " ".join(f"{b:.3f}" for b in r["best"]))
        print(f"   checkpoint bytes per generation: {r['checkpoint_bytes']}")
    print(f"the fork of generation 1 without a seed reproduces the parent's generations 1..: {reproduced}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

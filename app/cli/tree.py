"""CLI commands for runs as a tree: ``fork`` (a new run from generation G of a
stored run), ``verify`` (drift check of every stored elite), ``export-replay`` (a replay
that plays in a browser from a static file server)."""

from __future__ import annotations

import json
import sys

from evolution.settings import MODELS, PRESETS, VARIANTS

from ..lab import LabError
from ..lab.replays import REPLAY_TIMEOUT, replay_source
from ..runs.bodies import load_body
from ..runs.errors import RunBusy, UserError
from ..runs.fork import fork_run
from ..runs.store import Store
from ..runs.verify import platform_fingerprint, verify_run
from ..viewer.replay_export import export_source
from .runs import _drive, evaluator_args


def _run_or_fail(store: Store, run_id: int):
    rec = store.get_run(run_id)
    if rec is None:
        raise UserError(f"no run {run_id} in {store.path}")
    return rec


def cmd_fork(args) -> int:
    with Store(args.data) as store:
        return _fork(store, args)


def _fork(store: Store, args) -> int:
    _run_or_fail(store, args.run_id)
    body = load_body(args.body) if args.body is not None else None
    try:
        f = fork_run(store, args.run_id, args.generation, seed=args.seed, variant=args.variant,
                     body_text=None if body is None else body.source, body_name=None if body is None else body.name,
                     preset=args.preset, model=args.model, generations=args.generations, terrain=args.terrain)
    except (LookupError, ValueError) as e:
        raise UserError(str(e).strip("'\"")) from None
    if not args.json:
        print(f.describe(), file=sys.stderr)
    extra = {"parent": {"run": f.parent_run, "generation": f.parent_generation},
             "continues_checkpoint": f.continues_checkpoint, "reused_evaluations": f.reused_evaluations,
             "remap": f.remap}
    try:
        return _drive(store, f.run_id, args, None, extra)
    except RunBusy as e:  # pragma: no cover - the fork is new
        raise UserError(str(e)) from None


def cmd_verify(args) -> int:
    with Store(args.data) as store:
        return _verify(store, args)


def _verify(store: Store, args) -> int:
    rec = _run_or_fail(store, args.run_id)
    reports = verify_run(store, args.run_id)
    now = platform_fingerprint()
    changed = sorted(k for k, v in (rec.platform or {}).items() if now.get(k) != v)
    rows = [{"generation": g, "identical": r.identical, "first_differing_step": r.first_differing_step,
             "fitness_recorded": r.fitness_recorded, "fitness_now": r.fitness_now, "outcome_now": r.outcome_now,
             "frames_compared": r.frames_compared, "hash_recorded": r.hash_recorded, "hash_now": r.hash_now,
             "hash_identical": None if r.hash_recorded is None else r.hash_recorded == r.hash_now,
             "recorded_platform": None if t is None else t.platform} for g, r, t in reports]
    drifted = [row for row in rows if not row["identical"]]
    if drifted:
        d = drifted[0]
        where = (f"step {d['first_differing_step']}" if d["first_differing_step"] is not None
                 else "its trajectory hash")
        line = (f"run {args.run_id}: {len(drifted)} of {len(rows)} elites replay differently (first: generation"
                f" {d['generation']}, {where})")
    else:
        line = f"run {args.run_id}: all {len(rows)} elites replay identically"
    if rec.platform is None:
        line += " (the run predates recorded platforms)"
    elif changed:
        line += " (recorded on " + ", ".join(f"{k} {rec.platform[k]}" for k in changed) + "; now " + \
            ", ".join(f"{k} {now.get(k)}" for k in changed) + ")"
    if args.json:
        print(json.dumps({"run_id": args.run_id, "identical": not drifted, "platform": now,
                          "recorded_platform": rec.platform,
                          "generations": rows}, indent=1))
    else:
        for row in rows:
            step = row["first_differing_step"]
            state = ("identical" if row["identical"] else f"DIFFERS from step {step}" if step is not None
                     else "DIFFERS (its trajectory hash; the stored frames match)")
            print(f"generation {row['generation']:>4}: {state}; fitness {row['fitness_recorded']:.6f}"
                  f" recorded, {row['fitness_now']:.6f} now")
    print(line, file=sys.stderr if args.json else sys.stdout)
    return 1 if drifted else 0


def cmd_export_replay(args) -> int:
    with Store(args.data) as store:
        _run_or_fail(store, args.run_id)
        try:
            src = replay_source(store, args.run_id, args.generation, args.elite, REPLAY_TIMEOUT)
        except LabError as e:
            raise UserError(str(e)) from None
    out = export_source(args.out, src)
    print(f"wrote {out.directory}: {out.frames} frames, {out.seconds:.2f} s, recording {out.recording_bytes} bytes;"
          f" serve it with `python -m http.server -d {out.directory}` and open /")
    return 0


def add_commands(sub) -> None:
    f = sub.add_parser("fork", help="a new run whose first population is generation G of a stored run")
    f.add_argument("run_id", type=int)
    f.add_argument("--generation", type=int, required=True)
    f.add_argument("--seed", type=int, default=None, help="default: the parent's generator state (reproduces it)")
    f.add_argument("--variant", choices=VARIANTS, default=None, help="default: the parent's (genomes remapped)")
    f.add_argument("--model", choices=MODELS, default=None)
    f.add_argument("--preset", choices=list(PRESETS), default=None)
    f.add_argument("--body", default=None, help="an edited body (genomes remapped, §5.2 ids matched)")
    f.add_argument("--generations", type=int, default=None,
                   help="generations after the fork's first (default: what the parent had left)")
    f.add_argument("--terrain", default=None, metavar="SPEC",
                   help="another ground (flat, slope:DEG, steps:HEIGHT_M[:SEED], rough:AMPLITUDE_M[:SEED]):"
                        " the genomes are simulated again (default: the parent's)")
    evaluator_args(f)
    f.add_argument("--data", default="runs")
    f.add_argument("--json", action="store_true")
    f.set_defaults(func=cmd_fork)

    v = sub.add_parser("verify", help="re-simulate every stored elite of a run: does it replay identically?")
    v.add_argument("run_id", type=int)
    v.add_argument("--data", default="runs")
    v.add_argument("--json", action="store_true")
    v.set_defaults(func=cmd_verify)

    e = sub.add_parser("export-replay", help="a generation's replay (or its elite's showcase) for a static server")
    e.add_argument("run_id", type=int)
    e.add_argument("--generation", type=int, default=None, help="default: the latest complete one")
    e.add_argument("--elite", action="store_true", help="the elite next to the null-AI's fall")
    e.add_argument("--out", required=True)
    e.add_argument("--data", default="runs")
    e.set_defaults(func=cmd_export_replay)

"""CLI commands about runs: ``run`` (headless; ``--from-genome`` starts CMA-ES at a genome),
``resume``, ``runs`` (the list), ``export``, ``backup``. Each closes its store when it ends, however it ends (the WAL checkpointed: the
``.sqlite`` file alone is then the store)."""

from __future__ import annotations

import json
import sys
from dataclasses import replace

from evolution.evaluation.factory import BACKENDS
from evolution.genome import pack_genome
from evolution.settings import FITNESSES, MODELS, PRESETS, VARIANTS

from ..runs.backup import backup
from ..runs.bodies import load_body, resolve_genome
from ..runs.config import RunConfig
from ..runs.errors import RunBusy, UserError
from ..runs.export import export_genome
from ..runs.genome_file import genome_on, read_genome_file
from ..runs.headless import headless_runner
from ..runs.runner import RunListener
from ..runs.store import Store
from .output import plain
from .progress import ProgressBar
from .signals import stop_on_signals


def _drive(store: Store, run_id: int, args, generations: int | None, extra: dict | None = None) -> int:
    """Run it to its target (or ``generations`` more); ``extra`` joins the JSON (a fork's parent)."""
    rec = store.get_run(run_id)
    target = rec.generations_target if generations is None else rec.generations_done + generations
    listener = RunListener() if args.json else ProgressBar(target)
    try:
        with headless_runner(store, run_id, rec.config, backend=args.backend, workers=args.workers,
                             address=args.ray_address, listener=listener) as runner:
            try:
                with stop_on_signals(runner.stop) as received:  # also when the shell left SIGINT ignored
                    status = runner.run(generations)
                interrupted = bool(received)
            except KeyboardInterrupt:
                runner.stop()
                interrupted = True
            if interrupted:
                store.set_status(run_id, "stopped", None)
                print(f"\ninterrupted: run {run_id} keeps {runner.next_generation} complete generations;"
                      f" `evolab resume {run_id}` continues", file=sys.stderr)
                return 130
    finally:
        if isinstance(listener, ProgressBar):
            listener.close()
    gens = store.generations(run_id)
    if args.json:
        print(json.dumps({"run_id": run_id, "status": status, **(extra or {}), "generations": plain(gens)}, indent=1))
    else:
        best = gens[-1].best if gens else float("nan")
        print(f"run {run_id}: {status}, {len(gens)} generations, best fitness {best:.4f}"
              f" (null-AI {runner.null_fitness:.4f}); data in {store.path}")
    return 0


def from_genome(cfg: RunConfig, body, name: str) -> RunConfig:
    """``--from-genome``: the run starts (CMA-ES' mean) at the file's genome remapped onto
    the run's body, under the file's controller settings (they define what a gene means)."""
    gf = read_genome_file(str(resolve_genome(name)))
    if gf.variant != cfg.variant:
        raise UserError(f"--from-genome {name} holds a {gf.variant!r} genome, this run is variant {cfg.variant!r}:"
                        f" pass --variant {gf.variant}")
    if cfg.evolution.model != "cmaes":
        raise UserError(f"--from-genome seeds CMA-ES' mean; model {cfg.evolution.model!r} has none:"
                        f" use --model cmaes or --preset walk")
    genome, _ = genome_on(gf, body)
    return replace(cfg, controller=gf.controller, evolution=replace(cfg.evolution, start=pack_genome(genome)))


def cmd_run(args) -> int:
    body = load_body(args.body)
    try:
        cfg = RunConfig.from_preset(body.name, body.source, args.preset, args.variant, args.seed,
                                    args.generations, args.model, args.fitness, args.init_sigma, args.terrain)
    except ValueError as e:
        raise UserError(str(e)) from None
    if args.from_genome is not None:
        cfg = from_genome(cfg, body, args.from_genome)
    with Store(args.data) as store:
        run_id = store.create_run(cfg)
        if not args.json:
            print(f"run {run_id}: {body.name}, preset {args.preset}, variant {cfg.variant}, model"
                  f" {cfg.evolution.model}, {cfg.fitness.kind} fitness, terrain {cfg.physics.terrain}, seed {args.seed},"
                  f" {cfg.evolution.generations} generations, backend {args.backend}"
                  + (f", from genome {args.from_genome}" if args.from_genome else ""), file=sys.stderr)
        return _drive(store, run_id, args, None)


def cmd_resume(args) -> int:
    with Store(args.data) as store:
        if store.get_run(args.run_id) is None:
            raise UserError(f"no run {args.run_id} in {store.path}")
        try:
            return _drive(store, args.run_id, args, args.generations)
        except RunBusy as e:
            raise UserError(str(e)) from None


def cmd_runs(args) -> int:
    with Store(args.data) as store:
        return _list_runs(store, args)


def _list_runs(store: Store, args) -> int:
    runs = store.list_runs()
    if args.json:
        print(json.dumps(plain(runs), indent=1))
        return 0
    if not runs:
        print(f"no runs in {store.path}")
        return 0
    print(f"{'id':>4}  {'status':<10} {'generations':>11}  {'body':<12} {'variant':<13} {'preset':<12} seed  parent")
    for r in runs:
        print(f"{r.id:>4}  {r.status:<10} {r.generations_done:>5}/{r.generations_target:<5}  "
              f"{r.body:<12} {r.variant:<13} {r.preset:<12} {r.seed:<5} "
              f"{'' if r.parent_run is None else r.parent_run}{'' if r.parent_generation is None else f'@{r.parent_generation}'}")
    return 0


def cmd_export(args) -> int:
    with Store(args.data) as store:
        try:
            gf = export_genome(store, args.run_id, args.generation)
        except LookupError as e:  # KeyError too: no such run
            raise UserError(str(e).strip("'\"")) from None
    with open(args.out, "w", encoding="utf-8") as f:
        f.write(gf.to_json())
    print(f"wrote {args.out}: run {gf.run_id} generation {gf.generation} individual {gf.index},"
          f" fitness {gf.fitness:.6f} ({gf.outcome}), variant {gf.variant}, body {gf.body_name}")
    return 0


def cmd_backup(args) -> int:
    b = backup(args.data, args.out)
    print(f"wrote {b.path}: {b.runs} runs, {b.generations} generations, {b.bytes / 1e6:.1f} MB in {b.seconds:.1f} s;"
          f" `evolab runs --data {b.path.parent}` lists them")
    return 0


TERRAIN_HELP = ("the ground: flat, slope:DEG (> 0 uphill ahead), steps:HEIGHT_M[:SEED] or"
                " rough:AMPLITUDE_M[:SEED], beyond a flat pad under the body (default: the preset's, else flat)")


def evaluator_args(p) -> None:
    p.add_argument("--workers", type=int, default=None, help="worker processes (default: one per core)")
    p.add_argument("--backend", choices=BACKENDS, default="process")
    p.add_argument("--ray-address", default=None, help="Ray cluster address (default: a local runtime)")


def add_commands(sub) -> None:
    def run_args(p):
        evaluator_args(p)
        p.add_argument("--data", default="runs", help="data directory (default ./runs)")
        p.add_argument("--json", action="store_true")

    r = sub.add_parser("run", help="run evolution headless")
    r.add_argument("--body", default="humanoid")
    r.add_argument("--preset", choices=list(PRESETS), default="interactive")
    r.add_argument("--variant", choices=VARIANTS, default=None,
                   help="default: the preset's (walk: cpg), else sin")
    r.add_argument("--model", choices=MODELS, default=None,
                   help="default: the preset's (the family model; walk: cmaes); ga and cmaes on a family"
                        " preset get its evaluation budget per generation")
    r.add_argument("--fitness", choices=FITNESSES, default=None,
                   help="default: the preset's, else thesis for the thesis' variants, walking for cpg/hybrid")
    r.add_argument("--init-sigma", type=float, default=None,
                   help="spread of the initial genomes, N(0, S) (default: 1 for the thesis' variants, §6.2;"
                        " 0.1 starts them near zero output)")
    r.add_argument("--generations", type=int, default=None)
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--terrain", default=None, metavar="SPEC", help=TERRAIN_HELP)
    r.add_argument("--from-genome", default=None, metavar="FILE",
                   help="start CMA-ES' mean at this genome file (`evolab export`; `walker`: the bundled one),"
                        " remapped onto --body; its variant must be the run's")
    run_args(r)
    r.set_defaults(func=cmd_run)

    rs = sub.add_parser("resume", help="continue a run from its last complete generation")
    rs.add_argument("run_id", type=int)
    rs.add_argument("--generations", type=int, default=None,
                    help="generations to run beyond those completed (default: up to the run's target)")
    run_args(rs)
    rs.set_defaults(func=cmd_resume)

    ls = sub.add_parser("runs", help="list the runs in a data directory, newest first")
    ls.add_argument("--data", default="runs")
    ls.add_argument("--json", action="store_true")
    ls.set_defaults(func=cmd_runs)

    ex = sub.add_parser("export", help="write the elite's genome file")
    ex.add_argument("run_id", type=int)
    ex.add_argument("--generation", type=int, default=None)
    ex.add_argument("--data", default="runs")
    ex.add_argument("--out", required=True)
    ex.set_defaults(func=cmd_export)

    bk = sub.add_parser("backup", help="a consistent copy of a data directory's store, also while it is in use")
    bk.add_argument("--data", default="runs")
    bk.add_argument("--out", required=True,
                    help="a new or empty directory: the copy is OUT/evolab.sqlite, a data directory of its own")
    bk.set_defaults(func=cmd_backup)

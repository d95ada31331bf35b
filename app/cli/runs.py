"""CLI commands about runs: ``run``, ``runs``, ``resume``, ``export`` and ``serve``."""

from __future__ import annotations

import json
import sys
import time

from evolution.settings import FITNESSES, MODELS, PRESETS, VARIANTS, preset


def _store(data: str):
    from ..runs.store import Store

    return Store(data)


def _evaluator(args, ctx):
    from evolution.evaluation.factory import make_evaluator

    return make_evaluator(args.backend, ctx, args.workers, getattr(args, "ray_address", None))


class ProgressBar:
    """One status line on stderr: generation, evaluations done within it, ETA."""

    def __init__(self, target: int, stream=sys.stderr):
        self.target = target
        self.stream = stream
        self._last = 0.0

    def on_progress(self, generation, done, total, elapsed):
        now = time.monotonic()
        if now - self._last < 0.1 and done < total:
            return
        self._last = now
        frac = done / total if total else 0.0
        bar = "#" * int(frac * 24)
        eta = elapsed / done * (total - done) if done else float("nan")
        self.stream.write(
            f"\rgeneration {generation + 1}/{self.target} [{bar:<24}] {done}/{total} evaluations"
            f"  ETA {eta:5.1f} s "
        )
        self.stream.flush()

    def on_generation(self, generation, stats, heads):
        self.stream.write(
            f"\rgeneration {generation + 1}/{self.target}: best {stats['best']:.4f}  mean {stats['mean']:.4f}"
            f"  dropped {stats['dropped']:.0%}  rejected {stats['rejected']:.0%}"
            f"  mimic {stats['learned_by_mimicking']:.0%}  elite {stats['elite_upright_s']:.1f} s"
            f" {stats['elite_forward_m']:.2f} m  {stats['evaluations']} evals"
            f"  {stats['seconds']:.1f} s{' ' * 12}\n"
        )
        self.stream.flush()

    def on_status(self, status):
        pass


def _drive(store, run_id, args, generations) -> int:
    from ..runs.runner import RunConfig, Runner, RunListener

    rec = store.get_run(run_id)
    cfg = RunConfig.from_record(rec)
    evaluator = _evaluator(args, cfg.eval_context())
    try:
        target = rec.generations_target if generations is None else rec.generations_done + generations
        listener = RunListener() if args.json else ProgressBar(target)
        runner = Runner(store, run_id, evaluator, listener)
        try:
            status = runner.run(generations)
        except KeyboardInterrupt:
            runner.stop()
            store.set_status(run_id, "stopped", None)
            print(f"\ninterrupted: run {run_id} keeps {runner.next_generation} complete generations;"
                  f" `evolab resume {run_id}` continues", file=sys.stderr)
            return 130
    finally:
        evaluator.close()
    gens = store.generations(run_id)
    if args.json:
        print(json.dumps({"run_id": run_id, "status": status, "generations": gens}, indent=1))
    else:
        best = gens[-1]["best"] if gens else float("nan")
        print(f"run {run_id}: {status}, {len(gens)} generations, best fitness {best:.4f}"
              f" (null-AI {runner.null_fitness:.4f}); data in {store.path}")
    return 0


def cmd_run(args) -> int:
    from ..runs.bodies import load_body
    from ..runs.errors import UserError
    from ..runs.runner import RunConfig, create_run

    body = load_body(args.body)
    try:
        cfg = RunConfig.from_preset(body.name, body.source, args.preset, args.variant, args.seed,
                                    args.generations, args.model, args.fitness, args.init_sigma)
    except ValueError as e:
        raise UserError(str(e)) from None
    store = _store(args.data)
    run_id = create_run(store, cfg)
    if not args.json:
        print(f"run {run_id}: {body.name}, preset {args.preset}, variant {cfg.variant}, model"
              f" {cfg.evolution.model}, {cfg.fitness.kind} fitness, seed {args.seed},"
              f" {cfg.evolution.generations} generations, backend {args.backend}", file=sys.stderr)
    return _drive(store, run_id, args, None)


def cmd_resume(args) -> int:
    from ..runs.errors import UserError
    from ..runs.runner import RunBusy

    store = _store(args.data)
    rec = store.get_run(args.run_id)
    if rec is None:
        raise UserError(f"no run {args.run_id} in {store.path}")
    try:
        return _drive(store, args.run_id, args, args.generations)
    except RunBusy as e:
        raise UserError(str(e)) from None


def cmd_runs(args) -> int:
    store = _store(args.data)
    runs = [r.summary() for r in store.list_runs()]
    if args.json:
        print(json.dumps(runs, indent=1))
        return 0
    if not runs:
        print(f"no runs in {store.path}")
        return 0
    print(f"{'id':>4}  {'status':<10} {'generations':>11}  {'body':<12} {'variant':<13} {'preset':<12} seed")
    for r in runs:
        print(f"{r['id']:>4}  {r['status']:<10} {r['generations_done']:>5}/{r['generations_target']:<5}  "
              f"{r['body']:<12} {r['variant']:<13} {r['preset']:<12} {r['seed']}")
    return 0


def cmd_export(args) -> int:
    from ..runs.errors import UserError

    from ..runs.export import export_genome

    store = _store(args.data)
    try:
        gf = export_genome(store, args.run_id, args.generation)
    except (KeyError, LookupError) as e:
        raise UserError(str(e).strip("'\"")) from None
    with open(args.out, "w", encoding="utf-8") as f:
        f.write(gf.to_json())
    print(f"wrote {args.out}: run {gf.run_id} generation {gf.generation} individual {gf.index},"
          f" fitness {gf.fitness:.6f} ({gf.outcome}), variant {gf.variant}, body {gf.body_name}")
    return 0


def cmd_serve(args) -> int:
    from .serve import serve

    if args.variant is None:  # the preset's own variant (walk: cpg), else sin
        args.variant = preset(args.preset).variant or "sin"
    return serve(args)


def add_commands(sub) -> None:
    def backend_args(p):
        p.add_argument("--workers", type=int, default=None, help="worker processes (default: one per core)")
        p.add_argument("--backend", choices=["serial", "process", "ray"], default="process")
        p.add_argument("--ray-address", default=None, help="Ray cluster address (default: a local runtime)")
        p.add_argument("--data", default="runs", help="data directory (default ./runs)")
        p.add_argument("--json", action="store_true")

    r = sub.add_parser("run", help="run evolution headless")
    r.add_argument("--body", default="humanoid")
    r.add_argument("--preset", choices=list(PRESETS), default="interactive")
    r.add_argument("--variant", choices=list(VARIANTS), default=None,
                   help="default: the preset's (walk: cpg), else sin")
    r.add_argument("--model", choices=list(MODELS), default=None,
                   help="default: the preset's (the family model; walk: cmaes); ga and cmaes on a family"
                        " preset get its evaluation budget per generation")
    r.add_argument("--fitness", choices=list(FITNESSES), default=None,
                   help="default: the preset's, else thesis for the thesis' variants, walking for cpg/hybrid")
    r.add_argument("--init-sigma", type=float, default=None,
                   help="spread of the initial genomes, N(0, S) (default: 1 for the thesis' variants, §6.2;"
                        " 0.1 starts them near zero output)")
    r.add_argument("--generations", type=int, default=None)
    r.add_argument("--seed", type=int, default=0)
    backend_args(r)
    r.set_defaults(func=cmd_run)

    rs = sub.add_parser("resume", help="continue a run from its last complete generation")
    rs.add_argument("run_id", type=int)
    rs.add_argument("--generations", type=int, default=None,
                    help="generations to run beyond those completed (default: up to the run's target)")
    backend_args(rs)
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

    sv = sub.add_parser("serve", help="the lab: evolution in the background, Viser UI and HTTP API")
    sv.add_argument("--body", default="humanoid")
    sv.add_argument("--preset", choices=list(PRESETS), default="interactive")
    sv.add_argument("--variant", choices=list(VARIANTS), default=None)
    sv.add_argument("--seed", type=int, default=0)
    sv.add_argument("--data", default="runs")
    sv.add_argument("--workers", type=int, default=None)
    sv.add_argument("--backend", choices=["serial", "process", "ray"], default="process")
    sv.add_argument("--ray-address", default=None)
    sv.add_argument("--host", default="127.0.0.1")
    sv.add_argument("--port", type=int, default=8000)
    sv.add_argument("--viser-port", type=int, default=8080)
    sv.add_argument("--token", default=None, help="required for non-loopback hosts; then every state-changing"
                                                  " API call needs it (header X-Evolab-Token or ?token=)")
    sv.add_argument("--new", action="store_true", help="start a new run even if an unfinished one exists")
    sv.set_defaults(func=cmd_serve)

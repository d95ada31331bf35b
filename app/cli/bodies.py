"""``evolab check-body`` (parse and summarise a body file) and ``evolab simulate`` (one
episode of a reference controller, a random genome or a saved one)."""

from __future__ import annotations

import argparse

from evolution.settings import VARIANTS
from sim.controllers import REFERENCE_CONTROLLERS
from sim.episode import PUSH_BACK, PUSH_DIRECTIONS
from sim.settings import PhysicsSettings

from ..runs.bodies import load_body
from .output import emit, fmt


def body_summary(body) -> dict:
    s = PhysicsSettings()
    return {
        "name": body.name,
        "segments": len(body.segments),
        "joints": {"ball": body.n_ball, "hinge": body.n_hinge, "total": len(body.joints)},
        "dof": body.dof,
        "mass_kg": round(body.mass(s.mass_scale, s.head_density), 3),
        "standing_height_m": round(body.standing_height * s.unit_length, 4),
        "base_segment": body.base,
        "reference_segment": body.reference,
    }


def cmd_check_body(args) -> int:
    body = load_body(args.file)
    d = {"file": args.file, **body_summary(body)}
    text = (
        f"{args.file}: ok\n"
        f"  segments          {d['segments']}\n"
        f"  joints            {d['joints']['total']} ({d['joints']['ball']} ball-and-socket, "
        f"{d['joints']['hinge']} hinge)\n"
        f"  DOF               {d['dof']}\n"
        f"  total mass        {d['mass_kg']:.1f} kg\n"
        f"  standing height   {d['standing_height_m']:.3f} m\n"
        f"  base segment      {d['base_segment']}\n"
        f"  reference segment {d['reference_segment']} (highest at rest)"
    )
    emit(d, args.json, text)
    return 0


SIMULATE_LINES = [
    ("input_size", "input size"),
    ("genome_length", "genome length"),
    ("seed", "seed"),
    ("fell_at", "below 75 % at (s)"),
    ("min_height", "min height"),
    ("final_height", "final height"),
    ("distance", "forward distance (units)"),
    ("upright_s", "upright (s)"),
    ("forward_m", "forward (m, COM)"),
    ("fitness", "fitness"),
    ("recorded_fitness", "recorded fitness"),
    ("outcome", "outcome"),
    ("steps", "steps"),
    ("wall_seconds", "wall seconds"),
    ("real_time_factor", "real-time factor"),
]


def cmd_simulate(args) -> int:
    from .simulate import simulate

    body = load_body(args.file)
    d = simulate(body, controller=args.controller, variant=args.variant, seed=args.seed, genome_file=args.genome,
                 seconds=args.seconds, pushes=tuple(args.push or ()), terrain=args.terrain)
    d = {"file": args.file, **d}
    lines = [f"{args.file}: controller {d['controller']}" + (f", variant {d['variant']}" if d.get("variant") else "")
             + f", terrain {d['terrain']}"]
    for key, label in SIMULATE_LINES:
        if key in d:
            lines.append(f"  {label:<26}{fmt(d[key], 6 if 'fitness' in key else 3)}")
    g = d.get("gait")
    if g:
        steps = ", ".join(f"{f}: {n}" for f, n in g["touchdowns"].items())
        lines.append(f"  {'touchdowns per foot':<26}{steps}")
        lines.append(f"  {'cadence (Hz)':<26}{g['cadence_hz']:.2f}")
        lines.append(f"  {'mean stride (m)':<26}{g['mean_stride_m']:.3f}")
        lines.append(f"  {'no foot on the ground':<26}{g['airborne_fraction']:.1%}")
    emit(d, args.json, "\n".join(lines))
    return 0


def _push(text: str) -> tuple[float, float, float]:
    """``T:DV[:DIR]`` of ``--push``: at T seconds, DV m/s towards DIR — back (the default),
    forward, left, right (of the way the body faces) or an angle in degrees from its facing,
    counter-clockwise seen from above (90 = left)."""
    parts = text.split(":")
    try:
        if len(parts) not in (2, 3):
            raise ValueError
        t, dv = float(parts[0]), float(parts[1])
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected T:DV[:DIR] (seconds:metres per second[:back|forward|left|right"
                                         f"|degrees]), found {text!r}") from None
    if len(parts) == 2:
        return t, dv, PUSH_BACK
    d = parts[2].strip().lower()
    if d in PUSH_DIRECTIONS:
        return t, dv, PUSH_DIRECTIONS[d]
    try:
        return t, dv, float(d)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--push {text!r}: the direction must be back, forward, left, right or an"
                                         f" angle in degrees, found {parts[2]!r}") from None


def add_commands(sub) -> None:
    c = sub.add_parser("check-body", help="parse and summarise a body file (a path or a bundled name)")
    c.add_argument("file")
    c.add_argument("--json", action="store_true")
    c.set_defaults(func=cmd_check_body)

    s = sub.add_parser("simulate", help="run one episode of a controller")
    s.add_argument("file")
    s.add_argument("--controller", choices=[*REFERENCE_CONTROLLERS, "random"], default=None)
    s.add_argument("--variant", choices=VARIANTS, default="sin")
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--genome", default=None, help="replay a genome file written by `evolab export`")
    s.add_argument("--seconds", type=float, default=None,
                   help="simulated time (default: the episode's); may exceed a genome's own episode")
    s.add_argument("--terrain", default=None, metavar="SPEC",
                   help="the ground: flat, slope:DEG (> 0 uphill ahead), steps:HEIGHT_M[:SEED] or"
                        " rough:AMPLITUDE_M[:SEED], beyond a flat pad under the body (default: the genome's, else flat)")
    s.add_argument("--push", type=_push, action="append", metavar="T:DV[:DIR]",
                   help="at T s, change the base's velocity by DV m/s towards DIR: back (default), forward,"
                        " left, right or degrees from the facing, counter-clockwise (repeatable)")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=cmd_simulate)

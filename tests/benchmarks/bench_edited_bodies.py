"""The bundled walker on edited humanoids: zero-shot, then warm-started evolution.

    python tests/benchmarks/bench_edited_bodies.py [--generations 3] [--seed 0] [--workers 2]
                                                   [--edits legs+20 legs-20 arms+30 trunk-mass+30 foot-20]

Five edits of ``bodies/humanoid.body``, made here with :mod:`sim.body_edit` (the text stays
the one truth, every other character kept):

* ``legs+20`` / ``legs-20``: both thighs and shanks 20 % longer / shorter (their long axis);
* ``arms+30``: both upper and lower arms 30 % longer;
* ``trunk-mass+30``: upper and lower chest, waist and hip 30 % heavier (``segmentMass``);
* ``foot-20``: the right foot 20 % shorter (its forward axis).

For each, as a user would, through the command line only: ``evolab simulate EDITED
--genome walker --json`` (the bundled walker remapped onto the edited body, docs/design.md
§9: *zero-shot*), then ``evolab run --body EDITED --preset walk --from-genome walker
--generations G --json`` (CMA-ES' mean starts at the remapped walker; λ = 16, so G = 3 is
48 evaluations). A generation *walks* when its elite meets the walking target of
``bench_walking.walks``: upright the whole 10 s episode, ≥ 2 m forward, ≥ 10 touchdowns per
foot, no foot on the ground < 5 % of the time. Printed per edit: the zero-shot figures and
the evaluations until the first walking elite (or "no" within the budget).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(Path(__file__).resolve().parent))
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from bench_walking import walks  # noqa: E402
from sim.body_edit import resize_segment, segment_dims, segment_mass, segment_names, set_segment_mass  # noqa: E402

EPISODE_S = 10.0
AXIS = {"x": 0, "y": 1, "z": 2}


def _ids(text: str, *names: str) -> list[int]:
    return [k for k, n in segment_names(text).items() if any(n.endswith(m) or n.startswith(m) for m in names)]


def _scaled(text: str, ids: list[int], axis: str, factor: float) -> str:
    for k in ids:
        d = list(segment_dims(text)[k])
        d[AXIS[axis]] *= factor
        text = resize_segment(text, k, d)
    return text


def _heavier(text: str, ids: list[int], factor: float) -> str:
    for k in ids:
        text = set_segment_mass(text, k, segment_mass(text, k) * factor)
    return text


def edit(text: str, name: str) -> str:
    """One of the five edits of the humanoid's text."""
    if name in ("legs+20", "legs-20"):
        return _scaled(text, _ids(text, "upper leg", "lower leg"), "y", 1.2 if name == "legs+20" else 0.8)
    if name == "arms+30":
        return _scaled(text, _ids(text, "upper arm", "lower arm"), "x", 1.3)
    if name == "trunk-mass+30":
        return _heavier(text, _ids(text, "upper chest", "lower chest", "waist", "hip"), 1.3)
    if name == "foot-20":
        return _scaled(text, _ids(text, "right foot"), "z", 0.8)
    raise SystemExit(f"unknown edit {name!r}")


EDITS = ("legs+20", "legs-20", "arms+30", "trunk-mass+30", "foot-20")


def evolab(*args: str) -> dict:
    out = subprocess.run([sys.executable, "-m", "app.cli", *args], capture_output=True, text=True, cwd=REPO)
    if out.returncode != 0:
        raise SystemExit(f"evolab {' '.join(args)} failed:\n{out.stderr}")
    return json.loads(out.stdout)


def bench(name: str, text: str, generations: int, seed: int, workers: int, tmp: Path) -> dict:
    path = tmp / f"humanoid-{name}.body"
    path.write_text(text)
    zero = evolab("simulate", str(path), "--genome", "walker", "--json")
    m = zero
    run = evolab("run", "--body", str(path), "--preset", "walk", "--from-genome", "walker",
                 "--generations", str(generations), "--seed", str(seed), "--workers", str(workers),
                 "--data", str(tmp / f"runs-{name}"), "--json")
    evals, first, best = 0, None, None
    for g in run["generations"]:
        evals += g["evaluations"]
        ok = walks(g["elite_upright_s"], g["elite_forward_m"], g["elite_gait"], EPISODE_S)
        if best is None or g["elite_forward_m"] > best["elite_forward_m"]:
            best = g
        if ok and first is None:
            first = evals
    return {"edit": name, "zero_upright_s": m["upright_s"], "zero_forward_m": m["forward_m"],
            "zero_walks": walks(m["upright_s"], m["forward_m"], m.get("gait"), EPISODE_S),
            "evaluations": evals, "evaluations_to_walk": first,
            "best_upright_s": best["elite_upright_s"], "best_forward_m": best["elite_forward_m"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--generations", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--edits", nargs="+", default=list(EDITS), choices=EDITS)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    base = (REPO / "bodies" / "humanoid.body").read_text()
    rows = []
    with tempfile.TemporaryDirectory() as d:
        for name in a.edits:
            r = bench(name, edit(base, name), a.generations, a.seed, a.workers, Path(d))
            rows.append(r)
            if not a.json:
                to_walk = r["evaluations_to_walk"]
                print(f"{name:14s} zero-shot: {r['zero_upright_s']:5.2f} s upright, {r['zero_forward_m']:5.2f} m"
                      f" ({'walks' if r['zero_walks'] else 'does not walk'});"
                      f" warm start: {'walks after ' + str(to_walk) if to_walk else 'no walking elite in'}"
                      f" {'evaluations' if to_walk else str(r['evaluations']) + ' evaluations'}"
                      f" (best elite {r['best_upright_s']:.1f} s, {r['best_forward_m']:.2f} m)", flush=True)
    if a.json:
        print(json.dumps(rows, indent=1))
    else:
        n = sum(r["evaluations_to_walk"] is not None for r in rows)
        print(f"{n} of {len(rows)} edited bodies walk within {a.generations} generations")


if __name__ == "__main__":
    main()

"""Does a person's taste steer the gait? Scripted pickers drive a real ``evolab serve`` over HTTP.

    python tests/benchmarks/bench_steering.py [--seeds 0 1 2] [--tastes knees arms stride left]
                                              [--methods control favour more pairwise]
                                              [--generations 12] [--weight 0.5] [--workers 2]
                                              [--rows rows.json] [--controls earlier-rows.json]

For every seed a no-pick *control* run and, per taste and method, a steered run: each one a
real ``evolab serve --preset walk --paused --new`` in its own data directory, stepped
generation by generation with ``POST /api/run/step`` (lock-step: the picker sees every
generation before the next is bred) and judged only through the HTTP API, as a person's
script would. A taste is a hidden score on the style measures of
``GET /api/runs/{id}/generations/{g}/individuals`` (higher is better); the picker looks only
at the upright heads (outcome ``completed``):

* ``favour`` — favours the two heads its taste likes best, every generation;
* ``more`` — *more like this* on the head it likes best in generation 0, renewed (cleared and
  given again on the then-best head) every four generations;
* ``pairwise`` — answers four informative questions (``GET /api/pair``,
  ``POST /api/preference``) per generation by its taste.

After ``--generations`` generations it prints, per taste and method: the style value of the
elite and the mean of the upright heads of the last generation, how far that mean moved from
the control runs' (in standard deviations of the measure over the control runs' upright
heads), the number of human actions used, and whether the elite still walks (upright the
whole 10 s, forward ≥ 1.5 m) and how many of the last generation's heads do. The steering weight (``POST /api/run/steering``) is set once
per run before the first generation.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]

TASTES = {  # name -> (score of a style, the measure reported, the direction it should move)
    "knees": (lambda s: s["knee_flexion_deg"], "knee_flexion_deg", +1),
    "arms": (lambda s: s["arm_swing_deg"] - s["arm_hang_deg"], "arm_hang_deg", -1),
    "stride": (lambda s: s["stride_m"], "stride_m", +1),
    "left": (lambda s: s["heading_deg"], "heading_deg", +1),
}
METHODS = ("control", "favour", "more", "pairwise")
WALK_S, WALK_M = 10.0, 1.5


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Lab:
    """A real ``evolab serve`` and its HTTP API."""

    def __init__(self, data: Path, seed: int, workers: int):
        self.port, vport = free_port(), free_port()
        self.base = f"http://127.0.0.1:{self.port}"
        exe = Path(sys.executable).with_name("evolab")
        self.proc = subprocess.Popen(
            [str(exe), "serve", "--preset", "walk", "--seed", str(seed), "--paused", "--new", "--data", str(data),
             "--workers", str(workers), "--port", str(self.port), "--viser-port", str(vport)],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
        self.wait(lambda: self.get("/api/run").get("id") is not None, 300, "the lab to start")
        self.run_id = self.get("/api/run")["id"]
        self.actions = 0

    def _call(self, method: str, path: str, body: dict | None = None):
        data = None if body is None else json.dumps(body).encode()
        req = urllib.request.Request(self.base + path, data=data, method=method,
                                     headers={"Content-Type": "application/json"})
        with urllib.request.urlopen(req, timeout=60) as r:
            return json.loads(r.read())

    def get(self, path: str):
        try:
            return self._call("GET", path)
        except (urllib.error.URLError, ConnectionError):
            if self.proc.poll() is not None:
                raise SystemExit(f"evolab serve exited ({self.proc.returncode})") from None
            return {}

    def post(self, path: str, body: dict | None = None):
        return self._call("POST", path, body or {})

    def wait(self, cond, timeout: float, what: str):
        deadline = time.monotonic() + timeout
        while not cond():
            if time.monotonic() > deadline:
                raise SystemExit(f"timed out waiting for {what}")
            time.sleep(0.2)

    def step(self, done: int) -> None:
        """Run one generation and wait until ``done`` generations are complete."""
        self.post("/api/run/step")
        self.wait(lambda: self.get("/api/run").get("generation", 0) >= done
                  and self.get("/api/run").get("in_flight") is None, 1800, f"generation {done - 1}")

    def individuals(self, g: int) -> list[dict]:
        return self.get(f"/api/runs/{self.run_id}/generations/{g}/individuals")

    def mark(self, ind: str, action: str) -> None:
        r = self.post("/api/selection", {"individual": ind, "action": action})
        self.actions += bool(r["recorded"])

    def prefer(self, better: str, worse: str) -> None:
        r = self.post("/api/preference", {"better": better, "worse": worse})
        self.actions += bool(r["recorded"])

    def close(self) -> None:
        try:
            os.killpg(self.proc.pid, signal.SIGINT)
            self.proc.wait(120)
        except (ProcessLookupError, subprocess.TimeoutExpired):
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait()


def upright(inds: list[dict]) -> list[dict]:
    return [i for i in inds if i["outcome"] == "completed" and i.get("style")]


def taste_of(name: str, ind: dict) -> float:
    s = {k: (v if v is not None else 0.0) for k, v in ind["style"].items()}
    return TASTES[name][0](s)


def pick(lab: Lab, method: str, taste: str, g: int, inds: list[dict], state: dict) -> None:
    ups = sorted(upright(inds), key=lambda i: -taste_of(taste, i))
    if not ups:
        return
    if method == "favour":
        for i in ups[:2]:
            lab.mark(i["id"], "favour")
    elif method == "more":
        if g % 4 == 0:
            if state.get("more"):
                lab.mark(state["more"], "clear")
            lab.mark(ups[0]["id"], "more")
            state["more"] = ups[0]["id"]
    elif method == "pairwise":
        by_id = {i["id"]: i for i in inds}
        for _ in range(4):
            p = lab.get("/api/pair")
            if not p:
                return
            a, b = by_id[p["a"]], by_id[p["b"]]
            if not (a.get("style") and b.get("style")):
                return
            ok = {i["id"] for i in ups}
            if (a["id"] in ok) != (b["id"] in ok):  # one of them fell: the one standing is better
                better, worse = (a, b) if a["id"] in ok else (b, a)
            else:
                better, worse = (a, b) if taste_of(taste, a) >= taste_of(taste, b) else (b, a)
            before = lab.actions
            lab.prefer(better["id"], worse["id"])
            if lab.actions == before:  # the same question again: the model has nothing new to ask
                return


def one_run(seed: int, taste: str, method: str, generations: int, weight: float, workers: int, tmp: Path) -> dict:
    lab = Lab(tmp / f"{seed}-{taste}-{method}", seed, workers)
    state: dict = {}
    measure = TASTES[taste][1]
    trace = []  # per generation: the elite's forward m, the upright heads' mean of the measure, their number
    try:
        if method != "control":
            lab.post("/api/run/steering", {"weight": weight})
        for g in range(generations + 1):
            lab.step(g + 1)
            inds = lab.individuals(g)
            best = next(i for i in inds if i["elite"])
            vals = [i["style"][measure] for i in upright(inds) if i["style"].get(measure) is not None]
            trace.append([round(best["forward_m"], 2), round(float(np.mean(vals)), 2) if vals else None, len(vals)])
            if method != "control" and g < generations:
                pick(lab, method, taste, g, inds, state)
        last = inds
    finally:
        lab.close()
    elite = next(i for i in last if i["elite"])
    ups = upright(last)
    return {"seed": seed, "taste": taste, "method": method, "actions": lab.actions,
            "elite": (elite.get("style") or {}).get(measure), "elite_upright_s": elite["upright_s"],
            "elite_forward_m": elite["forward_m"],
            "elite_walks": elite["upright_s"] >= WALK_S - 1e-6 and elite["forward_m"] >= WALK_M,
            "walkers": sum(i["upright_s"] >= WALK_S - 1e-6 and i["forward_m"] >= WALK_M for i in last),
            "upright_values": [i["style"][measure] for i in ups if i["style"].get(measure) is not None],
            "all_upright": {m: [i["style"][m] for i in ups if i["style"].get(m) is not None]
                            for _, m, _ in TASTES.values()},
            "n_upright": len(ups), "trace": trace}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--tastes", nargs="+", default=list(TASTES), choices=list(TASTES))
    ap.add_argument("--methods", nargs="+", default=list(METHODS[1:]), choices=list(METHODS[1:]))
    ap.add_argument("--generations", type=int, default=12)
    ap.add_argument("--weight", type=float, default=0.5)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--rows", default=None, help="also write every run's row as JSON to this file")
    ap.add_argument("--controls", default=None,
                    help="take the control runs' rows from this earlier --rows file (a control has no picks: it"
                         " depends only on the seed, the generations and the code outside the taste model)")
    ap.add_argument("--report", nargs="+", default=None, metavar="ROWS",
                    help="run nothing: print the tables of these --rows files together (e.g. one per seed)")
    args = ap.parse_args()
    if args.report:
        rows = [r for f in args.report for r in json.loads(Path(f).read_text())]
        args.seeds = sorted({r["seed"] for r in rows})
        report(rows, args)
        return
    rows: list[dict] = []
    known = [r for r in json.loads(Path(args.controls).read_text()) if r["method"] == "control"] if args.controls else []
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        for seed in args.seeds:
            plan = [("-", "control")] + [(t, m) for t in args.tastes for m in args.methods]
            for taste, method in plan:
                old = next((r for r in known if r["seed"] == seed), None) if method == "control" else None
                if old is not None:
                    rows.append(old)
                    continue
                r = one_run(seed, args.tastes[0] if taste == "-" else taste, method, args.generations,
                            args.weight, args.workers, Path(tmp))
                r["taste"] = taste
                rows.append(r)
                print(f"seed {seed} {taste:>6} {method:>8}: actions {r['actions']:2d}, elite walks"
                      f" {r['elite_walks']} ({r['elite_upright_s']:.1f} s, {r['elite_forward_m']:.2f} m),"
                      f" {r['n_upright']} upright  [{(time.perf_counter() - t0) / 60:.1f} min]",
                      file=sys.stderr, flush=True)
                if args.rows:
                    Path(args.rows).write_text(json.dumps(rows, indent=1))
    report(rows, args)


def moved_sd(r: dict, rows: list[dict]) -> float:
    """How far run ``r``'s upright heads' mean moved towards its taste from the same seed's
    control, in SD of the measure over every control run's upright heads."""
    _, measure, sign = TASTES[r["taste"]]
    ctrl = next(c for c in rows if c["method"] == "control" and c["seed"] == r["seed"])
    pooled = [v for c in rows if c["method"] == "control" for v in c["all_upright"][measure]]
    sd = float(np.std(pooled)) if len(pooled) > 1 else float("nan")
    cvals = ctrl["all_upright"][measure]
    mean = float(np.mean(r["upright_values"])) if r["upright_values"] else float("nan")
    cmean = float(np.mean(cvals)) if cvals else float("nan")
    return sign * (mean - cmean) / sd if sd and sd == sd else float("nan")


def report(rows: list[dict], args) -> None:
    print(f"steering benchmark: walk preset, humanoid, {args.generations} generations, steering weight"
          f" {args.weight:g}, seeds {' '.join(map(str, args.seeds))}")
    print("| taste | method | moved per seed (SD) | seeds ≥ 2 SD | seeds whose elite walks | most actions |")
    print("|---|---|---|---|---|---|")
    for taste in args.tastes:
        for method in args.methods:
            rs = sorted((r for r in rows if r["taste"] == taste and r["method"] == method), key=lambda r: r["seed"])
            if not rs:
                continue
            moved = [moved_sd(r, rows) for r in rs]
            print(f"| {taste} | {method} | {', '.join(f'{m:+.1f}' for m in moved)} | {sum(m >= 2 for m in moved)} of"
                  f" {len(rs)} | {sum(r['elite_walks'] for r in rs)} of {len(rs)} | {max(r['actions'] for r in rs)} |")
    print()
    print("| taste | measure | method | seed | actions | elite value | upright heads' mean | control mean |"
          " moved (SD of the controls' upright heads) | elite walks (10 s, ≥ 1.5 m) | heads that walk |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for taste in args.tastes:
        _, measure, sign = TASTES[taste]
        for method in args.methods:
            for r in rows:
                if r["taste"] != taste or r["method"] != method:
                    continue
                ctrl = next(c for c in rows if c["method"] == "control" and c["seed"] == r["seed"])
                cvals = ctrl["all_upright"][measure]
                mean = float(np.mean(r["upright_values"])) if r["upright_values"] else float("nan")
                cmean = float(np.mean(cvals)) if cvals else float("nan")
                moved = moved_sd(r, rows)
                ev = "—" if r["elite"] is None else f"{r['elite']:.2f}"
                print(f"| {taste} | `{measure}` | {method} | {r['seed']} | {r['actions']} | {ev} | {mean:.2f} |"
                      f" {cmean:.2f} | {moved:+.1f} | {'yes' if r['elite_walks'] else 'no'}"
                      f" ({r['elite_upright_s']:.1f} s, {r['elite_forward_m']:.2f} m) | {r.get('walkers', '?')} |")


if __name__ == "__main__":
    main()

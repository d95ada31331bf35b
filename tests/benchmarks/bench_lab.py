"""Evaluations/s of the lab with a browser connected against a headless run, and the scene rate.

The same run (body, preset, variant, seed: identical evaluations, the simulation is
deterministic) is evolved for ``--generations`` generations in four ways, each in a fresh
data directory, with ``--workers`` worker processes:

1. headless: the runner alone, as ``evolab run`` does;
2. lab, no client: the Lab with the Viser hub running (every browser tab has its own scene
   and GUI, so with no tab the animation thread has nothing to update);
3. lab + browser, lab tab in the background: Debian's headless Chromium connected to the
   Viser page, receiving and applying every scene update, while another tab is in front
   (so Chromium draws the lab at about 1 frame/s);
4. lab + browser drawing: the lab tab in front. This machine has no GPU: Chromium draws
   WebGL in software (SwiftShader) on the same two CPUs the workers need — about one
   core at ~8 frames/s — which no scheduling setting here can keep off the workers (the
   sandbox ignores ``nice`` and SCHED_IDLE; Chromium also renices its GPU process). On a
   laptop the GPU draws.

It prints evaluations/s (Σ evaluations / Σ generation seconds) for each, their ratio to
the headless run, the browser's drawing rate, and the server-side scene update rate
measured by the LabView while the run evolved (the animation loop targets 40 Hz).

    python tests/benchmarks/bench_lab.py [--generations 4] [--workers 2] [--json]
"""

from __future__ import annotations

import argparse
import json
from dataclasses import asdict
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "tests"))

from app.lab import Lab, LabOptions  # noqa: E402
from app.runs.store import Store  # noqa: E402
from bench_evolution import headless_run  # noqa: E402  (this folder is on sys.path when run as a script)
from sim.parser import load_body  # noqa: E402


def rate(gens) -> float:
    return sum(g["evaluations"] for g in gens) / sum(g["seconds"] for g in gens)


def headless(body, args) -> list[dict]:
    return headless_run(body, args.preset, args.variant, args.seed, args.generations, args.workers)


FPS_JS = """() => new Promise(done => { let n = 0; const t0 = performance.now();
  function tick() { n++; if (performance.now() - t0 < 3000) requestAnimationFrame(tick);
                    else done(n * 1000 / (performance.now() - t0)); }
  requestAnimationFrame(tick); })"""


def lab_run(body, args, browser: str | None) -> tuple[list[dict], list[float], float | None]:
    """browser: None, "background" (lab tab behind another tab) or "foreground"."""
    import viser

    from app.viewer.view import LabView
    from browser_support import CHROMIUM, CHROMIUM_ARGS, free_port

    with tempfile.TemporaryDirectory() as d:
        store = Store(d)
        lab = Lab(store, LabOptions(body_name=body.name, body_text=body.source, preset=args.preset,
                                    variant=args.variant, seed=args.seed, workers=args.workers))
        port = free_port()
        server = viser.ViserServer(host="127.0.0.1", port=port, verbose=False)
        view = LabView(server, lab)
        pw = chromium = None
        fps = None
        rates: list[float] = []
        done = threading.Event()

        def sample():
            while not done.wait(0.5):
                if view.tick_hz:
                    rates.append(view.tick_hz)

        try:
            if browser:
                from playwright.sync_api import sync_playwright

                pw = sync_playwright().start()
                chromium = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True)
                context = chromium.new_context(viewport={"width": 1280, "height": 800})
                page = context.new_page()
                page.goto(f"http://127.0.0.1:{port}/")
                page.wait_for_selector("canvas", timeout=60_000)
                if browser == "background":
                    front = context.new_page()
                    front.goto("about:blank")
                    front.bring_to_front()
            sampler = threading.Thread(target=sample, daemon=True)
            sampler.start()
            run_id = lab.start()
            deadline = time.monotonic() + 3600
            while time.monotonic() < deadline and len(store.generations(run_id)) < args.generations:
                if browser and fps is None and len(store.generations(run_id)) >= 1:
                    fps = page.evaluate(FPS_JS)  # frames the browser draws while evolution runs
                time.sleep(0.2)
            lab.shutdown()
            gens = [asdict(g) for g in store.generations(run_id)[: args.generations]]
        finally:
            done.set()
            if chromium is not None:
                chromium.close()
            if pw is not None:
                pw.stop()
            view.close()
            server.stop()
            store.close()
        return gens, rates, fps


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--body", default=str(REPO / "bodies" / "humanoid.body"))
    ap.add_argument("--preset", default="interactive")
    ap.add_argument("--variant", default="sin")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--generations", type=int, default=4)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    body = load_body(args.body)
    h = headless(body, args)
    lab_gens, lab_hz, _ = lab_run(body, args, None)
    br_gens, br_hz, br_fps = lab_run(body, args, "background")
    fg_gens, fg_hz, fg_fps = lab_run(body, args, "foreground")
    same = [g["best"] for g in h] == [g["best"] for g in lab_gens] == [g["best"] for g in br_gens] == [
        g["best"] for g in fg_gens]
    res = {
        "body": body.name, "preset": args.preset, "variant": args.variant, "seed": args.seed,
        "generations": args.generations, "workers": args.workers, "identical_statistics": same,
        "headless_evaluations_per_s": rate(h),
        "lab_evaluations_per_s": rate(lab_gens),
        "lab_browser_evaluations_per_s": rate(br_gens),
        "lab_vs_headless": rate(lab_gens) / rate(h),
        "lab_browser_vs_headless": rate(br_gens) / rate(h),
        "scene_hz_median_no_client": statistics.median(lab_hz) if lab_hz else None,
        "scene_hz_min_no_client": min(lab_hz) if lab_hz else None,
        "scene_hz_median_browser": statistics.median(br_hz) if br_hz else None,
        "scene_hz_min_browser": min(br_hz) if br_hz else None,
        "browser_background_fps": br_fps,
        "lab_browser_drawing_evaluations_per_s": rate(fg_gens),
        "lab_browser_drawing_vs_headless": rate(fg_gens) / rate(h),
        "browser_drawing_fps": fg_fps,
        "scene_hz_median_browser_drawing": statistics.median(fg_hz) if fg_hz else None,
    }
    if args.json:
        print(json.dumps(res, indent=1))
        return
    print(f"{body.name}, preset {args.preset}, variant {args.variant}, seed {args.seed}: {args.generations} generations,"
          f" {args.workers} workers (identical statistics in all three: {same})")
    print(f"  headless run                 {res['headless_evaluations_per_s']:7.1f} evaluations/s")
    print(f"  lab, no client               {res['lab_evaluations_per_s']:7.1f} evaluations/s"
          f"  ({res['lab_vs_headless']:.1%} of headless)")
    print(f"  lab + browser, tab behind    {res['lab_browser_evaluations_per_s']:7.1f} evaluations/s"
          f"  ({res['lab_browser_vs_headless']:.1%} of headless; connected, drawing {br_fps or 0:.1f} frames/s)")
    print(f"  lab + browser drawing        {res['lab_browser_drawing_evaluations_per_s']:7.1f} evaluations/s"
          f"  ({res['lab_browser_drawing_vs_headless']:.1%} of headless; software WebGL at {fg_fps or 0:.1f}"
          f" frames/s on the workers' CPUs)")
    hz = lambda v: "–" if v is None else f"{v:.1f}"  # noqa: E731  (None: no tab, nothing updated)
    print(f"  scene updates (server side)  median {hz(res['scene_hz_median_no_client'])} Hz without a client,"
          f" {hz(res['scene_hz_median_browser'])} Hz with the browser (min {hz(res['scene_hz_min_browser'])} Hz)")


if __name__ == "__main__":
    main()

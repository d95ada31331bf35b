"""A normal install works: ``pip install .`` (not editable) into a fresh virtualenv, then,
from a directory outside the checkout, ``evolab check-body humanoid`` finds the bundled
body and ``evolab serve`` serves the lab, the API and the static page (package data, not
paths relative to the checkout).

    python3 tests/check_install.py [--venv DIR]

Run by ``.ci/run`` before the test suite; exits non-zero with the reason on failure.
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
import urllib.request
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def get(url: str) -> bytes:
    with urllib.request.urlopen(url, timeout=60) as r:  # generous: a loaded machine answers late, not never
        return r.read()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--venv", default=None, help="where to make the virtualenv (default: a temporary directory)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        venv = Path(args.venv or Path(tmp) / "venv")
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
        subprocess.run([str(venv / "bin" / "pip"), "install", "-q", str(REPO)], check=True)
        evolab = str(venv / "bin" / "evolab")
        elsewhere = Path(tmp) / "elsewhere"
        elsewhere.mkdir()

        r = subprocess.run([evolab, "check-body", "humanoid", "--json"], cwd=elsewhere, capture_output=True,
                           text=True, timeout=120)
        assert r.returncode == 0, f"evolab check-body humanoid failed:\n{r.stderr}"
        d = json.loads(r.stdout)
        assert d["segments"] == 18 and d["dof"] == 43, d
        where = subprocess.run([str(venv / "bin" / "python"), "-c", "import app; print(app.__file__)"],
                               cwd=elsewhere, capture_output=True, text=True, check=True).stdout.strip()
        assert Path(where).is_relative_to(venv), f"app was imported from {where}, not from the install"
        print(f"check-body humanoid: {d['segments']} segments, {d['dof']} DOF (app from {where})")

        # package data read by actions: the bundled walker, simulated by name and shown by the lab
        r = subprocess.run([evolab, "simulate", "humanoid", "--genome", "walker", "--json"], cwd=elsewhere,
                           capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, f"evolab simulate humanoid --genome walker failed:\n{r.stderr}"
        walk = json.loads(r.stdout)
        assert walk["upright_s"] >= 9.9 and walk["forward_m"] >= 2.0, walk
        print(f"simulate --genome walker: {walk['upright_s']:.1f} s upright, {walk['forward_m']:.2f} m")
        show = ("import sys\n"
                "from app.lab.service import Lab, LabOptions\n"
                "from app.runs.store import Store\n"
                "lab = Lab(Store(sys.argv[1]), LabOptions())\n"
                "r = lab.bundled_walker()\n"
                "assert r.upright_s >= 9.9 and len(r.frames) > 100, (r.upright_s, len(r.frames))\n")
        r = subprocess.run([str(venv / "bin" / "python"), "-c", show, str(elsewhere / "walker.sqlite")],
                           cwd=elsewhere, capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, f"the lab's show-the-bundled-walker failed:\n{r.stderr}"
        print("the lab's bundled walker: re-simulated from the installed package data")

        port, vport = free_port(), free_port()
        proc = subprocess.Popen([evolab, "serve", "--body", "small", "--preset", "smoke", "--backend", "serial",
                                 "--data", str(elsewhere / "data"), "--port", str(port), "--viser-port", str(vport)],
                                cwd=elsewhere, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        try:
            base = f"http://127.0.0.1:{port}"
            deadline = time.monotonic() + 120
            while True:
                if proc.poll() is not None:
                    raise AssertionError(f"evolab serve exited:\n{proc.stdout.read()}")
                try:
                    health = json.loads(get(base + "/api/health"))
                    break
                except OSError:
                    if time.monotonic() > deadline:
                        raise AssertionError("evolab serve did not come up") from None
                    time.sleep(0.1)
            page = get(base + "/").decode()
            assert "evolab" in page and "/docs" in page, page[:200]
            assert get(base + "/static/index.html").decode() == page
            assert json.loads(get(base + "/api/body"))["name"] == "small"
            assert get(f"http://127.0.0.1:{vport}/")  # the viewer answers
            print(f"serve: health {health['status']}, run {health['run_id']}, the page and the viewer answer")
        finally:
            proc.send_signal(signal.SIGINT)
            try:
                out, _ = proc.communicate(timeout=60)
            except subprocess.TimeoutExpired:
                proc.kill()
                out, _ = proc.communicate()
        assert proc.returncode == 0, f"evolab serve did not stop cleanly ({proc.returncode}):\n{out}"
    print("a normal install works")
    return 0


if __name__ == "__main__":
    os.environ.pop("PYTHONPATH", None)
    sys.exit(main())

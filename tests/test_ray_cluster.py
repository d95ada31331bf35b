"""The README's *Scaling out* recipe, for real: a token-authenticated Ray cluster (Ray >=
2.61) of a head and a second node started with ``ray start`` on this machine, one CPU
each, joined with ``evolab run --backend ray --ray-address HOST:PORT``; the run's
statistics equal the serial backend's. A wrong token is refused in one line.

The cluster's processes are ended by id: ``ray start`` runs in a session of its own and
every daemon it leaves (GCS, raylet, agents, workers) keeps that session, so the finaliser
kills exactly those — ``ray stop`` would end every Ray process on the machine."""

from __future__ import annotations

import json
import os
import secrets
import shutil
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

from support import evolab, free_port, scaled, stats_without_time, wait_until

pytest.importorskip("ray")

pytestmark = pytest.mark.slow

RAY = Path(sys.executable).with_name("ray")
RUN = ("run", "--body", "small", "--preset", "smoke", "--seed", "3", "--json")


def _session(sid: int) -> list[int]:
    """The processes of session ``sid``."""
    pids = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as f:
                    fields = f.read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[3]) == sid:
                pids.append(int(entry))
    return pids


def _end_sessions(sids: list[int]) -> None:
    for sid in sids:
        for pid in _session(sid):
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
    wait_until(lambda: not any(_session(s) for s in sids), 60, 0.1, what="the cluster's processes to end")


def _cluster_cpus(address: str, env: dict) -> tuple[int, float]:
    """(alive nodes, CPUs) of the cluster, as a driver that joins it sees them."""
    probe = ("import json, ray; ray.init(address=%r, log_to_driver=False);"
             " print(json.dumps([sum(n['Alive'] for n in ray.nodes()), ray.cluster_resources().get('CPU', 0)]))")
    r = subprocess.run([sys.executable, "-c", probe % address], env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    nodes, cpus = json.loads(r.stdout.strip().splitlines()[-1])
    return nodes, cpus


@pytest.fixture(scope="module")
def cluster():
    """A head and a second node, token-authenticated, one CPU each: (address, environment)."""
    env = {**os.environ, "RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN": secrets.token_hex(32),
           "RAY_USAGE_STATS_ENABLED": "0"}
    root = Path(tempfile.mkdtemp(prefix="evray", dir="/tmp"))  # short: Ray's socket paths must fit in 107 bytes
    port = free_port()
    address = f"127.0.0.1:{port}"
    sessions: list[int] = []

    def ray_start(name: str, *args) -> None:
        proc = subprocess.Popen([str(RAY), "start", *args, "--num-cpus", "1", "--disable-usage-stats",
                                 "--temp-dir", str(root / name), "--dashboard-agent-listen-port", str(free_port())],
                                env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                start_new_session=True)
        sessions.append(proc.pid)
        out, _ = proc.communicate(timeout=scaled(180))
        assert proc.returncode == 0, out

    try:
        ray_start("head", "--head", "--port", str(port), "--include-dashboard=false",
                  "--dashboard-port", str(free_port()))
        ray_start("node", "--address", address)
        wait_until(lambda: _cluster_cpus(address, env) == (2, 2.0), 180, 1.0, what="both nodes in the cluster")
        yield address, env
    finally:
        _end_sessions(sessions)
        shutil.rmtree(root, ignore_errors=True)


def _run(data: Path, *backend, env=None):
    r = subprocess.run([sys.executable, "-m", "app.cli", *RUN, "--data", str(data), *backend], env=env,
                       capture_output=True, text=True, timeout=600, cwd=Path(__file__).resolve().parent.parent)
    return r


def test_a_run_on_a_token_authenticated_two_node_cluster_equals_serial(cluster, tmp_path):
    address, env = cluster
    # two workers of one CPU each on two one-CPU nodes: an actor on each node
    r = _run(tmp_path / "ray", "--backend", "ray", "--ray-address", address, "--workers", "2", env=env)
    assert r.returncode == 0, r.stderr
    on_cluster = json.loads(r.stdout)
    serial = json.loads(evolab(*RUN, "--data", tmp_path / "serial", "--backend", "serial").stdout)
    assert len(serial["generations"]) == 3
    assert stats_without_time(on_cluster["generations"]) == stats_without_time(serial["generations"])


def test_a_wrong_token_is_refused_in_one_line(cluster, tmp_path):
    address, env = cluster
    r = _run(tmp_path / "wrong", "--backend", "ray", "--ray-address", address, "--workers", "2",
             env={**env, "RAY_AUTH_TOKEN": secrets.token_hex(32)})
    last = r.stderr.strip().splitlines()[-1]
    assert r.returncode == 1 and "Traceback" not in r.stderr, r.stderr
    assert last.startswith(f"evolab: cannot join the Ray cluster at {address}: ") and "RAY_AUTH_TOKEN" in last, last

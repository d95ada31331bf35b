"""What every test shares: the machine's measured slowdown in pytest's header (every deadline
of the suite is scaled by it: ``support.slowdown``), and the ``slow`` marker on the long tests,
so that ``pytest -m "not slow"`` is the quick subset for development (the README says how long
it takes). ``support.py`` holds the helpers (free ports, ``wait_until``, the small lab, a real
``evolab serve``), ``browser_support.py`` the Chromium ones."""

from __future__ import annotations

import pytest

from support import slowdown

#: Test files whose tests run real servers, browsers, clusters or many real generations: each
#: takes seconds to minutes (measured with ``pytest --durations=0``).
SLOW_FILES = frozenset({
    "test_backup.py", "test_browser.py", "test_browser_frame.py", "test_browser_runs.py",
    "test_browser_steering.py", "test_browser_views.py", "test_cli_tree.py", "test_cmaes.py",
    "test_elite_full.py", "test_engine.py", "test_fork_run.py", "test_hostile_api.py", "test_hostile_cli.py",
    "test_hostile_serve.py", "test_lifecycle.py", "test_ray_cluster.py", "test_replay_export.py",
    "test_serve.py", "test_signals.py", "test_steering.py", "test_store_file.py", "test_walking.py",
})


def pytest_report_header(config):
    return f"evolab: this machine is {slowdown():.2f}x slower than the reference (deadlines scaled by it)"


def pytest_collection_modifyitems(config, items):
    for item in items:
        if item.path.name in SLOW_FILES or item.get_closest_marker("browser"):
            item.add_marker(pytest.mark.slow)

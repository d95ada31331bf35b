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
    # in-process labs and viewers that run real generations, humanoid episodes through the CLI, grids of 100
    "test_client_view.py", "test_controller.py", "test_framing.py", "test_lineage_api.py", "test_resume_run.py",
    "test_runs_tab.py", "test_steering_view.py", "test_tree_lab.py", "test_tree_tab.py",
    "test_push.py", "test_push_view.py",
})
#: Single tests of other files that take seconds (real humanoid episodes, evolution, child
#: processes, property tests with many examples), measured with ``pytest --durations``.
SLOW_TESTS = frozenset({
    "test_cpg.py::test_amplitude_zero_reproduces_hold_exactly",
    "test_cpg.py::test_cpg_and_hybrid_work_on_every_bundled_body",
    "test_cpg.py::test_every_model_evolves_every_variant",
    "test_cpg.py::test_the_hybrid_with_zero_correction_equals_cpg",
    "test_datadir.py::test_a_killed_holder_leaves_no_stale_lock",
    "test_datadir.py::test_a_store_a_missing_or_an_empty_file_passes",
    "test_datadir.py::test_one_server_per_data_directory",
    "test_encoding.py::test_batched_vectors",
    "test_encoding.py::test_components_properties",
    "test_encoding.py::test_spatial_properties",
    "test_measure.py::test_a_push_changes_the_whole_body_velocity_backwards_at_its_time",
    "test_parser.py::test_arbitrary_text_only_body_file_errors",
    "test_parser.py::test_mutated_humanoid",
    "test_probe.py::test_a_genomes_replay_in_a_child_equals_the_in_process_episode",
    "test_run_words.py::test_the_tabs_speak_the_current_and_the_opened_runs_model",
    "test_store.py::test_a_store_of_main_8c37aa8_opens_migrated_and_resumes_exactly",
    "test_style.py::test_run_json_statistics_and_the_store_carry_every_heads_style",
    "test_world.py::test_joint_limits_hold_when_driven_past_them",
    "test_remap_cpg.py::test_run_from_genome_starts_at_it_and_is_deterministic",
    "test_remap_cpg.py::test_fork_body_on_a_cpg_run",
    "test_remap_cpg.py::test_the_bundled_walker_walks_on_legs_ten_percent_longer",
    "test_api.py::test_restart_and_put_body",
    "test_probe.py::test_a_body_too_slow_to_simulate_is_stopped_at_the_limit",
})


def pytest_report_header(config):
    return f"evolab: this machine is {slowdown():.2f}x slower than the reference (deadlines scaled by it)"


def pytest_collection_modifyitems(config, items):
    for item in items:
        name = f"{item.path.name}::{item.originalname}"
        if item.path.name in SLOW_FILES or name in SLOW_TESTS or item.get_closest_marker("browser"):
            item.add_marker(pytest.mark.slow)

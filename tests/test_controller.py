"""The neural controller and the thesis' five variants on the humanoid (§7.2.4, docs/design.md §4)."""

import json
import re
import subprocess
import sys

import numpy as np
import pytest

from evolution.controllers.neural import NeuralController
from evolution.controllers.output import NODES_PER_JOINT
from evolution.settings import THESIS_VARIANTS as VARIANTS, ControllerSettings
from sim.episode import Episode
from sim.parser import load_body
from sim.rollout import run
from support import REPO

HUMANOID = load_body(REPO / "bodies" / "humanoid.body")


def readme_variant_table() -> dict[str, tuple[int, int]]:
    """The README's table of input sizes and genome lengths for the humanoid."""
    text = (REPO / "README.md").read_text()
    rows = re.findall(r"^\|\s*`([a-z-]+)`\s*\|\s*(\d+)\s*\|\s*(\d+)\s*\|", text, flags=re.M)
    return {v: (int(i), int(g)) for v, i, g in rows if v in VARIANTS}


def test_input_sizes_and_genome_lengths_match_the_readme():
    table = readme_variant_table()
    assert set(table) == set(VARIANTS)
    for v in VARIANTS:
        c = NeuralController(HUMANOID, v)
        assert (c.input_size, c.genome_length) == table[v], v
        hidden = ControllerSettings().hidden
        assert c.shape.n_hidden == hidden and c.shape.n_out == NODES_PER_JOINT * len(HUMANOID.joints)


def expected_input_size(body, variant: str, cs: ControllerSettings) -> int:
    """Input sizes from the body's structure (§7.2.4; docs/design.md §4), independent of the code that
    builds the inputs: S − 1 segments relative to the base, 3 numbers per position and per
    velocity; one number per DOF for angles, velocities and the previous output; the
    weighted qualitative encodings use (n + 1)³ cells for a 3-vector or a ball joint's
    three DOFs (spatial, §7.2.2) and n + 1 cells for a scalar or a hinge (§7.2.1)."""
    rel = len(body.segments) - 1
    cells1, cells3 = cs.subdivisions + 1, (cs.subdivisions + 1) ** 3
    per_joint_qual = body.n_ball * cells3 + body.n_hinge * cells1
    return {
        "sin": cs.sin_subdivisions + 1,
        "quant-vector": 3 * rel + 3 * rel + body.dof,
        "qual-vector": cells3 * rel + cells3 * rel + per_joint_qual,
        "quant-joint": 3 * body.dof,
        "qual-joint": 3 * per_joint_qual,
    }[variant]


@pytest.mark.parametrize("name", ["humanoid", "small", "quadruped"])
def test_input_sizes_and_genome_lengths_follow_the_formula(name):
    body = load_body(REPO / "bodies" / f"{name}.body")
    cs = ControllerSettings()
    for v in ("sin", "quant-vector", "qual-vector", "quant-joint", "qual-joint"):
        c = NeuralController(body, v)
        n_in, n_out = expected_input_size(body, v, cs), NODES_PER_JOINT * len(body.joints)
        assert c.input_size == n_in, (name, v)
        assert c.genome_length == (n_in + 1) * cs.hidden + (cs.hidden + 1) * n_out, (name, v)  # weights + biases


def test_hidden_and_output_layers_are_the_same_for_all_variants():
    shapes = {(NeuralController(HUMANOID, v).shape.n_hidden, NeuralController(HUMANOID, v).shape.n_out)
              for v in VARIANTS}
    assert len(shapes) == 1


@pytest.mark.parametrize("variant", VARIANTS)
def test_every_variant_runs_a_full_humanoid_episode_through_the_cli(variant):
    r = subprocess.run([sys.executable, "-m", "app.cli", "simulate", str(REPO / "bodies" / "humanoid.body"),
                        "--controller", "random", "--variant", variant, "--seed", "4", "--json"],
                       capture_output=True, text=True, cwd=REPO, timeout=120)
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    c = NeuralController(HUMANOID, variant)
    assert d["variant"] == variant and d["steps"] == 500
    assert d["input_size"] == c.input_size and d["genome_length"] == c.genome_length
    assert d["blown_up"] is False and 0.0 <= d["min_height"] <= 1.0


@pytest.mark.parametrize("variant", VARIANTS)
def test_same_seed_same_trajectory(variant):
    ep = Episode(HUMANOID)
    c = NeuralController(HUMANOID, variant)

    def trajectory(seed):
        c.set_genome(c.random_genome(np.random.default_rng(seed)))
        r = run(ep, c, 150, record_every=1)
        return r.positions

    a, b = trajectory(8), trajectory(8)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, trajectory(9))


def test_controller_outputs_are_bounded_and_recurrent_variants_see_their_output():
    ep = Episode(HUMANOID)
    w = ep.settings.max_joint_speed
    for v in VARIANTS:
        c = NeuralController(HUMANOID, v)
        c.set_genome(c.random_genome(np.random.default_rng(1)))
        ep.reset()
        c.reset(ep)
        v1 = c.act(ep).copy()
        assert v1.shape == (HUMANOID.dof,) and np.all(np.abs(v1) <= w + 1e-12)
        x1 = c._x.copy()
        c.act(ep)  # same physical state (no step), different previous output for recurrent variants
        assert np.array_equal(x1, c._x) == (not c.variant.recurrent), v


def test_random_genomes_are_standard_normal_and_seeded():
    c = NeuralController(HUMANOID, "sin")
    g1 = c.random_genome(np.random.default_rng(3))
    assert np.array_equal(g1, c.random_genome(np.random.default_rng(3)))
    assert abs(g1.mean()) < 0.05 and abs(g1.std() - 1) < 0.05 and g1.shape == (c.genome_length,)


def test_variant_input_parts_follow_the_body():
    small = load_body(REPO / "bodies" / "small.body")
    for body in (HUMANOID, small):
        for v in VARIANTS:
            c = NeuralController(body, v)
            parts = c.variant.describe()
            assert sum(p["inputs"] for p in parts) == c.input_size
    qv = NeuralController(HUMANOID, "qual-vector").variant.describe()
    names = {p["name"]: p for p in qv}
    assert names["segment positions"]["count"] == 17 and names["segment positions"]["inputs"] == 17 * 27
    assert names["previous output (hinges)"]["count"] == 4 and names["previous output (hinges)"]["inputs"] == 12


def test_sin_input_table_equals_encoding_on_the_fly():
    from evolution.controllers.encoding import encode_1d

    ep = Episode(HUMANOID)
    c = NeuralController(HUMANOID, "sin")
    cs = ControllerSettings()
    c.set_genome(c.random_genome(np.random.default_rng(0)))
    ep.reset()
    c.reset(ep)
    for _ in range(120):
        c.act(ep)
        want = encode_1d(np.sin(2 * np.pi * ep.time / cs.sin_period), -1.0, 1.0, cs.sin_subdivisions)
        assert np.array_equal(c._x, want)
        ep.step(np.zeros(HUMANOID.dof))

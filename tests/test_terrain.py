"""Terrains (sim/terrain.py): the spec, the world's boxes, bit-identical replays, collisions
where the surface says, the head's height over the ground, the setting stored with a run
and restored on resume, the command line, the API and the viewer's boxes."""

from __future__ import annotations

import json
import math
import shutil
import sqlite3
from dataclasses import replace

import dartpy as dart
import numpy as np
import pytest

from app.cli.main import main
from app.runs.config import RunConfig
from app.runs.store import Store
from sim.controllers import REFERENCE_CONTROLLERS
from sim.episode import Episode
from sim.parser import load_body
from sim.rollout import run
from sim.settings import PhysicsSettings
from sim.terrain import MAX_ROUGH, MAX_SLOPE_DEG, MAX_STEP, PAD_MARGIN, STEP_TREAD, Terrain, TerrainError
from sim.world import _iso, _shape_node, build_world, rest_footprint, terrain_ground
from support import REPO, api_client, evolab, small_lab

BODIES = REPO / "bodies"
SMALL = load_body(BODIES / "small.body")
HUMANOID = load_body(BODIES / "humanoid.body")
TERRAINS = ("flat", "slope:5", "slope:-5", "steps:0.03", "rough:0.02:3")


# ---- the spec ------------------------------------------------------------------------------
@pytest.mark.parametrize("text, canonical", [
    ("flat", "flat"), (" FLAT ", "flat"), ("slope:5", "slope:5"), ("slope:+5.0", "slope:5"),
    ("slope:-2.5", "slope:-2.5"), ("steps:0.03", "steps:0.03"), ("steps:0.03:0", "steps:0.03"),
    ("steps:.05:7", "steps:0.05:7"), ("rough:0.02", "rough:0.02"), ("Rough:2e-2:11", "rough:0.02:11"),
])
def test_parse_accepts_and_keeps_a_canonical_text(text, canonical):
    t = Terrain.parse(text)
    assert str(t) == canonical and Terrain.parse(str(t)) == t


def test_parse_reads_kind_value_and_seed():
    assert Terrain.parse("steps:0.03:4") == Terrain("steps", 0.03, 4)
    assert Terrain.parse("slope:-5") == Terrain("slope", -5.0, 0)
    assert Terrain.parse("flat").flat and not Terrain.parse("rough:0.01").flat


EXPECTED = "terrain: expected flat, slope:DEG, steps:HEIGHT_M[:SEED] or rough:AMPLITUDE_M[:SEED], found "


@pytest.mark.parametrize("text", ["slop:5", "", "slope", "slope:", "slope:5:1", "steps", "steps:x",
                                  "rough:0.02:-1", "rough:0.02:1.5", "flat:1", "hills:3", "slope:nan",
                                  "slope:inf", "steps:0.03:1:2"])
def test_parse_rejects_what_it_cannot_read(text):
    with pytest.raises(TerrainError) as e:
        Terrain.parse(text)
    assert str(e.value) == EXPECTED + repr(text)


@pytest.mark.parametrize("text, why", [
    ("slope:0", f"terrain: slope:DEG needs 0 < |DEG| <= {MAX_SLOPE_DEG:g} (0 is flat), found 'slope:0'"),
    ("slope:31", f"terrain: slope:DEG needs 0 < |DEG| <= {MAX_SLOPE_DEG:g} (0 is flat), found 'slope:31'"),
    ("steps:0", f"terrain: steps:HEIGHT_M needs 0 < HEIGHT_M <= {MAX_STEP:g}, found 'steps:0'"),
    ("steps:-0.1", f"terrain: steps:HEIGHT_M needs 0 < HEIGHT_M <= {MAX_STEP:g}, found 'steps:-0.1'"),
    ("rough:0.3", f"terrain: rough:AMPLITUDE_M needs 0 < AMPLITUDE_M <= {MAX_ROUGH:g}, found 'rough:0.3'"),
])
def test_parse_rejects_out_of_range_values_in_one_line(text, why):
    with pytest.raises(TerrainError) as e:
        Terrain.parse(text)
    assert str(e.value) == why


def test_the_setting_is_validated_canonical_and_defaults_to_flat_for_old_records():
    assert PhysicsSettings().terrain == "flat"
    assert PhysicsSettings(terrain="Slope:5.0").terrain == "slope:5"
    with pytest.raises(ValueError, match="found 'slop:5'"):
        PhysicsSettings(terrain="slop:5")
    old = PhysicsSettings().to_dict()
    del old["terrain"]  # a run stored before terrains existed
    assert PhysicsSettings.from_dict(old) == PhysicsSettings()
    d = RunConfig("small", SMALL.source, physics=PhysicsSettings(terrain="steps:0.03:2")).to_dict()
    assert RunConfig.from_dict(json.loads(json.dumps(d))).physics.terrain == "steps:0.03:2"


def test_a_preset_may_set_the_terrain_and_the_option_overrides_it(monkeypatch):
    from evolution import settings as es

    monkeypatch.setitem(es.PRESETS, "hill", replace(es.PRESETS["smoke"], physics=(("terrain", "slope:4"),)))
    assert RunConfig.from_preset("small", SMALL.source, "hill").physics.terrain == "slope:4"
    assert RunConfig.from_preset("small", SMALL.source, "hill", terrain="flat").physics.terrain == "flat"
    assert RunConfig.from_preset("small", SMALL.source, "smoke").physics.terrain == "flat"
    with pytest.raises(ValueError, match="found 'bumpy'"):
        RunConfig.from_preset("small", SMALL.source, "smoke", terrain="bumpy")


# ---- the world ---------------------------------------------------------------------------------
def ground_shapes(bw):
    gbn = bw.world.getSkeleton("ground").getBodyNode(0)
    return gbn, [gbn.getShapeNode(i) for i in range(gbn.getNumShapeNodes())]


def test_flat_is_the_one_box_of_the_flat_world():
    bw = build_world(HUMANOID)
    gbn, shapes = ground_shapes(bw)
    assert bw.terrain is None and gbn.getName() == "ground" and len(shapes) == 1
    np.testing.assert_array_equal(shapes[0].getShape().getSize(), [400.0, 400.0, 1.0])
    np.testing.assert_array_equal(shapes[0].getWorldTransform().translation(), [0.0, 0.0, -0.5])


@pytest.mark.parametrize("spec", TERRAINS[1:])
def test_every_terrain_box_is_on_the_ground_node_and_the_pad_is_under_the_body(spec):
    bw = build_world(HUMANOID, PhysicsSettings(terrain=spec))
    gbn, shapes = ground_shapes(bw)
    assert len(shapes) == len(bw.terrain.boxes) > 1 and gbn.getName() == bw.ground == "ground"
    assert all(s.hasCollisionAspect() and s.hasDynamicsAspect() for s in shapes)
    lo, hi = rest_footprint(HUMANOID)
    assert bw.terrain.pad == pytest.approx((lo - PAD_MARGIN, hi + PAD_MARGIN))
    assert 0.5 <= hi + PAD_MARGIN - float(bw.rest_base_com[0]) <= 1.0  # the pad reaches 0.5–1 m ahead
    for u in np.linspace(lo - PAD_MARGIN, hi + PAD_MARGIN, 9):
        for v in (-1.5, 0.0, 1.5):
            assert bw.terrain.height(u, v) == 0.0
    # the body starts exactly where it starts on flat ground
    assert bw.rest_positions.tolist() == build_world(HUMANOID).rest_positions.tolist()


def test_the_terrain_is_where_the_spec_says():
    pad = terrain_ground(SMALL, PhysicsSettings(terrain="slope:5")).pad
    g = terrain_ground(SMALL, PhysicsSettings(terrain="slope:5"))
    assert g.height(pad[1] + 2.0, 0.3) == pytest.approx(2.0 * math.tan(math.radians(5)))  # uphill ahead
    assert g.height(pad[0] - 2.0, 0.3) == pytest.approx(-2.0 * math.tan(math.radians(5)))
    down = terrain_ground(SMALL, PhysicsSettings(terrain="slope:-5"))
    assert down.height(pad[1] + 2.0, 0.0) == pytest.approx(-2.0 * math.tan(math.radians(5)))
    steps = terrain_ground(SMALL, PhysicsSettings(terrain="steps:0.03"))
    heights = [steps.height(pad[1] + STEP_TREAD * (i + 0.5), 0.0) for i in range(40)]
    rises = np.diff([0.0] + heights)
    assert np.abs(rises).max() <= 0.03 and np.abs(rises).min() > 0 and len(set(heights)) == 40
    assert heights != [terrain_ground(SMALL, PhysicsSettings(terrain="steps:0.03:1")).height(
        pad[1] + STEP_TREAD * (i + 0.5), 0.0) for i in range(40)]  # another seed, other steps
    rough = terrain_ground(SMALL, PhysicsSettings(terrain="rough:0.02"))
    cells = [rough.height(pad[1] + 0.1 + 0.25 * i, -0.9 + 0.25 * j) for i in range(20) for j in range(8)]
    assert max(cells) <= 0.02 and min(cells) >= -0.02 and np.std(cells) > 0.008
    assert rough.height(pad[1] + 1.0, 5.0) == 0.0  # beside the strip: flat


def drop(spec: str, u: float, v: float = 0.0, size: float = 0.2, sphere: bool = False):
    """A free box (or sphere) of ``size`` dropped from 3 cm above the ground at (u, v) into
    the body's world, stepped until it rests: its world transform, and the ground's height
    under it."""
    s = PhysicsSettings(terrain=spec)
    bw = build_world(SMALL, s)
    sk = dart.dynamics.Skeleton("probe")
    j, bn = sk.createFreeJointAndBodyNodePair(None)
    shape = dart.dynamics.SphereShape(size / 2) if sphere else dart.dynamics.BoxShape([size] * 3)
    _shape_node(bn, shape, np.eye(3), s)
    inertia = dart.dynamics.Inertia()
    inertia.setMass(1.0)
    inertia.setMoment(shape.computeInertia(1.0))
    bn.setInertia(inertia)
    ground = bw.terrain
    j.setTransformFromParentBodyNode(_iso(np.eye(3), np.array([u, v, ground.height(u, v) + size / 2 + 0.03])))
    bw.world.addSkeleton(sk)
    for k in range(5000):
        bw.world.step()
        if k > 100 and np.abs(sk.getVelocities()).max() < 1e-5:
            break
    else:
        raise AssertionError("the probe never came to rest")
    t = bn.getWorldTransform()
    c = t.translation()
    return t, ground.height(c[0], c[1])


def test_a_box_dropped_on_a_step_rests_at_the_steps_height():
    ground = terrain_ground(SMALL, PhysicsSettings(terrain="steps:0.03"))
    for i in range(3):
        u = ground.pad[1] + STEP_TREAD * (i + 0.5)
        h = ground.height(u, 0.0)
        assert abs(h) > 0.003
        t, under = drop("steps:0.03", u)
        assert under == h
        assert t.translation()[2] - 0.1 == pytest.approx(h, abs=2e-3)  # its bottom on the step
        np.testing.assert_allclose(t.rotation(), np.eye(3), atol=1e-6)  # flat on it, not tipped


@pytest.mark.parametrize("deg", [10.0, -10.0])
def test_a_box_dropped_on_the_slope_lies_on_it(deg):
    ground = terrain_ground(SMALL, PhysicsSettings(terrain=f"slope:{deg}"))
    t, under = drop(f"slope:{deg}", ground.pad[1] + 1.5)
    c, r = t.translation(), t.rotation()
    th = math.radians(deg)
    assert (c[2] - under) * math.cos(th) == pytest.approx(0.1, abs=2e-3)  # half its size over the plane
    assert math.degrees(math.atan2(r[2, 0], r[0, 0])) == pytest.approx(deg, abs=0.05)  # tilted with it
    behind = ground.pad[0] - 1.5  # behind the pad the same plane goes on
    t, under = drop(f"slope:{deg}", behind)
    assert under == pytest.approx((t.translation()[0] - ground.pad[0]) * math.tan(th))
    assert (t.translation()[2] - under) * math.cos(th) == pytest.approx(0.1, abs=2e-3)


def test_a_ball_dropped_on_rough_ground_rests_on_its_cell():
    ground = terrain_ground(SMALL, PhysicsSettings(terrain="rough:0.05"))
    centres = [(start + sign * 0.25 * (i + 0.5), -0.875 + 0.25 * j) for start, sign in
               ((ground.pad[1], 1.0), (ground.pad[0], -1.0)) for i in range(4) for j in range(8)]
    picks = [next(c for c in centres if sign * (c[0] - ground.pad[0]) > 0 and abs(ground.height(*c)) > 0.01)
             for sign in (1.0, -1.0)]  # a cell well off 0 ahead of the pad and one behind it
    for u, v in picks:
        t, under = drop("rough:0.05", u, v, size=0.1, sphere=True)
        assert under == ground.height(u, v)
        assert t.translation()[2] == pytest.approx(under + 0.05, abs=2e-3)


def fall_forward(spec: str, steps: int = 200):
    """The humanoid shoved forward at 2.5 m/s with its motors off: it falls onto the
    terrain beyond the pad. Recorded every step."""
    ep = Episode(HUMANOID, PhysicsSettings(terrain=spec))
    return ep, run(ep, REFERENCE_CONTROLLERS["none"](), steps, record_every=1, pushes=((0.0, 2.5, 0.0),))


@pytest.mark.parametrize("spec", TERRAINS)
def test_each_terrain_replays_bit_for_bit(spec):
    ep, a = fall_forward(spec)
    b = run(ep, REFERENCE_CONTROLLERS["none"](), 200, record_every=1, pushes=((0.0, 2.5, 0.0),))  # reset, again
    _, c = fall_forward(spec)  # another world
    assert a.positions.tobytes() == b.positions.tobytes() == c.positions.tobytes()
    hold = Episode(HUMANOID, PhysicsSettings(terrain=spec))
    d = run(hold, REFERENCE_CONTROLLERS["hold"](), 100, record_every=1, pushes=((0.3, 1.0, 0.0),))
    e = run(hold, REFERENCE_CONTROLLERS["hold"](), 100, record_every=1, pushes=((0.3, 1.0, 0.0),))
    assert d.positions.tobytes() == e.positions.tobytes()


@pytest.mark.parametrize("spec", TERRAINS[1:])
def test_a_fall_beyond_the_pad_lands_on_the_terrain_and_counts_as_on_the_ground(spec):
    ep, r = fall_forward(spec)
    flat = fall_forward("flat")[1]
    assert r.fell_at is not None
    assert r.positions.tobytes() != flat.positions.tobytes()  # the terrain changed the fall
    pad_end = ep.bw.terrain.pad[1]
    res = ep.bw.world.getLastCollisionResult()
    contacts = [res.getContact(i) for i in range(res.getNumContacts())]
    pairs = [{c.collisionObject1.getShapeFrame().getBodyNodePtr().getName(),
              c.collisionObject2.getShapeFrame().getBodyNodePtr().getName()} for c in contacts]
    assert all("ground" in p or all(n.startswith("segment") for n in p) for p in pairs)  # one ground node
    points = np.array([c.point for c, p in zip(contacts, pairs) if "ground" in p]).reshape(-1, 3)
    on_terrain = points[points[:, 0] > pad_end]
    assert len(on_terrain)  # it lies on the terrain, not on the pad
    for x, y, z in on_terrain:  # ... where the terrain's surface is (within its contacts' depth)
        assert z == pytest.approx(ep.bw.terrain.height(x, y), abs=0.02)


def test_the_heads_height_is_measured_over_the_ground_under_it():
    """Moved 3 m down a 10° slope, standing on it (no step taken), the humanoid is upright:
    its head's height is over the ground there, not over the pad (docs/design.md §5: dropped
    below 75 %)."""
    down = terrain_ground(HUMANOID, PhysicsSettings(terrain="slope:-10")).height(3.0, 0.0) + 0.03
    assert down < -0.35
    heights = {}
    for spec in ("slope:-10", "flat"):  # the same pose in both worlds
        ep = Episode(HUMANOID, PhysicsSettings(terrain=spec))
        q = ep.bw.rest_positions.copy()
        q[3] += 3.0  # the free joint's x and z translation
        q[5] += down
        ep._skel.setPositions(q)
        ep.step(np.zeros(ep.dof))
        heights[spec] = ep.height
    assert heights["slope:-10"] > 0.97  # standing on the slope
    assert heights["flat"] < 0.85  # the same pose over the flat world: sunk 0.4 m into it


# ---- runs --------------------------------------------------------------------------------------
def test_the_terrain_is_stored_with_a_run_and_restored_on_resume_and_verify(tmp_path):
    data = tmp_path / "runs"
    out = evolab("run", "--body", "small", "--preset", "smoke", "--generations", "1", "--terrain", "steps:0.03:5",
                 "--backend", "serial", "--data", data, "--json")
    run_id = json.loads(out.stdout)["run_id"]
    with Store(data) as store:
        assert store.get_run(run_id).config.physics.terrain == "steps:0.03:5"
    evolab("resume", run_id, "--generations", "1", "--backend", "serial", "--data", data, "--json")
    with Store(data) as store:
        rec = store.get_run(run_id)
        assert rec.config.physics.terrain == "steps:0.03:5" and rec.generations_done == 2
    v = evolab("verify", run_id, "--data", data, "--json")
    assert json.loads(v.stdout)["identical"] is True
    f = evolab("fork", run_id, "--generation", "1", "--terrain", "flat", "--generations", "0", "--backend", "serial",
               "--data", data, "--json")
    fork = json.loads(f.stdout)
    with Store(data) as store:
        assert store.get_run(fork["run_id"]).config.physics.terrain == "flat"
    assert fork["continues_checkpoint"] is False  # other episodes: the genomes simulated again


def test_a_store_made_before_terrains_opens_on_flat_ground(tmp_path):
    shutil.copy(REPO / "tests" / "fixtures" / "store-8c37aa8.sqlite", tmp_path / "evolab.sqlite")
    with sqlite3.connect(tmp_path / "evolab.sqlite") as db:
        physics = [json.loads(s)["physics"] for (s,) in db.execute("SELECT settings FROM runs")]
    assert physics and all("terrain" not in p for p in physics)
    with Store(tmp_path) as store:
        runs = store.list_runs()
        assert runs and all(store.get_run(r.id).config.physics.terrain == "flat" for r in runs)


# ---- the command line --------------------------------------------------------------------------
def test_simulate_names_its_terrain(capsys):
    assert main(["simulate", str(BODIES / "small.body"), "--controller", "hold", "--seconds", "0.5", "--terrain",
                 "slope:5", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["terrain"] == "slope:5" and d["steps"] == 50 and d["fell_at"] is None
    assert main(["simulate", str(BODIES / "small.body"), "--controller", "hold", "--seconds", "0.5", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["terrain"] == "flat"
    assert main(["simulate", "humanoid", "--genome", "walker", "--seconds", "0.5", "--terrain", "steps:0.03",
                 "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["terrain"] == "steps:0.03" and d["controller"] == "genome"


@pytest.mark.parametrize("command", [["simulate", "small", "--controller", "hold"],
                                     ["run", "--body", "small", "--preset", "smoke"]])
def test_a_bad_terrain_is_one_line_and_exit_1(tmp_path, command):
    r = evolab(*command, "--terrain", "nonsense", "--data", tmp_path, check=False) if command[0] == "run" else \
        evolab(*command, "--terrain", "nonsense", check=False)
    assert r.returncode == 1 and r.stdout == ""
    assert r.stderr.strip() == "evolab: " + EXPECTED + "'nonsense'"


def test_serve_refuses_a_bad_terrain_before_it_starts(tmp_path):
    from support import free_port

    r = evolab("serve", "--data", tmp_path, "--terrain", "slope:90", "--port", free_port(), "--viser-port",
               free_port(), check=False, timeout=120)
    assert r.returncode == 1
    assert r.stderr.strip() == (f"evolab: terrain: slope:DEG needs 0 < |DEG| <= {MAX_SLOPE_DEG:g} (0 is flat),"
                                " found 'slope:90'")


# ---- the API -----------------------------------------------------------------------------------
def test_the_api_shows_the_terrain_and_refuses_a_bad_one(tmp_path):
    with small_lab(tmp_path, terrain="rough:0.01:2") as lab, api_client(lab) as client:
        run = client.get("/api/run").json()
        assert run["settings"]["physics"]["terrain"] == "rough:0.01:2"
        r = client.post("/api/run/restart", json={"terrain": "slop:5"})
        assert r.status_code == 422 and r.json()["detail"] == EXPECTED + "'slop:5'"
        assert client.get("/api/run").json()["id"] == run["id"]
        r = client.post("/api/run/restart", json={"seed": 3})  # the run's ground goes on
        assert r.status_code == 200
        assert client.get("/api/run").json()["settings"]["physics"]["terrain"] == "rough:0.01:2"
        r = client.post("/api/run/restart", json={"terrain": "slope:-3"})
        assert r.status_code == 200
        now = client.get("/api/run").json()
        assert now["id"] == r.json()["run_id"] and now["settings"]["physics"]["terrain"] == "slope:-3"


# ---- the viewer --------------------------------------------------------------------------------
def test_the_viewer_draws_the_terrain_under_each_body():
    from app.viewer import tableaux
    from evolution.evaluation.fitness import Outcome
    from types import SimpleNamespace

    physics = PhysicsSettings(terrain="steps:0.05")
    ep, r = fall_forward("flat", 100)
    frames = ep.poses_from_positions(r.positions)
    null = SimpleNamespace(frames=frames, frame_dt=0.01, outcome=Outcome.DROPPED)
    flat = tableaux.waiting(1, HUMANOID, PhysicsSettings(), null)
    assert flat.terrain is None
    still = tableaux.waiting(1, HUMANOID, physics, null).terrain  # at rest: the pad, the first steps ahead
    tops = still[:, 2] + still[:, 9] / 2
    assert still.shape[1] == 10 and len(still) >= 2 and tops[0] == pytest.approx(0.0) and np.abs(tops).max() > 0.001
    assert still[:, 0].max() > terrain_ground(HUMANOID, physics).pad[1]
    trajectory = SimpleNamespace(index=0, frame_dt=0.01, frames=frames)
    show = tableaux.showcase(None, None, trajectory, None, HUMANOID, physics, frames, title="t")
    t = show.terrain
    ground = terrain_ground(HUMANOID, physics)
    for (x, y, _), top in zip(t[:, :3] - show.offsets[0], t[:, 2] + t[:, 9] / 2):
        if abs(y) < 1.0 and abs(x) < 3.0:  # the elite's replay (offset 0 along x): each box's top is the ground
            assert top == pytest.approx(ground.height(x, 0.0), abs=1e-9)
    assert len({round(float(z), 6) for z in t[:, 2] + t[:, 9] / 2}) >= 3  # the pad and steps of the fall
    lanes = {tuple(np.round(off, 6)) for off in show.offsets}
    assert len(show.terrain) >= len(lanes)  # under the replays and each filmstrip pose
    for off in show.offsets:  # some box under every body shown, at its offset
        near = np.abs(show.terrain[:, :2] - off[:2]).max(axis=1) < 1.5
        assert near.any()


def test_the_stage_draws_the_terrain_as_one_batched_mesh():
    import viser

    from app.viewer import tableaux
    from app.viewer.stage import Stage
    from support import free_port

    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        stage = Stage(server.scene, server.atomic, lambda *a: None)
        rest = tableaux.rest_pose(HUMANOID, PhysicsSettings())[None]
        geometry = tableaux.segment_geometry(HUMANOID, PhysicsSettings())
        tab = tableaux.Tableau("preview", geometry, [rest, rest], np.array([[0.0, 0, 0], [0.0, 3.0, 0]]),
                               np.zeros((2, 3), np.uint8), [], 0.02, tableaux.rest_box(rest[0], geometry))
        tableaux.lay_terrain(tab, HUMANOID, PhysicsSettings(terrain="rough:0.03"))
        stage.show(tab)
        assert stage.terrain_boxes == len(tab.terrain) > 20
        assert stage.ground.position[2] < -0.03  # the grid under the lowest box
        flat = replace(tab, terrain=None)
        stage.show(flat)
        assert stage.terrain_boxes == 0 and stage.ground.position[2] == 0.0
        stage.close()
    finally:
        server.stop()

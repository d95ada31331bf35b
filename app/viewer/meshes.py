"""Triangle meshes for the lab's skeletons, and the grouping of a body's segments into
batched meshes (one draw call per group, whatever the number of individuals).

The segment types of the body language (docs/design.md §2, App. B.3): 0 cuboid (the thesis),
1 sphere and 2 capped cylinder (the thesis' "not implemented" types). Sizes come from
:func:`sim.world.segment_geometry`: full extents along the segment's own axes, in metres,
centred on the segment's COM, which is the origin of its recorded pose.

The primitives are trimesh's (``trimesh.creation``, a viser dependency):

* cuboids share one unit cube, scaled per instance and per axis (``batched_scales`` (N, 3));
* spheres share one unit-diameter icosphere, scaled per instance;
* a capped cylinder cannot be scaled without squashing its caps, so each distinct
  (axis, radius, length) gets its own capsule mesh, unscaled.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

BOX, SPHERE, CAPSULE = 0, 1, 2


def _arrays(mesh: trimesh.Trimesh) -> tuple[np.ndarray, np.ndarray]:
    return np.asarray(mesh.vertices, np.float32), np.asarray(mesh.faces, np.uint32)


def box() -> tuple[np.ndarray, np.ndarray]:
    """A unit cube centred on the origin (edges of length 1): 8 vertices, 12 triangles."""
    return _arrays(trimesh.creation.box(extents=(1.0, 1.0, 1.0)))


def add_terrain(scene, boxes: np.ndarray, color: tuple[int, int, int]):
    """A terrain's boxes ((T, 10) float32: centre, wxyz, size; :mod:`sim.terrain`) as one
    batched mesh ``/terrain`` on a viser scene (the lab's stage, a recorded replay)."""
    v, f = box()
    return scene.add_batched_meshes_simple(
        "/terrain", v, f, batched_wxyzs=boxes[:, 3:7], batched_positions=boxes[:, :3], batched_scales=boxes[:, 7:10],
        batched_colors=np.array(color, np.uint8), flat_shading=True, lod="off", cast_shadow=False,
        receive_shadow=True)


def terrain_floor(boxes: np.ndarray) -> float:
    """The grid's height under a terrain's boxes: 0, or just below the lowest box."""
    return float(min(0.0, (boxes[:, 2] - 0.5 * np.abs(boxes[:, 9])).min())) - 0.005


def icosphere(subdivisions: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """A sphere of diameter 1 (an icosahedron subdivided ``subdivisions`` times)."""
    return _arrays(trimesh.creation.icosphere(subdivisions=subdivisions, radius=0.5))


def capsule(radius: float, length: float, axis: int = 2, sides: int = 16,
            rings: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """A capped cylinder of total ``length`` (caps included) and ``radius`` along ``axis``
    (0 x, 1 y, 2 z), centred on the origin."""
    mesh = trimesh.creation.capsule(height=max(0.0, length - 2.0 * radius), radius=radius, count=[sides, 2 * rings])
    v, f = _arrays(mesh)
    out = np.empty_like(v)  # a cyclic permutation (keeps the winding): mesh z -> axis
    out[:, axis] = v[:, 2]
    out[:, (axis + 1) % 3] = v[:, 0]
    out[:, (axis + 2) % 3] = v[:, 1]
    return out, f


@dataclass
class ShapeGroup:
    """One batched mesh: its geometry, the segments (tree-order indices) it draws for every
    individual, and their per-instance scales (None: unscaled)."""

    key: str
    vertices: np.ndarray
    faces: np.ndarray
    segments: list[int]
    scales: np.ndarray | None  # (len(segments), 3)
    flat_shading: bool = False


def shape_groups(geometry: list[tuple[int, np.ndarray]]) -> list[ShapeGroup]:
    """Group a body's segments (``segment_geometry`` output) into batched meshes."""
    boxes, spheres, capsules = [], [], {}
    for i, (kind, size) in enumerate(geometry):
        size = np.asarray(size, float)
        k = int(kind)
        if k == SPHERE:
            spheres.append(i)
        elif k == CAPSULE:
            axis = int(np.argmax(size))
            radius = float(np.max(np.delete(size, axis))) / 2.0
            key = (axis, round(radius, 5), round(float(size[axis]), 5))
            capsules.setdefault(key, []).append(i)
        else:
            boxes.append(i)
    groups = []
    sizes = np.array([np.asarray(s, float) for _, s in geometry]).reshape(-1, 3)
    if boxes:
        v, f = box()
        groups.append(ShapeGroup("box", v, f, boxes, sizes[boxes].astype(np.float32), flat_shading=True))
    if spheres:
        v, f = icosphere(2)
        groups.append(ShapeGroup("sphere", v, f, spheres, sizes[spheres].astype(np.float32)))
    for n, ((axis, radius, length), segs) in enumerate(sorted(capsules.items())):
        v, f = capsule(radius, length, axis)
        groups.append(ShapeGroup(f"capsule{n}", v, f, segs, None))
    return groups


def signature(groups: list[ShapeGroup], n: int) -> tuple:
    """What decides whether batched meshes can be reused: shapes, segments, instance count."""
    return (n,) + tuple((g.key, tuple(g.segments), g.vertices.shape[0], float(np.sum(g.vertices))) for g in groups)

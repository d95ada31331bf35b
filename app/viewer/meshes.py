"""Triangle meshes for the lab's skeletons, and the grouping of a body's segments into
batched meshes (one draw call per group, whatever the number of individuals).

The segment types of the body language (SPEC §2, App. B.3): 0 cuboid (the thesis),
1 sphere and 2 capped cylinder (the thesis' "not implemented" types). Sizes come from
:func:`sim.world.segment_geometry`: full extents along the segment's own axes, in metres,
centred on the segment's COM, which is the origin of its recorded pose.

* cuboids share one unit cube, scaled per instance and per axis (``batched_scales`` (N, 3));
* spheres share one unit-diameter icosphere, scaled per instance;
* a capped cylinder cannot be scaled without squashing its caps, so each distinct
  (axis, radius, length) gets its own capsule mesh, unscaled.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

BOX, SPHERE, CAPSULE = 0, 1, 2


def box() -> tuple[np.ndarray, np.ndarray]:
    """A unit cube centred on the origin (edges of length 1): 8 vertices, 12 triangles."""
    v = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)], np.float32)
    # vertex index = 4*ix + 2*iy + iz; counter-clockwise seen from outside
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    f = []
    for a, b, c, d in quads:
        f += [(a, b, c), (a, c, d)]
    return v, np.array(f, np.uint32)


def icosphere(subdivisions: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """A sphere of diameter 1 (an icosahedron subdivided ``subdivisions`` times)."""
    t = (1.0 + 5.0**0.5) / 2.0
    verts = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t), (0, -1, -t), (0, 1, -t),
             (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
    faces = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4), (11, 10, 2),
             (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9), (4, 9, 5),
             (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    v = [np.array(p, float) / np.linalg.norm(p) for p in verts]
    for _ in range(subdivisions):
        cache: dict[tuple[int, int], int] = {}

        def mid(a: int, b: int) -> int:
            key = (min(a, b), max(a, b))
            if key not in cache:
                m = v[a] + v[b]
                v.append(m / np.linalg.norm(m))
                cache[key] = len(v) - 1
            return cache[key]

        new = []
        for a, b, c in faces:
            ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
            new += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        faces = new
    return (0.5 * np.array(v)).astype(np.float32), np.array(faces, np.uint32)


def capsule(radius: float, length: float, axis: int = 2, sides: int = 16,
            rings: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """A capped cylinder of total ``length`` (caps included) and ``radius`` along ``axis``
    (0 x, 1 y, 2 z), centred on the origin."""
    half = max(0.0, length / 2.0 - radius)
    profile = []  # (distance from the axis, position along the axis), bottom pole to top pole
    for k in range(rings + 1):  # bottom hemisphere
        a = -np.pi / 2 + (np.pi / 2) * k / rings
        profile.append((radius * np.cos(a), -half + radius * np.sin(a)))
    for k in range(rings + 1):  # top hemisphere
        a = (np.pi / 2) * k / rings
        profile.append((radius * np.cos(a), half + radius * np.sin(a)))
    phi = 2 * np.pi * np.arange(sides) / sides
    v = []
    for r, z in profile:
        for p in phi:
            v.append((r * np.cos(p), r * np.sin(p), z))
    n = len(profile)
    f = []
    for i in range(n - 1):
        for j in range(sides):
            a, b = i * sides + j, i * sides + (j + 1) % sides
            c, d = a + sides, b + sides
            f += [(a, b, d), (a, d, c)]
    v = np.array(v, np.float32)
    out = np.empty_like(v)  # a cyclic permutation (keeps the winding): mesh z -> axis
    out[:, axis] = v[:, 2]
    out[:, (axis + 1) % 3] = v[:, 0]
    out[:, (axis + 2) % 3] = v[:, 1]
    f = np.array(f, np.uint32)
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

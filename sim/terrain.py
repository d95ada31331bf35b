"""The ground a body walks on: ``flat``, ``slope:DEG``, ``steps:HEIGHT_M[:SEED]``, ``rough:AMPLITUDE_M[:SEED]``.

A physics setting (:attr:`sim.settings.PhysicsSettings.terrain`, so every run stores it);
:func:`sim.world.build_world` adds its boxes to the ground skeleton's one body node,
``"ground"``, so a contact with any of them is "on the ground" for touchdowns and falls as
on the flat world (docs/design.md §3). The walking direction is the body's forward at rest,
:data:`sim.frames.FORWARD` (the direction ``forward_m`` is measured along, :mod:`sim.measure`);
"across" is its left, up × forward.

* ``flat``: exactly the world of docs/design.md §3 (the same one 400 m box: bit-identical
  episodes to a world built before terrains existed).
* Every other terrain keeps a flat **pad** at height 0 under the body's rest footprint, widened
  by :data:`PAD_MARGIN` before and behind it, across the whole world: every episode starts
  exactly as on flat ground. The terrain begins at the pad's ends, both ways along the walking
  direction, out to the flat world's edge (:data:`WORLD_HALF`).
* ``slope:DEG``: an inclined plane cut by the pad (a terrace on a hillside); DEG > 0 rises
  in the walking direction (and falls behind the pad), < 0 falls; 0 < |DEG| ≤ 30.
* ``steps:HEIGHT_M[:SEED]``: steps :data:`STEP_TREAD` long across the whole width, each
  up or down from the one before by a uniform draw in [−HEIGHT, HEIGHT] (a random walk of
  heights, from SEED, default 0), :data:`STEP_COUNT` each way; the last one extends to the
  world's edge. 0 < HEIGHT ≤ 0.5.
* ``rough:AMPLITUDE_M[:SEED]``: a strip :data:`ROUGH_WIDTH` wide, :data:`ROUGH_AHEAD` ahead
  of and :data:`ROUGH_BEHIND` behind the pad, of square columns :data:`ROUGH_CELL` wide whose
  tops are independent uniform draws in [−AMPLITUDE, AMPLITUDE] (from SEED); flat at 0
  around it. 0 < AMPLITUDE ≤ 0.2.

Boxes, not a height map: dartpy 6.20 binds no ``HeightmapShape`` (``dart.dynamics`` has none;
checked), so rough ground is boxes. Their number is kept small because every shape costs
time at every physics step whether anything touches it or not (DART updates every FCL
collision object per step; measured: 500 boxes make a humanoid's step 1.5× as slow, 3 000 7×):
the rough strip is 400 columns. The boxes are static and built in a fixed order from SEED,
so episodes replay bit for bit like the flat world's (a fresh detector at every reset,
:class:`sim.episode.Episode`).

:meth:`Ground.height` is the surface under a point: what "upright" is measured from
(:class:`sim.episode.Episode`: the head's height over the ground under it, so a walk
downhill is not a fall); :meth:`Ground.patch` the boxes a viewer draws over a region.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from .frames import FORWARD

KINDS = ("flat", "slope", "steps", "rough")
SPEC = "flat, slope:DEG, steps:HEIGHT_M[:SEED] or rough:AMPLITUDE_M[:SEED]"

PAD_MARGIN = 0.5  # m of flat pad before and behind the body's rest footprint
WORLD_HALF = 200.0  # m: half the flat world's 400 m box (docs/design.md §3)
DEPTH = 1.0  # m: the thickness of the ground under its lowest surface
MAX_SLOPE_DEG = 30.0
MAX_STEP = 0.5  # m
MAX_ROUGH = 0.2  # m
STEP_TREAD = 0.5  # m: about a human stride
STEP_COUNT = 40  # steps each way (20 m), then the last height to the world's edge
ROUGH_CELL = 0.25  # m: about a human foot's length
ROUGH_AHEAD = 10.0  # m of rough ground ahead of the pad
ROUGH_BEHIND = 2.5  # m behind it
ROUGH_WIDTH = 2.0  # m across (centred on the pad's line)

UP = np.array([0.0, 0.0, 1.0])
ACROSS = np.cross(UP, FORWARD)  # the body's left at rest
_NUMBER = r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?"
_PATTERN = re.compile(rf"^(flat)$|^(slope):({_NUMBER})$|^(steps|rough):({_NUMBER})(?::(\d+))?$")


class TerrainError(ValueError):
    """A terrain spec that cannot be read or is out of range (one line)."""


def _number_text(v: float) -> str:
    r = repr(float(v))
    return r[:-2] if r.endswith(".0") else r


@dataclass(frozen=True)
class Terrain:
    """A terrain spec, parsed (:meth:`parse`); ``str()`` is its canonical text."""

    kind: str = "flat"
    value: float = 0.0  # slope: degrees; steps: the largest rise, m; rough: the amplitude, m
    seed: int = 0

    @classmethod
    def parse(cls, text: str) -> "Terrain":
        if not isinstance(text, str):
            raise TerrainError(f"terrain: expected {SPEC}, found {text!r}")
        m = _PATTERN.match(text.strip().lower())
        if m is None:
            raise TerrainError(f"terrain: expected {SPEC}, found {text!r}")
        if m.group(1):
            return cls()
        kind = m.group(2) or m.group(4)
        value = float(m.group(3) or m.group(5))
        seed = int(m.group(6)) if m.group(6) else 0
        t = cls(kind, value, seed)
        t.check(text)
        return t

    def check(self, text: str | None = None) -> None:
        """Ranges (docstring of the module); ``text`` is what the user wrote."""
        found = text if text is not None else str(self)
        v = self.value
        if self.kind == "slope" and not (0.0 < abs(v) <= MAX_SLOPE_DEG):
            raise TerrainError(f"terrain: slope:DEG needs 0 < |DEG| <= {MAX_SLOPE_DEG:g} (0 is flat), found {found!r}")
        if self.kind == "steps" and not (0.0 < v <= MAX_STEP):
            raise TerrainError(f"terrain: steps:HEIGHT_M needs 0 < HEIGHT_M <= {MAX_STEP:g}, found {found!r}")
        if self.kind == "rough" and not (0.0 < v <= MAX_ROUGH):
            raise TerrainError(f"terrain: rough:AMPLITUDE_M needs 0 < AMPLITUDE_M <= {MAX_ROUGH:g}, found {found!r}")
        if self.seed < 0 or self.seed >= 2 ** 63:
            raise TerrainError(f"terrain: SEED must be an integer in 0..{2 ** 63 - 1}, found {found!r}")

    def __str__(self) -> str:
        if self.kind == "flat":
            return "flat"
        seed = f":{self.seed}" if self.seed and self.kind != "slope" else ""
        return f"{self.kind}:{_number_text(self.value)}{seed}"

    @property
    def flat(self) -> bool:
        return self.kind == "flat"

    def describe(self) -> str:
        """In words, for the lab ("a 5° slope uphill")."""
        if self.kind == "flat":
            return "flat ground"
        if self.kind == "slope":
            return f"a {_number_text(abs(self.value))}° slope {'uphill' if self.value > 0 else 'downhill'}"
        if self.kind == "steps":
            return f"random steps up or down by up to {_number_text(self.value * 100)} cm (seed {self.seed})"
        return f"rough ground of ±{_number_text(self.value * 100)} cm (seed {self.seed})"

    def layout(self, pad: tuple[float, float]) -> "Ground":
        """The boxes of this terrain around a pad spanning ``pad`` = (behind, ahead) m along
        the walking direction (:func:`sim.world.terrain_ground` gives a body's)."""
        a, b = float(pad[0]), float(pad[1])
        if not a < b:
            raise ValueError(f"a pad needs behind < ahead, found {pad}")
        return Ground(self, (a, b))


def parse_terrain(text: str) -> Terrain:
    """:meth:`Terrain.parse`."""
    return Terrain.parse(text)


@dataclass(frozen=True)
class Box:
    """A box of the ground in (along, across, up) coordinates: centre, full size, and its
    incline (rad about the across axis; its top rises by tan(incline) per metre along)."""

    centre: tuple[float, float, float]
    size: tuple[float, float, float]
    incline: float = 0.0

    def rotation(self) -> np.ndarray:
        """Its axes (columns) in the world."""
        c, s = math.cos(self.incline), math.sin(self.incline)
        return np.column_stack([c * FORWARD + s * UP, ACROSS, -s * FORWARD + c * UP])

    def world_centre(self) -> np.ndarray:
        u, v, z = self.centre
        return u * FORWARD + v * ACROSS + z * UP


class Ground:
    """A terrain laid out around a pad: its boxes (physics and drawing) and its surface."""

    def __init__(self, terrain: Terrain, pad: tuple[float, float]):
        self.terrain = terrain
        self.pad = pad
        a, b = pad
        t = terrain
        self._steps: tuple[np.ndarray, np.ndarray] | None = None
        self._rough: np.ndarray | None = None
        if t.kind == "flat":
            self.boxes: tuple[Box, ...] = (Box((0.0, 0.0, -0.5), (2 * WORLD_HALF, 2 * WORLD_HALF, 1.0)),)
            return
        if t.kind == "slope":
            th = math.radians(t.value)
            self._tan = math.tan(th)
            c, s = math.cos(th), math.sin(th)
            inward = np.array([s, -c])  # (along, up): into the ground from its top face
            boxes = [_flat_box(a, b, -WORLD_HALF, WORLD_HALF, 0.0, -DEPTH)]
            for start, end in ((b, WORLD_HALF), (a, -WORLD_HALF)):
                length = abs(end - start) / c
                sign = 1.0 if end > start else -1.0
                mid = np.array([start, 0.0]) + sign * 0.5 * length * np.array([c, s]) + 0.5 * DEPTH * inward
                boxes.append(Box((float(mid[0]), 0.0, float(mid[1])), (length, 2 * WORLD_HALF, DEPTH), th))
            self.boxes = tuple(boxes)
            return
        rng = np.random.default_rng(t.seed)
        if t.kind == "steps":
            ahead = np.cumsum(rng.uniform(-t.value, t.value, STEP_COUNT))
            behind = np.cumsum(rng.uniform(-t.value, t.value, STEP_COUNT))
            self._steps = (ahead, behind)
            bottom = min(0.0, float(ahead.min()), float(behind.min())) - DEPTH
            boxes = [_flat_box(a, b, -WORLD_HALF, WORLD_HALF, 0.0, bottom)]
            for heights, start, sign in ((ahead, b, 1.0), (behind, a, -1.0)):
                for i, h in enumerate(heights):
                    near = start + sign * i * STEP_TREAD
                    far = WORLD_HALF * sign if i == len(heights) - 1 else start + sign * (i + 1) * STEP_TREAD
                    boxes.append(_flat_box(min(near, far), max(near, far), -WORLD_HALF, WORLD_HALF, float(h), bottom))
            self.boxes = tuple(boxes)
            return
        # rough: columns in a strip, flat ground around it
        n_ahead, n_behind = round(ROUGH_AHEAD / ROUGH_CELL), round(ROUGH_BEHIND / ROUGH_CELL)
        n_across = round(ROUGH_WIDTH / ROUGH_CELL)
        cells = rng.uniform(-t.value, t.value, (n_behind + n_ahead, n_across))
        self._rough = cells
        bottom = -t.value - DEPTH
        w = 0.5 * ROUGH_WIDTH
        lo, hi = a - n_behind * ROUGH_CELL, b + n_ahead * ROUGH_CELL
        self._strip = (lo, hi, n_behind)
        boxes = [_flat_box(a, b, -w, w, 0.0, bottom),  # the pad within the strip
                 _flat_box(-WORLD_HALF, lo, -WORLD_HALF, WORLD_HALF, 0.0, bottom),
                 _flat_box(hi, WORLD_HALF, -WORLD_HALF, WORLD_HALF, 0.0, bottom),
                 _flat_box(lo, hi, w, WORLD_HALF, 0.0, bottom),
                 _flat_box(lo, hi, -WORLD_HALF, -w, 0.0, bottom)]
        for i in range(n_behind + n_ahead):
            u0 = lo + i * ROUGH_CELL if i < n_behind else b + (i - n_behind) * ROUGH_CELL
            for j in range(n_across):
                v0 = -w + j * ROUGH_CELL
                boxes.append(_flat_box(u0, u0 + ROUGH_CELL, v0, v0 + ROUGH_CELL, float(cells[i, j]), bottom))
        self.boxes = tuple(boxes)

    # ---- the surface ------------------------------------------------------------------
    def height(self, x: float, y: float) -> float:
        """The ground's height (m) under world point (x, y)."""
        p = np.array([x, y, 0.0])
        u, v = float(p @ FORWARD), float(p @ ACROSS)
        a, b = self.pad
        kind = self.terrain.kind
        if kind == "flat" or a <= u <= b:
            return 0.0
        if kind == "slope":
            return self._tan * (u - (b if u > b else a))
        if kind == "steps":
            ahead, behind = self._steps
            i = int((u - b) // STEP_TREAD) if u > b else int((a - u) // STEP_TREAD)
            heights = ahead if u > b else behind
            return float(heights[min(i, len(heights) - 1)])
        lo, hi, n_behind = self._strip
        w = 0.5 * ROUGH_WIDTH
        if not (lo <= u < hi and -w <= v < w):
            return 0.0
        i = int((u - lo) // ROUGH_CELL) if u < a else n_behind + int((u - b) // ROUGH_CELL)
        j = min(int((v + w) // ROUGH_CELL), self._rough.shape[1] - 1)
        return float(self._rough[min(i, self._rough.shape[0] - 1), j])

    # ---- drawing ----------------------------------------------------------------------
    def patch(self, along: tuple[float, float], across: tuple[float, float], thickness: float = 0.04) -> np.ndarray:
        """(B, 10) boxes a viewer draws for the ground over the region ``along`` × ``across``
        (m, world coordinates along the walking direction and its left): per box its world
        centre (3), orientation (4, wxyz) and size (3) along its own axes. Level pieces are
        clipped to the region and drawn from their top down to ``thickness`` below the
        region's lowest top (their risers show); inclined ones as plates ``thickness``
        thick. Empty for flat ground (the viewer's grid is the flat world)."""
        if self.terrain.flat:
            return np.zeros((0, 10))
        u0, u1 = along
        v0, v1 = across
        pieces = []
        for box in self.boxes:
            cu, cv, cz = box.centre
            su, sv, sz = box.size
            if box.incline:
                c, s = math.cos(box.incline), math.sin(box.incline)
                # the top face's ends along the walking direction
                top = np.array([cu, cz]) + 0.5 * sz * np.array([-s, c])
                ends = sorted((top[0] - 0.5 * su * c, top[0] + 0.5 * su * c))
                lo, hi = max(ends[0], u0), min(ends[1], u1)
                if hi <= lo:
                    continue
                pieces.append(("plate", lo, hi, max(cv - sv / 2, v0), min(cv + sv / 2, v1), box.incline))
            else:
                lo, hi = max(cu - su / 2, u0), min(cu + su / 2, u1)
                vlo, vhi = max(cv - sv / 2, v0), min(cv + sv / 2, v1)
                if hi <= lo or vhi <= vlo:
                    continue
                pieces.append(("level", lo, hi, vlo, vhi, cz + sz / 2))
        floor = min([p[5] for p in pieces if p[0] == "level"] + [0.0]) - thickness
        out = []
        for kind, lo, hi, vlo, vhi, x in pieces:
            if kind == "level":
                box = Box((0.5 * (lo + hi), 0.5 * (vlo + vhi), 0.5 * (x + floor)), (hi - lo, vhi - vlo, x - floor))
            else:
                c, s = math.cos(x), math.sin(x)
                mid = 0.5 * (lo + hi)
                z = self.height_along(mid)
                box = Box((mid + 0.5 * thickness * s, 0.5 * (vlo + vhi), z - 0.5 * thickness * c),
                          ((hi - lo) / c, vhi - vlo, thickness), x)
            out.append(np.concatenate([box.world_centre(), _wxyz(box.rotation()), box.size]))
        return np.array(out).reshape(-1, 10)

    def height_along(self, u: float) -> float:
        """The surface at ``u`` m along the walking direction on the pad's line."""
        return self.height(*(u * FORWARD)[:2])


def _flat_box(u0: float, u1: float, v0: float, v1: float, top: float, bottom: float) -> Box:
    return Box((0.5 * (u0 + u1), 0.5 * (v0 + v1), 0.5 * (top + bottom)), (u1 - u0, v1 - v0, top - bottom))


def _wxyz(r: np.ndarray) -> np.ndarray:
    """The unit quaternion (w, x, y, z) of a rotation matrix (a rotation about one axis here)."""
    w = math.sqrt(max(0.0, 1.0 + r[0, 0] + r[1, 1] + r[2, 2])) / 2.0
    if w > 1e-9:
        return np.array([w, (r[2, 1] - r[1, 2]) / (4 * w), (r[0, 2] - r[2, 0]) / (4 * w), (r[1, 0] - r[0, 1]) / (4 * w)])
    # a half turn: the axis from the largest diagonal entry
    k = int(np.argmax(np.diag(r)))
    axis = np.zeros(3)
    axis[k] = 1.0
    return np.array([0.0, *axis])


__all__ = ["KINDS", "SPEC", "Box", "Ground", "Terrain", "TerrainError", "parse_terrain"]

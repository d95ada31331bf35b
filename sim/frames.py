"""The body file's frame and DART's world frame (docs/design.md §2).

The file frame is x = the body's right, y = up, z = forward: left-handed (the thesis'
DirectX convention). DART's world is right-handed and z-up. The map is a reflection,
applied to positions and axes alike::

    world = (file_z, -file_x, file_y)      # forward = +x, left = +y, up = +z

Because it is a reflection (det = -1), a cross product taken in file numbers maps to the
*negated* cross product of the mapped vectors: ``M (a x b) = -(M a x M b)``.
"""

from __future__ import annotations

import numpy as np

FILE_TO_WORLD = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
"""3x3 matrix M with world = M @ file."""

FORWARD = np.array([1.0, 0.0, 0.0])
"""The body's initial forward direction in the world (file +z)."""


def to_world(v) -> np.ndarray:
    """Map a file-frame vector (or an (..., 3) array of them) into the world frame."""
    return np.asarray(v, dtype=float) @ FILE_TO_WORLD.T

"""Per-DOF joint limits of a body, in the controllers' DOF order (§5.2, Appendix B.2)."""

from __future__ import annotations

import math

import numpy as np

from sim.body import Body, JointType


def joint_limits(body: Body) -> tuple[np.ndarray, np.ndarray]:
    """Per-DOF limits in radians, file DOF order (first, implicit, principal / hinge axis)."""
    lo, hi = [], []
    for j in body.joints:
        pairs = [j.limits[0], j.limits[0], j.limits[1]] if j.type == JointType.BALL else [j.limits[0]]
        for a, b in pairs:
            lo.append(math.radians(a))
            hi.append(math.radians(b))
    lo_a, hi_a = np.array(lo), np.array(hi)
    locked = hi_a <= lo_a  # equal limits: give the encoder a nominal range
    hi_a[locked] = lo_a[locked] + 1e-6
    return lo_a, hi_a

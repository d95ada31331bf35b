"""The fingerprint of a recorded episode: a hash of its generalised coordinates.

Lives with the simulation (which records the coordinates, :func:`sim.rollout.run`) so that
whoever makes an evaluation can keep its hash (an individual carried over unchanged keeps
its evaluation, not its coordinates); :mod:`app.runs.verify` compares it after a replay.
"""

from __future__ import annotations

import hashlib

import numpy as np

__all__ = ["trajectory_hash"]


def trajectory_hash(positions: np.ndarray) -> str:
    """Hex BLAKE2b (128 bit) of recorded generalised coordinates: their shape, then their
    float64 bytes (C order). Equal hashes ⇔ bit-identical trajectories of the same length."""
    a = np.ascontiguousarray(positions, dtype=np.float64)
    h = hashlib.blake2b(digest_size=16)
    h.update(repr(tuple(int(n) for n in a.shape)).encode())
    h.update(a.tobytes())
    return h.hexdigest()

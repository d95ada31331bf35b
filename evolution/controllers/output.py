"""The probabilistic 27-node output per joint (thesis §7.2.3; docs/design.md §4).

Each joint owns 27 non-negative output nodes read as a 3×3×3 partition.  Node k is
cell (k//9, (k//3)%3, k%3) and carries the direction d_k = cell − 1 ∈ {−1, 0, 1}³, in
the thesis' order (−1,−1,−1), (−1,−1,0), (−1,−1,1), (−1,0,−1), …, (1,1,1)
(= ``itertools.product((-1, 0, 1), repeat=3)``).  The joint's output vector is

    output_j = Σ_k w_k d_k / Σ_k w_k  ∈ [−1, 1]³,

whose three components are the desired angular velocities of the joint's three axes
(scaled by a maximum joint speed).  A joint whose nodes sum to zero (or are not
finite) outputs (0, 0, 0), without division warnings.

:func:`joint_vectors` is the allocating functional form; :class:`OutputDecoder` is the
allocation-free form.  Both use :func:`_vectors_into`.  Controllers run the fused policy
(:mod:`evolution.controllers.policy`); these two are its reference: the test oracles it is checked
against (``tests/test_network.py``), used nowhere else.
"""

from __future__ import annotations

import itertools

import numpy as np

__all__ = ["DIRECTIONS", "NODES_PER_JOINT", "joint_vectors", "OutputDecoder"]

#: Output nodes per joint (§7.2.3).
NODES_PER_JOINT = 27

#: (27, 3) direction vectors d_k in the thesis' order (§7.2.3); read-only.
DIRECTIONS = np.array(list(itertools.product((-1, 0, 1), repeat=3)), dtype=np.int64)
DIRECTIONS.setflags(write=False)


def _directions_ext(scale: float) -> np.ndarray:
    """(27, 4) matrix [scale·d_k | 1]: one matrix product yields numerator and Σ w_k."""
    d = np.empty((NODES_PER_JOINT, 4), dtype=np.float64)
    d[:, :3] = DIRECTIONS * scale
    d[:, 3] = 1.0
    return d


_UNIT_EXT = _directions_ext(1.0)
_UNIT_EXT.setflags(write=False)


class _Workspace:
    """Preallocated scratch of :func:`_vectors_into` for J joints (views built once)."""

    __slots__ = ("acc", "num", "total", "total_col", "valid", "valid_col")

    def __init__(self, n_joints: int):
        self.acc = np.empty((n_joints, 4), dtype=np.float64)  # [Σ w_k·scale·d_k | Σ w_k]
        self.num = self.acc[:, :3]
        self.total = self.acc[:, 3]
        self.total_col = self.acc[:, 3:]
        self.valid = np.empty(n_joints, dtype=bool)
        self.valid_col = self.valid[:, None]


def _vectors_into(nodes2d, d_ext, ws: _Workspace, res):
    """Core of §7.2.3, allocation-free.

    nodes2d: (J, 27) node weights; d_ext: from :func:`_directions_ext`; res: (J, 3)
    result, scale · Σ w_k d_k / Σ w_k, or 0 where Σ w_k is not in (0, ∞).
    """
    np.dot(nodes2d, d_ext, out=ws.acc)  # numerators and Σ w_k in one product
    np.greater(ws.total, 0.0, out=ws.valid)  # False for NaN
    np.less(ws.total, np.inf, out=ws.valid, where=ws.valid)
    res.fill(0.0)
    np.divide(ws.num, ws.total_col, out=res, where=ws.valid_col)
    return res


def _as_nodes2d(nodes) -> np.ndarray:
    nodes = np.asarray(nodes, dtype=np.float64)
    if nodes.ndim == 1 and nodes.size % NODES_PER_JOINT == 0:
        return nodes.reshape(-1, NODES_PER_JOINT)
    if nodes.ndim == 2 and nodes.shape[1] == NODES_PER_JOINT:
        return nodes
    raise ValueError(f"nodes must have shape (J*27,) or (J, 27), got {nodes.shape}")


def joint_vectors(nodes, out: np.ndarray | None = None) -> np.ndarray:
    """Output vector Σ w_k d_k / Σ w_k of every joint (§7.2.3); shape (J, 3).

    nodes: (J*27,) or (J, 27) non-negative weights.  Joints whose weights sum to 0
    or are not finite give (0, 0, 0).  ``out`` (float64, (J, 3)) is filled if given.
    """
    n2 = _as_nodes2d(nodes)
    j = n2.shape[0]
    if out is None:
        out = np.empty((j, 3), dtype=np.float64)
    elif out.shape != (j, 3) or out.dtype != np.float64:
        raise ValueError(f"out must be float64 of shape {(j, 3)}, got {out.dtype} {out.shape}")
    with np.errstate(invalid="ignore", over="ignore"):  # inf·0 inside the product
        return _vectors_into(n2, _UNIT_EXT, _Workspace(j), out)


class OutputDecoder:
    """Reference decoder, the test oracle of :mod:`evolution.controllers.policy`: network output nodes
    → desired joint velocities (§7.2.3, §5.3).

    ``joint_dofs`` lists each joint's DOF count, 3 (ball joint) or 1 (hinge), in the
    order of the network's 27-node blocks.  :meth:`decode` writes, per joint,

    * 3-DOF: the three components of output_j × max_speed (component 0, 1, 2 = the
      joint's first, implicit and principal axis, docs/design.md §3);
    * 1-DOF hinge: component 2 × max_speed.  Component 2 is the one that drives a ball
      joint's principal axis, so a hinge is treated as a ball joint reduced to its
      principal axis (the thesis only says a hinge "uses one component").

    ``dof_joint``, ``dof_component`` and ``dof_index`` (= 3·joint + component, an index
    into the flattened (J, 3) vectors) show which component each output DOF uses.
    """

    __slots__ = (
        "joint_dofs", "max_speed", "n_joints", "n_nodes", "size",
        "dof_joint", "dof_component", "dof_index",
        "_d_ext", "_ws", "_res", "_res_flat",
    )

    def __init__(self, joint_dofs, max_speed: float):
        dofs = tuple(int(d) for d in joint_dofs)
        if not dofs or any(d not in (1, 3) for d in dofs):
            raise ValueError(f"joint_dofs must be a non-empty sequence of 1s and 3s, got {dofs}")
        max_speed = float(max_speed)
        if not (np.isfinite(max_speed) and max_speed > 0):
            raise ValueError(f"max_speed must be finite and > 0, got {max_speed}")
        self.joint_dofs, self.max_speed = dofs, max_speed
        self.n_joints = len(dofs)
        self.n_nodes = NODES_PER_JOINT * self.n_joints
        self.size = sum(dofs)
        joint, comp = [], []
        for j, d in enumerate(dofs):
            cs = (0, 1, 2) if d == 3 else (2,)
            joint += [j] * len(cs)
            comp += cs
        self.dof_joint = np.array(joint, dtype=np.intp)
        self.dof_component = np.array(comp, dtype=np.intp)
        self.dof_index = 3 * self.dof_joint + self.dof_component
        for a in (self.dof_joint, self.dof_component, self.dof_index):
            a.setflags(write=False)
        self._d_ext = _directions_ext(max_speed)
        self._ws = _Workspace(self.n_joints)
        self._res = np.empty((self.n_joints, 3), dtype=np.float64)
        self._res_flat = self._res.reshape(-1)

    @property
    def vectors(self) -> np.ndarray:
        """(J, 3) output_j × max_speed of the last :meth:`decode` (internal buffer)."""
        return self._res

    def decode(self, nodes, out: np.ndarray | None = None) -> np.ndarray:
        """Write desired joint velocities (length ``size``) into ``out``; returns ``out``.

        nodes: ``n_nodes`` non-negative weights (1-D, e.g. the network output buffer).
        ``out``: preallocated float64 vector of length ``size`` (allocated if None).
        A joint with all-zero or NaN nodes gets zero velocities, silently.  ±inf nodes
        (which :class:`~evolution.controllers.network.Network`'s sigmoid cannot produce) also give
        zeros, but numpy may warn about inf·0 in the product: the hot path skips
        ``np.errstate`` (≈1 µs); :func:`joint_vectors` does not.
        """
        if out is None:
            out = np.empty(self.size, dtype=np.float64)
        _vectors_into(
            nodes.reshape(self.n_joints, NODES_PER_JOINT),
            self._d_ext, self._ws, self._res,
        )
        np.take(self._res_flat, self.dof_index, out=out, mode="clip")
        return out

    __call__ = decode

    def __repr__(self) -> str:
        return f"OutputDecoder(joint_dofs={self.joint_dofs}, max_speed={self.max_speed})"

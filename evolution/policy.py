"""The network's forward pass and the 27-node output decoding fused for the hot loop.

The same mathematics as :class:`evolution.network.Network` followed by
:class:`evolution.output.OutputDecoder` (§7.2.3–7.2.4), rearranged so that one control
step costs eight numpy calls:

* the biases become an extra column of each weight matrix (the input and hidden buffers
  end in a constant 1), copied from the genome once per genome;
* the sigmoid is written σ(z) = (1 + tanh(z/2)) / 2, and the halving of z is folded into
  the copied output weights (multiplying by 0.5 is exact in binary floating point);
* with t_k = tanh(z_k/2) the node weights are w_k = (1 + t_k)/2, and because the 27
  directions sum to zero, Σ w_k d_k / Σ w_k = Σ t_k d_k / (27 + Σ t_k): one matrix
  product gives every DOF's numerator (scaled to the maximum joint speed) and every
  joint's denominator at once.

A joint whose 27 nodes all saturate at 0 (t_k = −1) has numerator 0 and a zero
denominator, which is guarded: its output is 0, as in :class:`OutputDecoder`.
"""

from __future__ import annotations

import numpy as np

from .network import NetworkShape, unpack
from .output import DIRECTIONS, NODES_PER_JOINT


class Policy:
    """Genome → desired joint velocities for one network shape and one body's joints."""

    def __init__(self, shape: NetworkShape, joint_dofs, max_speed: float):
        self.shape = shape
        dofs = tuple(int(d) for d in joint_dofs)
        n_j = len(dofs)
        if shape.n_out != NODES_PER_JOINT * n_j:
            raise ValueError(f"n_out must be 27 × {n_j} joints, got {shape.n_out}")
        h, n_in, n_out = shape.n_hidden, shape.n_in, shape.n_out
        self.x = np.zeros(n_in + 1)  # the network input; x[-1] = 1 (the bias input)
        self.x[-1] = 1.0
        self.inputs = self.x[:n_in]  # where a variant writes the input
        self._h = np.zeros(h + 1)
        self._h[-1] = 1.0
        self._hv = self._h[:h]
        self._t = np.zeros(n_out + 1)
        self._t[-1] = 1.0
        self._tv = self._t[:n_out]
        self._w1 = np.zeros((h, n_in + 1))
        self._w2 = np.zeros((n_out, h + 1))
        # decode matrix: rows 0..dof-1 numerators (max_speed · d_k component), then one
        # denominator row per joint (Σ t_k + 27 through the constant last column)
        n_dof = sum(dofs)
        m = np.zeros((n_dof + n_j, n_out + 1))
        self.dof_joint = np.zeros(n_dof, dtype=np.intp)
        r = 0
        for j, d in enumerate(dofs):
            cols = slice(NODES_PER_JOINT * j, NODES_PER_JOINT * (j + 1))
            for comp in ((0, 1, 2) if d == 3 else (2,)):  # a hinge uses component 2 (see output.py)
                m[r, cols] = DIRECTIONS[:, comp] * max_speed
                self.dof_joint[r] = j
                r += 1
            m[n_dof + j, cols] = 1.0
            m[n_dof + j, -1] = float(NODES_PER_JOINT)
        self._m = m
        self._r = np.zeros(n_dof + n_j)
        self._num = self._r[:n_dof]
        self._den = self._r[n_dof:]
        self._den_g = np.zeros(n_dof)
        self.out = np.zeros(n_dof)

    def set_genome(self, genome: np.ndarray) -> None:
        w1, b1, w2, b2 = unpack(genome, self.shape)
        self._w1[:, :-1] = w1
        self._w1[:, -1] = b1
        np.multiply(w2, 0.5, out=self._w2[:, :-1])
        np.multiply(b2, 0.5, out=self._w2[:, -1])

    def __call__(self) -> np.ndarray:
        """Velocities for the input in :attr:`inputs` (returns the internal buffer)."""
        np.dot(self._w1, self.x, out=self._hv)
        np.tanh(self._hv, out=self._hv)
        np.dot(self._w2, self._h, out=self._tv)
        np.tanh(self._tv, out=self._tv)
        np.dot(self._m, self._t, out=self._r)
        np.take(self._den, self.dof_joint, out=self._den_g)
        np.maximum(self._den_g, 1e-300, out=self._den_g)
        np.divide(self._num, self._den_g, out=self.out)
        return self.out

"""The network's forward pass and the 27-node output decoding fused for the hot loop.

The same mathematics as :class:`evolution.controllers.network.Network` followed by
:class:`evolution.controllers.output.OutputDecoder` (§7.2.3–7.2.4), rearranged so that one control
step costs ten small numpy calls and no large temporaries:

* the biases become an extra column of each weight matrix (the input and hidden buffers
  end in a constant 1), copied from the genome once per genome;
* the sigmoid is written σ(z) = (1 + tanh(z/2)) / 2, and the halving of z is folded into
  the copied output weights (multiplying by 0.5 is exact in binary floating point);
* with t_k = tanh(z_k/2) the node weights are w_k = (1 + t_k)/2, and because the 27
  directions sum to zero, Σ w_k d_k / Σ w_k = Σ t_k d_k / (27 + Σ t_k): one matrix
  product per joint with the 27 × 4 matrix [max_speed · d_k | 1] gives its numerators
  and its denominator at once.

A joint whose 27 nodes all saturate at 0 (t_k = −1) has numerator 0 and a zero
denominator, which is guarded: its output is 0, as in :class:`OutputDecoder`.
"""

from __future__ import annotations

import numpy as np

from evolution.controllers.network import NetworkShape, unpack
from evolution.controllers.output import DIRECTIONS, NODES_PER_JOINT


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
        self._tv = np.zeros(n_out)
        self._w1 = np.zeros((h, n_in + 1))
        self._w2 = np.zeros((n_out, h + 1))
        # decode: each joint's 27 tanh values times [max_speed · d_k | 1] gives its three
        # numerators and Σ t_k in one small product (27 × 4, cache-friendly)
        n_dof = sum(dofs)
        d_ext = np.zeros((NODES_PER_JOINT, 4))
        d_ext[:, :3] = DIRECTIONS * max_speed
        d_ext[:, 3] = 1.0
        self._d_ext = d_ext
        self._t2 = self._tv.reshape(n_j, NODES_PER_JOINT)
        self._r = np.zeros((n_j, 4))
        self._r_flat = self._r.reshape(-1)
        num_idx, den_idx = [], []
        for j, d in enumerate(dofs):
            for comp in ((0, 1, 2) if d == 3 else (2,)):  # a hinge uses component 2 (see output.py)
                num_idx.append(4 * j + comp)
                den_idx.append(4 * j + 3)
        self._num_idx = np.array(num_idx, dtype=np.intp)
        self._den_idx = np.array(den_idx, dtype=np.intp)
        self._num = np.zeros(n_dof)
        self._den = np.zeros(n_dof)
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
        np.dot(self._t2, self._d_ext, out=self._r)
        np.take(self._r_flat, self._num_idx, out=self._num)
        np.take(self._r_flat, self._den_idx, out=self._den)
        np.add(self._den, float(NODES_PER_JOINT), out=self._den)  # Σ w_k ∝ 27 + Σ t_k
        np.maximum(self._den, 1e-300, out=self._den)
        np.divide(self._num, self._den, out=self.out)
        return self.out

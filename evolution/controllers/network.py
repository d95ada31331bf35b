"""Three-layer controller network and its genome (thesis §7.2.4, §6.2; docs/design.md §4).

input x (n_in) → hidden h = tanh(W1 x + b1) (n_hidden) → output
y = σ(W2 h + b2) (n_out), σ the logistic sigmoid.  Outputs lie in [0, 1], so each
joint's 27 output nodes form a probability-like distribution (§7.2.3).

Genome layout (the thesis' "opinions", §6.2): one flat float64 vector

    [ W1 (n_hidden, n_in) row-major | b1 (n_hidden) | W2 (n_out, n_hidden) row-major | b2 (n_out) ]

of length n_hidden·n_in + n_hidden + n_out·n_hidden + n_out.  :func:`unpack` returns
views into the genome; :func:`pack` inverts it bitwise.  Controllers run the fused policy
(:mod:`evolution.controllers.policy`); :class:`Network` and :func:`forward` are its reference: the
test oracles it is checked against, used nowhere else.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["NetworkShape", "unpack", "pack", "random_genome", "Network", "forward"]


@dataclass(frozen=True)
class NetworkShape:
    """Layer sizes of the three-layer network (§7.2.4)."""

    n_in: int
    n_hidden: int
    n_out: int

    def __post_init__(self):
        for name in ("n_in", "n_hidden", "n_out"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise ValueError(f"NetworkShape.{name} must be an integer >= 1, got {v!r}")
            object.__setattr__(self, name, int(v))

    @property
    def genome_length(self) -> int:
        """n_hidden·n_in + n_hidden + n_out·n_hidden + n_out."""
        h = self.n_hidden
        return h * self.n_in + h + self.n_out * h + self.n_out

    @property
    def offsets(self) -> tuple[int, int, int, int, int]:
        """Start offsets of W1, b1, W2, b2 in the genome, and the end."""
        a = self.n_hidden * self.n_in
        b = a + self.n_hidden
        c = b + self.n_out * self.n_hidden
        return 0, a, b, c, c + self.n_out


def _check_genome(genome, shape: NetworkShape) -> np.ndarray:
    if not isinstance(shape, NetworkShape):
        raise ValueError(f"shape must be a NetworkShape, got {type(shape).__name__}")
    if not isinstance(genome, np.ndarray):
        raise ValueError(f"genome must be a numpy array, got {type(genome).__name__}")
    if genome.dtype != np.float64:
        raise ValueError(f"genome must have dtype float64, got {genome.dtype}")
    if genome.ndim != 1:
        raise ValueError(f"genome must be 1-D, got shape {genome.shape}")
    if genome.shape[0] != shape.genome_length:
        raise ValueError(
            f"genome has length {genome.shape[0]}, but {shape} needs {shape.genome_length}"
        )
    return genome


def unpack(genome: np.ndarray, shape: NetworkShape):
    """Split a genome into (W1, b1, W2, b2) — views into ``genome``, no copy."""
    g = _check_genome(genome, shape)
    o0, o1, o2, o3, o4 = shape.offsets
    w1 = g[o0:o1].reshape(shape.n_hidden, shape.n_in)
    b1 = g[o1:o2]
    w2 = g[o2:o3].reshape(shape.n_out, shape.n_hidden)
    b2 = g[o3:o4]
    return w1, b1, w2, b2


def pack(W1, b1, W2, b2) -> np.ndarray:
    """Concatenate (W1, b1, W2, b2) into a new flat float64 genome (inverse of :func:`unpack`)."""
    W1, b1, W2, b2 = (np.asarray(a, dtype=np.float64) for a in (W1, b1, W2, b2))
    if W1.ndim != 2 or W2.ndim != 2 or b1.ndim != 1 or b2.ndim != 1:
        raise ValueError("pack expects 2-D W1, W2 and 1-D b1, b2")
    n_hidden, _ = W1.shape
    n_out = W2.shape[0]
    if b1.shape != (n_hidden,) or W2.shape != (n_out, n_hidden) or b2.shape != (n_out,):
        raise ValueError(
            f"inconsistent shapes W1 {W1.shape}, b1 {b1.shape}, W2 {W2.shape}, b2 {b2.shape}"
        )
    return np.concatenate([W1.ravel(), b1, W2.ravel(), b2])


def random_genome(shape: NetworkShape, rng: np.random.Generator) -> np.ndarray:
    """A random genome, every gene drawn from N(0, 1) (§6.2: initial opinions rnd(0, 1))."""
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    return rng.standard_normal(shape.genome_length)


def _sigmoid_inplace(z: np.ndarray) -> np.ndarray:
    """σ(z) = 0.5·(1 + tanh(z/2)) in place: overflow-free, no warnings for any finite z."""
    np.multiply(z, 0.5, out=z)
    np.tanh(z, out=z)
    np.multiply(z, 0.5, out=z)
    np.add(z, 0.5, out=z)
    return z


class Network:
    """The reference network for one genome (§7.2.4), the test oracle of :mod:`evolution.controllers.policy`.

    Holds views into ``genome`` (not a copy: changing the genome changes the network)
    and preallocated hidden and output buffers.  ``forward(x)`` returns the internal
    output buffer, which the next call overwrites — copy it to keep it.
    """

    __slots__ = ("genome", "shape", "W1", "b1", "W2", "b2", "hidden", "_out")

    def __init__(self, genome: np.ndarray, shape: NetworkShape):
        self.genome = _check_genome(genome, shape)
        self.shape = shape
        self.W1, self.b1, self.W2, self.b2 = unpack(genome, shape)
        #: hidden activations of the last forward pass (internal buffer)
        self.hidden = np.empty(shape.n_hidden, dtype=np.float64)
        self._out = np.empty(shape.n_out, dtype=np.float64)

    def forward(self, x: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """y = σ(W2 tanh(W1 x + b1) + b2) for a 1-D input of length n_in.

        Writes into ``out`` (C-contiguous float64, length n_out) if given, else into
        the internal output buffer, and returns it.
        """
        h = self.hidden
        y = self._out if out is None else out
        np.dot(self.W1, x, out=h)
        np.add(h, self.b1, out=h)
        np.tanh(h, out=h)
        np.dot(self.W2, h, out=y)
        np.add(y, self.b2, out=y)
        return _sigmoid_inplace(y)

    __call__ = forward

    def __repr__(self) -> str:
        return f"Network({self.shape})"


def forward(genome: np.ndarray, shape: NetworkShape, x) -> np.ndarray:
    """Functional form of :meth:`Network.forward`; returns a new array."""
    return Network(genome, shape).forward(np.asarray(x, dtype=np.float64)).copy()

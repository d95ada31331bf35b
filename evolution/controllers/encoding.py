"""Weighted qualitative encoding of network inputs (thesis §7.2.1, §7.2.2; docs/design.md §4).

A value x in [α, β] with n subdivisions is encoded as n + 1 weights.  With
ρ = (β − α)/n and boundaries b_i = α + ρ(i − 0.5), i = 0..n+1 (§7.2.1), weight w_i
is the overlap of [x − ρ/2, x + ρ/2] with the partition s_i = [b_i, b_{i+1})
divided by ρ.  Writing u = (x − α)/ρ ∈ [0, n] this is the hat function

    w_i = max(0, 1 − |u − i|),

so at most two adjacent weights are non-zero and they sum to 1.  The encoding is
lossless: with j the first index with w_j > 0, x = b_{j+1} + ρ/2 − ρ·w_j
(= α + ρ(j + 1 − w_j)).  Worked example (Fig. 8): x = 1.8 in [0, 5], n = 5 →
(0, 0.2, 0.8, 0, 0, 0) → 1.8.

Values outside [α, β] are clamped to it; NaN encodes like α (documented choice, so
a diverging simulation cannot poison the network with NaNs).

Vectors (§7.2.2) are encoded either *spatially* — a 3-D partition with (n + 1)³
cells whose weight is the product of the per-axis weights, cell order C-order over
(ix, iy, iz) — or *component-wise* with 3·(n + 1) weights (x's, then y's, then z's).

Two APIs, one implementation of the math (:func:`_hat_into`, :func:`_outer3_into`):

* :class:`QualEncoder` (hot path), built once for a fixed batch of values, whose
  :meth:`QualEncoder.encode` writes into a preallocated slice without allocating;
* functional, allocating: :func:`encode_1d`, :func:`encode_spatial`,
  :func:`encode_components` (each runs a throw-away :class:`QualEncoder`, so the
  results are bitwise identical) and the matching ``decode_*``.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

__all__ = [
    "MODES",
    "boundaries",
    "encode_1d",
    "decode_1d",
    "encode_spatial",
    "decode_spatial",
    "encode_components",
    "decode_components",
    "QualEncoder",
]

#: Encoding modes of :class:`QualEncoder`.
MODES = ("scalar", "spatial", "components")


# --------------------------------------------------------------------------- helpers


def _check_n(n) -> int:
    if isinstance(n, bool) or not isinstance(n, numbers.Integral) or n < 1:
        raise ValueError(f"n (number of subdivisions) must be an integer >= 1, got {n!r}")
    return int(n)


def _check_range(lo, hi) -> tuple[np.ndarray, np.ndarray]:
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    try:
        np.broadcast_shapes(lo.shape, hi.shape)
    except ValueError:
        raise ValueError(
            f"lo and hi do not broadcast: shapes {lo.shape} and {hi.shape}"
        ) from None
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        raise ValueError("lo and hi must be finite")
    if not np.all(lo < hi):
        raise ValueError("the encoding range requires lo < hi (elementwise)")
    if not np.all(np.isfinite(hi - lo)):
        raise ValueError("hi - lo overflows")
    return lo, hi


def _scale(lo: np.ndarray, hi: np.ndarray, n: int) -> np.ndarray:
    """1/ρ = n / (β − α), nudged up by an ulp or two where needed so that x = β maps to
    u = (β − α)·(1/ρ) ≥ n exactly (then clamped to n): the endpoints encode exactly."""
    width = np.asarray(hi - lo, dtype=np.float64)
    with np.errstate(over="ignore"):
        scale = np.asarray(n / width, dtype=np.float64)
    if not np.all(np.isfinite(scale)):
        raise ValueError("encoding range too narrow: n / (hi - lo) overflows")
    low = width * scale < n
    while np.any(low):
        scale = np.where(low, np.nextafter(scale, np.inf), scale)
        low = width * scale < n
    return scale


def _hat_into(x, lo, scale, n, grid, u, u_b, w):
    """Core of the 1-D encoding (§7.2.1), allocation-free.

    x: values (broadcastable to ``u``); lo, scale: α and 1/ρ (broadcastable to
    ``u``); u: scratch of the batch shape; u_b, grid: views of ``u`` and of
    ``arange(n + 1)`` that broadcast to ``w`` — ``u[..., None]`` and ``grid`` for
    the (..., n+1) layout, or ``u[None]`` and ``grid[:, None, ...]`` for the
    grid-first (n+1, ...) layout used by the spatial mode.
    """
    np.subtract(x, lo, out=u)
    np.multiply(u, scale, out=u)  # u = (x − α)/ρ
    np.fmax(u, 0.0, out=u)  # clamp to [0, n]; fmax maps NaN to 0 (= α)
    np.fmin(u, n, out=u)
    np.subtract(u_b, grid, out=w)
    np.abs(w, out=w)
    np.subtract(1.0, w, out=w)
    np.maximum(w, 0.0, out=w)  # w_i = max(0, 1 − |u − i|)
    return w


def _outer3_into(wx, wy, wz, tmp, tmp_col, cube, cube_t, out):
    """Spatial cell weights (§7.2.2): out[v, (i, j, k)] = wx_i · wy_j · wz_k, allocation-free.

    Works grid-first so numpy's inner loops run over the m vectors: with w the
    (n+1, m, 3) per-axis weights, wx = w[:, None, :, 0], wy = w[None, :, :, 1],
    wz = w[None, None, :, :, 2]; tmp (n+1, n+1, m), tmp_col = tmp[:, :, None];
    cube (n+1, n+1, n+1, m), cube_t = its (m, (n+1)**3) transposed view; out is
    an (m, (n+1)**3) view of the destination.
    """
    np.multiply(wx, wy, out=tmp)
    np.multiply(tmp_col, wz, out=cube)
    np.copyto(out, cube_t)
    return out


def _vector_input(v):
    v = np.asarray(v, dtype=np.float64)
    if v.ndim < 1 or v.shape[-1] != 3:
        raise ValueError(f"vectors must have shape (..., 3), got {v.shape}")
    return v


def _batch(x, lo, hi) -> tuple[int, ...]:
    try:
        return np.broadcast_shapes(np.shape(x), np.shape(lo), np.shape(hi))
    except ValueError:
        raise ValueError(
            f"lo/hi (shapes {np.shape(lo)}, {np.shape(hi)}) do not broadcast with "
            f"the values {np.shape(x)}"
        ) from None


def _encode(x, lo, hi, n, mode, out):
    """Functional encoding through a throw-away :class:`QualEncoder` (one implementation)."""
    lo, hi = _check_range(lo, hi)
    batch = _batch(x, lo, hi)
    enc = QualEncoder(lo, hi, n, mode, shape=batch)
    k = enc.n + 1
    shape = {
        "scalar": batch + (k,),
        "spatial": batch[:-1] + (k**3,),
        "components": batch[:-1] + (3 * k,),
    }[mode]
    if out is None:
        return enc.encode(x).reshape(shape)
    if not isinstance(out, np.ndarray) or out.dtype != np.float64:
        raise ValueError("out must be a float64 ndarray")
    if out.shape != shape:
        raise ValueError(f"out has shape {out.shape}, expected {shape}")
    if out.flags.c_contiguous:
        enc.encode(x, out.reshape(-1))  # a view of a C-contiguous array
    else:
        out[...] = enc.encode(x).reshape(shape)
    return out


# --------------------------------------------------------------------------- 1-D


def boundaries(lo: float, hi: float, n: int) -> np.ndarray:
    """Subdivision boundaries b_i = α + ρ(i − 0.5), i = 0..n+1 (§7.2.1); shape (n+2,)."""
    n = _check_n(n)
    lo, hi = _check_range(lo, hi)
    if lo.ndim or hi.ndim:
        raise ValueError("boundaries() takes scalar lo and hi")
    rho = (float(hi) - float(lo)) / n
    return float(lo) + rho * (np.arange(n + 2, dtype=np.float64) - 0.5)


def encode_1d(x, lo, hi, n: int, out: np.ndarray | None = None) -> np.ndarray:
    """Weighted qualitative encoding of x (§7.2.1); returns shape (..., n+1).

    x has any shape; lo, hi are scalars or arrays broadcast against x (per-element
    ranges, lo < hi).  Values are clamped to [lo, hi] (NaN → lo).  ``out``, if
    given, must be a float64 array of the result shape and is filled and returned.
    """
    return _encode(np.asarray(x, dtype=np.float64), lo, hi, n, "scalar", out)


def decode_1d(w, lo, hi, n: int) -> np.ndarray:
    """Inverse of :func:`encode_1d` (§7.2.1): x = b_{j+1} + ρ/2 − ρ·w_j, j = first i with w_i > 0.

    w has shape (..., n+1); lo, hi broadcast against ``w.shape[:-1]``.  Rows without
    a positive weight decode to NaN.
    """
    n = _check_n(n)
    lo, hi = _check_range(lo, hi)
    w = np.asarray(w, dtype=np.float64)
    if w.ndim < 1 or w.shape[-1] != n + 1:
        raise ValueError(f"weights must have shape (..., {n + 1}), got {w.shape}")
    positive = w > 0
    j = np.argmax(positive, axis=-1)
    wj = np.take_along_axis(w, j[..., None], axis=-1)[..., 0]
    rho = (hi - lo) / n
    # b_{j+1} + ρ/2 = α + ρ(j + 1)
    x = lo + rho * (j + 1 - wj)
    return np.where(positive.any(axis=-1), x, np.nan)


# --------------------------------------------------------------------------- 3-D


def encode_spatial(v, lo, hi, n: int, out: np.ndarray | None = None) -> np.ndarray:
    """Spatial encoding of 3-vectors (§7.2.2); returns shape (..., (n+1)**3).

    Cell (ix, iy, iz) — C-order, index ix·(n+1)² + iy·(n+1) + iz — has weight
    w_ix(v_x)·w_iy(v_y)·w_iz(v_z), the product of the per-axis 1-D coverages.
    v has shape (..., 3); lo, hi broadcast against v (per-axis ranges).
    """
    return _encode(_vector_input(v), lo, hi, n, "spatial", out)


def decode_spatial(w, lo, hi, n: int) -> np.ndarray:
    """Inverse of :func:`encode_spatial`: marginalise per axis, then 1-D decode; shape (..., 3)."""
    n = _check_n(n)
    k = n + 1
    w = np.asarray(w, dtype=np.float64)
    if w.ndim < 1 or w.shape[-1] != k**3:
        raise ValueError(f"weights must have shape (..., {k**3}), got {w.shape}")
    cube = w.reshape(w.shape[:-1] + (k, k, k))
    marg = np.stack(
        [cube.sum(axis=(-2, -1)), cube.sum(axis=(-3, -1)), cube.sum(axis=(-3, -2))],
        axis=-2,
    )  # (..., 3, n+1)
    with np.errstate(invalid="ignore", divide="ignore"):
        marg /= w.sum(axis=-1)[..., None, None]  # normalise (exact data: total = 1)
    return decode_1d(np.nan_to_num(marg, nan=0.0), lo, hi, n)


def encode_components(v, lo, hi, n: int, out: np.ndarray | None = None) -> np.ndarray:
    """Component-wise encoding of 3-vectors (§7.2.2); returns shape (..., 3*(n+1)).

    The n+1 weights of v_x come first, then v_y's, then v_z's.
    """
    return _encode(_vector_input(v), lo, hi, n, "components", out)


def decode_components(w, lo, hi, n: int) -> np.ndarray:
    """Inverse of :func:`encode_components`; shape (..., 3)."""
    n = _check_n(n)
    w = np.asarray(w, dtype=np.float64)
    if w.ndim < 1 or w.shape[-1] != 3 * (n + 1):
        raise ValueError(f"weights must have shape (..., {3 * (n + 1)}), got {w.shape}")
    return decode_1d(w.reshape(w.shape[:-1] + (3, n + 1)), lo, hi, n)


# --------------------------------------------------------------------------- hot path


class QualEncoder:
    """Allocation-free encoder for a fixed batch of values (§7.2.1, §7.2.2).

    ``QualEncoder(lo, hi, n, mode)`` fixes the batch shape to that of lo and hi
    broadcast together (or to ``shape`` if given).  ``mode`` is

    * ``"scalar"``: values of the batch shape; ``size = prod(batch)·(n+1)``; layout of
      :func:`encode_1d`, flattened;
    * ``"spatial"``: 3-vectors, batch (..., 3); ``size = prod(batch[:-1])·(n+1)³``;
      layout of :func:`encode_spatial`, flattened;
    * ``"components"``: 3-vectors, batch (..., 3); ``size = prod(batch[:-1])·3(n+1)``;
      layout of :func:`encode_components`, flattened.

    :meth:`encode` writes into a preallocated 1-D float64 ``out`` of length ``size``
    (typically a slice of the network-input buffer) and nothing else; all scratch is
    allocated here.  The functional API is implemented with this class.
    """

    __slots__ = (
        "n", "mode", "shape", "size", "out_shape",
        "_lo", "_scale", "_grid", "_u", "_u_b", "_w",
        "_wx", "_wy", "_wz", "_tmp", "_tmp_col", "_cube", "_cube_t",
    )

    def __init__(self, lo, hi, n: int, mode: str = "scalar", shape=None):
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        n = _check_n(n)
        lo, hi = _check_range(lo, hi)
        batch = np.broadcast_shapes(lo.shape, hi.shape)
        if shape is not None:
            shape = tuple(int(s) for s in np.atleast_1d(shape))
            try:
                np.broadcast_to(np.empty(batch), shape)
            except ValueError:
                raise ValueError(f"lo/hi of shape {batch} do not broadcast to {shape}") from None
            batch = shape
        if mode != "scalar" and (len(batch) == 0 or batch[-1] != 3):
            raise ValueError(f"mode {mode!r} needs a batch of 3-vectors (..., 3), got {batch}")
        self.n, self.mode, self.shape = n, mode, batch
        k = n + 1
        self._lo = np.array(np.broadcast_to(lo, batch), dtype=np.float64, order="C")
        self._scale = np.array(np.broadcast_to(_scale(lo, hi, n), batch), dtype=np.float64, order="C")
        self._u = np.empty(batch, dtype=np.float64)
        self._wx = self._wy = self._wz = self._tmp = self._tmp_col = None
        self._cube = self._cube_t = None
        if mode == "spatial":
            m = math.prod(batch[:-1])
            self.out_shape = (m, k**3)
            # grid-first layout (n+1, m, 3): long inner loops over the vectors
            self._grid = np.arange(k, dtype=np.float64)[:, None, None]
            self._u_b = self._u.reshape(1, m, 3)
            self._w = np.empty((k, m, 3), dtype=np.float64)
            self._wx = self._w[:, None, :, 0]
            self._wy = self._w[None, :, :, 1]
            self._wz = self._w[None, None, :, :, 2]
            self._tmp = np.empty((k, k, m), dtype=np.float64)
            self._tmp_col = self._tmp[:, :, None, :]
            self._cube = np.empty((k, k, k, m), dtype=np.float64)
            self._cube_t = self._cube.reshape(k**3, m).T
        else:  # scalar and components share the (batch, n+1) layout
            self.out_shape = batch + (k,)
            self._grid = np.arange(k, dtype=np.float64)
            self._u_b = self._u[..., None]
            self._w = None
        self.size = math.prod(self.out_shape)

    def encode(self, x, out: np.ndarray | None = None) -> np.ndarray:
        """Encode ``x`` (batch shape) into the 1-D float64 ``out`` of length ``size``; returns ``out``.

        Only ``out`` is written.  Without ``out`` a new array is allocated.
        """
        if out is None:
            out = np.empty(self.size, dtype=np.float64)
        elif out.shape != (self.size,):
            raise ValueError(f"out must be 1-D of length {self.size}, got shape {out.shape}")
        o = out.reshape(self.out_shape)  # splitting a 1-D array: always a view
        if self._w is None:
            _hat_into(x, self._lo, self._scale, self.n, self._grid, self._u, self._u_b, o)
        else:
            _hat_into(x, self._lo, self._scale, self.n, self._grid, self._u, self._u_b, self._w)
            _outer3_into(self._wx, self._wy, self._wz, self._tmp, self._tmp_col,
                         self._cube, self._cube_t, o)
        return out

    __call__ = encode

    def __repr__(self) -> str:
        return f"QualEncoder(mode={self.mode!r}, n={self.n}, shape={self.shape}, size={self.size})"


class MixedQualEncoder:
    """Hot path for a network input made of 3-vectors *and* scalars that share one n:
    the 1-D coverages of every value are computed in one pass (§7.2.1), then the vectors'
    cells are formed (spatial, §7.2.2, or component-wise) and the scalars' copied —
    about half the numpy calls of one :class:`QualEncoder` per kind, the same numbers.

    Write the values into :attr:`vectors` (m, 3) and :attr:`scalars` (K,), then
    :meth:`encode` fills ``out``: the vectors' cells (m·(n+1)³ or m·3(n+1)) followed by the
    scalars' (K·(n+1)), each part in the layout of the functional encoders.
    """

    def __init__(self, vec_lo, vec_hi, sc_lo, sc_hi, n: int, mode: str = "spatial"):
        if mode not in ("spatial", "components"):
            raise ValueError(f"mode must be 'spatial' or 'components', got {mode!r}")
        n = _check_n(n)
        vlo, vhi = _check_range(np.reshape(vec_lo, (-1, 3)), np.reshape(vec_hi, (-1, 3)))
        slo, shi = _check_range(np.reshape(sc_lo, -1), np.reshape(sc_hi, -1))
        m, K, k = vlo.shape[0], slo.shape[0], n + 1
        self.n, self.mode, self.m, self.K = n, mode, m, K
        lo = np.concatenate([vlo.reshape(-1), slo])
        hi = np.concatenate([vhi.reshape(-1), shi])
        self._lo = lo
        self._scale = np.asarray(_scale(lo, hi, n), dtype=np.float64)
        L = lo.shape[0]
        self.raw = np.zeros(L)
        self.vectors = self.raw[: 3 * m].reshape(m, 3)
        self.scalars = self.raw[3 * m :]
        self._u = np.empty(L)
        self._u_b = self._u[None, :]
        self._grid = np.arange(k, dtype=np.float64)[:, None]
        self._w = np.empty((k, L))
        self.vector_size = m * (k**3 if mode == "spatial" else 3 * k)
        self.size = self.vector_size + K * k
        if mode == "spatial" and m:
            w3 = self._w[:, : 3 * m].reshape(k, m, 3)
            self._wx = w3[:, None, :, 0]
            self._wy = w3[None, :, :, 1]
            self._wz = w3[None, None, :, :, 2]
            self._tmp = np.empty((k, k, m))
            self._tmp_col = self._tmp[:, :, None, :]
            self._cube = np.empty((k, k, k, m))
            self._cube_t = self._cube.reshape(k**3, m).T
            self._w_rest = self._w[:, 3 * m :].T  # scalars only
        else:
            self._w_rest = self._w.T  # components: vectors and scalars alike, (L, k)

    def encode(self, out: np.ndarray) -> np.ndarray:
        k = self.n + 1
        _hat_into(self.raw, self._lo, self._scale, self.n, self._grid, self._u, self._u_b, self._w)
        if self.mode == "spatial" and self.m:
            _outer3_into(self._wx, self._wy, self._wz, self._tmp, self._tmp_col, self._cube, self._cube_t,
                         out[: self.vector_size].reshape(self.m, k**3))
            np.copyto(out[self.vector_size :].reshape(self.K, k), self._w_rest)
        else:
            np.copyto(out.reshape(-1, k), self._w_rest)
        return out

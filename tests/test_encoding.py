"""Weighted qualitative encoding (thesis §7.2.1, §7.2.2; docs/design.md §4)."""

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from evolution.controllers.encoding import (
    QualEncoder,
    boundaries,
    decode_1d,
    decode_components,
    decode_spatial,
    encode_1d,
    encode_components,
    encode_spatial,
)

SETTINGS = settings(max_examples=60, deadline=None)
TOL = 1e-9


# ----------------------------------------------------------------- literal references


def ref_encode(x, lo, hi, n):
    """§7.2.1 literally: overlap of [x − ρ/2, x + ρ/2] with [b_i, b_{i+1}), divided by ρ."""
    x = min(max(float(x), lo), hi)
    rho = (hi - lo) / n
    b = [lo + rho * (i - 0.5) for i in range(n + 2)]
    left, right = x - rho / 2, x + rho / 2
    return np.array([max(0.0, min(right, b[i + 1]) - max(left, b[i])) / rho for i in range(n + 1)])


def ref_decode(w, lo, hi, n):
    """§7.2.1 literally: j = first i with w_i > 0, x = b_{j+1} + ρ/2 − ρ·w_j."""
    rho = (hi - lo) / n
    b = [lo + rho * (i - 0.5) for i in range(n + 2)]
    j = min(i for i in range(n + 1) if w[i] > 0)
    return b[j + 1] + rho / 2 - rho * w[j]


def ref_spatial(v, lo, hi, n):
    lo, hi = np.broadcast_to(lo, 3), np.broadcast_to(hi, 3)
    wx, wy, wz = (ref_encode(v[a], lo[a], hi[a], n) for a in range(3))
    return np.array([wx[i] * wy[j] * wz[k] for i, j, k in itertools.product(range(n + 1), repeat=3)])


# ----------------------------------------------------------------- strategies


@st.composite
def ranges(draw):
    lo = draw(st.floats(-100, 100))
    width = draw(st.floats(0.01, 200))
    return lo, lo + width


@st.composite
def value_in(draw, lo, hi):
    t = draw(st.one_of(st.just(0.0), st.just(1.0), st.just(0.5), st.floats(0, 1)))
    if t == 0.0:
        return lo
    if t == 1.0:
        return hi
    return min(max(lo + t * (hi - lo), lo), hi)


@st.composite
def case_1d(draw):
    lo, hi = draw(ranges())
    n = draw(st.integers(1, 12))
    return draw(value_in(lo, hi)), lo, hi, n


@st.composite
def case_3d(draw, max_n=6):
    los, his, xs = [], [], []
    for _ in range(3):
        lo, hi = draw(ranges())
        los.append(lo)
        his.append(hi)
        xs.append(draw(value_in(lo, hi)))
    return np.array(xs), np.array(los), np.array(his), draw(st.integers(1, max_n))


# ----------------------------------------------------------------- 1-D


def test_worked_example_fig8():
    assert np.allclose(boundaries(0, 5, 5), [-0.5, 0.5, 1.5, 2.5, 3.5, 4.5, 5.5])
    w = encode_1d(1.8, 0, 5, 5)
    assert w.shape == (6,)
    np.testing.assert_allclose(w, [0, 0.2, 0.8, 0, 0, 0], atol=1e-12)
    assert decode_1d(w, 0, 5, 5) == pytest.approx(1.8, abs=1e-12)
    np.testing.assert_allclose(ref_encode(1.8, 0, 5, 5), [0, 0.2, 0.8, 0, 0, 0], atol=1e-12)


def test_boundaries_formula():
    b = boundaries(-2.0, 3.0, 4)
    rho = 5.0 / 4
    np.testing.assert_allclose(b, [-2.0 + rho * (i - 0.5) for i in range(6)])
    assert b[0] < -2.0 and b[-1] > 3.0


@SETTINGS
@given(case_1d())
def test_1d_properties(case):
    x, lo, hi, n = case
    w = encode_1d(x, lo, hi, n)
    assert w.shape == (n + 1,)
    assert np.all(w >= 0)
    assert w.sum() == pytest.approx(1.0, abs=1e-12)
    nz = np.flatnonzero(w)
    assert 1 <= nz.size <= 2
    if nz.size == 2:
        assert nz[1] == nz[0] + 1
    np.testing.assert_allclose(w, ref_encode(x, lo, hi, n), atol=TOL)
    assert decode_1d(w, lo, hi, n) == pytest.approx(x, abs=TOL)
    assert ref_decode(w, lo, hi, n) == pytest.approx(x, abs=TOL)


@SETTINGS
@given(case_1d(), st.floats(1e-6, 1e6), st.booleans())
def test_1d_clamps_outside_range(case, excess, below):
    _, lo, hi, n = case
    x = lo - excess if below else hi + excess
    edge = lo if below else hi
    w = encode_1d(x, lo, hi, n)
    np.testing.assert_array_equal(w, encode_1d(edge, lo, hi, n))
    np.testing.assert_allclose(w, ref_encode(x, lo, hi, n), atol=TOL)
    assert decode_1d(w, lo, hi, n) == pytest.approx(edge, abs=TOL)


def test_1d_endpoints_and_non_finite():
    np.testing.assert_array_equal(encode_1d(0.0, 0, 1, 3), [1, 0, 0, 0])
    np.testing.assert_array_equal(encode_1d(1.0, 0, 1, 3), [0, 0, 0, 1])
    np.testing.assert_array_equal(encode_1d(np.inf, 0, 1, 3), [0, 0, 0, 1])
    np.testing.assert_array_equal(encode_1d(-np.inf, 0, 1, 3), [1, 0, 0, 0])
    np.testing.assert_array_equal(encode_1d(np.nan, 0, 1, 3), [1, 0, 0, 0])  # NaN → lo
    assert np.isnan(decode_1d(np.zeros(4), 0, 1, 3))


@SETTINGS
@given(st.integers(0, 2**32 - 1), st.integers(1, 12))
def test_1d_vectorised_per_element_ranges(seed, n):
    rng = np.random.default_rng(seed)
    lo = rng.uniform(-10, 10, (4, 5))
    hi = lo + rng.uniform(0.1, 20, (4, 5))
    x = rng.uniform(lo - 2, hi + 2)
    w = encode_1d(x, lo, hi, n)
    assert w.shape == (4, 5, n + 1)
    for idx in np.ndindex(4, 5):
        np.testing.assert_allclose(w[idx], ref_encode(x[idx], lo[idx], hi[idx], n), atol=TOL)
    np.testing.assert_allclose(decode_1d(w, lo, hi, n), np.clip(x, lo, hi), atol=TOL)
    # scalar range broadcast against an array of values, and out=
    out = np.full((4, 5, n + 1), np.nan)
    res = encode_1d(x, -1.0, 1.0, n, out=out)
    assert res is out
    np.testing.assert_array_equal(out, encode_1d(x, np.full_like(x, -1.0), np.ones_like(x), n))


def test_1d_out_non_contiguous():
    x = np.linspace(-1, 1, 7)
    big = np.full((7, 8), -5.0)
    view = big[:, ::2]  # (7, 4), not contiguous
    encode_1d(x, -1, 1, 3, out=view)
    np.testing.assert_array_equal(view, encode_1d(x, -1, 1, 3))
    assert np.all(big[:, 1::2] == -5.0)


@pytest.mark.parametrize(
    "lo, hi, n",
    [(1.0, 1.0, 3), (2.0, 1.0, 3), (0.0, 1.0, 0), (0.0, 1.0, 2.5), (0.0, np.inf, 3), (np.nan, 1.0, 2)],
)
def test_invalid_parameters(lo, hi, n):
    with pytest.raises(ValueError):
        encode_1d(0.5, lo, hi, n)
    with pytest.raises(ValueError):
        QualEncoder(lo, hi, n)


def test_invalid_shapes():
    with pytest.raises(ValueError):
        encode_1d(np.zeros(3), np.zeros(4), np.ones(4), 2)
    with pytest.raises(ValueError):
        encode_1d(0.5, 0, 1, 2, out=np.empty(4))
    with pytest.raises(ValueError):
        decode_1d(np.zeros(4), 0, 1, 2)
    with pytest.raises(ValueError):
        encode_spatial(np.zeros(2), 0, 1, 2)
    with pytest.raises(ValueError):
        QualEncoder(np.zeros(4), np.ones(4), 2, "spatial")
    with pytest.raises(ValueError):
        QualEncoder(0, 1, 2, "cubic")


# ----------------------------------------------------------------- 3-D


def test_spatial_cell_order():
    """C-order over (ix, iy, iz): index ix·(n+1)² + iy·(n+1) + iz."""
    n = 2
    for ix, iy, iz in itertools.product(range(3), repeat=3):
        v = np.array([ix, iy, iz], dtype=float) / n  # exactly on a cell centre in [0, 1]³
        w = encode_spatial(v, 0.0, 1.0, n)
        expect = np.zeros(27)
        expect[ix * 9 + iy * 3 + iz] = 1.0
        np.testing.assert_array_equal(w, expect)


@SETTINGS
@given(case_3d())
def test_spatial_properties(case):
    v, lo, hi, n = case
    w = encode_spatial(v, lo, hi, n)
    assert w.shape == ((n + 1) ** 3,)
    assert np.all(w >= 0)
    assert w.sum() == pytest.approx(1.0, abs=1e-12)
    assert np.count_nonzero(w) <= 8
    np.testing.assert_allclose(w, ref_spatial(v, lo, hi, n), atol=TOL)
    np.testing.assert_allclose(decode_spatial(w, lo, hi, n), v, atol=TOL)


@SETTINGS
@given(case_3d(), st.floats(1e-3, 1e3))
def test_spatial_clamps(case, excess):
    v, lo, hi, n = case
    outside = v + np.array([-1.0, 1.0, 0.0]) * (hi - lo + excess)
    w = encode_spatial(outside, lo, hi, n)
    clamped = np.clip(outside, lo, hi)
    np.testing.assert_array_equal(w, encode_spatial(clamped, lo, hi, n))
    np.testing.assert_allclose(decode_spatial(w, lo, hi, n), clamped, atol=TOL)


@SETTINGS
@given(case_3d(max_n=12))
def test_components_properties(case):
    v, lo, hi, n = case
    w = encode_components(v, lo, hi, n)
    k = n + 1
    assert w.shape == (3 * k,)
    for a in range(3):
        np.testing.assert_allclose(w[a * k:(a + 1) * k], ref_encode(v[a], lo[a], hi[a], n), atol=TOL)
        assert w[a * k:(a + 1) * k].sum() == pytest.approx(1.0, abs=1e-12)
    assert np.all(w >= 0)
    np.testing.assert_allclose(decode_components(w, lo, hi, n), v, atol=TOL)


@SETTINGS
@given(st.integers(0, 2**32 - 1), st.integers(1, 4))
def test_batched_vectors(seed, n):
    rng = np.random.default_rng(seed)
    lo = rng.uniform(-3, 0, 3)  # per-axis range shared by all vectors
    hi = lo + rng.uniform(0.5, 3, 3)
    v = rng.uniform(lo - 1, hi + 1, (2, 5, 3))
    ws = encode_spatial(v, lo, hi, n)
    wc = encode_components(v, lo, hi, n)
    assert ws.shape == (2, 5, (n + 1) ** 3) and wc.shape == (2, 5, 3 * (n + 1))
    for idx in np.ndindex(2, 5):
        np.testing.assert_allclose(ws[idx], ref_spatial(v[idx], lo, hi, n), atol=TOL)
        np.testing.assert_array_equal(wc[idx], encode_components(v[idx], lo, hi, n))
    np.testing.assert_allclose(decode_spatial(ws, lo, hi, n), np.clip(v, lo, hi), atol=TOL)
    np.testing.assert_allclose(decode_components(wc, lo, hi, n), np.clip(v, lo, hi), atol=TOL)


# ----------------------------------------------------------------- hot-path class


@SETTINGS
@given(st.integers(0, 2**32 - 1), st.sampled_from(["scalar", "spatial", "components"]),
       st.integers(1, 5), st.integers(1, 20))
def test_encoder_matches_functional_and_writes_only_its_slice(seed, mode, n, m):
    rng = np.random.default_rng(seed)
    shape = (m,) if mode == "scalar" else (m, 3)
    lo = rng.uniform(-5, 5, shape)
    hi = lo + rng.uniform(0.1, 5, shape)
    enc = QualEncoder(lo, hi, n, mode)
    k = n + 1
    expected_size = {"scalar": m * k, "spatial": m * k**3, "components": m * 3 * k}[mode]
    assert enc.size == expected_size
    func = {"scalar": encode_1d, "spatial": encode_spatial, "components": encode_components}[mode]
    buf = np.full(enc.size + 17, -7.0)
    dest = buf[9:9 + enc.size]
    for _ in range(3):  # repeated calls: no stale state in the slice or the scratch
        x = rng.uniform(lo - 1, hi + 1)
        dest[:] = rng.uniform(-3, 3, enc.size)  # garbage must be fully overwritten
        assert enc.encode(x, dest) is dest
        np.testing.assert_array_equal(dest, func(x, lo, hi, n).reshape(-1))
        assert np.all(buf[:9] == -7.0) and np.all(buf[9 + enc.size:] == -7.0)
    np.testing.assert_array_equal(enc.encode(x), dest)


def test_encoder_shape_argument_and_bad_out():
    enc = QualEncoder(np.array([-1.0, 0.0, -2.0]), np.array([1.0, 1.0, 2.0]), 2, "spatial", shape=(4, 3))
    assert enc.size == 4 * 27
    v = np.zeros((4, 3))
    np.testing.assert_array_equal(
        enc.encode(v), encode_spatial(v, [-1.0, 0.0, -2.0], [1.0, 1.0, 2.0], 2).reshape(-1)
    )
    with pytest.raises(ValueError):
        enc.encode(v, np.empty(enc.size + 1))


@pytest.mark.filterwarnings("error")
def test_encoder_humanoid_sizes_no_warnings():
    vec = QualEncoder(-np.ones((47, 3)), np.ones((47, 3)), 2, "spatial")
    assert vec.size == 47 * 27
    sca = QualEncoder(-np.ones(43), np.ones(43), 4, "scalar")
    assert sca.size == 43 * 5
    buf = np.empty(vec.size + sca.size)
    vec.encode(np.full((47, 3), np.nan), buf[:vec.size])
    sca.encode(np.linspace(-2, 2, 43), buf[vec.size:])
    assert np.all(np.isfinite(buf)) and np.all(buf >= 0)
    np.testing.assert_allclose(buf[:vec.size].reshape(47, 27).sum(axis=1), 1.0)


# ---- the mixed hot-path encoder (vectors and scalars in one pass) -------------------------
@pytest.mark.parametrize("mode", ["spatial", "components"])
def test_mixed_encoder_equals_one_encoder_per_kind_bitwise(mode):
    from evolution.controllers.encoding import MixedQualEncoder, QualEncoder

    rng = np.random.default_rng(3)
    m, K, n = 7, 5, 2
    vlo = rng.uniform(-3, -1, (m, 3))
    vhi = rng.uniform(1, 3, (m, 3))
    slo = rng.uniform(-2, 0, K)
    shi = rng.uniform(0.5, 2, K)
    mixed = MixedQualEncoder(vlo, vhi, slo, shi, n, mode)
    venc = QualEncoder(vlo, vhi, n, mode)
    senc = QualEncoder(slo, shi, n, "scalar")
    assert mixed.size == venc.size + senc.size and mixed.vector_size == venc.size
    for _ in range(20):
        v = rng.uniform(-4, 4, (m, 3))
        x = rng.uniform(-3, 3, K)
        mixed.vectors[:] = v
        mixed.scalars[:] = x
        out = np.full(mixed.size, np.nan)
        mixed.encode(out)
        assert np.array_equal(out[: venc.size], venc.encode(v))
        assert np.array_equal(out[venc.size :], senc.encode(x))

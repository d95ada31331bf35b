"""Three-layer network and genome (§7.2.4, §6.2) and the 27-node output (§7.2.3)."""

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from evolution.controllers.network import Network, NetworkShape, forward, pack, random_genome, unpack
from evolution.controllers.output import DIRECTIONS, OutputDecoder, joint_vectors

SETTINGS = settings(max_examples=40, deadline=None)
shapes = st.builds(NetworkShape, st.integers(1, 40), st.integers(1, 20), st.integers(1, 60))


def reference_forward(genome, shape, x):
    i, h, o = shape.n_in, shape.n_hidden, shape.n_out
    w1 = genome[: h * i].reshape(h, i)
    b1 = genome[h * i: h * i + h]
    w2 = genome[h * i + h: h * i + h + o * h].reshape(o, h)
    b2 = genome[h * i + h + o * h:]
    hidden = np.tanh(w1 @ x + b1)
    return 1.0 / (1.0 + np.exp(-(w2 @ hidden + b2)))


# ----------------------------------------------------------------- genome


def test_genome_length_formula():
    s = NetworkShape(1281, 16, 459)
    assert s.genome_length == 16 * 1281 + 16 + 459 * 16 + 459
    assert NetworkShape(3, 2, 4).genome_length == 6 + 2 + 8 + 4


@pytest.mark.parametrize("bad", [(0, 2, 3), (2, -1, 3), (2, 2, 1.5), (True, 2, 2)])
def test_shape_validation(bad):
    with pytest.raises(ValueError):
        NetworkShape(*bad)


def test_genome_layout():
    s = NetworkShape(3, 2, 4)
    g = np.arange(s.genome_length, dtype=np.float64)
    w1, b1, w2, b2 = unpack(g, s)
    np.testing.assert_array_equal(w1, [[0, 1, 2], [3, 4, 5]])
    np.testing.assert_array_equal(b1, [6, 7])
    np.testing.assert_array_equal(w2, np.arange(8, 16).reshape(4, 2))
    np.testing.assert_array_equal(b2, [16, 17, 18, 19])


@SETTINGS
@given(shapes, st.integers(0, 2**32 - 1))
def test_pack_unpack_roundtrip_bitwise_and_views(shape, seed):
    rng = np.random.default_rng(seed)
    g = random_genome(shape, rng)
    g[0] = -0.0
    g[-1] = 5e-324  # subnormal
    parts = unpack(g, shape)
    assert [p.shape for p in parts] == [
        (shape.n_hidden, shape.n_in), (shape.n_hidden,), (shape.n_out, shape.n_hidden), (shape.n_out,)
    ]
    assert all(np.shares_memory(p, g) for p in parts)
    g2 = pack(*parts)
    assert g2.dtype == np.float64 and g2.shape == g.shape
    assert g2.tobytes() == g.tobytes()
    assert not np.shares_memory(g2, g)
    # matrices -> genome -> matrices
    again = unpack(g2, shape)
    assert all(a.tobytes() == b.tobytes() for a, b in zip(parts, again))
    # views: writing into the genome changes the matrices
    w1, b1, w2, b2 = parts
    g[:] = np.arange(g.size)
    assert w1[0, 0] == 0 and b1[0] == shape.n_hidden * shape.n_in
    assert w2[-1, -1] == g.size - shape.n_out - 1 and b2[-1] == g.size - 1


def test_pack_validates():
    with pytest.raises(ValueError):
        pack(np.zeros((2, 3)), np.zeros(3), np.zeros((4, 2)), np.zeros(4))


def test_random_genome():
    s = NetworkShape(100, 16, 459)
    g = random_genome(s, np.random.default_rng(1))
    assert g.shape == (s.genome_length,) and g.dtype == np.float64
    np.testing.assert_array_equal(g, random_genome(s, np.random.default_rng(1)))
    assert abs(g.mean()) < 0.05 and abs(g.std() - 1.0) < 0.05
    with pytest.raises(ValueError):
        random_genome(s, np.random.RandomState(1))


@pytest.mark.parametrize(
    "genome",
    [
        np.zeros(20, dtype=np.float32),
        np.zeros((2, 10)),
        np.zeros(19),
        list(np.zeros(20)),
        np.zeros(20, dtype=np.int64),
    ],
)
def test_bad_genome_raises(genome):
    s = NetworkShape(3, 2, 4)
    assert s.genome_length == 20
    with pytest.raises(ValueError, match="genome"):
        Network(genome, s)
    with pytest.raises(ValueError, match="genome"):
        unpack(genome, s)


# ----------------------------------------------------------------- forward


@SETTINGS
@given(shapes, st.integers(0, 2**32 - 1))
def test_forward_matches_reference(shape, seed):
    rng = np.random.default_rng(seed)
    g = random_genome(shape, rng)
    net = Network(g, shape)
    for _ in range(2):
        x = rng.uniform(-2, 2, shape.n_in)
        y = net.forward(x)
        assert y.shape == (shape.n_out,)
        np.testing.assert_allclose(y, reference_forward(g, shape, x), rtol=1e-12, atol=1e-15)
        assert np.all((y >= 0) & (y <= 1))
        np.testing.assert_array_equal(forward(g, shape, x), y)


def test_forward_buffer_reuse_and_out():
    s = NetworkShape(5, 3, 7)
    g = random_genome(s, np.random.default_rng(2))
    net = Network(g, s)
    x1, x2 = np.ones(5), -np.ones(5)
    y1 = net.forward(x1)
    first = y1.copy()
    y2 = net.forward(x2)
    assert y2 is y1  # internal buffer, overwritten by the next call
    assert not np.array_equal(first, y2)
    buf = np.full(20, -1.0)
    res = net.forward(x1, out=buf[3:10])
    assert np.shares_memory(res, buf)
    np.testing.assert_array_equal(buf[3:10], first)
    assert np.all(buf[:3] == -1) and np.all(buf[10:] == -1)
    # the network reads the genome through views
    g[-s.n_out:] += 1.0
    assert not np.array_equal(net.forward(x1), first)


@pytest.mark.filterwarnings("error")
@pytest.mark.parametrize("scale", [1e3, 1e150, 1e300])
def test_no_warnings_for_huge_weights(scale):
    s = NetworkShape(50, 16, 459)
    g = random_genome(s, np.random.default_rng(3)) * scale
    net = Network(g, s)
    y = net.forward(np.random.default_rng(4).uniform(-1, 1, 50))
    assert np.all(np.isfinite(y)) and np.all((y >= 0) & (y <= 1))
    # saturated sigmoid: exactly 0 or 1 for huge pre-activations
    assert np.all((y == 0) | (y == 1)) or scale < 1e100
    v = OutputDecoder([3] * 17, 5.0).decode(y)
    assert np.all(np.isfinite(v)) and np.all(np.abs(v) <= 5.0)


# ----------------------------------------------------------------- output (§7.2.3)


def test_directions_order():
    assert DIRECTIONS.shape == (27, 3)
    assert np.issubdtype(DIRECTIONS.dtype, np.integer)
    np.testing.assert_array_equal(DIRECTIONS, list(itertools.product((-1, 0, 1), repeat=3)))
    np.testing.assert_array_equal(DIRECTIONS[:4], [(-1, -1, -1), (-1, -1, 0), (-1, -1, 1), (-1, 0, -1)])
    np.testing.assert_array_equal(DIRECTIONS[-1], (1, 1, 1))
    for k in range(27):  # node k is cell (k//9, (k//3)%3, k%3)
        np.testing.assert_array_equal(DIRECTIONS[k], (k // 9 - 1, (k // 3) % 3 - 1, k % 3 - 1))


def node_of(direction):
    return int(np.flatnonzero((DIRECTIONS == direction).all(axis=1))[0])


@pytest.mark.parametrize("weight", [1.0, 0.3, 1e-300])
def test_single_node_gives_its_direction(weight):
    k = node_of((1, 0, -1))
    assert k == 21
    nodes = np.zeros(27)
    nodes[k] = weight
    np.testing.assert_allclose(joint_vectors(nodes), [[1, 0, -1]])
    dec = OutputDecoder([3], max_speed=2.5)
    np.testing.assert_allclose(dec.decode(nodes), [2.5, 0.0, -2.5])


def test_equal_weights_cancel():
    np.testing.assert_allclose(joint_vectors(np.full(27, 0.37)), [[0, 0, 0]], atol=1e-15)
    np.testing.assert_allclose(OutputDecoder([3, 1], 4.0).decode(np.full(54, 0.6)), 0, atol=1e-14)


@pytest.mark.filterwarnings("error")
def test_zero_and_non_finite_nodes_give_zero():
    nodes = np.random.default_rng(5).uniform(size=(5, 27))
    nodes[0] = 0.0
    nodes[1, 3] = np.nan
    nodes[2, 4] = np.inf
    nodes[3, 5], nodes[3, 6] = np.inf, -np.inf
    v = joint_vectors(nodes)
    np.testing.assert_array_equal(v[:4], 0.0)
    np.testing.assert_allclose(v[4], nodes[4] @ DIRECTIONS / nodes[4].sum())
    # hot path: zero and NaN nodes (what a Network can produce) silently give zeros
    dec = OutputDecoder([3] * 3, 1.0)
    out = np.full(9, 9.0)
    dec.decode(nodes[[0, 1, 4]].reshape(-1), out)
    np.testing.assert_array_equal(out[:6], 0.0)
    np.testing.assert_allclose(out[6:], v[4])


def test_decoder_infinite_nodes_give_zero():
    nodes = np.random.default_rng(5).uniform(size=(3, 27))
    nodes[0, 4] = np.inf
    nodes[1, 5], nodes[1, 6] = np.inf, -np.inf
    out = np.full(9, 9.0)
    with np.errstate(invalid="ignore", over="ignore"):
        OutputDecoder([3] * 3, 1.0).decode(nodes.reshape(-1), out)
    np.testing.assert_array_equal(out[:6], 0.0)
    np.testing.assert_allclose(out[6:], joint_vectors(nodes[2]).ravel())


@SETTINGS
@given(st.integers(0, 2**32 - 1), st.integers(1, 8))
def test_joint_vectors_match_definition(seed, n_joints):
    rng = np.random.default_rng(seed)
    nodes = rng.uniform(size=n_joints * 27) ** 3
    v = joint_vectors(nodes)
    assert v.shape == (n_joints, 3)
    for j in range(n_joints):
        w = nodes[27 * j: 27 * (j + 1)]
        expect = sum(w[k] * DIRECTIONS[k] for k in range(27)) / w.sum()
        np.testing.assert_allclose(v[j], expect, rtol=1e-12, atol=1e-15)
    assert np.all(np.abs(v) <= 1 + 1e-15)
    np.testing.assert_array_equal(joint_vectors(nodes.reshape(n_joints, 27)), v)


def test_hinge_uses_component_2():
    dofs = [3, 1, 3, 1]
    dec = OutputDecoder(dofs, max_speed=3.0)
    assert dec.size == 8 and dec.n_nodes == 4 * 27
    np.testing.assert_array_equal(dec.dof_joint, [0, 0, 0, 1, 2, 2, 2, 3])
    np.testing.assert_array_equal(dec.dof_component, [0, 1, 2, 2, 0, 1, 2, 2])
    np.testing.assert_array_equal(dec.dof_index, [0, 1, 2, 5, 6, 7, 8, 11])
    directions = [(1, -1, 0), (1, 1, -1), (-1, 0, 1), (-1, 1, 1)]
    nodes = np.zeros((4, 27))
    for j, d in enumerate(directions):
        nodes[j, node_of(d)] = 0.8
    buf = np.full(12, 7.0)
    out = buf[2:10]
    assert dec.decode(nodes.reshape(-1), out) is out
    np.testing.assert_allclose(out, [3, -3, 0, -3, -3, 0, 3, 3])
    assert np.all(buf[:2] == 7.0) and np.all(buf[10:] == 7.0)
    np.testing.assert_allclose(dec.vectors, 3.0 * np.array(directions))


def test_decoder_validation():
    for bad in ([], [2], [3, 0]):
        with pytest.raises(ValueError):
            OutputDecoder(bad, 1.0)
    for speed in (0.0, -1.0, np.inf, np.nan):
        with pytest.raises(ValueError):
            OutputDecoder([3], speed)
    with pytest.raises(ValueError):
        joint_vectors(np.zeros(26))


def test_network_to_decoder_pipeline():
    dofs = [3] * 13 + [1] * 4
    dec = OutputDecoder(dofs, max_speed=5.0)
    s = NetworkShape(139, 16, dec.n_nodes)
    net = Network(random_genome(s, np.random.default_rng(6)), s)
    y = net.forward(np.random.default_rng(7).uniform(-1, 1, 139))
    v = dec.decode(y)
    assert v.shape == (dec.size,) == (43,)
    full = 5.0 * joint_vectors(y)
    np.testing.assert_allclose(v, full.reshape(-1)[dec.dof_index], rtol=1e-12, atol=1e-14)


# ---- the fused hot-loop policy ------------------------------------------------------------
def test_fused_policy_equals_network_then_decoder():
    from evolution.controllers.network import Network, NetworkShape, random_genome
    from evolution.controllers.output import OutputDecoder
    from evolution.controllers.policy import Policy

    dofs = [3, 3, 1, 3, 1]
    shape = NetworkShape(23, 7, 27 * len(dofs))
    rng = np.random.default_rng(5)
    pol = Policy(shape, dofs, 5.0)
    dec = OutputDecoder(dofs, 5.0)
    for scale in (0.1, 1.0, 3.0, 30.0):
        g = random_genome(shape, rng) * scale
        pol.set_genome(g)
        net = Network(g, shape)
        for _ in range(5):
            x = rng.normal(size=23)
            pol.inputs[:] = x
            got = pol().copy()
            want = dec.decode(net.forward(x).copy())
            assert np.allclose(got, want, rtol=1e-10, atol=1e-12)


def test_fused_policy_guards_a_fully_saturated_joint():
    from evolution.controllers.network import NetworkShape, pack
    from evolution.controllers.policy import Policy

    shape = NetworkShape(2, 2, 27)
    w1, b1 = np.zeros((2, 2)), np.zeros(2)
    w2, b2 = np.zeros((27, 2)), np.full(27, -1e6)  # every node saturates at 0
    pol = Policy(shape, [3], 5.0)
    pol.set_genome(pack(w1, b1, w2, b2))
    with np.errstate(all="raise"):
        assert np.array_equal(pol(), np.zeros(3))

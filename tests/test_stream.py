"""The actuation phase over a stream of objects (stiffjax.run_stream) against the NumPy reference of
the paper's stream (``tests/npref.py``: the objects in order, a novel one's press appended as a
column), with a capacity it overflows; a sweep over U (every object added at U = 0, none at a huge
U, the map shrinking and the error growing with U) and vmap over streams and U equal to unbatched
runs; bad input.

The per_object scan's final maps equal the compact scan's up to column order (the scan itself
against the reference, under the Fig. 6 sweep's vmap: tests/sweeps/test_stream_sweep.py)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import stiffjax as sj
from stiffjax import laws

from . import npref, training
from .training import random_stream


@pytest.fixture(scope="module")
def data():
    return training.position_streams()


# ------------------------------------------------------------- the per_object scan
def test_per_object_final_map_equals_compact_up_to_column_order(data):
    tmap, _, streams = data
    one = streams[0]
    fast = sj.run_stream(tmap, one, 40.0, slots="per_object")
    compact = sj.run_stream(tmap, one, 40.0)
    for name in ("novel", "added", "map_size", "status"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(compact, name))
    np.testing.assert_allclose(fast.dtheta, compact.dtheta, rtol=1e-6, atol=1e-6)
    zf = np.asarray(fast.tmap.z)[:, np.asarray(fast.tmap.active)]
    zc = np.asarray(compact.tmap.z)[:, np.asarray(compact.tmap.active)]
    np.testing.assert_allclose(zf, zc, rtol=1e-6)


# ------------------------------------------------------------- the compact scan
@pytest.mark.parametrize("generator", ["monotone", "paper"])
def test_run_stream_matches_numpy_reference(generator):
    _, cdF, cdt = training.training()
    tmap = sj.learn_map(cdF, cdt, rows=64, capacity=30)  # small capacity: overflow is exercised
    _, st = random_stream(jax.random.PRNGKey(12), 40)
    out = sj.run_stream(tmap, st, 20.0, generator=generator)
    ref = npref.run_stream(
        npref.Map(cdF, cdt, capacity=30),
        *(np.asarray(a, float) for a in st),
        20.0,
        generator=generator,
    )
    np.testing.assert_array_equal(out.novel, ref["novel"])
    np.testing.assert_array_equal(out.added, ref["added"])
    np.testing.assert_array_equal(out.map_size, ref["map_size"])
    np.testing.assert_array_equal(out.column, ref["column"])
    np.testing.assert_allclose(out.dtheta, ref["dtheta"], rtol=2e-3, atol=1e-3)
    full = ~ref["added"] & ref["novel"]
    assert full.any(), "test should overflow the capacity"
    assert np.all(np.asarray(out.status)[full] & sj.Status.CAPACITY_FULL)
    assert int(out.tmap.dropped) == int(full.sum())


@pytest.fixture(scope="module")
def u_sweep():
    objs, st = random_stream(jax.random.PRNGKey(21), 120)
    big = training.training_map(140)
    umbrals = jnp.array([0.0, 10.0, 30.0, 100.0, 300.0, 1e6])
    out = jax.jit(jax.vmap(sj.run_stream, in_axes=(None, None, 0)))(big, st, umbrals)
    return objs, st, umbrals, out


def test_umbral_zero_adds_every_object(u_sweep):
    _, st, _, out = u_sweep
    assert bool(np.all(out.added[0]))
    assert int(out.map_size[0, -1]) == 8 + st.target_dF.shape[0]


def test_large_umbral_adds_none(u_sweep):
    _, _, _, out = u_sweep
    assert not bool(np.any(out.novel[-1]))
    assert int(out.map_size[-1, -1]) == 8


def test_map_size_non_increasing_and_error_trend_in_umbral(u_sweep):
    objs, st, _, out = u_sweep
    sizes = np.asarray(out.map_size[:, -1])
    assert np.all(np.diff(sizes) <= 0) and sizes[0] > sizes[-1]
    truth = np.asarray(laws.ground_truth(objs, st.target_dF))
    err = np.median(np.abs(np.asarray(out.dtheta) - truth) / truth, axis=1)
    assert err[0] < err[-1]


def test_vmap_over_umbral_and_streams_equals_unbatched(u_sweep):
    _, st, umbrals, out = u_sweep
    big = training.training_map(140)
    single = sj.run_stream(big, st, umbrals[2])
    np.testing.assert_allclose(out.dtheta[2], single.dtheta, rtol=1e-5, atol=1e-6)
    np.testing.assert_array_equal(out.map_size[2], single.map_size)
    # two independent orderings at once (vmap over streams and U)
    perm = jax.random.permutation(jax.random.PRNGKey(0), st.target_dF.shape[0])
    both = jax.tree_util.tree_map(lambda x: jnp.stack([x, x[perm]]), st)
    f = jax.vmap(jax.vmap(sj.run_stream, in_axes=(None, None, 0)), in_axes=(None, 0, None))
    res = f(big, both, umbrals[2:4])
    np.testing.assert_allclose(res.dtheta[0, 0], single.dtheta, rtol=1e-5, atol=1e-6)
    alone = sj.run_stream(big, jax.tree_util.tree_map(lambda x: x[perm], st), umbrals[3])
    np.testing.assert_allclose(res.dtheta[1, 1], alone.dtheta, rtol=1e-5, atol=1e-6)


def test_per_object_slots_equal_compact(u_sweep):
    _, st, umbrals, out = u_sweep
    big = training.training_map(140)
    fast = jax.jit(jax.vmap(lambda u: sj.run_stream(big, st, u, slots="per_object")))(umbrals)
    np.testing.assert_allclose(fast.dtheta, out.dtheta, rtol=1e-6, atol=1e-6)
    for name in ("novel", "added", "map_size", "status"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(out, name))
    # same final maps, up to the order of their columns
    k = 2
    zc = np.asarray(out.tmap.z[k])[:, np.asarray(out.tmap.active[k])]
    zp = np.asarray(fast.tmap.z[k])[:, np.asarray(fast.tmap.active[k])]
    np.testing.assert_allclose(zc, zp, rtol=1e-6)
    with pytest.raises(sj.StiffjaxInputError, match="per_object"):
        sj.run_stream(
            sj.learn_map(*training.training()[1:], capacity=20),
            st,
            10.0,
            slots="per_object",
        )


def test_run_stream_bad_input():
    tmap = training.training_map()
    _, st = random_stream(jax.random.PRNGKey(1), 16)  # (test_estimator.py's program)
    with pytest.raises(sj.StiffjaxInputError, match="disagree"):
        sj.run_stream(tmap, st._replace(target_dF=st.target_dF[:3]), 10.0)
    with pytest.raises(sj.StiffjaxInputError, match="target_dF must be > 0"):
        sj.run_stream(tmap, st._replace(target_dF=st.target_dF.at[0].set(0.0)), 10.0)
    with pytest.raises(sj.StiffjaxInputError, match="umbral"):
        sj.run_stream(tmap, st, -5.0)

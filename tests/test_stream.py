"""run_stream's per_object scan (the Fig. 6 sweep's) against the straightforward scan, every
step an estimate_unchecked against the whole map (benchmarks.stream_scan.reference_per_object):
identical novelty, additions, columns, map sizes and statuses, estimates to float32 rounding,
under the sweep's vmap over U and seeds, for both generators, every umbral norm and Eq. 5
orders."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import stiffjax as sj
from benchmarks.stream_scan import reference_per_object, streams

N = 64
US = jnp.asarray([0.0, 10.0, 40.0, 150.0, 1e6], jnp.float32)


@pytest.fixture(scope="module")
def data():
    return streams(2, N, mode="position", seed=3)


def both(tmap, st, **kw):
    def lib(s, u):
        return sj.run_stream(tmap, s, u, slots="per_object", **kw)

    def ref(s, u):
        return reference_per_object(tmap, s, u, **kw)

    run = lambda f: jax.jit(jax.vmap(jax.vmap(f, in_axes=(0, None)), in_axes=(None, 0)))(st, US)
    return run(lib), run(ref)


@pytest.mark.parametrize(
    "kw",
    [{}, {"norm": "bracket", "generator": "paper", "order": 3}],
)
def test_per_object_scan_equals_the_straightforward_scan(data, kw):
    tmap, st = data
    got, ref = both(tmap, st, **kw)
    for name in ("novel", "added", "map_size", "status", "column"):
        np.testing.assert_array_equal(getattr(got, name), getattr(ref, name), err_msg=name)
    # The same float32 operations fused differently by XLA move the last bit of Z; Eq. 3's
    # sqrt|Δθ² - Z²| of a close column (Δθ ~ Z) magnifies it (both sides measured within 2e-5
    # of the float64 value, on either side of it)
    for name in ("dtheta", "dp"):
        a, b = np.asarray(getattr(got, name)), np.asarray(getattr(ref, name))
        np.testing.assert_allclose(a, b, rtol=1e-4, atol=1e-6, err_msg=name)
        assert np.mean(np.isclose(a, b, rtol=1e-6, atol=1e-6)) > 0.9
    np.testing.assert_array_equal(got.tmap.size, ref.tmap.size)
    # the sweep met every regime: U = 0 adds every object, a huge U none, some U a part
    sizes = np.asarray(got.map_size[:, :, -1])
    assert np.all(sizes[0] == 8 + N) and np.all(sizes[-1] == 8)
    assert np.any((sizes[1:-1] > 8) & (sizes[1:-1] < 8 + N))


def test_per_object_final_map_equals_compact_up_to_column_order(data):
    tmap, st = data
    one = jax.tree_util.tree_map(lambda x: x[0], st)
    fast = sj.run_stream(tmap, one, 40.0, slots="per_object")
    compact = sj.run_stream(tmap, one, 40.0)
    for name in ("novel", "added", "map_size", "status"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(compact, name))
    np.testing.assert_allclose(fast.dtheta, compact.dtheta, rtol=1e-6, atol=1e-6)
    zf = np.asarray(fast.tmap.z)[:, np.asarray(fast.tmap.active)]
    zc = np.asarray(compact.tmap.z)[:, np.asarray(compact.tmap.active)]
    np.testing.assert_allclose(zf, zc, rtol=1e-6)

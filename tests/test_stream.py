"""run_stream's per_object scan (the Fig. 6 sweep's, :mod:`sweeps.stream_sweep`) under the sweep's
vmap over U and seeds, against the NumPy reference of the paper's stream (``tests/npref.py``: the
objects in order, a novel one's press appended as a column): the same novelty, additions, map
sizes and columns, estimates and DP to float32 tolerance, for both generators, the training and
bracket umbral norms and an Eq. 5 order of 3."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import stiffjax as sj
from stiffjax import laws

from . import npref

N = 64
TRAIN = 8
US = jnp.asarray([0.0, 10.0, 40.0, 150.0, 1e6], jnp.float32)


@pytest.fixture(scope="module")
def data():
    """A map of 8 training presses with room for every object, and 2 streams of N objects
    (position-control samples through the default sensor, noisy presses, targets in 1-9.5 N)."""
    curves = jax.jit(laws.learning_curves, static_argnames=("points",))
    cdF, cdt = curves(laws.training_objects(TRAIN), 10.0, points=32)
    tmap = sj.learn_map(cdF, cdt, rows=64, capacity=TRAIN + N)
    policy = sj.fit_position_policy(cdF, cdt, n=3)
    pos = jax.jit(laws.position_samples, static_argnames=("n",))
    out = []
    for s in range(2):
        k = jax.random.split(jax.random.PRNGKey(3000 + s), 4)
        objs = laws.sample_objects(k[0], N)
        sdF, sdt = pos(objs, policy, n=3, sensor=sj.SensorModel(), key=k[1])
        cdF_o, cdt_o = curves(objs, 10.0, points=32, sensor=sj.SensorModel(), key=k[2])
        tgt = jax.random.uniform(k[3], (N,), minval=1.0, maxval=9.5)
        out.append(sj.Stream(sdF, sdt, cdF_o, cdt_o, tgt))
    return tmap, (np.asarray(cdF, float), np.asarray(cdt, float)), out


def sweep(tmap, streams, **kw):
    """The sweep's layout: vmap over U (outer) and seeds (inner) of the per_object scan."""
    st = jax.tree_util.tree_map(lambda *x: jnp.stack(x), *streams)
    one = lambda s, u: sj.run_stream(tmap, s, u, slots="per_object", **kw)
    return jax.jit(jax.vmap(jax.vmap(one, in_axes=(0, None)), in_axes=(None, 0)))(st, US)


def reference(train, stream, umbral, **kw):
    """npref.run_stream of one stream, its columns renamed to the per_object scan's slots (the
    k-th object's press goes to slot TRAIN + k there, to the next free column here)."""
    ref = npref.run_stream(
        npref.Map(*train, capacity=TRAIN + N),
        *(np.asarray(a, float) for a in stream),
        float(umbral),
        **kw,
    )
    slot_of = {TRAIN + i: TRAIN + k for i, k in enumerate(np.flatnonzero(ref["added"]))}
    ref["column"] = np.array([slot_of.get(c, c) for c in ref["column"]])
    return ref


@pytest.mark.parametrize(
    "kw",
    [
        {"generator": "monotone"},
        {"norm": "bracket", "generator": "paper", "order": 3},
    ],
)
def test_per_object_sweep_equals_the_numpy_stream(data, kw):
    tmap, train, streams = data
    got = sweep(tmap, streams, **kw)
    gap = npref.Map(*train).gap
    compared = 0
    for a, u in enumerate(np.asarray(US)):
        for s, stream in enumerate(streams):
            ref = reference(train, stream, u, **kw)
            # float32 against float64: a decision within 1e-3 of the gap of U is a coin toss,
            # after which the two maps differ; compare up to the first such object
            close = (np.abs(ref["dp"] - ref["u_abs"]) < 1e-3 * gap) & (u > 0)
            n = int(np.argmax(close)) if close.any() else N
            assert n >= N // 2, (u, s)
            for name in ("novel", "added", "map_size", "column"):
                np.testing.assert_array_equal(
                    np.asarray(getattr(got, name))[a, s, :n], ref[name][:n], err_msg=name
                )
            for name, rtol in (("dtheta", 2e-3), ("dp", 1e-3)):
                np.testing.assert_allclose(
                    np.asarray(getattr(got, name))[a, s, :n],
                    ref[name][:n],
                    rtol=rtol,
                    atol=1e-3,
                    err_msg=name,
                )
            compared += n
    assert compared >= 0.9 * len(US) * len(streams) * N
    # the sweep met every regime: U = 0 adds every object, a huge U none, some U a part
    sizes = np.asarray(got.map_size[:, :, -1])
    assert np.all(sizes[0] == TRAIN + N) and np.all(sizes[-1] == TRAIN)
    assert np.any((sizes[1:-1] > TRAIN) & (sizes[1:-1] < TRAIN + N))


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

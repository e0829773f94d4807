"""The Fig. 6 sweep's estimation (sweeps.stream_sweep): run_stream's per_object scan under the
sweep's vmap over U and seeds against the NumPy reference of the paper's stream (``tests/npref.py``:
the objects in order, a novel one's press appended as a column): the same novelty, additions, map
sizes and columns, estimates and DP to float32 tolerance, for both generators, the training and
bracket umbral norms and an Eq. 5 order of 3.  Its streams are tests/test_stream.py's (one xdist
group: built once)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from sweeps import stream_sweep

from .. import npref, training

N, TRAIN = training.STREAM_OBJECTS, 8
US = jnp.asarray([0.0, 10.0, 40.0, 150.0, 1e6], jnp.float32)


@pytest.fixture(scope="module")
def data():
    return training.position_streams()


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
    stacked = jax.tree_util.tree_map(lambda *x: jnp.stack(x), *streams)
    got = stream_sweep.sweep_jit(tmap, stacked, US, **kw)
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

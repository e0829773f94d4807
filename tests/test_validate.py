"""One-line input errors that name what to fix, at the library's boundary.

Each case below is an input that, unchecked, passes silently or fails deep inside JAX: a batch
of no objects, a ``chunk`` of -1, a U vector that adds an axis to ``novel``, ``n=True`` read as
one, a family string read as its letters.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import stiffjax as sj
from stiffjax import laws, validate


@pytest.fixture(scope="module")
def tmap():
    f = np.tile(np.linspace(1.0, 10.0, 9, dtype=np.float32), (5, 1))
    t = (np.geomspace(1, 6, 5)[:, None] * (f / 10.0) ** 0.6).astype(np.float32)
    return jax.jit(lambda a, b: sj.learn_map(a, b, rows=12, capacity=8))(f, t)


S_DF = np.array([[2.0, 4.0, 6.0]] * 2, np.float32)
S_DT = np.array([[1.0, 1.5, 2.0]] * 2, np.float32)
T = np.array([8.0, 8.0], np.float32)


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(chunk=-1), r"chunk \(objects per lax.map step\) must be an integer count >= 1"),
        (dict(chunk=0), "must be an integer count >= 1, got 0"),
        (dict(chunk=True), "got the bool True"),
        (dict(chunk=2.5), "integer count"),
    ],
)
def test_estimate_batch_chunk(tmap, kw, match):
    with pytest.raises(sj.StiffjaxInputError, match=match):
        sj.estimate_batch(tmap, S_DF, S_DT, T, 10.0, **kw)


def test_estimate_batch_of_no_objects(tmap):
    with pytest.raises(sj.StiffjaxInputError, match="the batch has no objects"):
        sj.estimate_batch(tmap, np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), 10.0)


def test_a_umbral_vector_is_refused_not_broadcast(tmap):
    u = np.array([10.0, 20.0])
    with pytest.raises(sj.StiffjaxInputError, match=r"umbral must be a scalar .* shape \(2,\)"):
        sj.estimate_batch(tmap, S_DF, S_DT, T, u)
    with pytest.raises(sj.StiffjaxInputError, match="vmap estimate over it"):
        sj.estimate(tmap, S_DF[0], S_DT[0], 8.0, u)
    stream = sj.Stream(S_DF, S_DT, np.tile(S_DF[:1] * 2, (2, 1)), S_DT * 2, T)
    with pytest.raises(sj.StiffjaxInputError, match="jax.vmap run_stream over U"):
        sj.run_stream(tmap, stream, u)
    # the documented way: vmap over U, one novel per (U, object)
    novel = jax.jit(jax.vmap(lambda x: sj.estimate_batch(tmap, S_DF, S_DT, T, x).novel))(u)
    assert novel.shape == (2, 2)


def test_counts_are_integers_not_bools():
    for call in (
        lambda: sj.force_levels(10.0, True),
        lambda: sj.sample_position(None, None, True, jax.random.key(0)),
        lambda: laws.sample_objects(jax.random.key(0), True),
        lambda: laws.training_objects(True),
    ):
        with pytest.raises(sj.StiffjaxInputError, match="got the bool True"):
            call()
    assert validate.check_count("n", np.int64(3)) == 3
    assert validate.check_count("n", jnp.int32(3)) == 3
    with pytest.raises(sj.StiffjaxInputError, match="got the bool True"):
        validate.check_count("n", np.bool_(True))


def test_a_family_string_is_not_read_as_letters():
    for call in (
        lambda: laws.sample_objects(jax.random.key(0), 4, "power"),
        lambda: laws.training_objects(4, "power"),
    ):
        with pytest.raises(sj.StiffjaxInputError, match=r"e.g. \('power',\), got the string"):
            call()
    assert laws.training_objects(4, ("power",)).family.shape == (4,)


def test_checks_run_on_a_map_closed_over_by_an_outer_jit(tmap):
    """Concrete arrays inside a jit trace: the value checks read them in NumPy (a jnp op on
    them is traced, and ``float()`` of it failed with a ConcretizationTypeError)."""
    short = np.linspace(1.0, 5.0, 6, dtype=np.float32)
    with pytest.raises(sj.StiffjaxInputError, match="short of the learned range"):
        jax.jit(lambda: sj.add_curve(tmap, short, short))()
    with pytest.raises(sj.StiffjaxInputError, match="above the learned range"):
        jax.jit(lambda: sj.estimate(tmap, S_DF[0], S_DT[0], 50.0, 10.0))()

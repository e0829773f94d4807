"""The reference object laws (stiffjax.laws): bad parameters refused; force and displacement are
exact inverses over every family, and a 10 N push lies in the documented range."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import stiffjax as sj
from stiffjax import laws


def test_objects_bad_params():
    with pytest.raises(sj.StiffjaxInputError, match="positive"):
        laws.objects_from_params(0, -1.0, 2.0)
    with pytest.raises(sj.StiffjaxInputError, match="families"):
        laws.sample_objects(jax.random.PRNGKey(0), 4, ("rubberish",))


def test_laws_inverse_exact():
    objs = laws.sample_objects(jax.random.PRNGKey(9), 500, ("power", "exponential", "linear"))
    f = jnp.linspace(0.1, 10.0, 7)
    o = jax.tree_util.tree_map(lambda x: x[:, None], objs)
    there_and_back = jax.jit(lambda o, f: laws.force(o, laws.displacement(o, f)))
    np.testing.assert_allclose(there_and_back(o, f), jnp.broadcast_to(f, (500, 7)), rtol=2e-4)
    # every object pushes back with 10 N somewhere in 2..12 mm
    d = np.asarray(laws.displacement(objs, 10.0))
    assert d.min() >= 2.0 - 1e-3 and d.max() <= 12.0 + 1e-3

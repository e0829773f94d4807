"""sims.press: one object's press (the step's helpers; the step itself is tested through the
platforms' presses in test_platforms.py and test_physical.py)."""

import jax
import jax.numpy as jnp
import numpy as np

from sims.press import _batched_like


def test_batched_like_keeps_every_value_under_vmap_and_outside():
    tree = (jnp.array([-0.0, jnp.nan, 1.5]), jnp.array(3, jnp.int32), jnp.array(True))
    out = jax.vmap(lambda r: _batched_like(r, tree))(jnp.arange(4))
    for x, y in zip(tree, out):
        assert y.shape == (4,) + x.shape and y.dtype == x.dtype
        np.testing.assert_array_equal(np.asarray(y), np.broadcast_to(np.asarray(x), y.shape))
    assert np.all(np.signbit(np.asarray(out[0][:, 0])))  # -0.0 stays -0.0
    same = _batched_like(jnp.int32(1), tree)  # outside vmap: the identity
    assert all(
        np.array_equal(np.asarray(a), np.asarray(b), equal_nan=True) for a, b in zip(same, tree)
    )

"""sims.press: one object's press, step by step (its helpers, and the stall rule of a reach; the
step itself is tested through every platform's press: test_acquire.py, test_physical.py)."""

import jax
import jax.numpy as jnp
import numpy as np

from sims import program
from sims.press import _batched_like
from stiffjax.sensor import IDEAL

from .support import FC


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


def test_reach_stalled_at_the_actuators_limit_stops_early(law_plat, law_objs, law_curves):
    """A target that needs more force than the actuators give never settles:
    it is flagged NOT_SETTLED (NaN) after stall_steps, not at the step budget,
    and the other reaches of the call are unaffected."""
    _, cdt = law_curves
    target = np.array(cdt[:, 15])
    target[0] = (
        0.5 * law_plat.stroke
    )  # object 0 (stiff) there needs far more than the actuators hold
    res = program.run(
        law_plat,
        program.make_jobs(law_objs, jax.random.PRNGKey(0), mode=program.REACH, target=target),
        program.make_shared(None, IDEAL, FC),
    )
    status, steps = np.asarray(res.status), np.asarray(res.steps)
    assert status[0] == program.NOT_SETTLED and steps[0] < law_plat.max_steps // 2, (status, steps)
    assert np.isnan(res.force_end[0])
    assert np.all(status[1:] == 0)
    ref = program.run(
        law_plat,
        program.make_jobs(law_objs, jax.random.PRNGKey(0), mode=program.REACH, target=cdt[:, 15]),
        program.make_shared(None, IDEAL, FC),
    )
    np.testing.assert_allclose(
        np.asarray(res.force_end)[1:], np.asarray(ref.force_end)[1:], rtol=1e-6
    )

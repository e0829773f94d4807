"""sims.press: one object's press, step by step (its helpers, and the stall rule of a reach; the
step itself is tested through every platform's press: test_acquire.py, test_physical.py)."""

import jax
import jax.numpy as jnp
import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from sims import program
from sims.press import _batched_like, settle_update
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


def _window(pattern, counting=True):
    """Run settle_update over a pattern: '.' at rest, 'x' a spike within SPIKE_RATIO x rest_speed,
    'X' a faster one; returns the counts and whether each step counted (NumPy)."""
    settle, spike, counts, counted = 0, False, [], []
    for c in pattern:
        rest, near = c == ".", c in ".x"
        settle, spike, took = settle_update(
            np.bool_(counting), np.bool_(rest), np.bool_(near), settle, spike, xp=np
        )
        settle, spike = int(settle), bool(spike)
        counts.append(settle)
        counted.append(bool(took))
    return counts, counted


def test_settling_window_forgives_single_spikes_only():
    """Hand-counted: a step just above rest between steps at rest neither counts nor restarts the
    window (the float32 chatter of a pin seen on beds that never settled); two in a row, a fast
    one, one before the window has started, or a step off the goal restart it."""
    assert _window("....x....x")[0] == [1, 2, 3, 4, 4, 5, 6, 7, 8, 8]
    assert _window("..xx..")[0] == [1, 2, 2, 0, 1, 2]
    assert _window("..X..")[0] == [1, 2, 0, 1, 2]
    assert _window("x..x.")[0] == [0, 1, 2, 2, 3]
    assert _window("..x.", counting=False)[0] == [0, 0, 0, 0]
    # only the steps at rest enter the window's means
    assert _window("..x.")[1] == [True, True, False, True]


@given(st.text(alphabet=".xX", max_size=40))
def test_settling_window_without_forgivable_spikes_is_the_run_of_steps_at_rest(pattern):
    """Invariants: the count never exceeds the steps at rest since the window last restarted;
    with no single spike to forgive ('x' replaced by 'X'), it is the length of the current run of
    steps at rest (the rule before spikes were forgiven)."""
    counts, _ = _window(pattern)
    assert all(c <= pattern[: i + 1].count(".") for i, c in enumerate(counts))
    strict = pattern.replace("x", "X")
    runs = [len(r) for r in [strict[: i + 1].split("X")[-1] for i in range(len(strict))]]
    assert _window(strict)[0] == runs

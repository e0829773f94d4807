"""sims.cworker: learning presses on MuJoCo C in a worker process give the curves the same
call gives in this process; bad requests and a failed or mismatched worker are refused."""

import warnings

import jax
import numpy as np
import pytest

sims = pytest.importorskip("sims")
from sims import cworker, physical  # noqa: E402
from stiffjax.sensor import SensorModel  # noqa: E402

GRID = (3, 3)
SENSOR = SensorModel(noise_std=0.01, resolution=0.005, saturation=25.0)


def _beds():
    return physical.training_objects(3, grid=GRID)


def test_worker_curves_are_the_in_process_ones():
    """The worker (a fresh interpreter, JAX on its CPU, MJX without Warp) presses the beds as
    ``learning_curves(engine="c")`` does here, bit for bit: the objects, the key's draws and
    the platform cross the process boundary intact; a bed that cannot finish comes back as a
    NaN row with the same warning."""
    plat = sims.load("finger", objects="physics", grid=GRID)
    beds = _beds()
    key = jax.random.PRNGKey(4)
    kw = dict(sensor=SENSOR, key=key, sensing="moving")
    pending = cworker.start_learning_curves("finger", beds, 2.0, 6, grid=GRID, **kw)
    here = sims.learning_curves(plat, beds, 2.0, 6, engine="c", **kw)
    got = pending.result(plat)
    for a, b in zip(got, here):
        np.testing.assert_array_equal(a, b)
    assert np.all(np.isfinite(got[1]))
    pending.cancel()  # (collected: a no-op)
    # on a finger of a short stroke (an override the worker gets too) the softest bed runs
    # out of stroke: NaN rows and the same warning, raised here
    short = {"stroke": 0.8}  # degrees past contact: the layered bed needs 1.04 at 2 N
    plat = sims.load("finger", objects="physics", grid=GRID, **short)
    pending = cworker.start_learning_curves(
        "finger", beds, 2.0, 4, grid=GRID, overrides=short, **kw
    )
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        here = sims.learning_curves(plat, beds, 2.0, 4, engine="c", **kw)
        got = pending.result(plat)
    texts = [str(w.message) for w in caught]
    assert len(texts) == 2 and texts[0] == texts[1] and "could not finish" in texts[0]
    np.testing.assert_array_equal(got[1], here[1])
    assert np.isnan(got[1]).any(axis=1).sum() == 1


def test_worker_refuses_what_it_cannot_press():
    beds = _beds()
    with pytest.raises(ValueError, match="pin beds"):
        cworker.start_learning_curves(
            "finger",
            sims.make_objects(jax.random.PRNGKey(0), 2),
            2.0,
            4,
            sensor=SENSOR,
            key=jax.random.PRNGKey(0),
        )
    with pytest.raises(ValueError, match="raw jax.random key"):
        cworker.start_learning_curves(
            "finger", beds, 2.0, 4, sensor=SENSOR, key=jax.random.key(0), grid=GRID
        )
    with pytest.raises(ValueError, match="unknown platform 'thumb'"):
        cworker.start_learning_curves(
            "thumb", beds, 2.0, 4, sensor=SENSOR, key=jax.random.PRNGKey(0)
        )
    # the worker's own error (learning_curves refusing the force) is quoted
    pending = cworker.start_learning_curves(
        "finger", beds, -1.0, 4, sensor=SENSOR, key=jax.random.PRNGKey(0), grid=GRID
    )
    with pytest.raises(RuntimeError, match="max_force"):
        pending.result()
    # curves pressed on a platform of other constants are refused
    pending = cworker.start_learning_curves(
        "finger", beds, 2.0, 4, sensor=SENSOR, key=jax.random.PRNGKey(0), grid=GRID
    )
    other = sims.load("finger", objects="physics", grid=GRID, rest_speed=2e-3)
    with pytest.raises(ValueError, match="rest_speed"):
        pending.result(other)

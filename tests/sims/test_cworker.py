"""sims.cworker: learning presses on MuJoCo C in a worker process give the curves the same
call gives in this process; bad requests and a failed or mismatched worker are refused."""

import json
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
    key = jax.random.PRNGKey(0)
    with pytest.raises(ValueError, match="pin beds"):
        objs = sims.make_objects(key, 2)
        cworker.start_learning_curves("finger", objs, 2.0, 4, sensor=SENSOR, key=key)
    with pytest.raises(ValueError, match="raw jax.random key"):
        cworker.start_learning_curves("finger", beds, 2.0, 4, sensor=SENSOR, key=jax.random.key(0))
    with pytest.raises(ValueError, match="unknown platform 'thumb'"):
        cworker.start_learning_curves("thumb", beds, 2.0, 4, sensor=SENSOR, key=key)
    with pytest.raises(ValueError, match="sensing must be"):
        cworker.start_learning_curves("finger", beds, 2.0, 4, sensor=SENSOR, key=key, sensing="x")
    with pytest.raises(ValueError, match="max_force must be"):
        cworker.start_learning_curves("finger", beds, -1.0, 4, sensor=SENSOR, key=key)
    with pytest.raises(ValueError, match="points must be"):
        cworker.start_learning_curves("finger", beds, 2.0, 1, sensor=SENSOR, key=key)


def _finished(tmp_path, code, constants=None):
    """A PendingCurves over a process that has ended with ``code``, its folder holding what a
    worker of platform ``constants`` writes (none: a worker that failed)."""
    import subprocess
    import sys

    folder = tmp_path / "worker"
    folder.mkdir(parents=True)
    if constants is not None:
        np.savez(folder / "out.npz", dF=np.ones((1, 2)), dtheta=np.ones((1, 2)))
        warned = [["a note", "RuntimeWarning"]]
        meta = {"constants": constants, "warnings": warned, "at": {"pressed": 0.0}}
        (folder / "out.json").write_text(json.dumps(meta))
    script = f"import sys; sys.stderr.write('Traceback ...\\nValueError: boom'); sys.exit({code})"
    with open(folder / "stderr.txt", "wb") as err:
        proc = subprocess.Popen([sys.executable, "-c", script], stderr=err)
    return cworker.PendingCurves(proc, folder, 0.0)


def test_a_failed_or_mismatched_worker_is_refused(tmp_path):
    """A worker that failed: its error output quoted; curves pressed on a platform of other
    constants than the caller's: refused, naming them."""
    with pytest.raises(RuntimeError, match=r"(?s)exit 1.*ValueError: boom"):
        _finished(tmp_path / "a", 1).result()
    plat = sims.load("finger", objects="physics", grid=GRID)
    other = cworker.platform_constants(sims.load("finger", "physics", GRID, rest_speed=2e-3))
    with pytest.raises(ValueError, match=r"constants \['rest_speed'\]"):
        _finished(tmp_path / "b", 0, other).result(plat)
    with pytest.warns(RuntimeWarning, match="a note"):  # (the worker's warning, its kind kept)
        dF, _ = _finished(tmp_path / "c", 0, cworker.platform_constants(plat)).result(plat)
    assert dF.shape == (1, 2)

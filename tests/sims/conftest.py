"""The compiled MJX programs of tests/sims and the fixtures that run them, once per test process.

Compiling an MJX program costs far more than running it on the tests' small batches, so every
test of a platform presses through the same program: the same platform object and one call
shape of :data:`N` objects (``batch=N``).  The fixtures below are session-scoped, shared by the
test modules of the sims modules they check (``test_acquire.py``, ``test_cpress.py``,
``test_grasp.py``, ...), and each test that runs a program runs on the one xdist worker that
compiles it: :func:`pytest_itemcollected` marks it with the group of the program
(:data:`GROUP_OF`, :data:`PARAM_GROUP`), which tests/conftest.py keeps.

The programs (groups):

* ``law_gripper``, ``law_finger``: the law objects' press on each platform; the finger's closed
  loop (VAM learning, force channel, grasps: 800 steps) runs beside it;
* ``physics``: the finger's pin-bed press (:func:`sims.physical.training_objects`, chunk N) and
  its closed loop (0.6 s);
* ``physics_gripper``: the gripper's pin-bed press (:data:`NG` objects).

Both pin-bed programs press 3 x 3 beds (:data:`GRID`, 9 pins).

The pin-bed programs are traced with every object law of :mod:`stiffjax.laws` raising
(:func:`laws_refused`), in this process (never loaded from a stored trace), before any test runs
them: their fixtures (``phys_plat``, ``gripper_pressed``) trace them first.
"""

import tempfile
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

sims = pytest.importorskip("sims")
import stiffjax as sj  # noqa: E402
from sims import force_channel as FCH  # noqa: E402
from sims import physical, program, settled, trace_cache  # noqa: E402
from sims import vam_learning as VL  # noqa: E402
from stiffjax.sensor import IDEAL  # noqa: E402

from .support import (  # noqa: E402
    F_T,
    GRID,
    K_P,
    NG,
    TARGET,
    TOP,
    N,
    acquisition,
    law_objects,
    laws_refused,
    take,
)

# a fixture -> the xdist group of the compiled programs it runs (and every fixture that uses it)
GROUP_OF = {
    "gripper": "law_gripper",
    "finger": "law_finger",
    "phys_plat": "physics",
    "gripper_pressed": "physics_gripper",
}
# (a parametrized fixture, its parameter) -> the group
PARAM_GROUP = {
    ("law_plat", "gripper"): "law_gripper",
    ("law_plat", "finger"): "law_finger",
    ("case", "finger"): "physics",
    ("case", "gripper"): "physics_gripper",
}


def pytest_itemcollected(item):
    """Mark a test that runs one of the shared programs with that program's xdist group."""
    params = getattr(getattr(item, "callspec", None), "params", {})
    groups = {GROUP_OF[f] for f in item.fixturenames if f in GROUP_OF}
    groups |= {PARAM_GROUP[f, params[f]] for f in ("law_plat", "case") if f in params}
    if len(groups) > 1:
        raise pytest.UsageError(f"{item.nodeid} runs the programs of groups {sorted(groups)}")
    if groups:
        item.add_marker(pytest.mark.xdist_group(groups.pop()))


# ------------------------------------------------------------ law objects
@pytest.fixture(scope="session")
def law_objs():
    return law_objects()


@pytest.fixture(scope="session")
def gripper():
    """The law gripper: its press program at N objects a call (also sweeps/test_umbral_mjx.py's)."""
    return sims.load("gripper")


@pytest.fixture(scope="session")
def finger():
    """The law finger: its press program at N objects a call and its closed loop."""
    return sims.load("finger")


@pytest.fixture(scope="session", params=["gripper", "finger"])
def law_plat(request):
    return request.getfixturevalue(request.param)


@pytest.fixture(scope="session")
def law_curves(law_plat, law_objs):
    return sims.learning_curves(law_plat, law_objs, max_force=10.0, points=32, sensor=IDEAL)


@pytest.fixture(scope="session")
def grasp_setup(finger):
    """The law finger's closed loop on the law objects: a map learned on their own curves (so
    the estimate is nearly exact and the force error isolates the motor side), the VAM learned
    on MJX, the force channel identified on MJX, and grasps at ΔF_T = 5 N at K = 0.2 and 0.5."""
    objs = sims.make_objects(jax.random.PRNGKey(2), N)
    cdF, cdt = sims.learning_curves(finger, objs, max_force=10.0, points=32)
    tmap = sj.learn_map(cdF, cdt)
    vam, res, used = VL.learn_vam_mjx(finger, jax.random.PRNGKey(0), 12, batch=N)
    channel = FCH.identify_force_channel(
        finger, batch=N, k_obj=(0.5, 1.0, 2.0, 4.0), commands=((0.2, 0.12), (0.5, 0.12))
    )
    out = {
        K: sims.grasp_mjx(finger, tmap, vam, objs, F_T, K, channel=channel, batch=N)
        for K in (0.2, 0.5)
    }
    return dict(
        plat=finger, objs=objs, tmap=tmap, vam=vam, res=res, used=used, channel=channel, out=out,
        curves=(cdF, cdt),
    )  # fmt: skip


# ------------------------------------------------------------ physics objects (pin beds)
def _traced_here(plat, batch):
    """Trace ``plat``'s press program at ``batch`` objects a call with the laws refused, in this
    process (a stored trace of an earlier run would skip the trace: it goes to a fresh folder),
    and compile it in the background; every later call of the process runs that program.

    Returns:
      ``(calls, stored)``: the laws called while tracing, and the traces written (none when the
      stored traces are off: then the trace fills the jit's own cache)."""
    with tempfile.TemporaryDirectory() as fresh, laws_refused() as calls:
        mp = pytest.MonkeyPatch()
        if trace_cache._folder() is not None:
            mp.setattr(trace_cache, "_folder", lambda: Path(fresh))
        try:
            future = program.precompile(plat, batch)
        finally:
            mp.undo()
        stored = sorted(p.name for p in Path(fresh).glob("*.jaxexport"))
    future.result()
    return calls, stored


@pytest.fixture(scope="session")
def beds():
    """The six training beds, training_objects(6) on 3 x 3 beds: foam, layered, viscoelastic,
    twice, stiff to soft."""
    return physical.training_objects(N, grid=GRID)


@pytest.fixture(scope="session")
def phys_trace():
    """The finger on pin beds, its press program (N a call) traced with the laws refused:
    ``dict(plat, calls, stored)`` (:func:`_traced_here`)."""
    plat = sims.load("finger", objects="physics", chunk=N, grid=GRID)
    calls, stored = _traced_here(plat, N)
    return dict(plat=plat, calls=calls, stored=stored)


@pytest.fixture(scope="session")
def phys_plat(phys_trace):
    """The finger on pin beds (its program traced by `phys_trace`)."""
    return phys_trace["plat"]


@pytest.fixture(scope="session")
def pressed(phys_trace, phys_plat, beds):
    """Curves, ground truth and reaches of the finger's pin-bed program on the training beds,
    run with every object law of stiffjax.laws (and the names sims imported from it) raising."""
    plat, objs = phys_plat, beds
    with laws_refused() as calls:
        drawn = sims.make_objects(
            jax.random.PRNGKey(3), N, ("foam", "layered", "viscoelastic"), grid=GRID
        )
        cdF, cdt = sims.learning_curves(plat, objs, 10.0, 32, sensor=IDEAL, batch=N)
        theta0 = acquisition.contact_points(plat, objs, batch=N)
        # (a held press to 5 N in 8 rows: 9-10 stops, the viscoelastic ones 0.2 s each)
        held_dF, held_dt = sims.learning_curves(
            plat, objs, TARGET, 8, sensor=IDEAL, sensing="held", batch=N
        )
        res = program.run(
            plat,
            program.make_jobs(objs, jax.random.PRNGKey(0), truth=[TARGET], theta0=theta0),
            program.make_shared(None, IDEAL, plat.contact_force),
            batch=N,
        )
        truth, ok, resid = settled.settled_truth(
            plat, objs, np.full(N, TARGET), res.truth_dtheta[:, 0], res.status == 0,
            reach_fn=lambda o, x: sims.reach(plat, o, x, return_status=True, batch=N),
            return_residual=True,
        )  # fmt: skip
        reached = sims.reach(plat, objs, truth, batch=N)
    return dict(
        cdF=cdF, cdt=cdt, truth=truth, ok=ok, resid=resid, reached=reached, calls=calls,
        trace_calls=phys_trace["calls"], stored=phys_trace["stored"], drawn=drawn,
        press_truth=np.asarray(res.truth_dtheta[:, 0]), theta0=theta0, held_dF=held_dF,
        held_dt=held_dt,
    )  # fmt: skip


@pytest.fixture(scope="session")
def gripper_pressed():
    """The gripper's learning curves and ground truth on 3 x 3 beds, its press program (NG a
    call) traced and run with the laws refused."""
    grip = sims.load("gripper", objects="physics", chunk=NG, grid=GRID)
    gobjs = physical.training_objects(NG, grid=GRID)
    trace_calls, stored = _traced_here(grip, NG)
    with laws_refused() as calls:
        cdF, cdt = sims.learning_curves(grip, gobjs, 10.0, 32, sensor=IDEAL, batch=NG)
        truth, ok = sims.ground_truth(grip, gobjs, TARGET, batch=NG)
        theta0 = acquisition.contact_points(grip, gobjs, batch=NG)  # (found by ground_truth)
        reached = sims.reach(grip, gobjs, truth, batch=NG)
    return dict(
        plat=grip, objs=gobjs, cdF=cdF, cdt=cdt, truth=truth, ok=ok, calls=calls, theta0=theta0,
        reached=reached, trace_calls=trace_calls, stored=stored,
    )  # fmt: skip


@pytest.fixture(scope="session", params=["finger", "gripper"])
def case(request):
    """A platform, its pin beds and what its program found for them (contact points, ground
    truth, learning curves): the finger's `pressed` or the gripper's `gripper_pressed`."""
    if request.param == "gripper":
        return request.getfixturevalue("gripper_pressed")
    p = request.getfixturevalue("pressed")
    plat, objs = request.getfixturevalue("phys_plat"), request.getfixturevalue("beds")
    return dict(p, plat=plat, objs=objs)


@pytest.fixture(scope="session")
def pin_beds(phys_plat, beds):
    """Pin beds grasped at ΔF_T = 5 N with the map learned from their own presses: the six
    training beds with moving sensing, the two foam beds with held sensing (each stop read
    settled; grasped from the map as learned).  The finger's pin-bed program and one closed
    loop (chunks of N)."""
    plat, objs = phys_plat, beds
    foam = take(objs, np.array([0, 3]))
    # the muscle model's inverse (test_vam_learning.py's learned VAM)
    vam = sj.VAM(jnp.asarray([[1.0, 1 / 3, 0.0], [1.0, -1 / 3, 0.0]]), jnp.asarray(0, jnp.int32))
    out = {}
    for sensing, o, kw in (("moving", objs, {}), ("held", foam, {"learn_novel": False})):
        cdF, cdt = sims.learning_curves(plat, o, TOP, 16, sensing=sensing, batch=N)
        tmap = sj.learn_map(cdF, cdt)
        out[sensing] = sims.grasp_mjx(
            plat, tmap, vam, o, F_T, K_P, sensing=sensing, batch=N, t_end=0.6, **kw
        )
    return dict(plat=plat, objs=objs, foam=foam, out=out)

"""Physics objects (sims.physical): pin beds whose stiffness comes from MuJoCo's physics.

Two compiled MJX press programs (module-scoped fixtures, one call shape each), traced and run
with ``stiffjax.laws`` unusable: the finger's (a 5 x 5 bed, N objects a call), which every test
presses, and the gripper's (a 3 x 3 bed, NG objects), which its parity and contact tests press
(`case`).  References are independent of the MJX program: MuJoCo C stepping the same MJCF and
parameters (``sims.cpress``, float64, ``mj_step``), the same object without its viscoelastic
arms, and the design choices of each family (what its elements must do to a curve).
"""

import contextlib
import importlib

import jax
import numpy as np
import pytest

import sims
from sims import cpress, physical, program, scene, settled
from stiffjax import laws
from stiffjax.sensor import IDEAL

acquisition = importlib.import_module("sims.acquire")  # (sims.acquire is also a function)
N = 6  # training_objects(6): foam, layered, viscoelastic, twice, stiff to soft
TARGET = 5.0


def _objects():
    return physical.training_objects(N)


def _with(objs, **fields):
    return objs._replace(**{k: np.asarray(v, np.float32) for k, v in fields.items()})


@pytest.fixture(scope="module", autouse=True)
def traced_here():
    """Every program of this module traced in this process, never loaded from a stored trace:
    the fixture `pressed` must trace it with the laws refused, and the later calls of the
    same platform and shape then run that one compiled program (a stored trace would be
    compiled again)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("STIFFJAX_TRACE_CACHE", "0")
        yield


@pytest.fixture(scope="module")
def objs():
    return _objects()


@pytest.fixture(scope="module")
def plat():
    """The finger presses every test of this module; the gripper (a smaller bed, fewer objects,
    one program of its own) only its MuJoCo C parity (`gripper_pressed`)."""
    return sims.load("finger", objects="physics", chunk=N)


@contextlib.contextmanager
def _laws_refused():
    """Every object law of stiffjax.laws (and the names sims imported from it) raising; the
    calls made are listed in the yielded list."""
    calls = []

    def refuse(*args, **kwargs):
        calls.append(args)
        raise AssertionError("stiffjax.laws was called on the physics object path")

    mp = pytest.MonkeyPatch()
    for name in (
        "force",
        "displacement",
        "sample_objects",
        "training_objects",
        "learning_curves",
        "force_samples",
        "position_samples",
        "ground_truth",
    ):
        mp.setattr(laws, name, refuse)
    mp.setattr(program, "displacement", refuse)
    mp.setattr(acquisition, "displacement", refuse)
    try:
        yield calls
    finally:
        mp.undo()


@pytest.fixture(scope="module")
def pressed(plat, objs):
    """Curves, ground truth and reaches of the MJX program, traced and run with every
    object law of stiffjax.laws (and the names sims imported from it) raising."""
    with _laws_refused() as calls:
        drawn = sims.make_objects(jax.random.PRNGKey(3), N, ("foam", "layered", "viscoelastic"))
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
        drawn=drawn, press_truth=np.asarray(res.truth_dtheta[:, 0]), theta0=theta0,
        held_dF=held_dF, held_dt=held_dt,
    )  # fmt: skip


GRIPPER_GRID = (3, 3)  # the gripper's bed: 9 pins (the finger's: 25)
NG = 3  # gripper objects: foam, layered, viscoelastic


@pytest.fixture(scope="module")
def gripper_pressed():
    """The gripper's learning curves and ground truth on a 3 x 3 bed, traced and run with the
    laws refused: the gripper's one compiled program of this module."""
    grip = sims.load("gripper", objects="physics", chunk=NG, grid=GRIPPER_GRID)
    gobjs = physical.training_objects(NG, grid=GRIPPER_GRID)
    with _laws_refused() as calls:
        cdF, cdt = sims.learning_curves(grip, gobjs, 10.0, 32, sensor=IDEAL, batch=NG)
        truth, ok = sims.ground_truth(grip, gobjs, TARGET, batch=NG)
        theta0 = acquisition.contact_points(grip, gobjs, batch=NG)  # (found by ground_truth)
        reached = sims.reach(grip, gobjs, truth, batch=NG)
    return dict(
        plat=grip, objs=gobjs, cdF=cdF, cdt=cdt, truth=truth, ok=ok, calls=calls, theta0=theta0,
        reached=reached,
    )  # fmt: skip


@pytest.fixture(scope="module", params=["finger", "gripper"])
def case(request):
    """A platform, its objects and what its MJX program found for them (contact points, ground
    truth, learning curves): the finger's `pressed` or the gripper's `gripper_pressed`."""
    if request.param == "gripper":
        return request.getfixturevalue("gripper_pressed")
    p = request.getfixturevalue("pressed")
    plat, objs = request.getfixturevalue("plat"), request.getfixturevalue("objs")
    return dict(p, plat=plat, objs=objs)


# ------------------------------------------------------------ no law in the loop
def test_physics_press_never_calls_a_force_law(pressed):
    """Both platforms press all three families with stiffjax.laws raising on every call."""
    assert pressed["calls"] == []
    assert np.all(np.isfinite(pressed["cdt"])) and np.all(pressed["ok"])
    assert set(np.asarray(pressed["drawn"].family).tolist()) <= set(physical.CODES.values())
    # three families, each a different curve (the batched model fields are per object)
    assert len({tuple(np.round(r, 4)) for r in pressed["cdt"]}) == N


# ------------------------------------------------------------ parity with MuJoCo C
def test_learning_curves_match_mujoco_c_within_one_percent(case):
    """The same MJCF and parameters stepped by mj_step (float64 C) give the same curve."""
    plat, objs, n = case["plat"], case["objs"], len(case["truth"])
    eng = cpress.Engine(plat, n, nthread=1)
    _, c_dt = cpress.c_learning_curves(eng, objs, 10.0, 32)
    # (relative to the curve's span: a moving press's first rows lie within a few steps of
    # contact, where float32 against float64 moves a crossing by a fraction of a step)
    rel = np.abs(case["cdt"] - c_dt) / c_dt[:, -1:]
    assert np.nanmax(rel) < 0.01, np.nanmax(rel, axis=1)
    # and the settled force MuJoCo C reaches at MJX's ground truth
    f, st = cpress.c_reach(eng, objs, case["truth"])
    assert np.all(st == 0)
    np.testing.assert_allclose(f, TARGET, rtol=0.01)


def test_gripper_presses_every_family_without_a_law(gripper_pressed):
    """The gripper's pin bed (a floating object squeezed by both fingers): no force law on its
    path, every family pressed, and a reach to its ground truth settles at ΔF_T (the search's
    0.1 % plus float32 jitter)."""
    g = gripper_pressed
    assert g["calls"] == [] and np.all(g["ok"]) and np.all(np.isfinite(g["cdt"]))
    assert sorted(np.asarray(g["objs"].family).tolist()) == sorted(physical.CODES.values())
    np.testing.assert_allclose(g["reached"], TARGET, rtol=2e-3)


# ------------------------------------------------------------ one contact point
def test_contact_point_is_settled_at_f0_and_matches_mujoco_c(case):
    """θ_0 is where the *settled* force is F_0: a reach to Δθ = 0 from it settles at
    ΔF = 0 (to the search's 0.5 % of F_0), and MuJoCo C's own search finds the same point."""
    plat, objs, th0 = case["plat"], case["objs"], case["theta0"]
    n = len(th0)
    assert np.all(np.isfinite(th0)) and np.all(th0 > 0)
    eng = cpress.Engine(plat, n, nthread=1)
    c_th0 = cpress.c_contact_points(eng, objs)
    np.testing.assert_allclose(th0, c_th0, rtol=0.01)
    f, st = cpress.c_reach(eng, objs, np.zeros(n), theta0=th0)
    assert np.all(st == 0) and np.all(np.abs(f) < 0.01 * plat.contact_force + 1e-4), f


def test_contact_point_does_not_move_with_press_speed(case):
    """MuJoCo C's contact points at 0.1x and 2x the press speed agree within 0.1 % of
    Δθ_T: the point is read settled, so the approach's speed leaves it alone."""
    plat, objs = case["plat"], case["objs"]
    pts = [
        cpress.c_contact_points(
            cpress.Engine(
                sims.load(
                    plat.name, objects="physics", grid=plat.grid,
                    press_speed=f * plat.press_speed,
                ),
                len(case["truth"]),
                1,
            ),
            objs,
        )
        for f in (0.1, 2.0)
    ]  # fmt: skip
    moved = np.abs(pts[0] - pts[1]) / case["truth"]
    assert np.all(moved < 1e-3), moved


# ------------------------------------------------------------ contact model
def test_settled_force_does_not_depend_on_friction(case, monkeypatch):
    """Elliptic friction cones: the normal compliance is solref / solimp alone, so the
    settled force at a fixed angle is the same at mu = 0.25 and 1.0 (MuJoCo C; the
    pyramidal cone's normal rows, regularised by 2 mu^2 R, changed it by 31-59 %)."""
    plat, objs = case["plat"], case["objs"]
    n = len(case["truth"])
    depth = case["theta0"] + case["truth"]  # from the start pose: ~5 N
    forces = []
    for mu in (0.25, 1.0):
        monkeypatch.setattr(scene, "FRICTION", mu)
        eng = cpress.Engine(plat, n, nthread=1)
        f, st = cpress.c_reach(eng, objs, depth, theta0=np.zeros(n))
        assert np.all(st == 0)
        forces.append(f + plat.contact_force)
    assert np.all(forces[0] > 4.0), forces[0]
    np.testing.assert_allclose(forces[1], forces[0], rtol=0.01)


# ------------------------------------------------------------ held sensing
def test_held_learning_press_reads_the_settled_truth(plat, objs, pressed):
    """Every row of a held press is read settled: at ΔF_T (its top row) its Δθ is the
    settled truth's within 0.5 % (foam, layered) and 1 % (viscoelastic: the truth's 0.2 s
    hold after one reach against a stop-by-stop press)."""
    assert np.isclose(pressed["held_dF"][0, -1], TARGET)
    err = pressed["held_dt"][:, -1] / pressed["truth"] - 1.0
    visco = np.asarray(objs.family) == physical.VISCOELASTIC
    assert np.all(np.abs(err[~visco]) < 0.005), err
    assert np.all(np.abs(err[visco]) < 0.01), err
    # the moving press reads the same objects short of the truth (its rate bias)
    moving = pressed["cdt"][:, 15] / pressed["truth"] - 1.0
    assert np.all(moving < -0.004), moving


# ------------------------------------------------------------ ground truth
def test_ground_truth_is_settled_at_the_target(objs, pressed):
    """reach(truth) gives ΔF_T within the search tolerance (0.1 %) plus float32 jitter."""
    assert np.all(np.abs(pressed["resid"]) <= settled.TRUTH_RTOL)
    np.testing.assert_allclose(pressed["reached"], TARGET, rtol=2e-3)
    # a viscoelastic object relaxes during the hold: its truth lies well beyond the
    # press's crossing; elastic ones settle near it (the press's dynamics: pin
    # damping, contact softness and friction; up to 8 % on the stiffest)
    visco = np.asarray(objs.family) == physical.VISCOELASTIC
    ratio = pressed["truth"] / pressed["press_truth"]
    assert np.all(ratio[visco] > 1.05), ratio
    assert np.all(np.abs(ratio[~visco] - 1.0) < 0.1), ratio


def test_viscoelastic_objects_relax_towards_their_equilibrium_springs(plat, objs, pressed):
    """During the hold a standard linear solid relaxes: at the truth's displacement the
    press read well above ΔF_T, and the settled force comes down to what the same bed
    without its arms settles at, short of it by at most the load static friction locks
    in on the pad's tilted contacts (history-dependent; 2.6-5.8 % measured, 0 without
    friction would be exact)."""
    visco = np.asarray(objs.family) == physical.VISCOELASTIC
    bare = _with(objs, k_arm=np.where(visco[:, None], 0.0, objs.k_arm))
    f_bare = sims.reach(plat, bare, pressed["truth"], batch=N)[visco]
    assert np.all(f_bare <= TARGET / 0.9) and np.all(f_bare >= TARGET * 0.99), f_bare
    # the press crossed ΔF_T well before the truth's displacement
    assert np.all(pressed["press_truth"][visco] < 0.95 * pressed["truth"][visco])


# ------------------------------------------------------------ what each family does
def test_family_curves_stiffen_and_viscoelastic_ones_depend_on_speed(plat, objs, pressed):
    cdt = pressed["cdt"]
    fam = np.asarray(objs.family)
    # a rounded pad engages more pins as it sinks (foam), a stiffer layer
    # closes its gaps (layered): both stiffen, so half the force comes after
    # more than half the displacement (a linear spring: exactly half)
    half = cdt[:, 15] / cdt[:, -1]
    assert np.all(half[fam != physical.VISCOELASTIC] > 0.53), half
    # the layer makes the late stiffness rise more than the pad's geometry alone
    late = (cdt[:, -1] - cdt[:, -5]) / (cdt[:, 7] - cdt[:, 3])  # Δθ per 1.25 N, top / low
    assert np.all(late[fam == physical.LAYERED] < 0.8), late
    # pressed twice as fast (MuJoCo C, same parameters), a viscoelastic bed
    # reads stiffer than the same bed without its arms does (the press's other
    # dynamics, the same in both, cancel)
    visco = fam == physical.VISCOELASTIC
    bare = _with(objs, k_arm=np.where(visco[:, None], 0.0, objs.k_arm))
    fast = sims.load(plat.name, objects="physics", chunk=N, press_speed=2 * plat.press_speed)
    change = []
    for o in (objs, bare):
        _, slow_dt = cpress.c_learning_curves(cpress.Engine(plat, N, nthread=1), o, 10.0, 32)
        _, fast_dt = cpress.c_learning_curves(cpress.Engine(fast, N, nthread=1), o, 10.0, 32)
        change.append(fast_dt[:, 15] / slow_dt[:, 15] - 1.0)
    assert np.all(change[0][visco] < change[1][visco] - 0.01), change


def test_viscoelastic_unloading_shows_hysteresis(plat, objs, pressed):
    """Load, hold and unload (MuJoCo C): the unloading branch of a viscoelastic bed lies
    below its loading branch at the same displacement, further than a foam bed's."""
    eng = cpress.Engine(plat, N, nthread=1)
    depth = pressed["cdt"][:, 23]  # ~7.5 N on loading
    theta, force = cpress.cycle(eng, objs, depth, hold_s=0.02)
    gaps = []
    for i in range(N):
        th, f = theta[i], force[i]
        k_top = int(np.argmax(th))
        probe = 0.6 * th[k_top]
        up = np.interp(probe, th[:k_top], f[:k_top])
        down_th, down_f = th[k_top:][::-1], f[k_top:][::-1]
        down = np.interp(probe, down_th, down_f)
        gaps.append((up - down) / up)
    gaps = np.array(gaps)
    fam = np.asarray(objs.family)
    # (friction gives the elastic beds a loop too; the arms widen it)
    assert np.all(gaps[fam == physical.VISCOELASTIC] > 0.2), gaps
    assert np.all(gaps[fam == physical.VISCOELASTIC] > 1.5 * gaps[fam == physical.FOAM]), gaps


# ------------------------------------------------------------ one program, many objects
def test_reordered_batch_gives_each_object_its_own_curve(plat, objs, pressed):
    rev = jax.tree_util.tree_map(lambda x: np.asarray(x)[::-1], objs)
    _, cdt = sims.learning_curves(plat, rev, 10.0, 32, sensor=IDEAL, batch=N)
    np.testing.assert_allclose(cdt[::-1], pressed["cdt"], rtol=1e-5, atol=1e-6)


# ------------------------------------------------------------ bad input
def test_bad_physics_inputs_raise_clear_value_errors(objs):
    key = jax.random.PRNGKey(0)
    with pytest.raises(ValueError, match="odd integers"):
        sims.make_objects(key, 2, ("foam",), grid=(4, 5))
    with pytest.raises(ValueError, match="odd integers"):
        sims.make_objects(key, 2, ("foam",), grid=(11, 11))
    with pytest.raises(ValueError, match="unknown object families"):
        sims.make_objects(key, 2, ("jelly",))
    with pytest.raises(ValueError, match="mix law and physics"):
        sims.make_objects(key, 2, ("foam", "power"))
    with pytest.raises(ValueError, match="delta_range"):
        sims.make_objects(key, 2, ("foam",), delta_range=(5.0, 1.0))
    with pytest.raises(ValueError, match="unknown physics-object range"):
        sims.make_objects(key, 2, ("foam",), stiffness=(1.0, 2.0))
    with pytest.raises(ValueError, match="pin stiffness must be > 0"):
        physical.check_beds(_with(objs, k_pin=np.where(np.arange(25) == 3, 0.0, objs.k_pin)))
    with pytest.raises(ValueError, match="unstable"):
        physical.check_beds(_with(objs, k_layer=objs.k_layer + 1e4))
    with pytest.raises(ValueError, match="pad radius"):
        physical.check_beds(_with(objs, pad_radius=np.full(N, 0.1)))
    with pytest.raises(ValueError, match="grid=\\(3, 3\\)"):
        physical.check_beds(objs, grid=(3, 3))
    with pytest.raises(ValueError, match="odd integers"):
        sims.load("finger", objects="physics", grid=(2, 2))
    with pytest.raises(ValueError, match="objects must be"):
        sims.load("finger", objects="jelly")
    law_plat = sims.load("finger")
    with pytest.raises(ValueError, match="objects='physics'"):
        sims.learning_curves(law_plat, objs)
    phys_plat = sims.load("finger", objects="physics", chunk=N)
    with pytest.raises(ValueError, match="physics objects"):
        sims.learning_curves(phys_plat, laws.training_objects(4))


def test_object_the_platform_cannot_press_through_is_flagged_not_made_up(plat, objs, pressed):
    """A bed too soft for 10 N within the stroke: a NaN row flagged STROKE, and counted."""
    soft = _with(objs, k_pin=np.where(np.arange(N)[:, None] == 2, objs.k_pin / 200, objs.k_pin))
    soft = _with(soft, k_arm=np.where(np.arange(N)[:, None] == 2, soft.k_arm / 200, soft.k_arm))
    with pytest.warns(UserWarning, match=r"1 of \d+ object\(s\) could not finish.*end of stroke"):
        _, cdt = sims.learning_curves(plat, soft, 10.0, 32, sensor=IDEAL, batch=N)  # NaN: default
    assert np.all(np.isnan(cdt[2])) and np.all(np.isfinite(np.delete(cdt, 2, axis=0)))
    with pytest.raises(ValueError, match=r"1 of \d+ object\(s\) could not finish.*end of stroke"):
        sims.learning_curves(plat, soft, 10.0, 32, sensor=IDEAL, on_unreachable="raise", batch=N)


def test_sweep_family_names_match_sims():
    from sweeps import common

    assert common.PHYSICS_FAMILIES == physical.FAMILIES
    assert sims.ALL_FAMILIES == laws.FAMILIES + physical.FAMILIES


def test_every_default_draw_is_a_bed_the_step_keeps_stable():
    """A GPU-sized draw (4,096 objects x 25 pins) passes check_beds: the lognormal tail's
    rare spring above K_MAX is held at K_MAX, every other spring keeps its drawn value."""
    objs = physical.sample_beds(jax.random.fold_in(jax.random.PRNGKey(0), 0), 4096)
    assert physical.check_beds(objs) == 4096
    for f in ("k_pin", "k_layer", "k_arm"):
        assert float(np.max(getattr(objs, f))) <= physical.K_MAX
    # this key's draw has exactly one layer spring in the tail (ratio x pin above 4,000 N/m);
    # the layer ratio of every other layered pin stays within its drawn range
    lay = np.asarray(objs.family) == physical.LAYERED
    ratio = np.asarray(objs.k_layer)[lay] / np.asarray(objs.k_pin)[lay]
    held = np.isclose(np.asarray(objs.k_layer)[lay], physical.K_MAX)
    assert held.sum() == 1
    lo, hi = physical.DEFAULT_RANGES["layer_ratio"]
    assert np.all((ratio[~held] >= lo * (1 - 1e-6)) & (ratio[~held] <= hi * (1 + 1e-6)))
    assert np.all(ratio[held] < hi)


def test_object_counts_and_family_strings_are_refused_not_misread():
    """A bare family string would be read letter by letter, a bool as the count 1."""
    key = jax.random.PRNGKey(0)
    with pytest.raises(ValueError, match=r"got the string 'foam' \(read as the names"):
        sims.make_objects(key, 3, "foam")
    with pytest.raises(ValueError, match="got the string"):
        physical.sample_beds(key, 3, "foam")
    with pytest.raises(ValueError, match="positive integer number of objects, got True"):
        sims.make_objects(key, True)
    assert sims.make_objects(key, 2, ("foam",)).family.tolist() == [3, 3]


def test_fig6_sweep_runs_on_physics_objects(tmp_path, monkeypatch):
    """python -m sweeps.umbral --platform finger --families foam,layered,viscoelastic, small:
    the sweep's presses run the fixtures' program (same platform, call shape N)."""
    from sweeps import rigs as SP
    from sweeps import umbral

    sim = sims.load("finger", objects="physics", chunk=N)

    def rig(name, families=None, sensing="moving"):
        return SP.Rig(name, sim.unit, sim)

    monkeypatch.setattr(SP, "load_rig", rig)
    argv = [
        "--platform", "finger", "--families", "foam,layered,viscoelastic", "--objects", "6",
        "--seeds", "1", "--train", "3", "--umbrals", "0,1e6", "--points", "16", "--rows", "16",
        "--no-plot", "--no-progress", "--out", str(tmp_path / "fig6"),
    ]  # fmt: skip
    rows = umbral.run(umbral.build_parser().parse_args(argv))
    assert [r["umbral_percent"] for r in rows] == [0.0, 1e6]
    assert all(r["objects"] >= 5 for r in rows)  # at most one dropped (flagged, counted)
    assert all(np.isfinite(r["error_percent_median"]) for r in rows)
    assert rows[0]["map_size"] == 3 + rows[0]["objects"]  # U = 0 learns every object
    assert rows[1]["map_size"] == 3


def test_sweeps_refuse_physics_families_without_mjx():
    from sweeps import baseline_study, umbral

    for run, argv in (
        (umbral, ["--families", "foam"]),
        (umbral, ["--platform", "finger", "--families", "foam,power"]),
        (baseline_study, ["--test-families", "foam", "--train-families", "foam"]),
        (baseline_study, ["--platform", "finger", "--train-families", "foam"]),  # tests: laws
    ):
        args = run.build_parser().parse_args(argv + ["--out", "/nonexistent/never"])
        with pytest.raises(SystemExit, match="error: --"):
            (umbral._check_args if run is umbral else baseline_study.check_args)(args)

"""sims.grasp: the paper's closed loop (VAM + GO + opponent muscles) on the MJX finger.

References independent of the loop: the static equilibrium of the muscle model against the
object's law (force_channel.predicted_force, a bisection on the law) and the MJX press's own
ground truth (law objects, tests/sims/conftest.py's `grasp_setup`); MuJoCo C on the same beds (its
own contact search and settled reach, sims.cpress), the muscle model's static balance at rest and
the beds' known sensing biases (pin beds, `pin_beds`).
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import sims
import stiffjax as sj
from sims import cpress
from sims import force_channel as FCH
from sims.finger_control import MJX_PARAMS
from sims.grasp import MJX_OPTIONS
from stiffjax import joint, laws
from stiffjax.validate import StiffjaxInputError
from stiffjax.vam import VAM

from .support import F_T, K_P, N


@pytest.mark.parametrize("K", [0.2, 0.5])
def test_reaches_target_force_without_overshoot(grasp_setup, K):
    o = grasp_setup["out"][K]
    assert np.all(o.status == 0)
    # Stated tolerance: 3 % of F_T on objects the map knows.
    assert np.all(o.rel_error < 0.03), o.force
    # "Without any oscillations": no overshoot beyond the float32 jitter (0.5 %).
    assert np.all(o.overshoot_F < 5e-3) and np.all(o.overshoot_theta < 5e-3)
    assert np.all(o.settle_time < 0.6) and np.all(o.settle_time > 0.05)
    # The tensions follow GO monotonically from (K, K) to the target, position from their
    # difference.
    np.testing.assert_allclose(o.A_start, K, atol=2e-3)
    assert np.all(np.diff(o.A1, axis=1) >= -1e-6) and np.all(np.diff(o.A2, axis=1) <= 1e-6)
    np.testing.assert_allclose(o.A1 + o.A2, 2 * K, atol=3e-3)
    # MJX settles where the muscle model's static equilibrium says (independent bisection).
    pred = np.asarray(FCH.predicted_force(MJX_PARAMS, grasp_setup["objs"], K, o.theta_cmd))
    np.testing.assert_allclose(o.force + grasp_setup["plat"].contact_force, pred, rtol=1e-2)


def test_estimate_matches_mjx_ground_truth(grasp_setup):
    truth, ok = sims.ground_truth(grasp_setup["plat"], grasp_setup["objs"], F_T, refine=0)
    assert ok.all()
    np.testing.assert_allclose(grasp_setup["out"][0.2].dtheta_T, truth, rtol=0.03, atol=0.02)


def test_external_load_lowers_force_as_predicted_less_at_larger_K(grasp_setup):
    s = grasp_setup
    load = 100.0  # N·mm = 1 N at the fingertip
    drops = {}
    for K in (0.2, 0.5):
        o = sims.grasp_mjx(
            s["plat"],
            s["tmap"],
            s["vam"],
            s["objs"],
            F_T,
            K,
            channel=s["channel"],
            load=load,
            batch=N,
        )
        pred = np.asarray(FCH.predicted_force(MJX_PARAMS, s["objs"], K, o.theta_cmd, load=load))
        np.testing.assert_allclose(o.force + s["plat"].contact_force, pred, rtol=1e-2)
        drop = s["out"][K].force - o.force
        assert np.all(drop > 0.1) and np.all(drop < 1.0 / 0.98)  # at most the load's τ/L
        assert np.all(o.overshoot_F < 5e-3)
        drops[K] = drop
    assert np.all(drops[0.5] < drops[0.2])  # a stiffer joint rejects the load better


def test_bad_inputs_raise(grasp_setup):
    s = grasp_setup
    args = (s["plat"], s["tmap"], s["vam"], s["objs"])
    for K in (0.0, 1.0, -0.2, 1.5, float("nan")):
        with pytest.raises(StiffjaxInputError, match="co-contraction K"):
            sims.grasp_mjx(*args, F_T, K)
    with pytest.raises(StiffjaxInputError, match="cannot be held"):
        sims.grasp_mjx(*args, 9.0, 0.02)  # muscles saturate at ~3 N at K = 0.02
    with pytest.raises(StiffjaxInputError, match="learned force range"):
        sims.grasp_mjx(*args, 12.0, 0.2)
    with pytest.raises(StiffjaxInputError, match="positive"):
        sims.grasp_mjx(*args, -1.0, 0.2)
    with pytest.raises(ValueError, match="sims.load"):
        sims.grasp_mjx(sims.load("gripper"), *args[1:], F_T, 0.2)


BAD_OPTIONS = [
    ({"record_every": 0}, "record_every"),
    ({"learn_points": 1}, "learn_points"),
    ({"go_A": 0.0}, r"go_A \(GO coefficient, s\) must be > 0"),
    ({"n_samples": 1}, "2 samples|n_samples"),
    ({"order": 5}, "polynomial order 5"),
    ({"generator": "x"}, "generator 'x'"),
]


def test_options_refused_as_stiffjax_grasp_refuses_them():
    """grasp_mjx takes stiffjax.grasp's GraspOptions (an options object, or fields as keywords)
    and refuses the bad fields stiffjax.grasp refuses, before any press."""
    plat = sims.load("finger")
    tmap = sj.learn_map(*laws.learning_curves(laws.training_objects(4), 10.0, 16), rows=16)
    vam = VAM(jnp.zeros((2, 3), jnp.float32), jnp.int32(0))  # (2 -> 2: the check passes)
    objs = laws.training_objects(2)
    for bad, match in BAD_OPTIONS:
        with pytest.raises(StiffjaxInputError, match=match):
            sj.grasp(tmap, vam, objs, F_T, 0.2, sj.GraspOptions(**bad))
        with pytest.raises(StiffjaxInputError, match=match):
            sims.grasp_mjx(plat, tmap, vam, objs, F_T, 0.2, MJX_OPTIONS.replace(**bad))
        with pytest.raises(StiffjaxInputError, match=match):
            sims.grasp_mjx(plat, tmap, vam, objs, F_T, 0.2, **bad)
    for grasp in (
        lambda *o, **kw: sj.grasp(tmap, vam, objs, F_T, 0.2, *o, **kw),
        lambda *o, **kw: sims.grasp_mjx(plat, tmap, vam, objs, F_T, 0.2, *o, **kw),
    ):
        with pytest.raises(TypeError, match="GraspOptions, got dict"):
            grasp({"umbral": 1.0})
        with pytest.raises(TypeError, match="umbrl"):
            grasp(umbrl=1.0)


def test_position_control_sampling_grasp(grasp_setup):
    """Position-control samples (Eq. 1 online): the estimate is the estimator's on the samples the
    same press gives through sims.acquire_samples, and the grasp reaches F_T as force control does.
    """
    s = grasp_setup
    policy = jax.jit(sj.fit_position_policy, static_argnames="n")(*s["curves"], n=3)
    key = jax.random.PRNGKey(5)
    o = sims.grasp_mjx(
        s["plat"],
        s["tmap"],
        s["vam"],
        s["objs"],
        F_T,
        0.5,
        channel=s["channel"],
        batch=N,
        policy=policy,
        key=key,
        learn_novel=False,  # every object from the map: the estimate on those samples
    )
    sdF, sdt = sims.acquire_samples(
        s["plat"], s["objs"], mode="position", n=3, policy=policy, key=key, batch=N
    )
    assert np.all(np.diff(sdt, axis=1) > 0) and np.all(np.diff(sdF, axis=1) > 0)
    ref = jax.jit(sj.estimate_batch)(s["tmap"], sdF, sdt, np.full(N, F_T, np.float32))
    np.testing.assert_allclose(o.dtheta_T, np.asarray(ref.dtheta), rtol=1e-6)
    assert np.all(o.status == 0)
    assert (
        np.max(o.rel_error) < 0.03
    )  # the force-control grasps' tolerance (on objects the map knows)
    with pytest.raises(StiffjaxInputError, match="PositionPolicy"):
        sims.grasp_mjx(
            s["plat"], s["tmap"], s["vam"], s["objs"], F_T, 0.5, channel=s["channel"], policy="eq1"
        )
    for pol in (None, policy):  # Eq. 5's line needs two samples, whichever control took them
        with pytest.raises(StiffjaxInputError, match="n_samples"):
            sims.grasp_mjx(
                s["plat"],
                s["tmap"],
                s["vam"],
                s["objs"],
                F_T,
                0.5,
                channel=s["channel"],
                policy=pol,
                n_samples=1,
            )


def test_novel_objects_are_pressed_through_added_and_grasped_from_their_press(grasp_setup):
    """The paper's rule on MJX: U = 0 finds every object novel; each is pressed through the
    map's range, added, and its Δθ_T read from that press at F_T (checked against a direct
    sims.learning_curves press of the same objects and key); a huge U learns none."""
    s = grasp_setup
    key = jax.random.PRNGKey(7)
    args = (s["plat"], s["tmap"], s["vam"], s["objs"], F_T, 0.2)
    every = sims.grasp_mjx(*args, channel=s["channel"], batch=N, key=key, umbral=0.0)
    none = sims.grasp_mjx(*args, channel=s["channel"], batch=N, key=key, umbral=1e9)
    n0 = int(s["tmap"].size)
    assert np.all(every.learned) and not np.any(none.learned)
    np.testing.assert_array_equal(every.presses, 2)
    np.testing.assert_array_equal(none.presses, 1)
    np.testing.assert_array_equal(every.map_size, n0 + 1 + np.arange(N))
    assert int(every.tmap.size) == n0 + N and int(none.tmap.size) == n0
    top = float(s["tmap"].row_dF[-1])
    cdF, cdt = sims.learning_curves(
        s["plat"], s["objs"], max_force=top, points=32, key=jax.random.fold_in(key, 1), batch=N
    )
    rows = np.asarray(s["tmap"].row_dF)
    for i in range(N):  # the object's own press, on the map's rows, read at F_T
        col = np.interp(rows, np.r_[0.0, np.maximum.accumulate(cdF[i])], np.r_[0.0, cdt[i]])
        np.testing.assert_allclose(every.dtheta_T[i], np.interp(F_T, rows, col), rtol=1e-4)
    assert np.all(every.status == 0) and np.all(every.rel_error < 0.03)
    summary = sj.grasp_metrics.summarize(every)
    assert summary["learned_fraction"] == 1.0 and summary["presses_per_object"] == 2.0


@pytest.mark.parametrize(
    "at_rest, progress, window, end, settled",
    [
        # the last full at-rest window after GO: steps 6..8, read up to 9
        ([0, 1, 1, 1, 0, 1, 1, 1, 1], [1] * 9, 3, 9, True),
        # the last window need not end the run
        ([1, 1, 1, 1, 0, 0], [1] * 6, 2, 4, True),
        # windows that start before GO is done do not count
        ([1, 1, 1, 0, 0, 0], [0, 0, 1, 1, 1, 1], 2, 6, False),
        ([0, 1, 1, 1, 1, 0], [0, 0, 1, 1, 1, 1], 2, 5, True),
        # never at rest: the run's end, not settled
        ([0] * 5, [1] * 5, 2, 5, False),
    ],
)
def test_settled_window_is_the_last_at_rest_window_after_go(
    at_rest, progress, window, end, settled
):
    """sims.grasp.settled_window on hand-worked runs, beside an object never at rest."""
    from sims.grasp import settled_window

    r = np.asarray([at_rest, [0] * len(at_rest)], bool)
    e, s, steps = settled_window(r, np.asarray(progress, float), window)
    assert e.tolist() == [end, len(at_rest)]
    assert s.tolist() == [settled, False]
    assert sorted(steps[0].tolist()) == list(range(end - window, end))
    # the same run with every step near rest only where it is at rest: the same window
    e2, s2, steps2 = settled_window(r, np.asarray(progress, float), window, near_rest=r)
    assert e2.tolist() == e.tolist() and s2.tolist() == s.tolist()
    np.testing.assert_array_equal(np.sort(steps2, axis=1), np.sort(steps, axis=1))


@pytest.mark.parametrize(
    "at_rest, near, window, end, counted",
    [
        # one step just above rest between steps at rest: forgiven, not counted
        ([1, 1, 0, 1, 1, 0, 0], [1, 1, 1, 1, 1, 0, 0], 4, 5, [0, 1, 3, 4]),
        # two in a row restart the count
        ([1, 1, 0, 0, 1, 1, 1], [1] * 7, 3, 7, [4, 5, 6]),
        # a faster step (not near rest) restarts it too
        ([1, 1, 0, 1, 1, 1], [1, 1, 0, 1, 1, 1], 3, 6, [3, 4, 5]),
        # a step above rest before any step at rest is not forgiven
        ([0, 1, 1, 0, 1], [1] * 5, 3, 5, [1, 2, 4]),
    ],
)
def test_settled_window_forgives_what_the_press_forgives(at_rest, near, window, end, counted):
    """sims.grasp.settled_window reads the press's settling rule (sims.press.settle_update)
    on hand-worked runs: the window's steps are the counted ones, the forgiven step left
    out."""
    from sims.grasp import settled_window

    e, s, steps = settled_window(
        np.asarray([at_rest], bool), np.ones(len(at_rest)), window, near_rest=[near]
    )
    assert e.tolist() == [end] and s.tolist() == [True]
    assert sorted(steps[0].tolist()) == counted


def test_physics_grasp_reads_the_settled_truth_of_mujoco_c(pin_beds):
    """The finger grasps pin beds whose force is MuJoCo's contact solver's: the grasp's settled
    (angle, force) is a settled state of MuJoCo C on the same bed, measured from MuJoCo C's own
    contact point, and at rest the muscle torque carries the hinge load over the 100 mm lever."""
    plat, objs, o = pin_beds["plat"], pin_beds["objs"], pin_beds["out"]["moving"]
    assert np.all(o.status == 0), [sj.describe_status(int(s)) for s in o.status]
    eng = cpress.Engine(plat, N, nthread=1)
    eng.set_objects(objs)
    theta0_c = cpress.c_contact_points(eng, objs)
    np.testing.assert_allclose(o.theta0, theta0_c, atol=0.01 * np.max(o.dtheta_T))
    f_c, st = cpress.c_reach(eng, objs, o.theta_end * plat.scale - theta0_c, theta0_c)
    assert np.all(st == 0)
    np.testing.assert_allclose(o.force, f_c, atol=0.01 * F_T)
    # static balance of the muscle model at rest: κ(K) (θ_c - θ) = L (ΔF + F_0), L = 100 mm, up
    # to what the dampers carry at the rest rule's speed (the pad below rest_speed: the hinge
    # below rest_speed / lever; muscle b(S) = b0 + 2 b1 K and the joint's own, plat.kd)
    kap = np.asarray(joint.stiffness_at(MJX_PARAMS, K_P))
    p = MJX_PARAMS
    damped = (p.b0 + 2 * p.b1 * K_P + 1e3 * plat.kd) * plat.rest_speed / plat.lever  # N·mm
    np.testing.assert_allclose(
        kap * (o.theta_cmd - o.theta_end),
        100.0 * (o.force + plat.contact_force),
        rtol=1e-3,
        atol=damped,
    )


def test_physics_grasp_error_held_against_moving(pin_beds):
    """Held sensing reads the settled truth, so the grasp reaches F_T; a moving press reads the
    beds high (their dampers, the contacts' velocity term), so its map aims short."""
    held, moving = pin_beds["out"]["held"], pin_beds["out"]["moving"]
    assert np.all(held.status == 0) and np.max(held.rel_error) < 0.01, held.force
    assert np.all(moving.force < F_T) and np.median(moving.rel_error) > 0.02, moving.force
    assert np.all(held.overshoot_F < 5e-3)

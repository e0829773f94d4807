"""MJX platforms (sims): the "Must show" list of the sims issue, on small batches.

Every call on a platform uses the same batch of 6 objects, so each platform
compiles its press program once (module-scoped fixtures); the references are
independent: the analytic laws of stiffjax.laws, the finger's geometry, and
settled reaches of the same physics.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import sims
import stiffjax as sj
from sims import program
from stiffjax.laws import Objects, displacement, force
from stiffjax.sensor import IDEAL, SensorModel

N = 6
FC = 0.05  # platforms' default contact force F_0
TIP = 0.1  # finger: fingertip distance from the hinge [m]


def _objects():
    """Two of each family, one stiff (2.5 mm at 10 N) and one soft (10 mm at 10 N)."""
    fam = np.array([0, 0, 1, 1, 2, 2], np.int32)
    dref = np.array([2.5, 10.0, 2.5, 10.0, 2.5, 10.0])
    n_pow, curv = np.array([2.2, 1.4]), np.array([3.0, 1.5])
    p1 = np.r_[10 / dref[:2] ** n_pow, 10 / np.expm1(curv), 10 / dref[4:]]
    p2 = np.r_[n_pow, curv / dref[2:4], 1.0, 1.0]
    return Objects(jnp.asarray(fam), jnp.asarray(p1, jnp.float32), jnp.asarray(p2, jnp.float32))


def _obj(objs, i):
    return jax.tree_util.tree_map(lambda x: x[i], objs)


def _object_dtheta(plat, objs, dF):
    """Independent reference: Δθ from first contact that deforms each object to F_0 + ΔF."""
    d1 = np.asarray(
        displacement(jax.tree_util.tree_map(lambda x: x[:, None], objs), FC + np.asarray(dF))
    )
    d0 = np.asarray(displacement(objs, FC))[:, None]
    if plat.name == "gripper":
        return d1 - d0  # closing = object deformation (mm)
    # the tip goes down by TIP sin(theta); deformation in mm
    return np.degrees(np.arcsin(d1 / 1e3 / TIP) - np.arcsin(d0 / 1e3 / TIP))


@pytest.fixture(scope="module")
def objs():
    return _objects()


@pytest.fixture(scope="module", params=["gripper", "finger"])
def plat(request):
    return sims.load(request.param)


@pytest.fixture(scope="module")
def curves(plat, objs):
    return sims.learning_curves(plat, objs, max_force=10.0, points=32, sensor=IDEAL)


# ------------------------------------------------------------ steady state
def test_steady_state_force_matches_law(plat, objs, curves):
    """Settled sensor force (noise off) = the law at the measured object deformation, within 1 %."""
    cdF, cdt = curves
    for k in (3, 15, 31):  # ΔF about 1, 5 and 10 N on every object
        jobs = program.make_jobs(objs, jax.random.PRNGKey(0), mode=program.REACH, target=cdt[:, k])
        res = program.run(plat, jobs, program.make_shared(None, IDEAL, FC))
        assert np.all(np.asarray(res.status) == 0)
        f_sensor = np.asarray(res.force_end) + FC
        f_law = np.asarray(force(objs, res.delta_end))
        np.testing.assert_allclose(f_sensor, f_law, rtol=0.01)
        assert np.all(f_law > 0.5)


# ------------------------------------------------------------ learning curves
def test_learning_curves_monotonic_from_contact_and_law_shaped(plat, objs, curves):
    cdF, cdt = curves
    assert cdF.shape == cdt.shape == (N, 32)
    np.testing.assert_allclose(cdF[0], 10.0 * np.arange(1, 33) / 32, rtol=1e-6)
    assert np.all(np.diff(cdt, axis=1) > 0) and np.all(np.diff(cdF, axis=1) > 0)
    # starts at first contact: the curve follows the object's law from F_0,
    # so it passes through (0, 0); the first point is a small fraction of the press
    ref = _object_dtheta(plat, objs, cdF)
    np.testing.assert_allclose(cdt, ref, rtol=0.03, atol=0.02)
    assert np.all(cdt[:, 0] < 0.2 * cdt[:, -1])
    # Fig. 2: shapes differ by family.  Normalised displacement at half force:
    # power (0.5)^(1/n), exponential ln(1 + (e^c - 1)/2)/c, linear 1/2.
    half = cdt[:, 15] / cdt[:, -1]
    ref_half = ref[:, 15] / ref[:, -1]
    np.testing.assert_allclose(half, ref_half, atol=0.01)
    assert half[0] > 0.7 and half[2] > 0.7  # power n=2.2 and exponential c=3: steep late
    assert abs(half[4] - 0.5) < 0.02 and abs(half[5] - 0.5) < 0.02  # linear
    # the map learns from them directly
    tmap = sj.learn_map(cdF, cdt, rows=16, capacity=8)
    assert int(tmap.size) == N


# ------------------------------------------------------------ samples
def test_position_sampling_uses_eq1_and_spreads(plat, objs, curves):
    cdF, cdt = curves
    policy = sj.fit_position_policy(cdF, cdt, n=3)
    sdF, sdt = sims.acquire_samples(plat, objs, mode="position", n=3, policy=policy, sensor=IDEAL)
    assert sdF.shape == sdt.shape == (N, 3)
    # each commanded increment is Eq. 1 applied to the measured sample before it
    np.testing.assert_allclose(sdt[:, 0], float(policy.first_step), rtol=1e-6)
    for k in range(2):
        step = np.asarray(sj.next_step(policy, jnp.asarray(sdF[:, k]), jnp.asarray(sdt[:, k])))
        np.testing.assert_allclose(sdt[:, k + 1], sdt[:, k] + step, rtol=1e-5, atol=1e-5)
    # the measured force is the object's law at that displacement
    np.testing.assert_allclose(sdt, _object_dtheta(plat, objs, sdF), rtol=0.03, atol=0.02)
    # spread over the force range: increasing, the last well up the range
    assert np.all(np.diff(sdF, axis=1) > 0)
    assert np.all(sdF[:, -1] > 2.0) and np.all(sdF[:, -1] < 10.0)
    assert np.all(sdF[:, -1] > 2.0 * sdF[:, 0])


def test_force_sampling_hits_levels_within_resolution(plat, objs):
    levels = np.array([1.5, 3.0, 4.5], np.float32)
    coarse = SensorModel(noise_std=0.0, resolution=0.05, saturation=25.0)
    sdF, sdt = sims.acquire_samples(plat, objs, mode="force", levels=levels, sensor=coarse)
    np.testing.assert_array_equal(sdF, np.broadcast_to(levels, (N, 3)))
    # where the samples were taken (absolute positions) against the true force
    # there, from a dense noise-free press of the same objects
    q = program.run(
        plat,
        program.make_jobs(objs, jax.random.PRNGKey(0), levels=levels),
        program.make_shared(None, coarse, FC),
    )
    pos = np.asarray(q.theta0)[:, None] + sdt
    dense = np.linspace(0.1, 6.0, 64)
    r = program.run(
        plat,
        program.make_jobs(objs, jax.random.PRNGKey(0), levels=dense),
        program.make_shared(None, IDEAL, FC),
    )
    pos_true = np.asarray(r.theta0)[:, None] + np.asarray(r.levels_dtheta)
    f_true = np.array([np.interp(p, pt, dense) for p, pt in zip(pos, pos_true)])
    assert np.all(np.abs(f_true - levels) <= coarse.resolution + 1e-3)


# ------------------------------------------------------------ press speed, stalls
def test_press_speed_scales_with_compliance_and_evens_out_press_lengths(plat, objs):
    """Stiff objects press at press_speed, soft ones proportionally faster
    (their compliance at speed_force), so no press is much longer than one
    of a speed_travel-soft object; the law-match tests above run on both."""
    v = np.asarray(sims.platforms.press_speeds(plat, objs))
    travel = np.asarray(displacement(objs, plat.speed_force))
    ratio = np.clip(travel / plat.speed_travel, 1.0, plat.press_speed_max / plat.press_speed)
    np.testing.assert_allclose(v, plat.press_speed * ratio, rtol=1e-6)
    assert np.all(v[0::2] == plat.press_speed) and np.all(v[1::2] > 1.5 * plat.press_speed)
    res = program.run(
        plat,
        program.make_jobs(objs, jax.random.PRNGKey(0), levels=[10.0]),
        program.make_shared(None, IDEAL, FC),
    )
    assert np.all(np.asarray(res.status) == 0)
    # steps to 10 N: about speed_travel at press_speed for the soft ones (plus contact), fewer for
    # stiff ones
    v_mm = (
        plat.press_speed if plat.name == "gripper" else np.radians(plat.press_speed) * TIP * 1e3
    )  # mm/s
    at_base = plat.speed_travel / (v_mm * plat.dt)
    assert np.all(np.asarray(res.steps) < 1.3 * at_base), (res.steps, at_base)


def test_reach_stalled_at_the_actuators_limit_stops_early(plat, objs, curves):
    """A target that needs more force than the actuators give never settles:
    it is flagged NOT_SETTLED (NaN) after stall_steps, not at the step budget,
    and the other reaches of the call are unaffected."""
    _, cdt = curves
    target = np.array(cdt[:, 15])
    target[0] = 0.5 * plat.stroke  # object 0 (stiff) there needs far more than the actuators hold
    res = program.run(
        plat,
        program.make_jobs(objs, jax.random.PRNGKey(0), mode=program.REACH, target=target),
        program.make_shared(None, IDEAL, FC),
    )
    status, steps = np.asarray(res.status), np.asarray(res.steps)
    assert status[0] == program.NOT_SETTLED and steps[0] < plat.max_steps // 2, (status, steps)
    assert np.isnan(res.force_end[0])
    assert np.all(status[1:] == 0)
    ref = program.run(
        plat,
        program.make_jobs(objs, jax.random.PRNGKey(0), mode=program.REACH, target=cdt[:, 15]),
        program.make_shared(None, IDEAL, FC),
    )
    np.testing.assert_allclose(
        np.asarray(res.force_end)[1:], np.asarray(ref.force_end)[1:], rtol=1e-6
    )


# ------------------------------------------------------------ ground truth
def test_ground_truth_inverts_reach(plat, objs):
    target = np.array([2.0, 5.0, 8.0, 3.0, 6.0, 4.0])
    truth, ok = sims.ground_truth(plat, objs, target)
    assert ok.all()
    np.testing.assert_allclose(sims.reach(plat, objs, truth), target, rtol=0.01)
    # the dense press alone (no settled refinement) is within 1.5 %
    press, _ = sims.ground_truth(plat, objs, target, refine=0)
    np.testing.assert_allclose(sims.reach(plat, objs, press), target, rtol=0.015)
    # and it is the object's law (independent reference)
    ref = np.array(
        [_object_dtheta(plat, _obj_batch(objs, i), [[t]])[0, 0] for i, t in enumerate(target)]
    )
    np.testing.assert_allclose(truth, ref, rtol=0.03, atol=0.02)


def _obj_batch(objs, i):
    return jax.tree_util.tree_map(lambda x: x[i : i + 1], objs)


def test_acquire_one_press_matches_separate_calls(plat, objs, curves):
    cdF, cdt = curves
    policy = sj.fit_position_policy(cdF, cdt, n=3)
    acq = sims.acquire(plat, objs, policy=policy, target_force=5.0, sensor=IDEAL)
    assert acq.reachable.all() and np.all(acq.steps < plat.max_steps)
    np.testing.assert_allclose(acq.curves_dtheta, cdt, rtol=1e-5, atol=1e-6)
    sdF, sdt = sims.acquire_samples(plat, objs, mode="position", n=3, policy=policy, sensor=IDEAL)
    np.testing.assert_allclose(acq.samples_dtheta, sdt, rtol=1e-5)
    press, _ = sims.ground_truth(plat, objs, 5.0, refine=0)
    np.testing.assert_allclose(acq.truth_dtheta, press, rtol=1e-5)
    stream = sims.to_stream(acq, 5.0)
    assert stream.curves_dF.shape == (N, 32) and stream.target_dF.shape == (N,)


def test_noisy_position_samples_never_read_below_contact():
    # A tiny first step samples just past contact, where a 0.1 N noisy reading can fall below F_0:
    # the sample is a zero increment, never a negative one (the estimator rejects ΔF < 0).
    from stiffjax import laws

    plat = sims.load("gripper")
    tr = laws.training_objects(8)
    policy = sj.fit_position_policy(
        *sims.learning_curves(plat, tr, max_force=10.0, points=32, sensor=IDEAL, batch=N), n=3
    )
    policy = policy._replace(first_step=policy.first_step * 0.05)
    objs = laws.sample_objects(jax.random.PRNGKey(5), 64)
    sdF, _ = sims.acquire_samples(
        plat,
        objs,
        mode="position",
        n=3,
        policy=policy,
        sensor=SensorModel(0.1, 0.0),
        key=jax.random.PRNGKey(1),
        on_unreachable="nan",
        batch=N,  # the fixtures' program: 11 calls of N (the keys are per object, not per call)
    )
    ok = np.isfinite(sdF)
    assert ok.mean() > 0.9
    assert np.all(sdF[ok] >= 0.0) and np.any(
        sdF[ok] == 0.0
    )  # without the clamp: 3 negative samples here


def test_policies_of_any_degree_share_one_program_shape_and_value(curves):
    cdF, cdt = curves
    shapes, steps = set(), []
    r = np.linspace(0.0, 3.0, 97, dtype=np.float32)  # slopes below and above r_max / 2
    for n in (2, 3, 5):
        pol = sj.fit_position_policy(cdF, cdt, n=n)
        shared = program.make_shared(pol, IDEAL, FC)
        shapes.add(tuple(np.shape(x) for x in jax.tree_util.tree_leaves(shared)))
        dF = r * 1.0  # a slope r at dθ = 1
        ref = np.asarray(sj.next_step(pol, dF, np.ones_like(r)))
        np.testing.assert_array_equal(
            np.asarray(sj.next_step(shared.policy, dF, np.ones_like(r))), ref
        )  # bitwise
        steps.append(ref)
    assert len(shapes) == 1  # one compiled press for every sample count
    assert not np.array_equal(steps[0], steps[2])  # the degrees really differ


# ------------------------------------------------------------ determinism, batching
def test_batched_equals_unbatched_and_keys_are_deterministic(objs):
    plat = sims.load("gripper")
    noisy = SensorModel()
    a = sims.acquire_samples(plat, objs, mode="force", n=3, sensor=noisy, key=jax.random.PRNGKey(7))
    b = sims.acquire_samples(plat, objs, mode="force", n=3, sensor=noisy, key=jax.random.PRNGKey(7))
    c = sims.acquire_samples(plat, objs, mode="force", n=3, sensor=noisy, key=jax.random.PRNGKey(8))
    np.testing.assert_array_equal(a[1], b[1])
    assert not np.array_equal(a[1], c[1])
    # one object alone gives what it gives inside the batch: its call pads it with copies of
    # itself (batch=N, the fixtures' program), so no other object is in its call
    i = 3
    single = program.run(
        plat,
        program.make_jobs(_obj_batch(objs, i), jax.random.PRNGKey(0), levels=[2.0, 5.0]),
        program.make_shared(None, IDEAL, FC),
        batch=N,
    )
    batch = program.run(
        plat,
        program.make_jobs(objs, jax.random.PRNGKey(0), levels=[2.0, 5.0]),
        program.make_shared(None, IDEAL, FC),
    )
    np.testing.assert_allclose(
        np.asarray(single.levels_dtheta)[0, :2], np.asarray(batch.levels_dtheta)[i, :2], rtol=1e-5
    )
    k = jax.random.PRNGKey(11)
    o1, o2 = sims.make_objects(k, 5), sims.make_objects(k, 5)
    for x, y in zip(o1, o2):
        np.testing.assert_array_equal(x, y)


# ------------------------------------------------------------ bad input
def test_fixed_call_shape_pads_and_splits_without_recompiling(objs):
    """batch=N runs every request through the N-object program (the fixtures'
    shape): a smaller request is padded, a larger one split into calls, no
    new press program is compiled and every object's result is unchanged
    (bit for bit on CPU; the tolerance is float32 rounding)."""
    plat = sims.load("gripper")
    cdF, cdt = sims.learning_curves(
        plat, objs, max_force=10.0, points=32, sensor=IDEAL
    )  # compiles shape N
    dth = cdt[:, 15]
    ref = sims.reach(plat, objs, dth)
    idx = np.array([5, 0, 3, 1, 4, 2, 0, 5, 3])  # 9 requests: two calls of N
    built = []

    def on_compile(event, secs, **kw):
        if event == "/jax/core/compile/backend_compile_duration":
            built.append(kw.get("fun_name"))

    jax.monitoring.register_event_duration_secs_listener(on_compile)
    try:
        big = sims.reach(plat, jax.tree_util.tree_map(lambda x: x[idx], objs), dth[idx], batch=N)
        sub = jax.tree_util.tree_map(lambda x: x[idx[:2]], objs)  # 2 requests: one padded call
        small = sims.learning_curves(plat, sub, max_force=10.0, points=32, sensor=IDEAL, batch=N)
    finally:
        jax.monitoring.unregister_event_duration_listener(on_compile)
    # (the press program is jit(run); jit(call) when it runs from its stored trace)
    assert not {"jit(run)", "jit(call)"} & set(built), built
    np.testing.assert_allclose(big, ref[idx], rtol=1e-6)
    np.testing.assert_allclose(small[1], cdt[idx[:2]], rtol=1e-6)


def test_bad_inputs_raise_clear_value_errors(objs):
    g = sims.load("gripper")
    with pytest.raises(ValueError, match="unknown platform"):
        sims.load("hand")
    with pytest.raises(ValueError, match="unknown object families"):
        sims.make_objects(jax.random.PRNGKey(0), 4, families=("rubber",))
    bad = objs._replace(p1=objs.p1.at[2].set(-1.0))
    with pytest.raises(ValueError, match="finite and positive"):
        sims.learning_curves(g, bad)
    with pytest.raises(ValueError, match="saturation"):
        sims.ground_truth(g, objs, 30.0)  # default sensor saturates at 25 N
    with pytest.raises(ValueError, match="actuators"):
        sims.ground_truth(sims.load("finger"), objs, 30.0, sensor=SensorModel(saturation=100.0))
    with pytest.raises(ValueError, match=r"\[n_objects\]"):
        sims.learning_curves(g, jax.tree_util.tree_map(lambda x: x.reshape(2, 3), objs))
    with pytest.raises(ValueError, match="one value per object"):
        sims.reach(g, objs, np.ones(4))
    with pytest.raises(ValueError, match="stroke"):
        sims.reach(g, objs, 100.0)
    with pytest.raises(ValueError, match="too stiff"):
        stiff = objs._replace(
            family=objs.family.at[0].set(2), p1=objs.p1.at[0].set(500.0), p2=objs.p2.at[0].set(1.0)
        )
        sims.learning_curves(g, stiff)
    with pytest.raises(ValueError, match="PositionPolicy"):
        sims.acquire_samples(g, objs, mode="position")
    with pytest.raises(ValueError, match="mode"):
        sims.acquire_samples(g, objs, mode="torque")
    with pytest.raises(ValueError, match="strictly increasing"):
        sims.acquire_samples(g, objs, mode="force", levels=[3.0, 1.0])


def test_unreachable_object_is_flagged_not_made_up(objs):
    f = sims.load("finger")
    # object 1 becomes a very soft linear spring: 5 N needs 50 mm, the
    # finger's stroke (15 degrees) gives the tip 26 mm
    soft = objs._replace(
        family=objs.family.at[1].set(2), p1=objs.p1.at[1].set(0.1), p2=objs.p2.at[1].set(1.0)
    )
    truth, ok = sims.ground_truth(f, soft, 5.0)
    assert not ok[1] and np.isnan(truth[1])
    assert ok[[0, 2, 3, 4, 5]].all() and np.all(np.isfinite(truth[[0, 2, 3, 4, 5]]))
    with pytest.raises(ValueError, match="could not finish"):
        sims.learning_curves(f, soft, max_force=5.0, on_unreachable="raise")
    with pytest.warns(UserWarning, match="1 of 6 object"):  # the default: NaN rows, counted
        dF, dth = sims.learning_curves(f, soft, max_force=5.0, sensor=IDEAL)
    assert np.all(np.isnan(dth[1])) and np.all(np.isfinite(dth[[0, 2]]))


# ------------------------------------------------------------ opponent finger
def test_finger_tension_rollout_torque_balance_and_cocontraction(objs):
    f = sims.load("finger")
    steps = 800
    a = np.zeros((N, steps, 2), np.float32)
    a[:, :, 0] = 40.0 + 5.0  # agonist: 0.4 N·m of net torque
    a[:, :, 1] = 5.0
    obs = sims.finger_rollout(f, objs, a)
    a2 = a + 20.0  # co-contraction: same net torque
    obs2 = sims.finger_rollout(f, objs, a2)
    F, th = np.asarray(obs.force[:, -1]), np.radians(np.asarray(obs.theta[:, -1]))
    # static torque balance about the hinge: r (A1 - A2) = F * lever, the
    # lever being the tip's horizontal distance from the hinge
    np.testing.assert_allclose(F * TIP * np.cos(th), 0.01 * 40.0, rtol=0.01)
    np.testing.assert_allclose(obs2.force[:, -1], obs.force[:, -1], rtol=1e-3)
    # agonist shortens with flexion; antagonist lengthens
    np.testing.assert_allclose(obs.length[:, -1, 0], -0.01 * th, rtol=1e-4)
    np.testing.assert_allclose(obs.length[:, -1, 1], 0.01 * th, rtol=1e-4)
    omega = np.radians(np.asarray(obs.omega[:, 5]))  # while moving
    np.testing.assert_allclose(obs.velocity[:, 5, 0], -0.01 * omega, rtol=1e-4)
    # lengths at the step's start, the same instant as theta (not one step behind)
    np.testing.assert_allclose(
        obs.length[:, 5, 0], -0.01 * np.radians(np.asarray(obs.theta[:, 5])), rtol=1e-5
    )
    with pytest.raises(ValueError, match="tensions must be"):
        sims.finger_rollout(f, objs, np.zeros((N, steps, 3)))

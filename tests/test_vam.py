"""Motor command generator: VAM (least squares, Eq. 7, optax), GO, opponent-muscle joint,
pipeline."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from stiffjax import go, joint, laws, pipeline
from stiffjax import vam as VM
from stiffjax.topomap import learn_map
from stiffjax.types import STATUS_NONFINITE
from stiffjax.validate import StiffjaxInputError

PARAMS = joint.JointParams()


def _numpy_lstsq(s, r):
    X = np.concatenate([np.asarray(s, np.float64), np.ones((len(s), 1))], axis=1)
    return np.linalg.lstsq(X, np.asarray(r, np.float64), rcond=None)[0].T


# ------------------------------------------------------------------ VAM
def test_lstsq_recovers_linear_map_exactly():
    key = jax.random.PRNGKey(0)
    W_true = np.array([[0.7, -1.3, 0.25], [0.2, 0.9, -0.4]], np.float32)
    s = jax.random.uniform(key, (200, 2), minval=-1, maxval=1)
    r = np.asarray(s) @ W_true[:, :2].T + W_true[:, 2]
    vam = VM.vam_fit(s, r)
    np.testing.assert_allclose(vam.W, W_true, atol=2e-5)
    assert float(jnp.max(VM.vam_residual(vam, s, r))) < 1e-5
    # vam_apply vmaps and matches the batch form.
    np.testing.assert_allclose(
        jax.vmap(lambda x: VM.vam_apply(vam, x))(s), VM.vam_apply(vam, s), atol=1e-6
    )


def test_lstsq_with_noise_reaches_noise_level():
    k1, k2 = jax.random.split(jax.random.PRNGKey(1))
    W_true = np.array([[0.7, -1.3, 0.25], [0.2, 0.9, -0.4]], np.float32)
    n, sigma = 2000, 0.05
    s = jax.random.uniform(k1, (n, 2), minval=-1, maxval=1)
    r = (
        np.asarray(s) @ W_true[:, :2].T
        + W_true[:, 2]
        + sigma * np.asarray(jax.random.normal(k2, (n, 2)))
    )
    vam = VM.vam_fit(s, r)
    np.testing.assert_allclose(vam.W, _numpy_lstsq(s, r), atol=1e-4)  # independent reference
    res = np.asarray(VM.vam_residual(vam, s, r))
    np.testing.assert_allclose(res, sigma, rtol=0.1)
    # Weight error at the estimation-noise level: sigma / sqrt(n var(s)) ~ 2e-3.
    assert np.max(np.abs(np.asarray(vam.W) - W_true)) < 5 * sigma / np.sqrt(n / 3)


def test_erg_on_joint_learns_the_opponent_map():
    s, r = VM.erg_sample(jax.random.PRNGKey(2), 128, lambda A: joint.equilibrium(PARAMS, A))
    A = np.asarray(r)
    assert A.min() >= 0 and A.max() <= 1
    np.testing.assert_allclose(s[:, 0], A.mean(1), atol=1e-6)  # K = mean tension
    vam = VM.vam_fit(s, r)
    ts = PARAMS.theta_span
    np.testing.assert_allclose(vam.W, [[1, 1 / (2 * ts), 0], [1, -1 / (2 * ts), 0]], atol=1e-4)
    # The learned map is the plant's exact inverse.
    K, th = jnp.array([0.2, 0.5, 0.7]), jnp.array([0.1, -0.3, 0.4])
    np.testing.assert_allclose(
        VM.vam_apply(vam, jnp.stack([K, th], -1)), joint.tensions_for(PARAMS, K, th), atol=1e-4
    )
    # With a noisy position readout the fit residual is the noise mapped to tensions.
    s2, r2 = VM.erg_sample(
        jax.random.PRNGKey(3), 2000, lambda A: joint.equilibrium(PARAMS, A), noise_std=0.01
    )
    res = np.asarray(VM.vam_residual(VM.vam_fit(s2, r2), s2, r2))
    assert np.all(res < 0.01 / (2 * ts) * 1.2) and np.all(res > 0.01 / (2 * ts) * 0.7)


def test_eq7_step_matches_hand_computation_and_optax():
    rng = np.random.default_rng(0)
    W0 = rng.normal(size=(2, 3)).astype(np.float32)
    s1, r1 = np.array([0.3, -0.5], np.float32), np.array([0.1, 0.9], np.float32)
    lr = 0.2
    st = np.append(s1, 1.0)
    expected = W0 + lr * np.outer(r1 - W0 @ st, st)  # Eq. 7, one Euler step
    v = VM.vam_step(VM.vam_from_weights(W0), s1, r1, lr)
    np.testing.assert_allclose(v.W, expected, atol=1e-6)
    # Same sequence of single and batch steps through optax.sgd on the squared error.
    S = rng.uniform(-1, 1, size=(30, 4, 2)).astype(np.float32)
    R = rng.uniform(0, 1, size=(30, 4, 2)).astype(np.float32)
    opt = VM.vam_optax(lr)
    va, vb = VM.vam_from_weights(W0), VM.vam_from_weights(W0)
    ostate = opt.init(vb.W)
    eq7 = jax.jit(VM.vam_step_unchecked)
    via_optax = jax.jit(functools.partial(VM.vam_step_optax, opt=opt))
    for k in range(30):
        s_k, r_k = (S[k, 0], R[k, 0]) if k % 2 else (S[k], R[k])
        va = eq7(va, s_k, r_k, lr)
        vb, ostate = via_optax(vb, opt_state=ostate, s=s_k, r=r_k)
    np.testing.assert_allclose(va.W, vb.W, atol=1e-5)
    assert int(va.status) == 0 and int(vb.status) == 0
    # vam_adapt (scan) is the same loop.
    vc = VM.vam_adapt(VM.vam_from_weights(W0), S[:, 0], R[:, 0], lr)
    vd = VM.vam_from_weights(W0)
    for k in range(30):
        vd = eq7(vd, S[k, 0], R[k, 0], lr)
    np.testing.assert_allclose(vc.W, vd.W, atol=1e-5)


def _reach_error(vam, plant_params, load=0.0, K=0.3):
    th = jnp.linspace(-0.3, 0.3, 7)
    A = VM.vam_apply(vam, jnp.stack([jnp.full_like(th, K), th], -1))
    return float(jnp.max(jnp.abs(joint.equilibrium(plant_params, A, load) - th)))


def test_eq7_reconverges_after_muscle_gain_change():
    vam = pipeline.learn_vam(jax.random.PRNGKey(4))
    weak = joint.with_gains(PARAMS, gain1=0.6)  # the agonist loses 40 % of its force
    before = _reach_error(vam, weak)
    s, r = VM.erg_sample(jax.random.PRNGKey(5), 1500, lambda A: joint.equilibrium(weak, A))
    adapted = VM.vam_adapt(vam, s, r, 0.3)
    # Weights converge to the new plant's exact inverse (affine again).
    Kg, thg = jnp.meshgrid(jnp.linspace(0.1, 0.9, 5), jnp.linspace(-0.5, 0.5, 5))
    sg = jnp.stack([Kg.ravel(), thg.ravel()], -1)
    ref = joint.tensions_for(weak, sg[:, 0], sg[:, 1])
    err0 = float(jnp.max(jnp.abs(VM.vam_apply(vam, sg) - ref)))
    err1 = float(jnp.max(jnp.abs(VM.vam_apply(adapted, sg) - ref)))
    assert err0 > 0.05 and err1 < 2e-3 * err0 / 0.05
    after = _reach_error(adapted, weak)
    assert before > 0.05 and after < before / 50
    assert int(adapted.status) == 0


def test_eq7_reconverges_under_external_load():
    vam = pipeline.learn_vam(jax.random.PRNGKey(4))
    load = 150.0  # N·mm, 3 N at the fingertip
    before = _reach_error(vam, PARAMS, load)
    s, r = VM.erg_sample(
        jax.random.PRNGKey(6),
        1500,
        lambda A: joint.equilibrium(PARAMS, A, load),
        K_range=(0.25, 0.35),
    )
    after = _reach_error(VM.vam_adapt(vam, s, r, 0.3), PARAMS, load)
    assert before > 0.02 and after < before / 10


def test_diverging_learning_rate_raises_or_flags():
    vam = VM.vam_from_weights(np.zeros((2, 3)))
    s, r = jnp.array([1.0, 1.5]), jnp.array([0.5, 0.5])  # |s~|^2 = 4.25: lr < 0.47
    with pytest.raises(StiffjaxInputError, match="diverges"):
        VM.vam_step(vam, s, r, 0.6)
    step = jax.jit(VM.vam_step_unchecked)
    v = step(vam, s, r, 0.6)
    assert int(v.status) & VM.STATUS_VAM_UNSTABLE
    assert np.all(np.isfinite(v.W))
    # Many clamped steps on varying pairs stay finite (Eq. 7 would blow up).
    S = jax.random.uniform(jax.random.PRNGKey(7), (200, 2), minval=-2, maxval=2)
    vv = jax.jit(VM.vam_adapt)(vam, S, S[:, ::-1], 50.0)
    assert np.all(np.isfinite(vv.W)) and int(vv.status) & VM.STATUS_VAM_UNSTABLE
    # Non-finite pair: skipped and flagged, never NaN weights.
    vn = step(vam, jnp.array([jnp.nan, 1.0]), r, 0.1)
    np.testing.assert_array_equal(vn.W, vam.W)
    assert int(vn.status) & STATUS_NONFINITE
    with pytest.raises(StiffjaxInputError):
        VM.vam_step(vam, jnp.array([jnp.nan, 1.0]), r, 0.1)
    # Optax path: a diverging step is caught by the finite check too.
    opt = VM.vam_optax(1e30)
    vo, _ = VM.vam_step_optax(
        VM.vam_from_weights(np.ones((2, 3)) * 1e10), opt, opt.init(vam.W), s, r
    )
    assert np.all(np.isfinite(vo.W))


def test_vam_fit_bad_input():
    with pytest.raises(StiffjaxInputError, match="at least"):
        VM.vam_fit(np.ones((2, 2)), np.ones((2, 2)))
    with pytest.raises(StiffjaxInputError, match="rank"):
        VM.vam_fit(np.ones((10, 2)), np.ones((10, 2)))
    with pytest.raises(StiffjaxInputError, match="non-finite"):
        VM.vam_fit(np.full((10, 2), np.nan), np.ones((10, 2)))
    with pytest.raises(StiffjaxInputError, match="K_range"):
        VM.erg_tensions(jax.random.PRNGKey(0), 4, (0.5, 1.5))


# ------------------------------------------------------------------- GO
def test_go_signal_shape():
    t = jnp.linspace(0, 2, 401)
    for A in (0.05, 0.2, 0.5):
        g = np.asarray(go.go_signal(t, A))
        assert g.min() >= 0 and g.max() < 1 and np.all(np.diff(g) >= 0)
        np.testing.assert_allclose(go.go_signal(A, A), 0.5, atol=1e-6)
    with pytest.raises(StiffjaxInputError):
        go.go_signal(t, 0.0)


def test_go_trajectory_reaches_target_monotone_and_faster_for_smaller_A():
    t = jnp.linspace(0, 3, 3001)
    start, target = jnp.array([0.2, 0.2]), jnp.array([0.31, 0.09])
    settle = []
    prev = None
    for A in (0.02, 0.05, 0.1, 0.25):
        traj = np.asarray(go.go_trajectory(t, start, target, A))
        # Independent reference: Euler integration of dA/dt = G(t)/A (A* - A).
        ref = np.empty_like(traj)
        a, dt = np.array(start), float(t[1] - t[0])
        for k, tk in enumerate(np.asarray(t)):
            ref[k] = a
            g = ((tk + dt / 2) / A) ** 2 / (1 + ((tk + dt / 2) / A) ** 2)
            a = a + dt * g / A * (np.asarray(target) - a)
        np.testing.assert_allclose(traj, ref, atol=2e-3)
        np.testing.assert_allclose(traj[-1], target, atol=1e-4)  # reaches the target
        prog = (traj - np.asarray(start)) / (np.asarray(target) - np.asarray(start))
        assert np.all(np.diff(prog, axis=0) >= -1e-7) and prog.max() <= 1 + 1e-6  # no overshoot
        i = np.argmax(np.all(np.abs(prog - 1) <= 0.02, axis=1))
        settle.append(float(t[i]))
        np.testing.assert_allclose(settle[-1], go.go_settle_time(A), rtol=0.02, atol=2e-3)
        if prev is not None:
            assert np.all(prog[1:, 0] <= prev[1:] + 1e-7)  # slower at every instant
        prev = prog[:, 0]
    assert np.all(np.diff(settle) > 0)


# ---------------------------------------------------------------- joint
def test_joint_factorises_position_and_stiffness():
    # Same tension difference, different co-contraction: same free equilibrium.
    for K in (0.2, 0.5, 0.7):
        A = jnp.array([K + 0.1, K - 0.1])
        np.testing.assert_allclose(joint.equilibrium(PARAMS, A), 0.2 * PARAMS.theta_span, rtol=1e-6)
    # Stiffness from the sum: measured as -dτ/dθ from the load response.
    for K in (0.2, 0.6):
        A = jnp.array([K, K])
        dth = joint.equilibrium(PARAMS, A, 10.0) - joint.equilibrium(PARAMS, A, 0.0)
        np.testing.assert_allclose(-10.0 / dth, PARAMS.k0 + 2 * K * PARAMS.k1, rtol=1e-4)


def test_simulate_settles_to_static_equilibrium_with_object():
    obj = laws.objects_from_params(laws.POWER, 10.0 / 4.0**1.8, 1.8)  # 10 N at 4 mm
    A = jnp.array([0.32, 0.08])
    dt, T = 5e-4, 1200
    traj = joint.simulate(PARAMS, jnp.tile(A, (T, 1)), dt, obj=obj, load=20.0)
    eq = float(joint.equilibrium(PARAMS, A, 20.0, obj))
    np.testing.assert_allclose(traj.theta[-1], eq, atol=1e-5)
    # Independent check of the equilibrium: torque balance with the law in NumPy.
    kap = PARAMS.k0 + PARAMS.k1 * 0.4
    tc = PARAMS.theta_span * 0.24
    F = 10.0 / 4.0**1.8 * (PARAMS.lever * eq) ** 1.8
    np.testing.assert_allclose(kap * (tc - eq), PARAMS.lever * F + 20.0, rtol=1e-4)
    np.testing.assert_allclose(traj.force[-1], F, rtol=1e-4)
    # At rest the muscle torque balances contact and load.
    np.testing.assert_allclose(
        joint.joint_torque(PARAMS, A[0], A[1], traj.theta[-1], traj.omega[-1]),
        PARAMS.lever * traj.force[-1] + 20.0,
        rtol=1e-3,
    )
    assert np.all(np.isfinite(traj.theta))


def test_K_range_checked():
    for bad in (0.0, 1.0, 1.2, -0.1, float("nan")):
        with pytest.raises(StiffjaxInputError, match="co-contraction"):
            joint.check_K(bad)
    Kc, st = jax.jit(joint.clip_K)(jnp.array([0.2, 1.5, -1.0, jnp.nan]))
    assert np.all(np.isfinite(Kc)) and np.all((Kc > 0) & (Kc < 1))
    np.testing.assert_array_equal(np.asarray(st) != 0, [False, True, True, True])


# ------------------------------------------------------------- pipeline
@pytest.fixture(scope="module")
def setup():
    tmap = pipeline.analytic_map()
    vam = pipeline.learn_vam(jax.random.PRNGKey(1))
    objs = laws.sample_objects(jax.random.PRNGKey(2), 16)
    jitted = jax.jit(functools.partial(pipeline.grasp_unchecked, t_end=0.8, go_A=0.08))

    def run(tmap, vam, objs, target_F, K, load=0.0, umbral=10.0):  # one compile per shape
        return jitted(tmap, vam, objs, target_F, K, load=load, umbral=umbral)

    return tmap, vam, objs, run


def test_pipeline_no_overshoot_and_consistent(setup):
    tmap, vam, objs, run = setup
    for K in (0.2, 0.5):
        out = run(tmap, vam, objs, 8.0, K)
        assert np.all(np.asarray(out.status) == 0)
        assert np.max(out.overshoot_F) < 1e-3 and np.max(out.overshoot_theta) < 1e-3
        assert np.all(np.isfinite(out.rel_error)) and np.all(out.settle_time < 0.8)
        # The loop ends at the static equilibrium of the target tensions with the object.
        eq = jax.vmap(lambda a, o: joint.equilibrium(PARAMS, a, 0.0, o))(out.A_target, objs)
        np.testing.assert_allclose(out.theta[:, -1], eq, atol=1e-4)
        np.testing.assert_allclose(out.F[:, -1], out.force, rtol=1e-6)
        np.testing.assert_allclose(out.A1[:, -1], out.A_target[:, 0], atol=1e-3)
        # The compliant joint does not add error on top of the estimator's.
        e_est = np.abs(np.asarray(out.force_at_estimate) - 8.0) / 8.0
        assert np.median(out.rel_error) <= np.median(e_est) + 1e-3


def test_pipeline_reaches_target_when_estimate_exact(setup):
    _, vam, objs, run = setup
    # The objects themselves trained the map: Δθ_T is exact up to row interpolation.
    cdF, cdt = laws.learning_curves(objs, 10.0, 64)
    tmap = learn_map(cdF, cdt, rows=64, capacity=16, dF_max=10.0)  # same shapes: no recompile
    for K in (0.2, 0.5):
        out = run(tmap, vam, objs, 8.0, K)
        assert np.max(out.rel_error) < 0.01, np.asarray(out.rel_error)


def test_pipeline_external_load(setup):
    tmap, vam, objs, run = setup
    free = run(tmap, vam, objs, 8.0, 0.2)
    errs = {}
    for K in (0.2, 0.5):
        out = run(tmap, vam, objs, 8.0, K, load=100.0)
        assert np.all(np.isfinite(out.force))
        errs[K] = np.asarray(out.force) - np.asarray(run(tmap, vam, objs, 8.0, K).force)
        assert np.all(errs[K] < 0)  # the load pulls the finger off the object
    # A stiffer joint (larger K) loses less force to the same load.
    assert np.all(np.abs(errs[0.5]) < np.abs(errs[0.2]))
    # Eq. 7 on loaded ERG data at the operating K restores the unloaded result.
    s, r = VM.erg_sample(
        jax.random.PRNGKey(9),
        800,
        lambda A: joint.equilibrium(PARAMS, A, 100.0),
        K_range=(0.15, 0.25),
    )
    adapted = VM.vam_adapt(vam, s, r, 0.3)
    out = run(tmap, adapted, objs, 8.0, 0.2, load=100.0)
    np.testing.assert_allclose(out.force, free.force, rtol=0.02)


def test_pipeline_bad_input(setup):
    tmap, vam, objs, run = setup
    with pytest.raises(StiffjaxInputError, match="co-contraction"):
        pipeline.grasp(tmap, vam, objs, 8.0, 1.2)
    with pytest.raises(StiffjaxInputError, match="cannot be reached"):
        pipeline.grasp(tmap, vam, objs, 8.0, 0.02)  # muscles saturate at ~1.5 N
    with pytest.raises(StiffjaxInputError, match="learned force range"):
        pipeline.grasp(tmap, vam, objs, 50.0, 0.5)
    with pytest.raises(StiffjaxInputError, match="positive"):
        pipeline.grasp(tmap, vam, objs, -1.0, 0.5)
    # Under jit: flags, finite numbers, never NaN.
    out = run(tmap, vam, objs, 8.0, 0.02)
    assert np.all(np.asarray(out.status) & joint.STATUS_UNREACHABLE)
    assert np.all(np.isfinite(out.force)) and np.all(np.isfinite(out.theta))
    assert np.all(out.A_target >= 0) and np.all(out.A_target <= 1)
    out = run(tmap, vam, objs, 8.0, 1.5)
    assert np.all(np.asarray(out.status) & joint.STATUS_K_RANGE) and np.all(np.isfinite(out.force))
    out = run(tmap, vam, objs, jnp.nan, 0.2)
    assert np.all(np.asarray(out.status) & STATUS_NONFINITE) and np.all(np.isfinite(out.theta))


def test_pipeline_learns_novel_objects_the_papers_way(setup):
    """DP > U: the object is pressed through the range, added, then grasped from its own
    column; U = 0 learns every object, a huge U none, and learn_novel=False keeps the map."""
    tmap, vam, objs, run = setup
    n0 = int(tmap.size)
    every = run(tmap, vam, objs, 8.0, 0.2, umbral=0.0)
    none = run(tmap, vam, objs, 8.0, 0.2, umbral=1e9)
    assert np.all(np.asarray(every.learned)) and not np.any(np.asarray(none.learned))
    np.testing.assert_array_equal(np.asarray(every.map_size), n0 + 1 + np.arange(16))
    np.testing.assert_array_equal(np.asarray(every.presses), 2)
    np.testing.assert_array_equal(np.asarray(none.presses), 1)
    assert int(every.tmap.size) == n0 + 16 and int(none.tmap.size) == n0
    # a learned object is grasped from its own press: at the sensor-free press's accuracy
    e_own = np.abs(np.asarray(every.force_at_estimate) - 8.0) / 8.0
    e_map = np.abs(np.asarray(none.force_at_estimate) - 8.0) / 8.0
    assert np.max(e_own) < 0.01 < np.max(e_map)
    assert np.median(every.rel_error) < np.median(none.rel_error)
    # the same object twice: learned the first time, known the second (its 32-point press,
    # resampled onto the rows, puts its own samples up to ~11 % of the gap off its column)
    twice = jax.tree_util.tree_map(lambda x: jnp.concatenate([x[:8], x[:8]]), objs)
    rep = run(tmap, vam, twice, 8.0, 0.2, umbral=20.0)
    assert np.asarray(rep.learned)[:8].sum() > 0 and not np.asarray(rep.learned)[8:].any()
    two = jax.tree_util.tree_map(lambda x: x[:2], objs)
    kept = pipeline.grasp(tmap, vam, two, 8.0, 0.2, umbral=0.0, learn_novel=False, t_end=0.2)
    assert np.all(np.asarray(kept.novel)) and not np.any(np.asarray(kept.learned))
    assert int(kept.tmap.size) == n0

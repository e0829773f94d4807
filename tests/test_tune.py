"""stiffjax.tune: relaxed path vs hard path, gradients vs finite differences, tuning beats the
paper's rule.  The study's own run is tests/sweeps/test_tuning_study.py (one xdist group with
this file: the same compiled helpers)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import stiffjax as sj
from stiffjax import laws, tune
from sweeps import rigs, tuning_study

SENSOR = sj.SensorModel(
    noise_std=0.01, resolution=0.005, saturation=25.0
)  # the sweep's default sensor
SMOOTH_SENSOR = sj.SensorModel(
    noise_std=0.01, resolution=0.0, saturation=25.0
)  # no rounding: FD-able
N_OBJ = tuning_study.QUICK["objects"]


@pytest.fixture(scope="module")
def setup():
    # The study's jitted helpers with the shapes of its --quick run (test_tuning_study.py): one
    # compile serves both.
    plat = rigs.load_rig("analytic")
    tobj = laws.training_objects(8)
    cdF, cdt = plat.learning_curves(tobj, 10.0, 32, SENSOR, jax.random.PRNGKey(1))
    tmap = tuning_study._learn_map(cdF, cdt, rows=tuning_study.QUICK["rows"], capacity=8)
    policy = tuning_study._fit_policy(cdF, cdt, 3)
    objs = plat.make_objects(jax.random.PRNGKey(2), N_OBJ, ("power", "exponential"))
    targets = tuning_study._targets(jax.random.PRNGKey(3), N_OBJ, 1.0, 9.5)
    truth = jax.jit(laws.ground_truth)(objs, targets)
    problem = tune.make_problem(
        tmap,
        objs,
        targets,
        policy.r_max,
        sensor=SENSOR,
        points=32,
        key=jax.random.PRNGKey(4),
        presses=None,
        truth=truth,
    )
    return tmap, policy, problem, tune.params_from_policy(policy, 50.0)


# ------------------------------------------------- relaxed -> hard at T -> 0
def test_relaxations_tend_to_the_hard_path(setup):
    tmap, policy, problem, _ = setup
    cold = tune.Relax(1e-5, 1e-5, 1e-5, 1e-5, 1e-5)
    x = jnp.linspace(-3.0, 9.0, 50)
    np.testing.assert_allclose(tune.soft_clip(x, 0.5, 4.0, 1e-4), np.clip(x, 0.5, 4.0), atol=2e-4)
    dF, dth = jnp.linspace(0.05, 9.0, 40), jnp.full(40, 1.0)  # slopes on both sides of R_max / 2
    np.testing.assert_allclose(
        tune.relaxed_next_step(policy, dF, dth, cold),
        sj.next_step(policy, dF, dth),
        rtol=1e-3,
        atol=1e-4,
    )
    z = jnp.linspace(0.1, 5.0, 30)
    np.testing.assert_allclose(
        tune.smooth_signed_error(3.0, z, 1e-6), sj.signed_error(3.0, z), atol=1e-3
    )
    # Whole estimator: softmin + sigmoid at tiny temperature == argmin + DP > U.
    sdF, sdt = rigs.load_rig("analytic").samples(
        problem.objs, "position", 3, policy, None, SENSOR, jax.random.PRNGKey(5)
    )
    both = jax.jit(
        lambda a, b, t: (
            tune.relaxed_estimate(tmap, a, b, t, 50.0, cold),
            sj.estimate_unchecked(tmap, a, b, t, 50.0),
        )
    )
    soft, hard = jax.vmap(both)(sdF, sdt, problem.target_dF)
    np.testing.assert_allclose(soft.dtheta, hard.dtheta, rtol=2e-3, atol=2e-3)
    np.testing.assert_allclose(soft.dp, hard.dp, rtol=2e-3, atol=2e-3)
    np.testing.assert_array_equal(soft.p_novel > 0.5, hard.novel)
    np.testing.assert_array_equal(jnp.argmax(soft.weights, axis=1), hard.column)


def test_relaxed_sampling_matches_hard_sampling_forward(setup):
    _, policy, problem, _ = setup
    cold = tune.Relax(1e-6, 1e-6, 1e-6, 1e-6, 1e-6)
    obj = jax.tree_util.tree_map(lambda a: a[0], problem.objs)
    k = jax.random.PRNGKey(6)
    hard = sj.sample_position(
        policy, lambda kk, d: sj.read_force(SENSOR, kk, laws.force(obj, d)), 3, k
    )
    soft = tune.relaxed_sample_position(
        policy, lambda kk, d: tune.relaxed_read_force(SENSOR, kk, laws.force(obj, d)), 3, k, cold
    )
    np.testing.assert_allclose(soft[1], hard[1], rtol=1e-4)
    np.testing.assert_allclose(soft[0], hard[0], atol=6e-3)  # one quantum of the sensor at most


def test_soft_clip_and_straight_through_keep_gradients(setup):
    _, policy, _, _ = setup
    # A step far above max_step: the hard clip has zero gradient, the soft one does not.
    big = policy._replace(coeffs=policy.coeffs.at[0].set(20.0))
    g_hard = jax.grad(lambda c: sj.next_step(big._replace(coeffs=c), 0.1, 1.0))(big.coeffs)
    g_soft = jax.grad(
        lambda c: tune.relaxed_next_step(big._replace(coeffs=c), 0.1, 1.0, tune.Relax())
    )(big.coeffs)
    assert np.all(np.asarray(g_hard) == 0) and np.abs(g_soft[0]) > 1e-6
    # Quantised reading: rounding kills the gradient, straight-through passes it.
    k = jax.random.PRNGKey(0)
    assert float(jax.grad(lambda f: sj.read_force(SENSOR, k, f))(3.0)) == 0.0
    assert float(jax.grad(lambda f: tune.relaxed_read_force(SENSOR, k, f))(3.0)) == pytest.approx(
        1.0
    )
    assert float(tune.relaxed_read_force(SENSOR, k, 3.0)) == pytest.approx(
        float(sj.read_force(SENSOR, k, 3.0))
    )


# ------------------------------------------------- gradients vs finite differences
def test_relaxed_objective_gradient_matches_central_differences(setup):
    _, _, problem, p0 = setup
    with jax.enable_x64(True):
        f64 = lambda t: jax.tree_util.tree_map(
            lambda a: (
                jnp.asarray(a, jnp.float64)
                if jnp.issubdtype(jnp.asarray(a).dtype, jnp.floating)
                else a
            ),
            t,
        )
        prob, p = f64(problem), f64(p0)
        sub = jax.tree_util.tree_map(lambda a: a[:12], prob._replace(tmap=None, r_max=None))
        prob = sub._replace(tmap=prob.tmap, r_max=prob.r_max)
        relax = tune.Relax(0.1, 0.2, 0.05, 0.05, 0.05)
        key = jax.random.PRNGKey(7)
        vg = jax.jit(
            jax.value_and_grad(
                lambda q: tune.relaxed_objective(
                    q, prob, key, relax, penalty=0.05, sensor=SMOOTH_SENSOR
                )[0]
            )
        )
        f = lambda q: vg(q)[0]
        g = vg(p)[1]
        leaves, tree = jax.tree_util.tree_flatten(p)
        flat_g = np.concatenate([np.ravel(x) for x in jax.tree_util.tree_leaves(g)])
        sizes = [np.size(x) for x in leaves]
        assert np.all(np.isfinite(flat_g)) and np.linalg.norm(flat_g) > 1e-4
        rng = np.random.default_rng(0)
        dirs = list(np.eye(flat_g.size)) + [rng.normal(size=flat_g.size) for _ in range(3)]
        h = 1e-6
        for v in dirs:
            parts = np.split(v, np.cumsum(sizes)[:-1])
            step = lambda s: jax.tree_util.tree_unflatten(
                tree,
                [
                    jnp.asarray(x + s * d.reshape(np.shape(x)), jnp.float64)
                    for x, d in zip(leaves, parts)
                ],
            )
            fd = (float(f(step(h))) - float(f(step(-h)))) / (2 * h)
            ad = float(flat_g @ v)
            assert fd == pytest.approx(ad, rel=1e-4, abs=1e-7), (v, fd, ad)


# ------------------------------------------------- tuning
def test_tuned_beats_paper_on_training_set(setup):
    _, policy, problem, p0 = setup
    key = jax.random.PRNGKey(8)
    # Same call (and compile) as the sweep's --quick run.
    res = tuning_study.tune_jit(
        p0,
        problem,
        key,
        steps=tuning_study.QUICK["steps"],
        learning_rate=0.02,
        relax=tune.Relax(),
        anneal=0.25,
        n=3,
        order=2,
        penalty=0.05,
        range_penalty=1.0,
        sensor=SENSOR,
        tune_umbral=True,
    )
    assert res.loss.shape == (tuning_study.QUICK["steps"],) and np.all(np.isfinite(res.loss))
    assert float(np.mean(res.loss[-10:])) < 0.95 * float(np.mean(res.loss[:3]))
    hard = lambda p: tuning_study.hard_jit(
        p,
        problem,
        jax.random.PRNGKey(9),
        penalty=0.05,
        range_penalty=1.0,
        n=3,
        order=2,
        sensor=SENSOR,
    )
    (l_paper, paper), (l_tuned, tuned) = hard(p0), hard(res.params)
    # The hard (argmin, DP > U) estimator with the learned parameters, on the training objects.
    assert float(l_tuned) < 0.95 * float(l_paper)
    assert float(np.mean(tuned.final_error)) < float(np.mean(paper.final_error)) or float(
        np.mean(tuned.p_novel)
    ) < float(np.mean(paper.p_novel))
    # The learned policy is a valid hard Eq. 1 policy the rest of stiffjax takes.
    pol = tune.policy_from_params(res.params, policy.r_max)
    assert isinstance(pol, sj.PositionPolicy) and float(pol.min_step) < float(pol.max_step)
    # Paper params round-trip to the hand-fitted policy.
    back = tune.policy_from_params(p0, policy.r_max)
    for a, b in zip(back, policy):
        np.testing.assert_allclose(a, b, rtol=1e-5)
    assert float(tune.umbral_of(p0)) == pytest.approx(50.0)


def test_bad_input_raises(setup):
    tmap, policy, problem, p0 = setup
    key = jax.random.PRNGKey(0)
    with pytest.raises(sj.StiffjaxInputError, match="column_temp"):
        tune.check_relax(tune.Relax(column_temp=0.0))
    with pytest.raises(sj.StiffjaxInputError, match="novelty_temp"):
        tune.tune(p0, problem, key, steps=5, relax=tune.Relax(novelty_temp=-1.0))
    with pytest.raises(sj.StiffjaxInputError, match="steps"):
        tune.tune(p0, problem, key, steps=0)
    with pytest.raises(sj.StiffjaxInputError, match="learning_rate"):
        tune.tune(p0, problem, key, steps=5, learning_rate=0.0)
    with pytest.raises(sj.StiffjaxInputError, match="anneal"):
        tune.tune(p0, problem, key, steps=5, anneal=1.5)
    with pytest.raises(sj.StiffjaxInputError, match="samples"):
        tune.tune(p0, problem, key, steps=5, n=1)
    with pytest.raises(sj.StiffjaxInputError, match="penalty"):
        tune.tune(p0, problem, key, steps=5, penalty=-0.1)
    with pytest.raises(sj.StiffjaxInputError, match="umbral"):
        tune.params_from_policy(policy, 0.0)
    with pytest.raises(sj.StiffjaxInputError, match="target_dF"):
        tune.make_problem(tmap, problem.objs, problem.target_dF[:3], policy.r_max)
    with pytest.raises(sj.StiffjaxInputError, match="target_dF"):
        tune.make_problem(tmap, problem.objs, -problem.target_dF, policy.r_max)

"""sims.program: the batch program (specs of what it compiles for, the jobs' keys, the shared
inputs of any policy) and its calls: batched against unbatched, padded and split calls of one
compiled shape, a reordered batch of pin beds."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import sims
import stiffjax as sj
from sims import program
from stiffjax.sensor import IDEAL, SensorModel

from .support import FC, N, take


def test_program_specs_match_the_jobs_and_shared_inputs_run_builds():
    """sims.program.precompile compiles for job_spec/shared_spec: they must be what
    make_jobs/make_shared give."""

    def spec(tree):
        return jax.tree_util.tree_map(lambda x: (np.shape(x), jnp.result_type(x)), tree)

    objs = sims.make_objects(jax.random.PRNGKey(0), 5)
    jobs = program.make_jobs(
        objs, jax.random.PRNGKey(1), levels=np.ones(3), truth=np.ones(2), n_pos=3
    )
    jobs = jax.tree_util.tree_map(program._host, jobs)  # what run() hands the program
    assert spec(jobs) == spec(program.job_spec(5))
    # a policy as fit_position_policy returns one (3 coefficients), in float64 fields: make_shared
    # pads the coefficients to N_POS and casts every field to float32
    policy = sj.PositionPolicy(
        coeffs=np.array([0.1, 0.5, -0.02]), r_max=4.0, r0=0.3, first_step=0.5, min_step=0.05,
        max_step=3.0,
    )  # fmt: skip
    for p in (None, policy):
        assert spec(program.make_shared(p, SensorModel(), FC)) == spec(program.shared_spec())


@pytest.mark.parametrize("n", [1, 5, 4096, 70000])
def test_job_keys_are_the_split_of_n_whatever_size_computes_them(n):
    """make_jobs splits at a bucketed size (fewer compiles): the keys must be jax.random.split(key,
    n)."""
    key = jax.random.PRNGKey(11)
    np.testing.assert_array_equal(program._split(key, n), np.asarray(jax.random.split(key, n)))
    typed = jax.random.key(11)
    np.testing.assert_array_equal(
        jax.random.key_data(program._split(typed, 3)),
        jax.random.key_data(jax.random.split(typed, 3)),
    )


def test_policies_of_any_degree_share_one_program_shape_and_value(law_curves):
    cdF, cdt = law_curves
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


def test_batched_equals_unbatched_and_keys_are_deterministic(gripper, law_objs):
    plat = gripper
    noisy = SensorModel()
    a = sims.acquire_samples(
        plat, law_objs, mode="force", n=3, sensor=noisy, key=jax.random.PRNGKey(7)
    )
    b = sims.acquire_samples(
        plat, law_objs, mode="force", n=3, sensor=noisy, key=jax.random.PRNGKey(7)
    )
    c = sims.acquire_samples(
        plat, law_objs, mode="force", n=3, sensor=noisy, key=jax.random.PRNGKey(8)
    )
    np.testing.assert_array_equal(a[1], b[1])
    assert not np.array_equal(a[1], c[1])
    # one object alone gives what it gives inside the batch: its call pads it with copies of
    # itself (batch=N, the fixtures' program), so no other object is in its call
    i = 3
    single = program.run(
        plat,
        program.make_jobs(
            take(law_objs, slice(i, i + 1)), jax.random.PRNGKey(0), levels=[2.0, 5.0]
        ),
        program.make_shared(None, IDEAL, FC),
        batch=N,
    )
    batch = program.run(
        plat,
        program.make_jobs(law_objs, jax.random.PRNGKey(0), levels=[2.0, 5.0]),
        program.make_shared(None, IDEAL, FC),
    )
    np.testing.assert_allclose(
        np.asarray(single.levels_dtheta)[0, :2], np.asarray(batch.levels_dtheta)[i, :2], rtol=1e-5
    )
    k = jax.random.PRNGKey(11)
    o1, o2 = sims.make_objects(k, 5), sims.make_objects(k, 5)
    for x, y in zip(o1, o2):
        np.testing.assert_array_equal(x, y)


def test_fixed_call_shape_pads_and_splits_without_recompiling(gripper, law_objs):
    """batch=N runs every request through the N-object program (the fixtures'
    shape): a smaller request is padded, a larger one split into calls, no
    new press program is compiled and every object's result is unchanged
    (bit for bit on CPU; the tolerance is float32 rounding)."""
    plat = gripper
    cdF, cdt = sims.learning_curves(
        plat, law_objs, max_force=10.0, points=32, sensor=IDEAL
    )  # compiles shape N
    dth = cdt[:, 15]
    ref = sims.reach(plat, law_objs, dth)
    idx = np.array([5, 0, 3, 1, 4, 2, 0, 5, 3])  # 9 requests: two calls of N
    built = []

    def on_compile(event, secs, **kw):
        if event == "/jax/core/compile/backend_compile_duration":
            built.append(kw.get("fun_name"))

    jax.monitoring.register_event_duration_secs_listener(on_compile)
    try:
        big = sims.reach(
            plat, jax.tree_util.tree_map(lambda x: x[idx], law_objs), dth[idx], batch=N
        )
        sub = jax.tree_util.tree_map(lambda x: x[idx[:2]], law_objs)  # 2 requests: one padded call
        small = sims.learning_curves(plat, sub, max_force=10.0, points=32, sensor=IDEAL, batch=N)
    finally:
        jax.monitoring.unregister_event_duration_listener(on_compile)
    # (the press program is jit(run); jit(call) when it runs from its stored trace)
    assert not {"jit(run)", "jit(call)"} & set(built), built
    np.testing.assert_allclose(big, ref[idx], rtol=1e-6)
    np.testing.assert_allclose(small[1], cdt[idx[:2]], rtol=1e-6)


def test_reordered_batch_gives_each_object_its_own_curve(phys_plat, beds, pressed):
    rev = jax.tree_util.tree_map(lambda x: np.asarray(x)[::-1], beds)
    _, cdt = sims.learning_curves(phys_plat, rev, 10.0, 32, sensor=IDEAL, batch=N)
    np.testing.assert_allclose(cdt[::-1], pressed["cdt"], rtol=1e-5, atol=1e-6)

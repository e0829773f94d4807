"""The analytic closed loop (stiffjax.pipeline): no overshoot, the target reached from an exact
estimate, an external load and Eq. 7 against it, bad input, the paper's rule for novel objects,
and the options given as one pytree argument."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from stiffjax import joint, laws, pipeline
from stiffjax import vam as VM
from stiffjax.grasp_options import GraspOptions
from stiffjax.status import Status
from stiffjax.topomap import learn_map
from stiffjax.validate import StiffjaxInputError

PARAMS = joint.JointParams()


@pytest.fixture(scope="module")
def setup():
    tmap = pipeline.analytic_map()
    vam = pipeline.learn_vam(jax.random.PRNGKey(1))
    objs = laws.sample_objects(jax.random.PRNGKey(2), 16)
    jitted = jax.jit(pipeline.grasp_unchecked)  # the options are an argument (a pytree)
    opts = GraspOptions(t_end=0.8, go_A=0.08)

    def run(tmap, vam, objs, target_F, K, load=0.0, umbral=10.0):  # one compile per shape
        return jitted(tmap, vam, objs, target_F, K, opts.replace(load=load, umbral=umbral))

    run.jitted, run.opts = jitted, opts
    return tmap, vam, objs, run


def test_options_argument_equals_option_keywords_and_shares_one_program(setup):
    """A new load or U is a new leaf value, not a new program; option fields given as keywords
    (bound static by functools.partial, as sweeps do) give the same grasp."""
    tmap, vam, objs, run = setup
    a = run.jitted(tmap, vam, objs, 8.0, 0.2, run.opts.replace(load=50.0))
    n = run.jitted._cache_size()
    b = run.jitted(tmap, vam, objs, 8.0, 0.2, run.opts.replace(load=0.0))
    run.jitted(tmap, vam, objs, 8.0, 0.2, run.opts.replace(umbral=30.0))
    assert run.jitted._cache_size() == n
    kw = jax.jit(functools.partial(pipeline.grasp_unchecked, t_end=0.8, go_A=0.08, load=50.0))
    c = kw(tmap, vam, objs, 8.0, 0.2)
    np.testing.assert_allclose(a.force, c.force, rtol=1e-5)
    np.testing.assert_allclose(a.theta, c.theta, rtol=1e-5, atol=1e-7)
    assert np.all(np.asarray(a.force) < np.asarray(b.force))  # the load pulls the finger off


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
    assert np.all(np.asarray(out.status) & Status.UNREACHABLE)
    assert np.all(np.isfinite(out.force)) and np.all(np.isfinite(out.theta))
    assert np.all(out.A_target >= 0) and np.all(out.A_target <= 1)
    out = run(tmap, vam, objs, 8.0, 1.5)
    assert np.all(np.asarray(out.status) & Status.K_RANGE) and np.all(np.isfinite(out.force))
    out = run(tmap, vam, objs, jnp.nan, 0.2)
    assert np.all(np.asarray(out.status) & Status.NONFINITE) and np.all(np.isfinite(out.theta))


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

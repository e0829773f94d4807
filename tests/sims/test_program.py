"""sims.program: the batch program's inputs (specs of what it compiles for, the jobs' keys)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import sims
import stiffjax as sj
from sims import program
from stiffjax.sensor import SensorModel

FC = 0.05  # platforms' default contact force F_0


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

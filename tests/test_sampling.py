"""Samples acquisition (stiffjax.sampling, Eqs. 1-2, Fig. 4): the force-control levels by hand and
their refusals; Eq. 1's steps and the position-control scan on hand-made springs and policies; the
ideal positions of linear presses; a policy fitted on the training presses spreads the samples."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import stiffjax as sj
from stiffjax import laws
from stiffjax.sampling import ideal_positions

from . import training
from .training import F_MAX


@pytest.fixture(scope="module")
def train():
    return training.training()


def test_force_levels_by_hand():
    np.testing.assert_allclose(sj.force_levels(10.0, 3), [5 / 3, 10 / 3, 5.0], rtol=1e-6)
    np.testing.assert_allclose(sj.force_levels(8.0, 4, span=1.0), [2.0, 4.0, 6.0, 8.0], rtol=1e-6)


@pytest.mark.parametrize(
    "args, match",
    [
        ((10.0, 0), r"n \(number of samples\) must be an integer count >= 1, got 0"),
        ((10.0, 3.0), r"must be an integer count >= 1, got 3.0"),
        ((10.0, True), "got the bool True"),
        ((-10.0, 3), "dF_max must be finite and > 0"),
        ((10.0, 3, 0.0), "span must be finite and > 0"),
    ],
)
def test_force_levels_refuses_empty_or_negative_levels(args, match):
    with pytest.raises(sj.StiffjaxInputError, match=match):
        sj.force_levels(*args)


def _policy(coeffs, r_max=100.0, r0=0.2, first_step=1.0, min_step=0.1, max_step=2.0):
    f = lambda v: jnp.asarray(v, jnp.float32)
    return sj.PositionPolicy(f(coeffs), f(r_max), f(r0), f(first_step), f(min_step), f(max_step))


def test_position_samples_of_linear_springs_by_hand():
    """Eq. 1 with a constant polynomial (step 0.5) below R_max / 2 = 50, R_0 = 0.2 above; Eq. 2's
    slope of a linear spring is its stiffness."""
    pol = _policy([0.5])
    spring = lambda k: lambda key, dtheta: k * dtheta
    dF, dt = sj.sample_position(pol, spring(2.0), 3, jax.random.PRNGKey(0))
    np.testing.assert_allclose(dt, [1.0, 1.5, 2.0], rtol=1e-6)
    np.testing.assert_allclose(dF, [2.0, 3.0, 4.0], rtol=1e-6)
    dF, dt = sj.sample_position(pol, spring(80.0), 3, jax.random.PRNGKey(0))  # R = 80 > 50
    np.testing.assert_allclose(dt, [1.0, 1.2, 1.4], rtol=1e-6)
    # a step beyond the range seen in training is clipped to it: 0.02 + 0.05 R, R = 3
    np.testing.assert_allclose(sj.next_step(_policy([0.02, 5.0]), 3.0, 1.0), 0.17, rtol=1e-5)
    np.testing.assert_allclose(sj.next_step(_policy([0.02, 500.0]), 3.0, 1.0), 2.0, rtol=1e-6)
    np.testing.assert_allclose(sj.next_step(_policy([0.0, 1.0]), 0.1, 1.0), 0.1, rtol=1e-6)


def test_ideal_positions_of_linear_presses():
    d = np.linspace(0.0, 5.0, 11)
    k = np.array([1.0, 2.0, 4.0])
    levels = np.array([1.0, 2.5, 4.0])
    got = ideal_positions(k[:, None] * d, np.broadcast_to(d, (3, 11)), levels)
    np.testing.assert_allclose(got, levels[None, :] / k[:, None], rtol=1e-6)


def test_position_policy_spreads_samples(train):
    _, cdF, cdt = train
    pol = sj.fit_position_policy(cdF, cdt, 3)
    objs = laws.sample_objects(jax.random.PRNGKey(4), 200)
    pdF, pdt = laws.position_samples(objs, pol, 3)
    pdF, pdt = np.asarray(pdF), np.asarray(pdt)
    assert np.all(np.diff(pdt, axis=1) > 0) and np.all(np.diff(pdF, axis=1) > 0)
    # the three samples of a typical object climb through the force range
    med = np.median(pdF, axis=0)
    assert med[0] < 0.25 * F_MAX and 0.25 * F_MAX < med[2] <= F_MAX

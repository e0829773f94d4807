"""sims.finger_control: the muscle model of the MJX finger (MJX_PARAMS) and its limits."""

import jax.numpy as jnp
import numpy as np

from sims import force_channel as FCH
from sims.finger_control import MJX_PARAMS
from stiffjax import joint


def test_max_force_matches_muscle_limits():
    # θ_c at most 2 θ_s min(K, 1-K); κ(K) = k0 + 2 k1 K; lever 100 mm at θ = 0.
    K = np.array([0.1, 0.2, 0.5, 0.8])
    p = MJX_PARAMS
    ref = 2 * p.theta_span * np.minimum(K, 1 - K) * (p.k0 + 2 * p.k1 * K) / 100.0
    lever = FCH.GEOMETRIC_CHANNEL.c0
    np.testing.assert_allclose(joint.max_force(p, jnp.asarray(K), lever=lever), ref, rtol=1e-6)
    np.testing.assert_allclose(np.asarray(joint.stiffness_at(p, 0.2)), 12000.0)

"""The opponent-muscle joint (stiffjax.joint): position and stiffness factorised, settling to
the static equilibrium with an object, the co-contraction range."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from stiffjax import joint, laws
from stiffjax.validate import StiffjaxInputError

PARAMS = joint.JointParams()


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

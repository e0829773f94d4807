"""The GO signal (stiffjax.go): its shape, and trajectories that reach the target monotonically,
faster for a smaller A."""

import jax.numpy as jnp
import numpy as np
import pytest

from stiffjax import go
from stiffjax.validate import StiffjaxInputError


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

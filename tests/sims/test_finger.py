"""sims.finger: the opponent-muscle finger driven by its two tensions (open-loop rollouts), against
the static torque balance about its hinge and its tendons' geometry."""

import jax
import numpy as np
import pytest

import sims

from .support import TIP, N


def test_finger_tension_rollout_torque_balance_and_cocontraction(finger, law_objs):
    f = finger
    steps = 800
    a = np.zeros((N, steps, 2), np.float32)
    a[:, :, 0] = 40.0 + 5.0  # agonist: 0.4 N·m of net torque
    a[:, :, 1] = 5.0
    a2 = a + 20.0  # co-contraction: same net torque
    # one rollout of both: the objects twice, under a and under a2 (one compile)
    twice = jax.tree_util.tree_map(lambda x: np.concatenate([x, x]), law_objs)
    both = sims.finger_rollout(f, twice, np.concatenate([a, a2]))
    obs = jax.tree_util.tree_map(lambda x: np.asarray(x)[:N], both)
    obs2 = jax.tree_util.tree_map(lambda x: np.asarray(x)[N:], both)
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
        sims.finger_rollout(f, law_objs, np.zeros((N, steps, 3)))

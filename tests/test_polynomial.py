"""Fixed-shape least-squares polynomials (stiffjax.polynomial, Eqs. 1 and 5) against numpy.polyfit:
every order, weights, degenerate abscissae."""

import jax.numpy as jnp
import numpy as np
import pytest

from stiffjax.polynomial import polyfit, polyval


@pytest.mark.parametrize("order", [1, 2, 3, 4])
def test_polyfit_matches_numpy(order):
    rng = np.random.default_rng(order)
    x = np.sort(rng.uniform(0.5, 9.0, 6))
    y = rng.normal(size=6)
    ours = polyfit(jnp.asarray(x, jnp.float32), jnp.asarray(y, jnp.float32), order)
    ref = np.polyfit(x, y, order - 1)[::-1]
    xs = np.linspace(0, 10, 7)
    np.testing.assert_allclose(polyval(ours, xs), np.polyval(ref[::-1], xs), rtol=2e-3, atol=2e-3)


def test_polyfit_degenerate_abscissae_no_nan():
    c = polyfit(jnp.array([2.0, 2.0, 2.0]), jnp.array([1.0, 2.0, 3.0]), 2)
    assert np.all(np.isfinite(c))
    np.testing.assert_allclose(polyval(c, 5.0), 2.0, rtol=1e-6)


def test_weighted_polyfit_matches_numpy_and_zero_weight_drops_a_sample():
    rng = np.random.default_rng(5)
    x = np.sort(rng.uniform(0.5, 9.0, 7))
    y = rng.normal(size=7)
    w = rng.uniform(0.2, 3.0, 7)
    w[2] = 0.0
    xs = np.linspace(0, 10, 5)
    for order in (2, 3):
        ours = polyfit(jnp.asarray(x, jnp.float32), jnp.asarray(y, jnp.float32), order, w)
        # numpy weighs the residuals (w_i r_i)²: ours weighs r_i², so numpy's w is sqrt(ours)
        ref = np.polyfit(x, y, order - 1, w=np.sqrt(w))
        np.testing.assert_allclose(polyval(ours, xs), np.polyval(ref, xs), rtol=2e-3, atol=2e-3)
        keep = np.arange(7) != 2
        dropped = np.polyfit(x[keep], y[keep], order - 1, w=np.sqrt(w[keep]))
        np.testing.assert_allclose(ref, dropped, rtol=1e-9, atol=1e-12)


def test_polyval_evaluates_a_batch_of_coefficients_at_their_own_points():
    c = np.array([[1.0, -2.0, 0.5], [0.0, 1.0, 0.0], [3.0, 0.0, -1.0]], np.float32)  # b_0 first
    x = np.array([3.0, -1.5, 2.0], np.float32)
    ref = [np.polyval(c[i, ::-1], x[i]) for i in range(3)]  # (numpy: highest power first)
    np.testing.assert_allclose(polyval(jnp.asarray(c), jnp.asarray(x)), ref, rtol=1e-6)

"""The tactile sensor model (stiffjax.sensor): bad concrete values refused by every function that
takes a sensor, a plain pytree JAX can rebuild; readings of an explicit key against their noise
statistics, quantisation and saturation by hand, the one-sigma floor against measured readings."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import stiffjax as sj
from stiffjax import laws
from stiffjax.sensor import IDEAL, sensor_floor

F_MAX = 10.0


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(noise_std=-0.01), r"sensor.noise_std must be a finite value >= 0 \[N\], got -0.01"),
        (dict(resolution=float("nan")), "sensor.resolution must be a finite value >= 0"),
        (dict(saturation=0.0), "sensor.saturation must be a positive force"),
    ],
)
def test_functions_taking_a_sensor_refuse_bad_concrete_values(kw, match):
    objs = laws.training_objects(2)
    bad = sj.SensorModel(**kw)
    for call in (
        lambda: laws.learning_curves(objs, F_MAX, 8, sensor=bad),
        lambda: laws.force_samples(objs, sj.force_levels(F_MAX, 3), sensor=bad),
        lambda: sj.check_sensor(bad),
    ):
        with pytest.raises(sj.StiffjaxInputError, match=match):
            call()
    with pytest.raises(sj.StiffjaxInputError, match="must be a stiffjax.SensorModel, got tuple"):
        sj.check_sensor((0.01, 0.005, 25.0))


def test_sensor_model_stays_a_plain_pytree_jax_can_rebuild():
    """JAX rebuilds it from arrays, tracers and in_axes placeholders: its constructor checks
    nothing."""
    s = sj.SensorModel(noise_std=0.0, resolution=0.0, saturation=1.0)
    batched = jax.vmap(
        lambda sen: sen.noise_std + sen.saturation, in_axes=(sj.SensorModel(0, None, None),)
    )(sj.SensorModel(jnp.array([0.1, 0.2]), 0.0, 1.0))
    np.testing.assert_allclose(np.asarray(batched), [1.1, 1.2], rtol=1e-6)
    assert jax.tree_util.tree_map(lambda _: 0, s) == sj.SensorModel(0, 0, 0)
    traced = jax.jit(
        lambda a: laws.learning_curves(
            laws.training_objects(2), F_MAX, 8, sensor=sj.SensorModel(a, 0.0, 25.0)
        )[0]
    )(0.0)
    assert traced.shape == (2, 8)  # a traced sensor passes the check (the values are not known)


def test_noise_of_an_explicit_key_has_its_standard_deviation():
    n, sigma = 20_000, 0.1
    s = sj.SensorModel(noise_std=sigma, resolution=0.0, saturation=float("inf"))
    f = jnp.full(n, 5.0)
    r = np.asarray(sj.read_force(s, jax.random.PRNGKey(0), f), np.float64)
    assert abs(r.mean() - 5.0) < 4 * sigma / np.sqrt(n)  # 4 standard errors
    assert abs(r.std() - sigma) < 4 * sigma / np.sqrt(2 * n)
    np.testing.assert_array_equal(sj.read_force(s, jax.random.PRNGKey(0), f), r.astype(np.float32))
    assert not np.array_equal(np.asarray(sj.read_force(s, jax.random.PRNGKey(1), f)), r)
    np.testing.assert_array_equal(sj.read_force(IDEAL, jax.random.PRNGKey(0), f), f)


def test_readings_are_rounded_to_the_resolution_and_clipped_to_the_range():
    f = np.array([-0.3, 0.1, 0.13, 0.9, 1.87, 3.0], np.float32)
    s = sj.SensorModel(noise_std=0.0, resolution=0.25, saturation=2.0)
    # by hand: -0.25 -> 0, 0.0, 0.25, 1.0, 1.75, 3.0 -> 2.0
    np.testing.assert_allclose(
        sj.read_force(s, jax.random.PRNGKey(0), f), [0.0, 0.0, 0.25, 1.0, 1.75, 2.0], atol=1e-7
    )
    floor = sj.read_force(s, jax.random.PRNGKey(0), f, quantize=jnp.floor)
    np.testing.assert_allclose(floor, [0.0, 0.0, 0.0, 0.75, 1.75, 2.0], atol=1e-7)


def test_floor_is_the_standard_deviation_of_noisy_quantised_readings():
    s = sj.SensorModel(noise_std=0.01, resolution=0.05, saturation=25.0)
    np.testing.assert_allclose(sensor_floor(s), np.sqrt(0.01**2 + 0.05**2 / 12), rtol=1e-12)
    assert sensor_floor(IDEAL) == 0.0
    f = np.random.default_rng(0).uniform(1.0, 2.0, 20_000)  # off the grid: uniform rounding
    r = np.asarray(sj.read_force(s, jax.random.PRNGKey(2), jnp.asarray(f, jnp.float32)))
    np.testing.assert_allclose(np.std(r - f), sensor_floor(s), rtol=0.03)

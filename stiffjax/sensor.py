"""Tactile force sensor model: noise, resolution and saturation.

The paper's Fig. 6 keeps a minimal error e_sensor at every U "due to the
precision characteristics of tactile sensor"; this model is what produces
that floor in the simulations (analytic and MJX alike).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from . import validate


class SensorModel(NamedTuple):
    """A force sensor reading ``clip(round((F + noise) / resolution) * resolution, 0, saturation)``.

    Attributes:
      noise_std: standard deviation of additive Gaussian noise [N], finite, >= 0.
      resolution: quantisation step [N], finite, >= 0 (0 disables quantisation).
      saturation: largest force the sensor reports [N], > 0 (``inf``: none).

    A plain pytree: the functions that take one check it
    (:func:`check_sensor`), not its constructor, which JAX also calls to
    rebuild it from arrays, tracers and ``in_axes`` placeholders.
    """

    noise_std: float = 0.01
    resolution: float = 0.005
    saturation: float = 25.0


def check_sensor(sensor, name: str = "sensor"):
    """Refuse a concrete sensor a press could not mean (traced fields pass).

    Raises:
      StiffjaxInputError: not a :class:`SensorModel`, a negative or
        non-finite ``noise_std`` or ``resolution``, or ``saturation <= 0``.
    """
    if not isinstance(sensor, SensorModel):
        validate.fail(f"{name} must be a stiffjax.SensorModel, got {type(sensor).__name__}.")
    if not validate.is_concrete(sensor):
        return
    nonneg = "a finite value >= 0 [N]"
    for field, want in (
        ("noise_std", nonneg),
        ("resolution", nonneg),
        ("saturation", "a positive force [N] (inf: no saturation)"),
    ):
        v = np.asarray(getattr(sensor, field), np.float64)
        ok = v.ndim == 0 and (v > 0 if field == "saturation" else np.isfinite(v) and v >= 0)
        if not ok:
            validate.fail(f"{name}.{field} must be {want}, got {v.tolist()!r}.")


IDEAL = SensorModel(noise_std=0.0, resolution=0.0, saturation=float("inf"))


def read_force(sensor: SensorModel, key, force, *, quantize=None):
    """The sensor's reading of a true force (any shape; one key for all).

    ``quantize`` (default ``jnp.round``) rounds to whole resolution steps;
    :mod:`stiffjax.tune` passes a straight-through rounding.
    """
    force = jnp.asarray(force)
    noisy = force + sensor.noise_std * jax.random.normal(key, force.shape, force.dtype)
    res = jnp.asarray(sensor.resolution, force.dtype)
    rnd = jnp.round if quantize is None else quantize
    q = jnp.where(res > 0, rnd(noisy / jnp.where(res > 0, res, 1.0)) * res, noisy)
    return jnp.clip(q, 0.0, sensor.saturation)


def sensor_floor(sensor: SensorModel):
    """One-sigma force uncertainty of a reading: noise and quantisation combined."""
    return (sensor.noise_std**2 + sensor.resolution**2 / 12.0) ** 0.5

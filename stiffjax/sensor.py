"""Tactile force sensor model: noise, resolution and saturation.

The paper's Fig. 6 keeps a minimal error e_sensor at every U "due to the
precision characteristics of tactile sensor"; this model is what produces
that floor in the simulations (analytic and MJX alike).
"""

from __future__ import annotations

import numbers
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from . import validate as V


class _SensorFields(NamedTuple):
    noise_std: float = 0.01
    resolution: float = 0.005
    saturation: float = 25.0


class SensorModel(_SensorFields):
    """A force sensor reading ``clip(round((F + noise) / resolution) * resolution, 0, saturation)``.

    Attributes:
      noise_std: standard deviation of additive Gaussian noise [N], finite, >= 0.
      resolution: quantisation step [N], finite, >= 0 (0 disables quantisation).
      saturation: largest force the sensor reports [N], > 0 (``inf``: none).

    Python and NumPy numbers are checked on construction (a negative noise
    std would otherwise run to a plausible-looking but meaningless sweep).
    Arrays are not: JAX rebuilds this pytree from arrays, tracers and
    placeholders (``jit`` outputs, ``tree_map``), which are not a user's input.
    """

    __slots__ = ()

    def __new__(cls, noise_std=0.01, resolution=0.005, saturation=25.0):
        nonneg = "a finite value >= 0 [N]"
        for name, v, want in (("noise_std", noise_std, nonneg), ("resolution", resolution, nonneg),
                              ("saturation", saturation, "a positive force [N] (inf: no saturation)")):
            if isinstance(v, numbers.Real) and not isinstance(v, bool):  # NumPy scalars included
                v = float(v)
                if not (v > 0 if name == "saturation" else np.isfinite(v) and v >= 0):
                    V.fail(f"SensorModel {name} must be {want}, got {v!r}.")
        return super().__new__(cls, noise_std, resolution, saturation)


IDEAL = SensorModel(noise_std=0.0, resolution=0.0, saturation=float("inf"))


def read_force(sensor: SensorModel, key, force):
    """The sensor's reading of a true force (any shape; one key for all)."""
    force = jnp.asarray(force)
    noisy = force + sensor.noise_std * jax.random.normal(key, force.shape, force.dtype)
    res = jnp.asarray(sensor.resolution, force.dtype)
    q = jnp.where(res > 0, jnp.round(noisy / jnp.where(res > 0, res, 1.0)) * res, noisy)
    return jnp.clip(q, 0.0, sensor.saturation)


def sensor_floor(sensor: SensorModel):
    """One-sigma force uncertainty of a reading: noise and quantisation combined."""
    return (sensor.noise_std**2 + sensor.resolution**2 / 12.0) ** 0.5

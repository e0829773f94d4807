"""Reference object laws and the MJX-free "analytic" acquisition.

Objects with nonlinear stiffness, as in the paper's introduction (power, or
"potential", and exponential laws fit soft bodies), plus the naive linear
spring:

* power        F = k δ^n            δ = (F / k)^(1 / n)
* exponential  F = a (e^{bδ} - 1)    δ = ln(1 + F / a) / b
* linear       F = k δ              δ = F / k   (power law with n = 1)

δ is the object's deformation from first contact.  Units of the analytic
mode: δ in mm, F in N (the estimator itself is unit-agnostic).

The analytic platform here mirrors ``sims``' API (learning curves, initial
samples under force or position control, ground truth) with exact laws and
the :mod:`stiffjax.sensor` model, for tests and for the sweep's ``analytic``
mode.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from . import validate
from .sampling import sample_position
from .sensor import IDEAL, SensorModel, check_sensor, read_force
from .types import PositionPolicy

FAMILIES = ("power", "exponential", "linear")
POWER, EXPONENTIAL, LINEAR = 0, 1, 2


class Objects(NamedTuple):
    """A batch of objects (add a leading axis for a batch).

    Attributes:
      family: int32 family code (0 power, 1 exponential, 2 linear).
      p1: k [N/mm^n] (power, linear) or a [N] (exponential).
      p2: n (power; 1 for linear) or b [1/mm] (exponential).
    """

    family: jax.Array
    p1: jax.Array
    p2: jax.Array


def force(objs: Objects, delta):
    """True force at deformation ``delta`` (broadcasts against the batch)."""
    delta = jnp.maximum(jnp.asarray(delta), 0.0)
    p1, p2 = objs.p1, objs.p2
    power = p1 * delta ** jnp.where(objs.family == EXPONENTIAL, 1.0, p2)
    expo = p1 * jnp.expm1(jnp.where(objs.family == EXPONENTIAL, p2, 0.0) * delta)
    return jnp.where(objs.family == EXPONENTIAL, expo, power)


def displacement(objs: Objects, f):
    """Exact inverse of :func:`force`: the deformation that gives force ``f``."""
    f = jnp.maximum(jnp.asarray(f), 0.0)
    is_exp = objs.family == EXPONENTIAL
    p2 = jnp.where(is_exp, 1.0, objs.p2)
    power = (f / objs.p1) ** (1.0 / p2)
    b = jnp.where(is_exp, objs.p2, 1.0)
    expo = jnp.log1p(f / objs.p1) / b
    return jnp.where(is_exp, expo, power)


def objects_from_params(family, p1, p2) -> Objects:
    """Objects from explicit parameters, validated (eager) and broadcast."""
    family = jnp.asarray(family, jnp.int32)
    p1, p2 = jnp.asarray(p1, jnp.float32), jnp.asarray(p2, jnp.float32)
    if validate.is_concrete(family, p1, p2):
        if np.any((np.asarray(family) < 0) | (np.asarray(family) > 2)):
            validate.fail(
                "family codes must be 0 (power), 1 (exponential) or 2 (linear), got "
                f"{np.unique(family)}."
            )
        if (
            not (np.all(np.isfinite(p1)) and np.all(np.isfinite(p2)))
            or np.any(np.asarray(p1) <= 0)
            or np.any(np.asarray(p2) <= 0)
        ):
            validate.fail(
                "object parameters must be finite and positive (k or a > 0, n or b > 0): a "
                "non-positive stiffness has no force law to press against."
            )
    family, p1, p2 = jnp.broadcast_arrays(family, p1, p2)
    p2 = jnp.where(family == LINEAR, 1.0, p2)
    return Objects(family, p1, p2)


def sample_objects(
    key,
    n: int,
    families: Sequence[str] = ("power", "exponential"),
    *,
    f_ref: float = 10.0,
    delta_range=(2.0, 12.0),
    power_n=(1.2, 2.5),
    exp_curvature=(1.0, 4.0),
) -> Objects:
    """Draw ``n`` objects spanning soft foam to stiff rubber.

    Every object is parameterised by the deformation ``δ_ref`` at which it
    pushes back with ``f_ref`` (log-uniform in ``delta_range``, mm) and a
    shape parameter: the exponent ``n`` of a power law, or the curvature
    ``b δ_ref`` of an exponential law.  Families are drawn uniformly.

    Args:
      key: ``jax.random`` key.
      n: number of objects (static).
      families: names from :data:`FAMILIES`.
      f_ref: reference force [N] (the top of the force range).
      delta_range: ``(lo, hi)`` of δ_ref [mm]: 2 mm stiff rubber, 12 mm foam.
      power_n: range of the power-law exponent.
      exp_curvature: range of ``b · δ_ref`` for exponential objects.

    Returns:
      :class:`Objects` with ``[n]`` fields.
    """
    n, families = validate.check_count("n", n, 1), validate.family_names(families)
    unknown = [f for f in families if f not in FAMILIES]
    if unknown or not families:
        validate.fail(f"unknown object families {unknown or families}: choose from {FAMILIES}.")
    codes = jnp.asarray([FAMILIES.index(f) for f in families], jnp.int32)
    kf, kd, ks = jax.random.split(key, 3)
    family = codes[jax.random.randint(kf, (n,), 0, len(families))]
    lo, hi = np.log(delta_range[0]), np.log(delta_range[1])
    d_ref = jnp.exp(jax.random.uniform(kd, (n,), minval=lo, maxval=hi))
    u = jax.random.uniform(ks, (n,))
    n_exp = power_n[0] + u * (power_n[1] - power_n[0])
    curv = exp_curvature[0] + u * (exp_curvature[1] - exp_curvature[0])
    k_pow = f_ref / d_ref**n_exp
    b = curv / d_ref
    a = f_ref / jnp.expm1(curv)
    is_exp = family == EXPONENTIAL
    is_lin = family == LINEAR
    p1 = jnp.where(is_exp, a, jnp.where(is_lin, f_ref / d_ref, k_pow))
    p2 = jnp.where(is_exp, b, jnp.where(is_lin, 1.0, n_exp))
    return Objects(family, p1.astype(jnp.float32), p2.astype(jnp.float32))


def training_objects(
    n: int,
    families: Sequence[str] = ("power", "exponential"),
    *,
    f_ref: float = 10.0,
    delta_range=(2.0, 12.0),
    power_n=(1.2, 2.5),
    exp_curvature=(1.0, 4.0),
) -> Objects:
    """``n`` training objects spread evenly over the range of :func:`sample_objects`.

    δ_ref on a geometric grid from stiff to soft, families taken in turn,
    shape parameters swept across their ranges: a deterministic learning
    set whose curves fan out like the paper's Fig. 2.
    """
    n, families = validate.check_count("n", n, 2), validate.family_names(families)
    unknown = [f for f in families if f not in FAMILIES]
    if unknown or not families:
        validate.fail(f"unknown object families {unknown or families}: choose from {FAMILIES}.")
    if n < 2:
        validate.fail(f"a learning set needs at least 2 objects, got {n}.")
    d_ref = np.geomspace(delta_range[0], delta_range[1], n)
    family = np.array([FAMILIES.index(families[i % len(families)]) for i in range(n)], np.int32)
    u = (np.arange(n) * 0.618034) % 1.0  # low-discrepancy sweep of the shape parameter
    n_exp = power_n[0] + u * (power_n[1] - power_n[0])
    curv = exp_curvature[0] + u * (exp_curvature[1] - exp_curvature[0])
    p1 = np.where(
        family == EXPONENTIAL,
        f_ref / np.expm1(curv),
        np.where(family == LINEAR, f_ref / d_ref, f_ref / d_ref**n_exp),
    )
    p2 = np.where(family == EXPONENTIAL, curv / d_ref, np.where(family == LINEAR, 1.0, n_exp))
    return Objects(jnp.asarray(family), jnp.asarray(p1, jnp.float32), jnp.asarray(p2, jnp.float32))


# ------------------------------------------------------- analytic platform
def object_keys(key, n: int):
    """One key per object, ``fold_in(key, i)``: object i's noise does not depend
    on the batch it is simulated in (chunking and device padding keep results)."""
    return jax.vmap(jax.random.fold_in, in_axes=(None, 0))(key, jnp.arange(n))


def learning_curves(
    objs: Objects, dF_max: float = 10.0, points: int = 32, *, sensor: SensorModel = IDEAL, key=None
):
    """Press each object from contact in equal displacement steps up to ``dF_max``.

    The measured forces go through the sensor model and are kept as their
    running maximum (the loading envelope a careful learning press records,
    so noise never folds a curve back).

    Returns:
      ``(curves_dF, curves_dtheta)``, each ``[objects, points]``.
    """
    check_sensor(sensor)
    key = jax.random.PRNGKey(0) if key is None else key
    top = displacement(objs, dF_max)  # [N]
    frac = jnp.arange(1, points + 1, dtype=jnp.float32) / points
    dtheta = top[:, None] * frac[None, :]
    true = force(jax.tree_util.tree_map(lambda x: x[:, None], objs), dtheta)
    keys = object_keys(key, true.shape[0])
    meas = jax.lax.cummax(jax.vmap(lambda k, f: read_force(sensor, k, f))(keys, true), axis=1)
    # The last press reaches dF_max by construction; the reading may not.
    return meas, dtheta


def force_samples(objs: Objects, levels, *, sensor: SensorModel = IDEAL, key=None):
    """Force-control sampling: press until the sensor reads each ΔF level.

    The controller stops when the *reading* reaches a level, so the true
    force there is the level minus the reading's error: the displacement
    recorded is the law's inverse at that true force.

    Args:
      objs: ``[N]`` objects.
      levels: ``[n]`` increasing ΔF levels.

    Returns:
      ``(samples_dF [N, n] = the levels, samples_dtheta [N, n])``.
    """
    check_sensor(sensor)
    key = jax.random.PRNGKey(0) if key is None else key
    levels = jnp.asarray(levels, jnp.float32)
    n_obj = objs.family.shape[0]
    keys = object_keys(key, n_obj)
    noise = sensor.noise_std * jax.vmap(lambda k: jax.random.normal(k, levels.shape))(keys)
    true = jnp.maximum(levels[None, :] - noise, 1e-6)
    dtheta = displacement(jax.tree_util.tree_map(lambda x: x[:, None], objs), true)
    return jnp.broadcast_to(levels, (n_obj, levels.shape[0])), dtheta


def position_samples(
    objs: Objects, policy: PositionPolicy, n: int, *, sensor: SensorModel = IDEAL, key=None
):
    """Position-control sampling with the Eq. 1 increment rule, per object.

    Returns:
      ``(samples_dF [N, n], samples_dtheta [N, n])``.
    """
    check_sensor(sensor)
    key = jax.random.PRNGKey(0) if key is None else key
    keys = object_keys(key, objs.family.shape[0])

    def one(obj, k):
        return sample_position(policy, lambda kk, d: read_force(sensor, kk, force(obj, d)), n, k)

    return jax.vmap(one)(objs, keys)


def ground_truth(objs: Objects, target_dF):
    """The displacement that produces ``target_dF`` exactly (law inverse)."""
    return displacement(objs, target_dF)

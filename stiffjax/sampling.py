"""Samples acquisition module (Section 3.1, Eqs. 1-2, Fig. 4).

Two modes produce the same ``(samples_dF, samples_dtheta)`` arrays:

* force control: press until the sensor reads fixed ΔF levels of the
  operating range and record the displacement (:func:`force_levels`);
* position control: choose each next displacement step from the measured
  slope R = ΔF_i / Δθ_i (Eq. 2) with the polynomial of Eq. 1,
  ``step = Σ_i a_i R^i`` for R <= R_max / 2 and ``R_0`` above, fitted on the
  learned curves so the n samples land spread over the force range (Fig. 4).

Here Eq. 1's Δθ_{i+1} is read as the next *step*: the joint moves to
``Δθ_i + step`` (each new position "depends on the previous position").
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from . import validate
from .polynomial import polyfit, polyval
from .types import PositionPolicy


def force_levels(dF_max, n: int, span: float = 0.5):
    """``n`` equally spaced ΔF levels over the lower ``span`` of the range.

    Initial samples are gentle presses: by default they cover up to half the
    learned force range, and the estimator extrapolates err (Eq. 5) to the
    target beyond.

    Raises:
      StiffjaxInputError: ``n < 1``, or a concrete ``dF_max`` or ``span``
        that is not finite and > 0 (levels must be positive increments).
    """
    n = validate.check_count("force_levels n (number of samples)", n, 1)
    if validate.is_concrete(dF_max, span):
        for name, v in (("dF_max", dF_max), ("span", span)):
            v = np.asarray(v)
            if not np.all(np.isfinite(v) & (v > 0)):
                validate.fail(f"force_levels {name} must be finite and > 0, got {v.tolist()!r}.")
    return jnp.asarray(dF_max, jnp.float32) * span * jnp.arange(1, n + 1, dtype=jnp.float32) / n


def slope(dF, dtheta):
    """Eq. 2: R = ΔF_i / Δθ_i (secant slope from first contact)."""
    return dF / jnp.maximum(dtheta, jnp.finfo(jnp.result_type(dtheta, jnp.float32)).tiny)


def next_step(policy: PositionPolicy, dF, dtheta, *, branch=None, clip=None):
    """Eq. 1: the next displacement step from the current sample.

    Args:
      policy: fitted :class:`PositionPolicy`.
      dF, dtheta: the last sample (measured force, commanded displacement).
      branch: optional ``branch(R, R_max) -> w`` in [0, 1], the weight of the
        stiff-object step R_0 (default: the paper's switch ``R > R_max / 2``);
        :mod:`stiffjax.tune` passes a sigmoid.
      clip: optional ``clip(step, lo, hi)`` (default ``jnp.clip``); the
        tuner passes a soft clip.

    Returns:
      The step, clipped to ``[min_step, max_step]``, to add to ``dtheta``.
    """
    r = slope(dF, dtheta)
    poly = polyval(policy.coeffs, r / policy.r_max)
    if branch is None:
        step = jnp.where(r <= policy.r_max / 2, poly, policy.r0)
    else:
        w = branch(r, policy.r_max)
        step = (1.0 - w) * poly + w * policy.r0
    return (jnp.clip if clip is None else clip)(step, policy.min_step, policy.max_step)


def sample_position(policy: PositionPolicy, measure, n: int, key, *, step=None):
    """Position-controlled sampling of one object (a scan over n presses).

    Args:
      policy: the Eq. 1 rule.
      measure: ``measure(key, dtheta) -> dF``, the platform: move the joint
        to ``dtheta`` from contact and read the force increment.
      n: number of samples (static).
      key: ``jax.random`` key for the measurement noise.
      step: optional ``step(policy, dF, dtheta)`` in place of
        :func:`next_step` (the tuner's relaxed rule).

    Returns:
      ``(samples_dF [n], samples_dtheta [n])``.
    """
    n = validate.check_count("sample_position n (number of samples)", n, 1)
    keys = jax.random.split(key, n)
    step = next_step if step is None else step

    def body(dtheta, k):
        dF = measure(k, dtheta)
        return dtheta + step(policy, dF, dtheta), (dF, dtheta)

    start = jnp.asarray(policy.first_step, jnp.result_type(policy.coeffs, jnp.float32))
    _, (dF, dth) = jax.lax.scan(body, start, keys)
    return dF, dth


def ideal_positions(curves_dF, curves_dtheta, levels):
    """Δθ at which each learned curve reaches each ΔF level: ``[objects, n]``."""

    def one(cdF, cdt):
        xp = jnp.concatenate([jnp.zeros(1), jax.lax.cummax(cdF)])
        fp = jnp.concatenate([jnp.zeros(1), cdt])
        return jnp.interp(levels, xp, fp)

    return jax.vmap(one)(
        jnp.asarray(curves_dF, jnp.float32), jnp.asarray(curves_dtheta, jnp.float32)
    )


def policy_training_pairs(curves_dF, curves_dtheta, n: int, span: float = 0.5, first_step=None):
    """The (R, ideal step) pairs behind Fig. 4, from the learned curves.

    For every curve, the ideal samples sit at the ΔF levels of
    :func:`force_levels`; from sample k (and from the blind first step) the
    ideal step is the displacement to the next level.

    Returns:
      ``(R [m], step [m], first_step, valid [m])`` with ``m = objects *
      n``; ``valid`` drops pairs with no next level to reach.
    """
    curves_dF = jnp.asarray(curves_dF, jnp.float32)
    curves_dtheta = jnp.asarray(curves_dtheta, jnp.float32)
    top = jnp.min(curves_dF[:, -1])
    levels = force_levels(top, n, span)
    theta = ideal_positions(curves_dF, curves_dtheta, levels)  # [N, n]
    if first_step is None:
        # The stiffest learned object must not overshoot the first level.
        first_step = jnp.min(theta[:, 0])
    first_step = jnp.asarray(first_step, jnp.float32)
    # Force each curve gives at the blind first step.
    f_first = jax.vmap(
        lambda cdF, cdt: jnp.interp(
            first_step, jnp.concatenate([jnp.zeros(1), cdt]), jnp.concatenate([jnp.zeros(1), cdF])
        )
    )(curves_dF, curves_dtheta)
    r_first = slope(f_first, first_step)
    # From the blind step, the next ideal position is the first level above
    # the force it reached (a curve that passed every level gives no pair).
    reached = jnp.sum(f_first[:, None] >= levels[None, :] * (1 - 1e-6), axis=1)
    nxt = jnp.minimum(jnp.maximum(reached, 1), n - 1)
    step_first = jnp.take_along_axis(theta, nxt[:, None], axis=1)[:, 0] - first_step
    r_k = slope(levels[None, :-1], theta[:, :-1])
    step_k = theta[:, 1:] - theta[:, :-1]
    r = jnp.concatenate([r_first, r_k.ravel()])
    step = jnp.concatenate([step_first, step_k.ravel()])
    valid = jnp.concatenate([reached < n, jnp.ones(step_k.size, bool)]) & (step > 0)
    return r, step, first_step, valid


def fit_position_policy(
    curves_dF, curves_dtheta, n: int = 3, *, span: float = 0.5, degree=None, first_step=None
) -> PositionPolicy:
    """Fit Eq. 1's coefficients on learned curves (Fig. 4).

    Args:
      curves_dF, curves_dtheta: ``[objects, points]`` learned presses.
      n: number of samples the rule must place (the paper uses 3).
      span: fraction of the force range the samples should cover.
      degree: polynomial degree in R; default ``n - 1`` (Eq. 1 sums
        ``i = 0 .. samples - 1``).
      first_step: the blind first increment; default the median Δθ at which
        the curves reach the first level.

    Returns:
      A :class:`PositionPolicy`.
    """
    if np.ndim(curves_dF) != 2 or np.shape(curves_dF) != np.shape(curves_dtheta):
        validate.fail(
            f"curves must be [objects, points] pairs of equal shape, got {np.shape(curves_dF)} and "
            f"{np.shape(curves_dtheta)}."
        )
    n = validate.check_count("position-control sampling n (number of samples)", n, 2)
    if not 0 < span <= 1:
        validate.fail(f"span must be in (0, 1], got {span}.")
    degree = n - 1 if degree is None else degree
    r, step, first_step, valid = policy_training_pairs(
        curves_dF, curves_dtheta, n, span, first_step
    )
    r_max = jnp.max(jnp.where(valid, r, 0.0))
    low = valid & (r <= r_max / 2)
    high = valid & ~low
    # Fit in the normalised slope for conditioning; stiff outliers above
    # R_max / 2 get the constant R_0 (their mean ideal step).
    # Relative least squares (weights 1/step²): a stiff object overshoots
    # the force range on a small absolute error of its small step.
    w = jnp.where(low, 1.0 / jnp.where(valid, step, 1.0) ** 2, 0.0)
    coeffs = polyfit(r / r_max, step, degree + 1, weights=w)
    big, small = jnp.max(jnp.where(valid, step, -jnp.inf)), jnp.min(jnp.where(valid, step, jnp.inf))
    r0 = jnp.where(
        jnp.any(high), jnp.sum(jnp.where(high, step, 0.0)) / jnp.maximum(jnp.sum(high), 1), small
    )
    # A polynomial in R extrapolates badly outside the training slopes:
    # clip to the range of ideal steps seen in training.
    return PositionPolicy(
        coeffs=coeffs, r_max=r_max, r0=r0, first_step=first_step, min_step=small, max_step=big
    )

"""Learned parameters and the Eq. 1 policy, both ways, and the checks of their inputs."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from .. import validate
from ..estimator import check_options
from ..types import PositionPolicy
from .types import Relax, TuneParams


def check_relax(relax: Relax):
    """Raise :class:`~stiffjax.StiffjaxInputError` unless every temperature is > 0 (eager)."""
    if not isinstance(relax, Relax):
        validate.fail(f"relax must be a stiffjax.tune.Relax, got {type(relax).__name__}.")
    for name, v in relax._asdict().items():
        if validate.is_concrete(v):
            v = np.asarray(v)
            if not np.all(np.isfinite(v)) or np.any(v <= 0):
                validate.fail(
                    f"Relax.{name} must be a finite temperature > 0, got {v!r}: a zero temperature "
                    "is the hard, non-differentiable estimator (evaluate it with hard_objective)."
                )


def check_common(n, order, penalty, generator="monotone"):
    if int(n) != n or n < 2:
        validate.fail(f"position-control sampling needs an integer n >= 2 samples, got {n!r}.")
    check_options(int(n), order, "training", generator)
    if validate.is_concrete(penalty):
        validate.check_scalar_range("penalty (per novel object)", penalty, lo=0.0)


def params_from_policy(policy: PositionPolicy, umbral) -> TuneParams:
    """The hand-fitted ("paper") starting point: an Eq. 1 policy and a U in percent."""
    if validate.is_concrete(umbral):
        validate.check_scalar_range("umbral (percent)", umbral, lo=0.0, lo_open=True)
    for name in ("first_step", "r0", "min_step", "max_step"):
        v = getattr(policy, name)
        if validate.is_concrete(v) and not float(v) > 0:
            validate.fail(f"policy.{name} must be > 0 to be tuned in log form, got {float(v)!r}.")
    f = jnp.float32 if policy.coeffs.dtype != jnp.float64 else jnp.float64
    log = lambda x: jnp.log(jnp.asarray(x, f))
    return TuneParams(
        coeffs=jnp.asarray(policy.coeffs, f),
        log_first_step=log(policy.first_step),
        log_r0=log(policy.r0),
        log_min_step=log(policy.min_step),
        log_max_step=log(policy.max_step),
        log_umbral=log(umbral),
    )


def policy_from_params(params: TuneParams, r_max) -> PositionPolicy:
    """The hard Eq. 1 policy (for :func:`stiffjax.sample_position`) of some parameters."""
    lo, hi = jnp.exp(params.log_min_step), jnp.exp(params.log_max_step)
    # The clip range is learned as two free numbers: keep it ordered.
    return PositionPolicy(
        coeffs=params.coeffs,
        r_max=jnp.asarray(r_max, params.coeffs.dtype),
        r0=jnp.exp(params.log_r0),
        first_step=jnp.exp(params.log_first_step),
        min_step=jnp.minimum(lo, hi),
        max_step=jnp.maximum(lo, hi),
    )


def umbral_of(params: TuneParams):
    """U in percent."""
    return jnp.exp(params.log_umbral)

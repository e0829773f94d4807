"""The tuning objectives: the relaxed one trained on, the hard one reported."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from .. import laws
from ..estimator import estimate_unchecked
from ..sampling import sample_position
from ..sensor import IDEAL, SensorModel, read_force
from .params import policy_from_params, umbral_of
from .problem import true_force
from .relax import relaxed_estimate, relaxed_read_force, relaxed_sample_position
from .types import ObjectiveParts, Relax, TuneParams, TuneProblem


def _smooth_abs(x, delta=1e-4):
    return jnp.sqrt(x * x + delta * delta)


def _combine(parts: ObjectiveParts, own_err, penalty, range_penalty):
    cost = (1.0 - parts.p_novel) * parts.error + parts.p_novel * (own_err + penalty)
    return jnp.mean(cost) + range_penalty * jnp.mean(parts.overpress**2)


def relaxed_objective(
    params: TuneParams,
    problem: TuneProblem,
    key,
    relax: Relax = Relax(),
    *,
    n: int = 3,
    order: int = 2,
    generator: str = "monotone",
    penalty=0.05,
    range_penalty=1.0,
    sensor: SensorModel = IDEAL,
):
    """The smooth training objective and its parts.

    Per object: ``(1 - p) · e + p · (e_own + penalty)``: the relative
    displacement error e of the interpolated estimate if the object is
    judged known, or the error of its own learned column plus the cost of
    the extra full press (and map column) if novel.  ``penalty`` is that
    cost in units of relative error: the exchange rate between error and
    map growth.  A squared hinge (``range_penalty``) keeps the samples inside
    the learned force range (beyond it the map is extrapolated).

    Args:
      params: the parameters being learned.
      problem: the training objects.
      key: ``jax.random`` key of the sensor noise (per object
        ``fold_in(key, i)``, as :func:`stiffjax.laws.position_samples`).
      relax: temperatures.
      n: samples per object (static).
      order, generator: Eq. 5 order and the displacement generator (static).
      penalty: cost per novel object.
      range_penalty: weight of the over-range hinge.
      sensor: the sensor model (quantisation passes gradients straight through).

    Returns:
      ``(loss, ObjectiveParts)``.
    """
    policy = policy_from_params(params, problem.r_max)
    u = umbral_of(params)
    keys = laws.object_keys(key, problem.target_dF.shape[0])
    top = problem.tmap.row_dF[-1]

    def one(i, k, t_dF):
        measure = lambda kk, d: relaxed_read_force(sensor, kk, true_force(problem, i, d))
        s_dF, s_dt = relaxed_sample_position(policy, measure, n, k, relax)
        est = relaxed_estimate(
            problem.tmap, s_dF, s_dt, t_dF, u, relax, order=order, generator=generator
        )
        return est, s_dF

    est, s_dF = jax.vmap(one)(jnp.arange(problem.target_dF.shape[0]), keys, problem.target_dF)
    e = _smooth_abs(est.dtheta - problem.truth) / problem.truth
    own = jnp.abs(problem.own_dtheta - problem.truth) / problem.truth
    over = jax.nn.relu(jnp.max(s_dF, axis=1) / top - 1.0)
    parts = ObjectiveParts(
        error=e,
        p_novel=est.p_novel,
        final_error=(1 - est.p_novel) * e + est.p_novel * own,
        overpress=over,
        samples_dF=s_dF,
    )
    return _combine(parts, own, penalty, range_penalty), parts


def hard_objective(
    params: TuneParams,
    problem: TuneProblem,
    key,
    *,
    n: int = 3,
    order: int = 2,
    generator: str = "monotone",
    penalty=0.05,
    range_penalty=1.0,
    sensor: SensorModel = IDEAL,
):
    """The same objective with the hard estimator (what is reported).

    Sampling by :func:`stiffjax.sample_position` with :func:`stiffjax.next_step`
    (via the policy of :func:`policy_from_params`), estimation by
    :func:`stiffjax.estimate_unchecked` (argmin column, DP > U), the real
    sensor model.  Not differentiable in the parameters.

    Returns:
      ``(loss, ObjectiveParts)`` with 0/1 ``p_novel``.
    """
    policy = policy_from_params(params, problem.r_max)
    u = umbral_of(params)
    keys = laws.object_keys(key, problem.target_dF.shape[0])
    top = problem.tmap.row_dF[-1]

    def one(i, k, t_dF):
        measure = lambda kk, d: read_force(sensor, kk, true_force(problem, i, d))
        s_dF, s_dt = sample_position(policy, measure, n, k)
        est = estimate_unchecked(
            problem.tmap, s_dF, s_dt, t_dF, u, order=order, generator=generator
        )
        return est, s_dF

    est, s_dF = jax.vmap(one)(jnp.arange(problem.target_dF.shape[0]), keys, problem.target_dF)
    e = jnp.abs(est.dtheta - problem.truth) / problem.truth
    own = jnp.abs(problem.own_dtheta - problem.truth) / problem.truth
    p = est.novel.astype(e.dtype)
    over = jax.nn.relu(jnp.max(s_dF, axis=1) / top - 1.0)
    parts = ObjectiveParts(
        error=e,
        p_novel=p,
        final_error=jnp.where(est.novel, own, e),
        overpress=over,
        samples_dF=s_dF,
    )
    return _combine(parts, own, penalty, range_penalty), parts

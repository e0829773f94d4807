"""The optimiser loop: optax on the relaxed objective, temperatures annealed."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import optax

from .. import validate
from ..sensor import IDEAL, SensorModel
from .objective import relaxed_objective
from .params import check_common, check_relax
from .types import Relax, TuneParams, TuneProblem, TuneResult


def anneal_relax(relax: Relax, frac, anneal):
    """Temperatures at training progress ``frac`` in [0, 1]: geometric from 1x to ``anneal``x."""
    f = jnp.asarray(anneal, jnp.float32) ** jnp.asarray(frac, jnp.float32)
    return Relax(*(t * f for t in relax))


def tune(
    params0: TuneParams,
    problem: TuneProblem,
    key,
    *,
    steps: int = 300,
    learning_rate: float = 0.02,
    relax: Relax = Relax(),
    anneal: float = 0.25,
    n: int = 3,
    order: int = 2,
    generator: str = "monotone",
    penalty=0.05,
    range_penalty=1.0,
    sensor: SensorModel = IDEAL,
    optimizer=None,
    tune_umbral: bool = True,
    resample_noise: bool = True,
) -> TuneResult:
    """Learn the parameters with optax on :func:`relaxed_objective` (a ``lax.scan``).

    Args:
      params0: the starting point (e.g. :func:`params_from_policy` of the
        hand-fitted policy).
      problem: training objects.
      key: ``jax.random`` key; step s draws the sensor noise from
        ``fold_in(key, s)`` when ``resample_noise`` (else one fixed draw).
      steps: optimisation steps (static, > 0).
      learning_rate: adam's step size (> 0), unless ``optimizer`` is given.
      relax: initial temperatures; annealed to ``anneal`` times them.
      anneal: final / initial temperature ratio, in (0, 1].
      n, order, generator: samples, Eq. 5 order and the displacement
        generator (static).
      penalty: cost per novel object (relative error units).
      range_penalty: weight of the over-range hinge.
      sensor: sensor model of the measurements.
      optimizer: an ``optax.GradientTransformation`` (default: adam with
        global-norm clipping at 1).
      tune_umbral: learn U too (else it stays at ``params0``'s).
      resample_noise: fresh sensor noise every step (a stochastic objective).

    Returns:
      :class:`TuneResult`.  Jit the call with ``steps``, ``n``, ``order``, ``generator``,
      ``optimizer``, ``tune_umbral``, ``resample_noise`` static.

    Raises:
      StiffjaxInputError: (eager) steps <= 0, learning rate <= 0, a
        temperature <= 0, anneal outside (0, 1], bad n / order / penalty.
    """
    if not isinstance(steps, (int, np.integer)) or steps <= 0:
        validate.fail(f"steps must be a positive integer, got {steps!r}.")
    if validate.is_concrete(learning_rate):
        validate.check_scalar_range("learning_rate", learning_rate, lo=0.0, lo_open=True)
    if validate.is_concrete(anneal):
        validate.check_scalar_range("anneal", anneal, lo=0.0, hi=1.0, lo_open=True)
    check_relax(relax)
    check_common(n, order, penalty, generator)
    if validate.is_concrete(range_penalty):
        validate.check_scalar_range("range_penalty", range_penalty, lo=0.0)
    if not isinstance(params0, TuneParams):
        validate.fail(
            f"params0 must be a TuneParams (see params_from_policy), got {type(params0).__name__}."
        )
    opt = optimizer or optax.chain(optax.clip_by_global_norm(1.0), optax.adam(learning_rate))
    mask = TuneParams(*([1.0] * 5 + [1.0 if tune_umbral else 0.0]))

    def loss_fn(p, k, rel):
        return relaxed_objective(
            p,
            problem,
            k,
            rel,
            n=n,
            order=order,
            generator=generator,
            penalty=penalty,
            range_penalty=range_penalty,
            sensor=sensor,
        )[0]

    grad_fn = jax.value_and_grad(loss_fn)

    def body(carry, s):
        p, state = carry
        k = jax.random.fold_in(key, s) if resample_noise else key
        rel = anneal_relax(relax, s / max(steps - 1, 1), anneal)
        loss, g = grad_fn(p, k, rel)
        g = jax.tree_util.tree_map(lambda gi, m: gi * m, g, mask)
        upd, state = opt.update(g, state, p)
        return (optax.apply_updates(p, upd), state), (loss, optax.tree.norm(g))

    (p, _), (loss, gn) = jax.lax.scan(body, (params0, opt.init(params0)), jnp.arange(steps))
    return TuneResult(params=p, loss=loss, grad_norm=gn)

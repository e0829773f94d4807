"""The baselines study's throughput: estimates/s of every method, objects/s of the map's stream."""

from __future__ import annotations

import math
import time

import jax
import jax.numpy as jnp
import numpy as np

import stiffjax as sj
from stiffjax import baselines

from .baseline_methods import map_label


def _rate(fn, args_, batch, reps):
    jax.block_until_ready(fn(*args_))  # compile and warm up
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args_))
        times.append(time.perf_counter() - t0)
    return batch / float(np.median(times))


def measure_rates(args, data) -> dict:
    """Estimates/s of every method: a jitted, vmapped call on ``--time-batch`` objects, after
    warm-up.

    Inputs are condition 0 (seed 0, first noise level) of the reference n,
    tiled to the batch.  The paper's rows get the rate of ``vmap(estimate)``
    (the same for every U) and, second, the objects/s of one ``run_stream``
    over the stream (sequential: decision and map growth included).
    """
    take = lambda x: jnp.asarray(x)[0]
    tmap = jax.tree_util.tree_map(take, data["tmap"])
    sdF, sdt, tdF = take(data["samples_dF"]), take(data["samples_dtheta"]), take(data["target_dF"])
    reps = math.ceil(args.time_batch / sdF.shape[0])
    tile = lambda x: jnp.tile(x, (reps,) + (1,) * (x.ndim - 1))[: args.time_batch]
    bdF, bdt, btd = tile(sdF), tile(sdt), tile(tdF)
    rates = {}
    for name, fn in baselines.MODEL_FITS.items():
        rates[name] = (
            _rate(jax.jit(jax.vmap(fn)), (bdF, bdt, btd), args.time_batch, args.time_reps),
            None,
        )
    near = jax.jit(jax.vmap(baselines.nearest_curve, in_axes=(None, 0, 0, 0)))
    rates["nearest_curve"] = (
        _rate(near, (tmap, bdF, bdt, btd), args.time_batch, args.time_reps),
        None,
    )
    est = jax.jit(
        jax.vmap(
            lambda t, a, b, c: (
                sj.estimate_unchecked(
                    t, a, b, c, 100.0, order=args.order, generator=args.generator
                ).dtheta
            ),
            in_axes=(None, 0, 0, 0),
        )
    )
    r_est = _rate(est, (tmap, bdF, bdt, btd), args.time_batch, args.time_reps)
    stream = sj.Stream(sdF, sdt, take(data["curves_dF"]), take(data["curves_dtheta"]), tdF)
    run = jax.jit(
        lambda t, s, u: sj.run_stream(t, s, u, order=args.order, generator=args.generator).dtheta
    )
    r_stream = _rate(
        run, (tmap, stream, jnp.float32(args.umbral_values[0])), sdF.shape[0], args.time_reps
    )
    for u in args.umbral_values:
        rates[map_label(u)] = (r_est, r_stream)
    return rates

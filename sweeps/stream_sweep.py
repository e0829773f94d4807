"""The Fig. 6 sweep's estimation: :func:`stiffjax.run_stream` vmapped over U (and seeds).

One program, written once, used by :mod:`sweeps.umbral` on one device (:data:`sweep_jit`) and by
:func:`sweeps.sharding.sharded_sweep` with the U axis split over devices.
"""

from __future__ import annotations

import jax

import stiffjax as sj


def sweep_fn(tmap0, streams, umbrals, order=2, norm="training", generator="monotone"):
    """``run_stream`` of every stream at every U: a :class:`stiffjax.StreamOut` ``[U, seeds, ...]``.

    Args:
      tmap0: the training map; its capacity is training + objects, so every object can own a
        slot: the copy-free ``slots="per_object"`` scan (identical estimates).
      streams: a :class:`stiffjax.Stream` stacked ``[seeds, objects, ...]``, or one stream
        ``[objects, ...]`` (then the result has no seeds axis).
      umbrals: ``[U]`` umbrals (%).
      order, norm, generator: the estimator's options (static).

    Returns:
      The streams' results with the final maps' arrays left out (:func:`drop_final_maps`).
    """

    def one(st, u):
        return sj.run_stream(
            tmap0, st, u, order=order, norm=norm, generator=generator, slots="per_object"
        )

    per_u = jax.vmap(one, in_axes=(0, None)) if streams.target_dF.ndim == 2 else one
    return drop_final_maps(jax.vmap(per_u, in_axes=(None, 0))(streams, umbrals))


def drop_final_maps(out: sj.StreamOut) -> sj.StreamOut:
    """The sweep reads only the final maps' counters (``dropped``): leave their
    ``[rows, capacity]`` arrays out of the result, which XLA then never materialises
    (returned, they would cost 64 x 4 B per object per (U, seed), about two thirds of the
    sweep's memory per object)."""
    return out._replace(tmap=out.tmap._replace(z=None, active=None, col_mean=None))


# jitted once, next to the function (as sweeps.rigs does), not per U group
sweep_jit = jax.jit(sweep_fn, static_argnames=("order", "norm", "generator"))

__all__ = ["drop_final_maps", "sweep_fn", "sweep_jit"]

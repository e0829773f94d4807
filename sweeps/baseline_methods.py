"""The baselines study's methods: model fits, the nearest column, the map at every U, on one stream.

Every method sees the same samples of the same objects (:func:`estimate_all`); the rows of its
result are in the order of :func:`method_names`.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

import stiffjax as sj
from stiffjax import baselines

FIT_NAMES = tuple(baselines.MODEL_FITS)


def map_label(u: float) -> str:
    """A row of the topographic-map estimator (the paper's architecture) at umbral ``u``."""
    return f"map U={u:g}%"


def method_names(umbrals) -> list[str]:
    return list(FIT_NAMES) + ["nearest_curve"] + [map_label(u) for u in umbrals]


def estimate_all(
    tmap,
    samples_dF,
    samples_dtheta,
    curves_dF,
    curves_dtheta,
    target_dF,
    umbrals,
    order,
    generator="monotone",
):
    """Δθ_T of every method on one stream of objects.

    Returns:
      ``(dtheta [methods, N], added [U, N], map_size [U])``, methods in the
      order of :func:`method_names`.
    """
    ests = [
        jax.vmap(fn)(samples_dF, samples_dtheta, target_dF) for fn in baselines.MODEL_FITS.values()
    ]
    ests.append(
        jax.vmap(baselines.nearest_curve, in_axes=(None, 0, 0, 0))(
            tmap, samples_dF, samples_dtheta, target_dF
        )
    )
    stream = sj.Stream(samples_dF, samples_dtheta, curves_dF, curves_dtheta, target_dF)
    cols = sj.stream_columns(tmap, stream)
    out = jax.vmap(
        lambda u: sj.run_stream(tmap, stream, u, order=order, generator=generator, columns=cols)
    )(umbrals)
    return jnp.concatenate([jnp.stack(ests), out.dtheta]), out.added, out.map_size[:, -1]


def estimate_conditions(data, args):
    """:func:`estimate_all` vmapped over a stack of conditions (one compile per shape)."""
    umbrals = jnp.asarray(args.umbral_values, jnp.float32)
    f = jax.jit(
        jax.vmap(estimate_all, in_axes=(0, 0, 0, 0, 0, 0, None, None, None)),
        static_argnums=(7, 8),
    )
    return f(
        data["tmap"],
        data["samples_dF"],
        data["samples_dtheta"],
        data["curves_dF"],
        data["curves_dtheta"],
        data["target_dF"],
        umbrals,
        args.order,
        args.generator,
    )

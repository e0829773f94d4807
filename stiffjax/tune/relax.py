"""Smooth relaxations of the estimate's discontinuities (the training objective's path)."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from ..displacement import monotone_displacement
from ..estimator import signed_error
from ..polynomial import polyfit, polyval
from ..sampling import next_step, sample_position
from ..sensor import SensorModel, read_force
from ..topomap import read_rows
from ..types import PositionPolicy, TopoMap
from .types import Relax, RelaxedEstimate


def soft_clip(x, lo, hi, width):
    """A smooth ``clip(x, lo, hi)`` with rounded corners of size ``width``.

    Built from ``squareplus(u) = (u + sqrt(u² + 4)) / 2`` instead of softplus:
    its slope decays like ``1 / u²`` rather than ``e^{-u}``, so a step pushed
    far past the clip range still gets a usable gradient (a softplus corner
    underflows to exactly 0 in float32 a few dozen widths out).  Inside the
    range, at distance d from a bound, it differs from ``x`` by about
    ``width² / d``; at a bound by ``width``.
    """
    y = lo + width * jax.nn.squareplus((x - lo) / width)
    return hi - width * jax.nn.squareplus((hi - y) / width)


def relaxed_next_step(policy: PositionPolicy, dF, dtheta, relax: Relax):
    """:func:`stiffjax.next_step` with a sigmoid switch at R_max / 2 and a soft clip."""
    width = relax.clip_temp * (policy.max_step - policy.min_step)
    return next_step(
        policy,
        dF,
        dtheta,
        branch=lambda r, r_max: jax.nn.sigmoid((r - r_max / 2) / (relax.branch_temp * r_max)),
        clip=lambda x, lo, hi: soft_clip(x, lo, hi, width),
    )


def straight_through_round(x):
    """``round(x)`` forward, the identity's gradient backward."""
    return x + jax.lax.stop_gradient(jnp.round(x) - x)


def relaxed_read_force(sensor: SensorModel, key, force):
    """:func:`stiffjax.read_force` with straight-through quantisation.

    Same forward value (noise, rounding to the resolution, saturation), but
    the rounding passes the gradient through unchanged instead of zeroing it.
    """
    return read_force(sensor, key, force, quantize=straight_through_round)


def relaxed_sample_position(policy: PositionPolicy, measure, n: int, key, relax: Relax):
    """:func:`stiffjax.sample_position` with :func:`relaxed_next_step` (same key use).

    Returns:
      ``(samples_dF [n], samples_dtheta [n])``.
    """
    step = lambda pol, dF, dtheta: relaxed_next_step(pol, dF, dtheta, relax)
    return sample_position(policy, measure, n, key, step=step)


def smooth_signed_error(dtheta, z, eps):
    """Eq. 3 with a smooth signed square root (:func:`stiffjax.signed_error` with ``eps``)."""
    return signed_error(dtheta, z, eps)


def relaxed_estimate(
    tmap: TopoMap,
    samples_dF,
    samples_dtheta,
    target_dF,
    umbral,
    relax: Relax,
    *,
    order: int = 2,
    generator: str = "monotone",
) -> RelaxedEstimate:
    """Smooth Eqs. 3-6 for one object (the "training" umbral norm).

    Every active column j gives its own estimate Δθ_T,j and DP_j (what the
    hard estimator computes for j = j*); a softmin of the column-selection
    SSE mixes them.  As the temperatures go to 0 this is
    :func:`stiffjax.estimate_unchecked`.

    Args:
      tmap: the map.
      samples_dF, samples_dtheta: ``[n]`` initial samples.
      target_dF: ΔF_T.
      umbral: U in percent (may be traced: it is learned).
      relax: the temperatures.
      order: Eq. 5's number of coefficients (static, ``generator="paper"``).
      generator: the displacement generator (static).  ``"monotone"``
        evaluates :func:`stiffjax.displacement.monotone_displacement` per
        column (continuous in its inputs, no relaxation needed);
        ``"paper"`` Eqs. 5-6 with a floor under Eq. 6's square root.

    Returns:
      A :class:`RelaxedEstimate`.
    """
    dtype = tmap.z.dtype
    s_dF = jnp.asarray(samples_dF, dtype)
    s_dt = jnp.asarray(samples_dtheta, dtype)
    t_dF = jnp.asarray(target_dF, dtype)
    n = s_dF.shape[0]
    zs = read_rows(tmap, s_dF)  # [n, C]
    sse = jnp.sum((s_dt[:, None] - zs) ** 2, axis=0)
    logits = -sse / (relax.column_temp * n * tmap.gap_dtheta**2)
    logits = jnp.where(tmap.active, logits, -jnp.inf)
    w = jax.nn.softmax(logits)
    w = jnp.where(tmap.active, w, 0.0)
    eps = (relax.sqrt_eps * tmap.gap) ** 2
    err = smooth_signed_error(s_dt[:, None], zs, eps)  # [n, C]
    dp_j = jnp.max(jnp.abs(err), axis=0)
    z_t = read_rows(tmap, t_dF)  # [C]
    if generator == "paper":
        coef = jax.vmap(lambda e: polyfit(s_dF, e, order), in_axes=1)(err)  # [C, order]
        err_t = jax.vmap(polyval, in_axes=(0, None))(coef, t_dF)
        # Eq. 6 with a floor under the square root (its slope is infinite at 0).
        x = jnp.sign(err_t) * err_t**2 + z_t**2
        dth_j = jnp.sqrt(jnp.maximum(x, eps * 1e-4))
    else:  # the library's generator, column by column

        def column(z_n, z_target):
            return monotone_displacement(
                [s_dF[k] for k in range(n)],
                [s_dt[k] for k in range(n)],
                [z_n[k] for k in range(n)],
                t_dF,
                z_target,
            )[0]

        dth_j = jax.vmap(column, in_axes=(1, 0))(zs, z_t)
    dth = jnp.sum(jnp.where(tmap.active, w * dth_j, 0.0))
    dp = jnp.sum(jnp.where(tmap.active, w * dp_j, 0.0))
    u_abs = jnp.asarray(umbral, dtype) / 100.0 * tmap.gap
    p = jax.nn.sigmoid((dp - u_abs) / (relax.novelty_temp * tmap.gap))
    return RelaxedEstimate(dtheta=dth, dp=dp, p_novel=p, weights=w)

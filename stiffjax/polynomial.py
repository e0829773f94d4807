"""Fixed-shape least-squares polynomials (Eqs. 1 and 5).

The paper's "orden" is the number of coefficients: Eq. 5 sums ``k = 0 ..
orden - 1``.  Here ``order`` keeps that meaning: ``order=1`` is a constant,
``order=2`` (the default of the estimator) a straight line.  Coefficients
are stored lowest power first, ``p(x) = Σ_k b_k x^k``.

All functions are pure and shape-static, so they vmap over many fits at
once; the two common orders have closed forms (no linear solve).
"""

from __future__ import annotations

import jax.numpy as jnp


def polyval(coeffs, x):
    """Evaluate ``Σ_k coeffs[k] x^k`` by Horner's rule.

    Args:
      coeffs: ``[order]`` coefficients, lowest power first.
      x: array of any shape.

    Returns:
      Array shaped like ``x``.
    """
    acc = jnp.zeros_like(jnp.asarray(x, dtype=coeffs.dtype))
    for k in range(coeffs.shape[-1] - 1, -1, -1):
        acc = acc * x + coeffs[..., k]
    return acc


def polyfit(x, y, order: int, weights=None):
    """Least-squares polynomial through ``(x, y)`` with ``order`` coefficients.

    Args:
      x, y: ``[n]`` sample abscissae and values (``n >= order``).
      order: number of coefficients (static).  1 = mean, 2 = line.
      weights: optional ``[n]`` non-negative weights (0 drops a sample).

    Returns:
      ``[order]`` coefficients, lowest power first.  Degenerate abscissae
      (all equal) fall back to lower powers instead of producing NaN.
    """
    x = jnp.asarray(x)
    y = jnp.asarray(y, dtype=x.dtype)
    w = jnp.ones_like(x) if weights is None else jnp.asarray(weights, x.dtype)
    sw = jnp.maximum(jnp.sum(w), jnp.finfo(x.dtype).tiny)
    if order == 1:
        return (jnp.sum(w * y) / sw)[None]
    # Centre and scale x: the normal equations stay well conditioned for
    # force increments of any unit.
    xm = jnp.sum(w * x) / sw
    xs = jnp.sqrt(jnp.sum(w * (x - xm) ** 2) / sw)
    degenerate = xs <= 1e-6 * (jnp.abs(xm) + 1.0)
    xs = jnp.where(degenerate, 1.0, xs)
    u = (x - xm) / xs
    if order == 2:
        ym = jnp.sum(w * y) / sw
        slope_u = jnp.sum(w * u * (y - ym)) / jnp.maximum(
            jnp.sum(w * u * u), jnp.finfo(x.dtype).tiny
        )
        slope_u = jnp.where(degenerate, 0.0, slope_u)
        c = jnp.stack([ym, slope_u])
    else:
        v = u[:, None] ** jnp.arange(order)
        a = (v * w[:, None]).T @ v
        # A tiny ridge keeps exactly-determined fits solvable; in the scaled
        # variable it changes well-posed fits by ~1e-7 relative.
        a = a + 1e-7 * jnp.trace(a) / order * jnp.eye(order, dtype=x.dtype)
        c = jnp.linalg.solve(a, (v * w[:, None]).T @ y)
        c = jnp.where(degenerate, jnp.zeros_like(c).at[0].set(jnp.sum(w * y) / sw), c)
    return _unscale(c, xm, xs)


def _unscale(c, xm, xs):
    """Coefficients in ``u = (x - xm) / xs`` -> coefficients in ``x``."""
    order = c.shape[-1]
    # p(x) = Σ_k c_k ((x - xm)/xs)^k ; expand with binomials (order is small).
    out = jnp.zeros_like(c)
    for k in range(order):
        ck = c[k] / xs**k
        # (x - xm)^k = Σ_m C(k, m) x^m (-xm)^(k-m)
        for m in range(k + 1):
            out = out.at[m].add(ck * _binom(k, m) * (-xm) ** (k - m))
    return out


def _binom(n: int, k: int) -> float:
    from math import comb

    return float(comb(n, k))

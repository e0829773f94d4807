"""The GO signal (Section 3.2, Fig. 9) and the GO-shaped tension trajectory.

GO modulator, the VITE form (Bullock & Grossberg 1988) with G0 = 1:

    G(t) = t^m / (A^m + t^m),        t >= 0,

in ``[0, 1)``, non-decreasing, ``G(A) = 1/2``: ``A`` [s] is the time at
which the GO signal is half on, so a smaller A starts the move sooner.

The paper applies GO as a *feedback* sigmoid to the tension outputs.  Here
it gates the Difference Vector between target and present tensions, as the
VITE present-position integrator does:

    dA_i/dt = (G(t) / A) (A_i* - A_i),

with exponent ``m = 2`` this integrates in closed form, with ``u = t / A``:

    A_i(t) = A_i* - (A_i* - A_i(0)) exp(-(u - arctan u)).

So the tension trajectory is a function of ``t / A`` only (A sets the
convergence speed and nothing else), starts with zero slope and zero
acceleration (``u - arctan u ≈ u³/3``), converges exponentially, and is
monotone: it never overshoots the target for any A (a first-order
approach with a non-negative gain cannot cross its target).  It reaches 2 %
of the remaining move at ``t ≈ 5.3 A`` (:func:`go_settle_time`).
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from . import validate


def _check_A(A):
    if validate.is_concrete(A):
        validate.check_scalar_range("GO coefficient A (s)", A, lo=0.0, lo_open=True)


def go_signal(t, A, m: float = 2.0):
    """G(t) = t^m / (A^m + t^m): the GO modulator of Fig. 9, in [0, 1).

    Args:
      t: time(s) [s] from the start of the move (negative t gives 0).
      A: half-activation time [s] (> 0); broadcasts against ``t``.
      m: steepness exponent (> 0; VITE uses 2).

    Returns:
      G, same broadcast shape, non-decreasing in t.
    """
    _check_A(A)
    if validate.is_concrete(m):
        validate.check_scalar_range("GO exponent m", m, lo=0.0, lo_open=True)
    u = jnp.maximum(jnp.asarray(t, jnp.float32), 0.0) / jnp.asarray(A, jnp.float32)
    um = u**m
    return um / (1.0 + um)


def go_progress(t, A):
    """Fraction of the tension move done at time t: ``1 - exp(-(u - arctan u))``, ``u = t/A``.

    The closed-form solution of ``dP/dt = (G(t)/A)(1 - P)``, ``P(0) = 0``
    with the m = 2 GO signal: a sigmoid from 0 to 1, monotone.
    """
    _check_A(A)
    u = jnp.maximum(jnp.asarray(t, jnp.float32), 0.0) / jnp.asarray(A, jnp.float32)
    # u - arctan(u) loses every digit for small u; use its series there.
    phi = jnp.where(u < 1e-2, u**3 / 3.0 - u**5 / 5.0, u - jnp.arctan(u))
    return -jnp.expm1(-phi)


def go_trajectory(t, A_start, A_target, A):
    """GO-shaped tensions from ``A_start`` to ``A_target`` at times ``t``.

    Args:
      t: ``[T]`` times [s] from the start of the move.
      A_start: ``[..., k]`` present tensions (e.g. ``(K, K)`` at rest).
      A_target: ``[..., k]`` target tensions from the VAM.
      A: GO coefficient [s].

    Returns:
      ``[..., T, k]`` tensions ``A_start + P(t/A) (A_target - A_start)``.
    """
    p = go_progress(t, A)[:, None]  # [T, 1]
    a0 = jnp.asarray(A_start, jnp.float32)[..., None, :]
    a1 = jnp.asarray(A_target, jnp.float32)[..., None, :]
    return a0 + p * (a1 - a0)


def go_settle_time(A, tol: float = 0.02):
    """Time at which the GO move is within ``tol`` of its target: ``u - arctan u = ln(1/tol)``.

    Solved by Newton's method on u (10 iterations from ``u = ln(1/tol) + π/2``).
    """
    c = float(np.log(1.0 / tol))
    u = jnp.asarray(c + np.pi / 2, jnp.float32)
    for _ in range(10):
        u = u - (u - jnp.arctan(u) - c) / (u**2 / (1.0 + u**2))
    return u * jnp.asarray(A, jnp.float32)

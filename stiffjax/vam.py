"""Vector Associative Map: the motor command generator (Section 3.2, Eq. 7).

The VAM maps a *spatial* vector s = (K, Δθ) (co-contraction K and joint
displacement Δθ) to a *motor* vector r = (A1, A2) (agonist and antagonist
tensions; the paper's ΔA1, ΔA2 counted from the relaxed state A = 0):

    r̂ = W s̃,    s̃ = (s_1, ..., s_M, 1)

``W`` is ``[outputs, inputs + 1]``; its last column multiplies the constant
bias input, so an affine map (a rest offset) is represented exactly.

* Learning phase: an Endogenous Random Generator (ERG, :func:`erg_tensions`)
  drives the plant with random tension pairs; each pair settles to a
  position, which gives a training pair (s, r) (:func:`erg_sample`).  ``W``
  is the ordinary least-squares solution over those pairs
  (:func:`vam_fit`; the paper's "Least Square Method (LMS)").  The
  Difference Vector (DV) block of the VAM is the residual ``r - W s̃`` that
  least squares drives to its minimum.
* Actuation phase: Eq. 7, ``dW_ij/dt = η s_j (r_i - Σ_j W_ij s_j)``, the
  Widrow-Hoff rule, keeps adapting ``W`` to the pairs the plant produces
  (:func:`vam_step`).  It is SGD on ``½‖r - W s̃‖²``, so the same update is
  available as an optax transformation (:func:`vam_optax`,
  :func:`vam_loss`, :func:`vam_step_optax`).

Stability of Eq. 7: one step shrinks the error along s̃ by
``1 - η‖s̃‖²``, so it diverges once ``η ‖s̃‖² >= 2`` (for a batch step,
``η λ_max(E[s̃ s̃ᵀ]) >= 2``).  Eagerly that raises; under ``jit`` the step is
clamped to the stable normalised-LMS rate ``1 / λ`` and
:attr:`Status.VAM_UNSTABLE` is set in ``vam.status``.  Non-finite input
skips the step and sets :attr:`Status.NONFINITE`.

Needs JAX and optax only.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

from . import validate
from .status import Status

# Status bit of the motor command generator (the estimator uses 1, 2, 4, 8).


class VAM(NamedTuple):
    """State of a Vector Associative Map.

    Attributes:
      W: ``[outputs, inputs + 1]`` weights W_ij; column ``j = inputs`` is the
        bias (constant input 1).
      status: int32 bitfield: :attr:`Status.VAM_UNSTABLE` once a step was
        clamped, :attr:`Status.NONFINITE` once a step was skipped
        for non-finite input (sticky: OR-ed over steps).
    """

    W: jax.Array
    status: jax.Array

    @property
    def inputs(self) -> int:
        return self.W.shape[-1] - 1

    @property
    def outputs(self) -> int:
        return self.W.shape[-2]


def augment(s):
    """s̃ = (s, 1): append the bias input along the last axis."""
    s = jnp.asarray(s, jnp.float32)
    return jnp.concatenate([s, jnp.ones(s.shape[:-1] + (1,), s.dtype)], axis=-1)


def vam_init(inputs: int, outputs: int) -> VAM:
    """A VAM with zero weights (before any learning)."""
    return VAM(jnp.zeros((outputs, inputs + 1), jnp.float32), jnp.asarray(Status.OK, jnp.int32))


def vam_from_weights(W) -> VAM:
    """Wrap a ``[outputs, inputs + 1]`` weight matrix (last column = bias)."""
    W = jnp.asarray(W, jnp.float32)
    if np.ndim(W) != 2 or np.shape(W)[1] < 2:
        validate.fail(
            f"W must be [outputs, inputs + 1] with the bias last, got shape {np.shape(W)}."
        )
    return VAM(W, jnp.asarray(Status.OK, jnp.int32))


def _check_pairs(s, r, min_rows: int):
    validate.check_ndim("s", s, 2, "Pass the spatial vectors as [N, inputs].")
    validate.check_ndim("r", r, 2, "Pass the motor vectors as [N, outputs].")
    if np.shape(s)[0] != np.shape(r)[0]:
        validate.fail(
            f"s and r must hold the same number of pairs, got {np.shape(s)[0]} and "
            f"{np.shape(r)[0]}."
        )
    if np.shape(s)[0] < min_rows:
        validate.fail(
            f"least squares with {np.shape(s)[1]} inputs + bias needs at least {min_rows} "
            f"pairs, got {np.shape(s)[0]}: draw more ERG samples."
        )
    if validate.is_concrete(s, r):
        for name, x in (("s", s), ("r", r)):
            if not np.all(np.isfinite(np.asarray(x))):
                validate.fail(
                    f"{name} has non-finite values: drop ERG samples whose plant did not settle."
                )


def vam_fit(s, r, ridge: float = 0.0) -> VAM:
    """Learning phase: least-squares W on ERG pairs.

    Args:
      s: ``[N, inputs]`` spatial vectors (e.g. ``(K, Δθ)`` the plant settled at).
      r: ``[N, outputs]`` motor vectors (the ERG tensions that produced them).
      ridge: optional Tikhonov weight (0 = plain least squares).  Useful
        when the ERG excites some input direction poorly.

    Returns:
      The fitted :class:`VAM`; the fit residual is :func:`vam_residual`.

    Raises:
      StiffjaxInputError: (eager) wrong shapes, too few pairs, non-finite data.
    """
    _check_pairs(s, r, min_rows=np.shape(s)[-1] + 1 if np.ndim(s) == 2 else 1)
    X = augment(s)
    Y = jnp.asarray(r, jnp.float32)
    if (
        validate.is_concrete(X)
        and ridge == 0.0
        and np.linalg.matrix_rank(np.asarray(X)) < X.shape[1]
    ):
        validate.fail(
            "the ERG pairs do not span every input direction (rank-deficient s): widen the ERG "
            "ranges of K and tensions, or pass ridge > 0."
        )
    # Normal equations would square the condition number; solve the
    # (optionally ridge-augmented) least-squares problem directly.
    if ridge:
        m = X.shape[1]
        X = jnp.concatenate([X, jnp.sqrt(ridge) * jnp.eye(m, dtype=X.dtype)])
        Y = jnp.concatenate([Y, jnp.zeros((m, Y.shape[1]), Y.dtype)])
    sol = jnp.linalg.lstsq(X, Y)[0]  # [inputs + 1, outputs]
    return VAM(sol.T, jnp.asarray(Status.OK, jnp.int32))


def vam_apply(vam: VAM, s):
    """r̂ = W s̃ for ``s`` of shape ``[..., inputs]`` (vmappable)."""
    return augment(s) @ vam.W.T


def vam_residual(vam: VAM, s, r):
    """RMS of ``r - W s̃`` per output (the fit residual): ``[outputs]``."""
    e = jnp.asarray(r, jnp.float32) - vam_apply(vam, s)
    return jnp.sqrt(jnp.mean(e**2, axis=0))


def vam_loss(W, s, r):
    """½‖r - W s̃‖², averaged over the batch when ``s`` is ``[N, inputs]``.

    Eq. 7 is gradient descent on this loss: ``-∂L/∂W_ij = s̃_j (r_i - Σ W_ij s̃_j)``.
    """
    e = jnp.asarray(r, jnp.float32) - augment(s) @ W.T
    return 0.5 * jnp.mean(jnp.sum(jnp.atleast_2d(e) ** 2, axis=-1))


def stability_bound(s):
    """λ = largest eigenvalue of E[s̃ s̃ᵀ] (``‖s̃‖²`` for one sample).

    Eq. 7 with learning rate η is stable on these inputs iff ``η λ < 2``.
    """
    X = jnp.atleast_2d(augment(s))
    if X.shape[0] == 1:  # rank one: the eigenvalue is |s~|^2
        return jnp.sum(X**2)
    return jnp.linalg.eigvalsh(X.T @ X / X.shape[0])[-1]


def vam_step(vam: VAM, s, r, lr) -> VAM:
    """One Euler step of Eq. 7, ``W += η (r - W s̃) s̃ᵀ``.

    Args:
      vam: current state.
      s: ``[inputs]`` one spatial vector, or ``[N, inputs]`` (the step then
        uses the mean of the per-pair updates, i.e. batch SGD).
      r: ``[outputs]`` or ``[N, outputs]`` the motor vector that produced it.
      lr: η, the learning rate (``η dt`` of the continuous law).

    Returns:
      The updated :class:`VAM`.  See the module doc for the stability clamp
      and the status bits set under ``jit``.

    Raises:
      StiffjaxInputError: (eager) shapes that do not match the VAM, a
        non-finite pair, or ``η λ >= 2`` (the update would diverge).
    """
    if np.shape(s)[-1] != vam.inputs or np.shape(r)[-1] != vam.outputs:
        validate.fail(
            f"this VAM maps {vam.inputs} inputs to {vam.outputs} outputs, got s {np.shape(s)} "
            f"and r {np.shape(r)}."
        )
    if validate.is_concrete(s, r, lr):
        if not (np.all(np.isfinite(np.asarray(s))) and np.all(np.isfinite(np.asarray(r)))):
            validate.fail(
                "vam_step got a non-finite (s, r) pair: skip readings from an unsettled plant."
            )
        lam = float(stability_bound(s))
        validate.check_scalar_range("lr (Eq. 7 learning rate)", lr, lo=0.0)
        if float(lr) * lam >= 2.0:
            validate.fail(
                f"learning rate {float(lr):.4g} diverges on these inputs: Eq. 7 is stable only for "
                f"lr * |s~|^2 < 2 (here |s~|^2 = {lam:.4g}, so lr < {2.0 / lam:.4g}); lower lr or "
                "scale the inputs."
            )
    return vam_step_unchecked(vam, s, r, lr)


def vam_step_unchecked(vam: VAM, s, r, lr) -> VAM:
    """:func:`vam_step` without the eager checks (scans, jit)."""
    X = jnp.atleast_2d(augment(s))
    R = jnp.atleast_2d(jnp.asarray(r, jnp.float32))
    lr = jnp.asarray(lr, jnp.float32)
    lam = stability_bound(s)
    unstable = ~(lr * lam < 2.0)
    # Clamp to the normalised-LMS rate 1/λ (fastest non-oscillating step).
    lr_eff = jnp.where(unstable, 1.0 / jnp.maximum(lam, 1e-30), lr)
    finite = jnp.all(jnp.isfinite(X)) & jnp.all(jnp.isfinite(R)) & jnp.isfinite(lr)
    E = R - X @ vam.W.T
    dW = lr_eff * (E.T @ X) / X.shape[0]
    W = jnp.where(finite, vam.W + jnp.where(finite, dW, 0.0), vam.W)
    status = (
        vam.status
        | jnp.where(unstable & finite, Status.VAM_UNSTABLE, Status.OK)
        | jnp.where(finite, Status.OK, Status.NONFINITE)
    ).astype(jnp.int32)
    return VAM(W, status)


def vam_optax(lr) -> optax.GradientTransformation:
    """Eq. 7 as an optax transformation: plain SGD with step ``lr`` on :func:`vam_loss`.

    ``optax.sgd(lr)`` applied to ``∇_W vam_loss`` gives exactly the weights of
    :func:`vam_step` (for a stable ``lr``).  Chain other transformations
    (momentum, clipping) in front of it to get variants of the rule.
    """
    return optax.sgd(lr)


def vam_step_optax(vam: VAM, opt: optax.GradientTransformation, opt_state, s, r):
    """One optax update of ``vam.W`` on ``vam_loss``; returns ``(vam, opt_state)``.

    A non-finite pair leaves ``W`` unchanged and sets :attr:`Status.NONFINITE`.
    """
    g = jax.grad(vam_loss)(vam.W, s, r)
    updates, new_state = opt.update(g, opt_state, vam.W)
    W = optax.apply_updates(vam.W, updates)
    ok = jnp.all(jnp.isfinite(W))
    status = (vam.status | jnp.where(ok, Status.OK, Status.NONFINITE)).astype(jnp.int32)
    return VAM(jnp.where(ok, W, vam.W), status), new_state


def vam_adapt(vam: VAM, s, r, lr) -> VAM:
    """Eq. 7 over a sequence of pairs, one step per pair (a ``lax.scan``).

    Args:
      s: ``[T, inputs]``, r: ``[T, outputs]`` pairs in the order met.

    Returns:
      The final :class:`VAM`.
    """

    def body(v, sr):
        return vam_step_unchecked(v, sr[0], sr[1], lr), None

    out, _ = jax.lax.scan(body, vam, (jnp.asarray(s, jnp.float32), jnp.asarray(r, jnp.float32)))
    return out


# ------------------------------------------------------------------ ERG
def erg_tensions(key, n: int, K_range=(0.0, 1.0)):
    """Endogenous Random Generator: ``n`` random admissible tension pairs.

    Co-contraction ``K = (A1 + A2) / 2`` is uniform in ``K_range`` and the
    tension difference ``A1 - A2`` uniform in the widest interval that keeps
    both tensions in ``[0, 1]``, ``|A1 - A2| <= 2 min(K, 1 - K)``: the draws
    cover every (K, position) the opponent pair can hold.

    Returns:
      ``[n, 2]`` tensions ``(A1, A2)``.
    """
    lo, hi = K_range
    if validate.is_concrete(lo, hi) and not (0.0 <= float(lo) < float(hi) <= 1.0):
        validate.fail(
            f"K_range must satisfy 0 <= lo < hi <= 1 (tensions live in [0, 1]), got {K_range}."
        )
    kk, kd = jax.random.split(key)
    K = jax.random.uniform(kk, (n,), minval=lo, maxval=hi)
    half = jnp.minimum(K, 1.0 - K)
    d = jax.random.uniform(kd, (n,), minval=-1.0, maxval=1.0) * 2.0 * half
    return jnp.stack([K + d / 2, K - d / 2], axis=-1)


def erg_sample(key, n: int, plant: Callable, *, K_range=(0.0, 1.0), noise_std: float = 0.0):
    """ERG learning data: random tensions, the positions they settle to.

    Args:
      key: ``jax.random`` key (tensions and position-reading noise).
      n: number of ERG movements (static).
      plant: ``plant(A) -> Δθ``, pure: the settled position under tensions
        ``A = (A1, A2)`` (e.g. :func:`stiffjax.joint.equilibrium` or a
        :func:`stiffjax.joint.simulate` run to rest).  Called under ``vmap``.
      K_range: range of co-contraction the ERG explores.
      noise_std: std of the position reading noise (same unit as Δθ).

    Returns:
      ``(s [n, 2] = (K, Δθ), r [n, 2] = (A1, A2))`` ready for :func:`vam_fit`.
    """
    ka, kn = jax.random.split(key)
    A = erg_tensions(ka, n, K_range)
    x = jax.vmap(plant)(A)
    x = x + noise_std * jax.random.normal(kn, x.shape, x.dtype)
    K = jnp.mean(A, axis=-1)
    return jnp.stack([K, x], axis=-1), A

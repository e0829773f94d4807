"""Analytic opponent-muscle finger joint, FLETE style (Section 3.3).

One revolute joint (angle θ [rad], 0 at first contact with the object,
positive = flexion into the object) driven by an agonist (flexor, tension
A1) and an antagonist (extensor, tension A2), tensions in ``[0, 1]``.

Muscle model (a λ / equilibrium-point model of each muscle with its spinal
stretch reflex, the mechanism FLETE uses to "factorise length and tension"):
each muscle is a spring pulling the joint towards its own commanded angle,
``+2 θ_s A1`` for the agonist and ``-2 θ_s A2`` for the antagonist, with half
the reflex stiffness ``k(S) = k0 + k1 S`` each, where ``S = A1 + A2`` is the
total co-activation shared by the two reflex arcs, and a viscosity
``b(S) = b0 + b1 S`` (muscle viscosity rises with activation):

    τ_1 = g1 k(S)/2 (2 θ_s A1 - θ),        τ_2 = g2 k(S)/2 (-2 θ_s A2 - θ),
    I θ'' = τ_1 + τ_2 - b(S) θ' - L F(L θ⁺) - τ_ext.

With equal muscle gains ``g1 = g2 = 1`` this factorises exactly:

* position from the tension *difference*: free equilibrium
  ``θ_c = θ_s (A1 - A2)``, independent of co-contraction;
* stiffness from the tension *sum*: ``κ = k0 + k1 (A1 + A2) = k0 + 2 k1 K``
  with co-contraction ``K = (A1 + A2) / 2``.

So ``A1 = K + θ/(2 θ_s)``, ``A2 = K - θ/(2 θ_s)``: the map the VAM learns is
affine in ``(K, θ)`` (:func:`tensions_for`).  Unequal gains (a weakened
muscle, :func:`with_gains`) keep it affine but shift it, which is what the
Eq. 7 online update must follow.

Contact: the fingertip, at lever arm L from the joint, presses the object
by ``δ = L θ⁺`` [mm]; the object pushes back with ``F(δ)`` [N] from its law
(:mod:`stiffjax.laws`), a torque ``L F``.  ``τ_ext`` is an external load
torque opposing flexion [N·mm].

Force channel: at the equilibrium ``κ (θ_c - θ) = L F + τ_ext``, so the
joint presses with ``F_T`` at ``θ_T`` when it is commanded to the virtual
angle ``θ_c = θ_T + L F_T / κ(K)`` (:func:`virtual_target`): a compliant
joint holds a force by aiming past the surface.  Larger K means a stiffer
joint: less deflection under an unmodelled load, more force error from a
position error.

Default parameters (:class:`JointParams`): a 50 g finger segment at
L = 50 mm (I = 0.125 N·mm·s²/rad), θ_s = 1.5 rad per unit tension
difference, k0 = 500 and k1 = 5000 N·mm/rad (κ = 2500 N·mm/rad, a 1 N/mm
fingertip at the paper's K = 0.2), b0 = 60, b1 = 300 N·mm·s/rad (over-damped
on the free joint and about critically damped against the stiffest objects
of :func:`stiffjax.laws.sample_objects`).

Admissible co-contraction: ``0 < K < 1`` (both tensions in [0, 1]); the
angles a given K can hold are ``|θ_c| <= 2 θ_s min(K, 1 - K)``.

Integration (:func:`simulate`): ``lax.scan`` over per-step tension commands
``[T, 2]``, the same array the MJX finger of ``sims`` takes; semi-implicit
Euler, implicit in the muscle stiffness and damping (stable for any
co-contraction), explicit in the contact force.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from . import laws, validate
from .status import Status

# Status bits of the motor side (the estimator uses 1, 2, 4, 8; the VAM 64).

K_EPS = 1e-3  # K is clipped to [K_EPS, 1 - K_EPS] under jit


class JointParams(NamedTuple):
    """Parameters of the analytic opponent-muscle joint (units in the module doc).

    Attributes:
      theta_span: θ_s [rad]: free equilibrium angle per unit tension difference.
      k0: reflex stiffness at zero co-activation [N·mm/rad].
      k1: stiffness per unit of summed tension S = A1 + A2 [N·mm/rad].
      b0: viscosity at zero co-activation [N·mm·s/rad].
      b1: viscosity per unit of S [N·mm·s/rad].
      inertia: I [N·mm·s²/rad] (kg·mm² / 1000).
      lever: L, joint to fingertip contact [mm].
      gain1, gain2: muscle gains g1 (agonist), g2 (antagonist); 1 = nominal.
    """

    theta_span: float = 1.5
    k0: float = 500.0
    k1: float = 5000.0
    b0: float = 60.0
    b1: float = 300.0
    inertia: float = 0.125
    lever: float = 50.0
    gain1: float = 1.0
    gain2: float = 1.0


class JointTrajectory(NamedTuple):
    """Output of :func:`simulate`, every field ``[T]`` (one entry per step, after it).

    Attributes:
      theta: joint angle [rad] from first contact.
      omega: angular velocity [rad/s].
      force: contact force on the object [N] (0 out of contact).
    """

    theta: jax.Array
    omega: jax.Array
    force: jax.Array


def with_gains(params: JointParams, gain1=None, gain2=None) -> JointParams:
    """The same joint with changed muscle gains (a plant change for Eq. 7)."""
    return params._replace(
        gain1=params.gain1 if gain1 is None else gain1,
        gain2=params.gain2 if gain2 is None else gain2,
    )


def check_K(K):
    """Eager check of the co-contraction: ``0 < K < 1``."""
    if validate.is_concrete(K):
        k = np.asarray(K)
        if not np.all(np.isfinite(k)) or np.any(k <= 0.0) or np.any(k >= 1.0):
            validate.fail(
                f"co-contraction K must be in the open interval (0, 1) (both tensions live in "
                f"[0, 1] and K is their mean), got {K!r}; the paper uses K = 0.2."
            )


def clip_K(K):
    """``(K clipped to [K_EPS, 1 - K_EPS], status)`` for use under jit (NaN -> 0.5)."""
    K = jnp.asarray(K, jnp.float32)
    bad = ~((K > 0.0) & (K < 1.0))
    Kc = jnp.clip(jnp.where(jnp.isfinite(K), K, 0.5), K_EPS, 1.0 - K_EPS)
    return Kc, jnp.where(bad, Status.K_RANGE, Status.OK).astype(jnp.int32)


def reflex_stiffness(params: JointParams, A1, A2):
    """k(S) = k0 + k1 (A1 + A2)."""
    return params.k0 + params.k1 * (A1 + A2)


def stiffness(params: JointParams, A1, A2):
    """Joint stiffness of the muscle pair, ``κ = k(S) (g1 + g2) / 2`` [N·mm/rad]."""
    return reflex_stiffness(params, A1, A2) * (params.gain1 + params.gain2) / 2


def stiffness_at(params: JointParams, K):
    """κ at co-contraction K (``S = 2K``)."""
    return stiffness(params, K, K)


def damping(params: JointParams, A1, A2):
    """b(S) = b0 + b1 (A1 + A2) [N·mm·s/rad]."""
    return params.b0 + params.b1 * (A1 + A2)


def command_angle(params: JointParams, A1, A2):
    """θ_c = 2 θ_s (g1 A1 - g2 A2) / (g1 + g2): the free, unloaded equilibrium [rad]."""
    g1, g2 = params.gain1, params.gain2
    return 2.0 * params.theta_span * (g1 * A1 - g2 * A2) / (g1 + g2)


def muscle_torque(params: JointParams, A1, A2, theta):
    """τ_1 + τ_2 = κ (θ_c - θ) [N·mm]."""
    return stiffness(params, A1, A2) * (command_angle(params, A1, A2) - theta)


def joint_torque(params: JointParams, A1, A2, theta, omega):
    """Muscle-pair torque on the joint, ``κ (θ_c - θ) - b ω`` [N·mm].

    The per-step law to apply as a plain torque (motor) actuator when the
    same tension commands drive another plant, e.g. the MJX finger: the
    simulator then supplies θ, ω and the contact.
    """
    return muscle_torque(params, A1, A2, theta) - damping(params, A1, A2) * omega


def contact_force(params: JointParams, obj, theta):
    """Object reaction F(L θ⁺) [N]; zero when ``obj`` is None."""
    if obj is None:
        return jnp.zeros_like(jnp.asarray(theta, jnp.float32))
    return laws.force(obj, params.lever * jnp.maximum(theta, 0.0))


def equilibrium(params: JointParams, A, load=0.0, obj=None, iters: int = 60):
    """Static equilibrium angle under tensions ``A = (A1, A2)`` [rad].

    Solves ``κ (θ_c - θ) = L F(L θ⁺) + τ_ext``: in closed form without an
    object, by bisection with one (the left side falls and the right side
    rises with θ, so the root is unique).

    Args:
      params: joint parameters.
      A: ``[..., 2]`` tensions.
      load: τ_ext [N·mm] opposing flexion.
      obj: optional :class:`stiffjax.laws.Objects` (one object, or broadcast).
      iters: bisection iterations (static).
    """
    A = jnp.asarray(A, jnp.float32)
    A1, A2 = A[..., 0], A[..., 1]
    kap = stiffness(params, A1, A2)
    free = command_angle(params, A1, A2) - load / kap
    if obj is None:
        return free

    def g(th):
        return kap * (free - th) - params.lever * contact_force(params, obj, th)

    th = bisect_root(g, jnp.minimum(free, 0.0), jnp.maximum(free, 0.0), iters)
    # Out of contact the free equilibrium is the answer.
    return jnp.where(free <= 0.0, free, th)


def bisect_root(g, lo, hi, iters: int):
    """Root of a function that falls through zero on ``[lo, hi]`` (elementwise, fixed iterations).

    ``g(lo) > 0 > g(hi)``; the equilibria of this module (muscle pull minus
    object push) all have that shape.  Returns the bracket's midpoint.
    """

    def body(_, lh):
        lo, hi = lh
        mid = 0.5 * (lo + hi)
        pos = g(mid) > 0
        return jnp.where(pos, mid, lo), jnp.where(pos, hi, mid)

    lo, hi = jax.lax.fori_loop(0, iters, body, (lo, hi))
    return 0.5 * (lo + hi)


def tensions_for(params: JointParams, K, theta):
    """Exact inverse of the unloaded plant: tensions that hold ``theta`` at co-contraction K.

    ``A1 = θ/(2 θ_s) + 2 g2 K / (g1 + g2)``, ``A2 = 2K - A1`` (``K ± θ/(2 θ_s)``
    at nominal gains).  The reference the VAM must learn.

    Returns:
      ``[..., 2]`` tensions (not clipped).
    """
    g1, g2 = params.gain1, params.gain2
    A1 = theta / (2.0 * params.theta_span) + 2.0 * g2 * K / (g1 + g2)
    return jnp.stack([A1, 2.0 * K - A1], axis=-1)


def admissible(A, tol: float = 1e-6):
    """True when both tensions are in [0, 1] (up to ``tol``)."""
    A = jnp.asarray(A)
    return jnp.all((A >= -tol) & (A <= 1.0 + tol), axis=-1)


def clip_tensions(A):
    """``(A clipped into [0, 1], Status.UNREACHABLE where it had to be)``; NaN -> 0."""
    A = jnp.asarray(A, jnp.float32)
    ok = admissible(A) & jnp.all(jnp.isfinite(A), axis=-1)
    Ac = jnp.clip(jnp.where(jnp.isfinite(A), A, 0.0), 0.0, 1.0)
    return Ac, jnp.where(ok, Status.OK, Status.UNREACHABLE).astype(jnp.int32)


def virtual_target(params: JointParams, K, theta_T, F_T):
    """Force channel: the command angle that holds ``F_T`` at ``theta_T``.

    ``θ_c = θ_T + L F_T / κ(K)`` (equilibrium ``κ (θ_c - θ_T) = L F_T``).

    Args:
      K: co-contraction.
      theta_T: target angle [rad] (the estimator's Δθ_T / L).
      F_T: target force [N].
    """
    return theta_T + params.lever * F_T / stiffness_at(params, K)


def max_force(params: JointParams, K, theta_T=0.0, lever=None):
    """Largest force the joint can hold at ``theta_T`` with co-contraction K [N].

    The tension difference is at most ``2 min(K, 1 - K)``, so
    ``θ_c <= 2 θ_s min(K, 1 - K)`` (nominal gains).  ``lever`` [mm]: the
    force's lever about the joint (default ``params.lever``; the MJX finger
    passes its identified force channel's ``c0``).
    """
    top = 2.0 * params.theta_span * jnp.minimum(K, 1.0 - K)
    arm = params.lever if lever is None else lever
    return (top - theta_T) * stiffness_at(params, K) / arm


def rest_tensions(K):
    """Tensions at rest on the object (θ = 0, no force): ``(K, K)``."""
    K = jnp.asarray(K, jnp.float32)
    return jnp.stack([K, K], axis=-1)


def simulate(
    params: JointParams, tensions, dt: float, obj=None, load=0.0, theta0=0.0, omega0=0.0
) -> JointTrajectory:
    """Integrate the joint under per-step tension commands (``lax.scan``).

    Args:
      params: joint parameters.
      tensions: ``[T, 2]`` commands (A1, A2) held over each step.
      dt: time step [s] (static; 5e-4 resolves the stiffest default contact).
      obj: optional :class:`stiffjax.laws.Objects` for one object (the
        object surface is at θ = 0).
      load: τ_ext [N·mm], scalar or ``[T]`` per step.
      theta0, omega0: initial state.

    Returns:
      :class:`JointTrajectory` of ``[T]`` arrays.
    """
    tensions = jnp.asarray(tensions, jnp.float32)
    T = tensions.shape[0]
    load = jnp.broadcast_to(jnp.asarray(load, jnp.float32), (T,))
    I = params.inertia

    def step(state, x):
        th, om = state
        A, tau_ext = x
        A1, A2 = A[0], A[1]
        kap = stiffness(params, A1, A2)
        b = damping(params, A1, A2)
        tau_c = params.lever * contact_force(params, obj, th)
        # Implicit in the muscle spring and viscosity: θ' = θ + dt ω'.
        num = I * om / dt + kap * (command_angle(params, A1, A2) - th) - tau_c - tau_ext
        om_new = num / (I / dt + b + kap * dt)
        th_new = th + dt * om_new
        f = contact_force(params, obj, th_new)
        return (th_new, om_new), (th_new, om_new, f)

    init = (jnp.asarray(theta0, jnp.float32), jnp.asarray(omega0, jnp.float32))
    _, (th, om, f) = jax.lax.scan(step, init, (tensions, load))
    return JointTrajectory(th, om, f)

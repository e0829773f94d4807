"""The force channel of the MJX fingertip: its lever, identified by settles, and its uses.

At rest the muscle torque balances the contact:
``κ(K) (θ_c - θ) = L_eff(θ) F`` [L_eff in mm].  The effective lever of the
fingertip force is identified on MJX by settles against linear objects
(:func:`identify_force_channel`, least squares ``L_eff = c0 + c2 θ²``;
geometry predicts ``100 cos θ`` mm: the contact normal stays vertical and
passes through the tip sphere's centre).  The joint then aims at
``θ_c = θ_T + L_eff(θ_T) (F_T + F_0) / κ(K)`` (:func:`virtual_angle`): a
compliant joint holds a force by aiming past the surface.

On physics objects (pin beds, ``sims.load("finger", objects="physics")``)
the force the finger reads is the hinge's constraint load over the fixed
lever ``plat.lever`` (what a joint torque sensor reads), so at rest, where
the muscle torque carries that load alone, the lever is ``plat.lever``
exactly: :func:`default_channel` gives it (``c2 = 0``), and
:func:`identify_force_channel` on pin beds finds it.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from stiffjax import joint, laws

from .finger import check_finger
from .finger_control import MJX_PARAMS, STEPS, TIP_MM, linear_objects, settle
from .platforms import Platform


class ForceChannel(NamedTuple):
    """Identified static lever of the fingertip force, ``L_eff(θ) = c0 + c2 θ²`` [mm], θ in rad.

    Attributes:
      c0, c2: coefficients; residual: RMS fit residual [mm]; n: settles used.
    """

    c0: float
    c2: float
    residual: float
    n: int


GEOMETRIC_CHANNEL = ForceChannel(TIP_MM, -TIP_MM / 2.0, 0.0, 0)  # 100 cos θ to second order


def default_channel(plat: Platform) -> ForceChannel:
    """The force channel of a finger: :data:`GEOMETRIC_CHANNEL` on law objects (the touch
    sensor's contact normal, ``100 cos θ`` mm), the reading's own lever ``plat.lever`` on
    physics objects (their force is the hinge load over it)."""
    check_finger(plat)
    if plat.physics:
        return ForceChannel(1e3 * float(plat.lever), 0.0, 0.0, 0)
    return GEOMETRIC_CHANNEL


def identify_force_channel(
    plat: Platform,
    *,
    params: joint.JointParams = MJX_PARAMS,
    steps: int = STEPS,
    batch: int = 4,
    k_obj=(0.5, 1.0, 2.0, 4.0),
    commands=((0.2, 0.12), (0.2, 0.3), (0.5, 0.2), (0.5, 0.12)),
) -> ForceChannel:
    """Identify the static force lever ``L_eff(θ)`` of the MJX fingertip by settles.

    Each (K, θ_c) command (rad) is held against each linear object ``k_obj``
    [N/mm]; at rest ``κ(K) (θ_c - θ) = L_eff(θ) F``, so every settle gives one
    ``L_eff = κ (θ_c - θ) / F`` and least squares fits ``c0 + c2 θ²``.
    Settles above ``plat.force_limit`` (tendon saturation) are dropped.

    Returns:
      :class:`ForceChannel` (expect about ``c0 = 100``, ``c2 = -50`` mm).
    """
    check_finger(plat)
    K = np.repeat([c[0] for c in commands], len(k_obj)).astype(np.float32)
    th_c = np.repeat([c[1] for c in commands], len(k_obj)).astype(np.float32)
    ks = np.tile(np.asarray(k_obj, np.float32), len(commands))
    A = np.asarray(joint.tensions_for(params, jnp.asarray(K), jnp.asarray(th_c)))
    theta, F, ok = settle(
        plat, linear_objects(ks), jnp.asarray(A), params=params, steps=steps, batch=batch
    )
    kap = np.asarray(joint.stiffness_at(params, jnp.asarray(K)))
    ok &= (F > 0.5) & (F < plat.force_limit)  # above it the tendons saturate (300 N)
    lev = kap * (th_c - theta) / np.maximum(F, 1e-9)
    X = np.stack([np.ones_like(theta), theta**2], axis=1)[ok]
    c = np.linalg.lstsq(X, lev[ok], rcond=None)[0]
    res = float(np.sqrt(np.mean((X @ c - lev[ok]) ** 2)))
    return ForceChannel(float(c[0]), float(c[1]), res, int(ok.sum()))


def lever(channel: ForceChannel, theta):
    """L_eff(θ) [mm]."""
    return channel.c0 + channel.c2 * theta**2


def virtual_angle(params: joint.JointParams, channel: ForceChannel, K, theta_T, F_abs):
    """Force channel: ``θ_c = θ_T + L_eff(θ_T) F / κ(K)`` [rad] (F absolute touch force, N)."""
    return theta_T + lever(channel, theta_T) * F_abs / joint.stiffness_at(params, K)


def predicted_force(
    params: joint.JointParams,
    obj: laws.Objects,
    K,
    theta_c,
    load=0.0,
    channel: ForceChannel = GEOMETRIC_CHANNEL,
    iters: int = 60,
):
    """Static equilibrium of the muscle model on the finger: the force [N] it settles at.

    Solves ``κ (θ_c - θ) - τ_ext = L_eff(θ) F(100 sin θ)`` by bisection on θ
    in ``[0, θ_c]`` (unique: the left side falls, the right side rises);
    the reference for the external-load behaviour.  Vectorised over
    ``obj`` / ``K`` / ``theta_c`` / ``load``.
    """
    kap = joint.stiffness_at(params, jnp.asarray(K, jnp.float32))

    def g(th):
        return (
            kap * (theta_c - th) - load - lever(channel, th) * laws.force(obj, TIP_MM * jnp.sin(th))
        )

    lo = jnp.zeros_like(kap * theta_c)
    th = joint.bisect_root(g, lo, jnp.maximum(jnp.asarray(theta_c, jnp.float32) + lo, 0.0), iters)
    return laws.force(obj, TIP_MM * jnp.sin(th))

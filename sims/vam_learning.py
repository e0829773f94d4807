"""The VAM of the MJX finger: learned from ERG settles, adapted online by Eq. 7.

Learned on MJX (:func:`learn_vam_mjx`): the ERG draws random tension
pairs, each held constant on the MJX finger pressing a free plate until it
settles; least squares on ``(K, θ_settled [rad]) -> (A1, A2)``
(``stiffjax.vam_fit``).  Adapted online by Eq. 7 from the grasps it
commands (:func:`adapt_vam_mjx`): each settled grasp gives the pair (K, the
angle its tensions would have held without the object) -> its tensions, so
an unmodelled load is learned within a round of grasps.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from stiffjax import joint
from stiffjax.grasp_metrics import GraspOut
from stiffjax.vam import VAM, vam_adapt, vam_apply, vam_fit

from .finger import check_finger
from .finger_control import MJX_PARAMS, STEPS, free_objects, settle
from .force_channel import GEOMETRIC_CHANNEL, ForceChannel, lever
from .objects import fail
from .platforms import Platform


def erg_tensions_mjx(key, n: int, K_range=(0.1, 0.9), diff_range=(-0.1, 0.3)):
    """ERG draws for the finger: K ~ U(K_range), A1 - A2 ~ U(diff_range) within ``2 min(K, 1 - K)``.

    The difference range keeps the fingertip inside the finger's working
    range (θ_c = θ_s (A1 - A2) in about [-9, 26] degrees).
    """
    kk, kd = jax.random.split(key)
    K = jax.random.uniform(kk, (n,), minval=K_range[0], maxval=K_range[1])
    half = 2.0 * jnp.minimum(K, 1.0 - K)
    d = jnp.clip(
        jax.random.uniform(kd, (n,), minval=diff_range[0], maxval=diff_range[1]), -half, half
    )
    return jnp.stack([K + d / 2, K - d / 2], axis=-1)


def learn_vam_mjx(
    plat: Platform,
    key,
    n: int = 64,
    *,
    params: joint.JointParams = MJX_PARAMS,
    steps: int = STEPS,
    batch: int | None = None,
    K_range=(0.1, 0.9),
    diff_range=(-0.1, 0.3),
):
    """VAM learning phase on the MJX finger: ERG tensions, settled angles, least squares.

    Args:
      plat: ``sims.load("finger")``.
      key: ``jax.random`` key of the ERG.
      n: ERG movements; batch: objects per compiled run (default n).
      params: the muscle model the tensions drive.
      steps: steps each movement is held.

    Returns:
      ``(vam, residual [2], used)``: the :class:`stiffjax.VAM` mapping
      ``(K, θ [rad]) -> (A1, A2)``, the RMS fit residual per output and the
      number of settled movements used.
    """
    check_finger(plat)
    A = erg_tensions_mjx(key, n, K_range, diff_range)
    theta, _, ok = settle(plat, free_objects(n), A, params=params, steps=steps, batch=batch)
    if ok.sum() < 3:
        fail(f"only {int(ok.sum())} of {n} ERG movements settled in {steps} steps: raise steps.")
    s = np.stack([np.asarray(A).mean(axis=1), theta], axis=1)[ok]
    r = np.asarray(A)[ok]
    vam = vam_fit(s, r)
    res = np.sqrt(np.mean((r - np.asarray(vam_apply(vam, s))) ** 2, axis=0))
    return vam, res, int(ok.sum())


def adapt_vam_mjx(
    plat: Platform,
    vam: VAM,
    out: GraspOut,
    *,
    channel: ForceChannel = GEOMETRIC_CHANNEL,
    params: joint.JointParams = MJX_PARAMS,
    lr=0.5,
):
    """Eq. 7 online: adapt the VAM to the grasps it has just commanded.

    Each settled grasp is one (s, r) pair of the actuation phase: ``r`` the
    target tensions it commanded (A1, A2), ``s = (K, θ_v)`` with K their mean
    (as :func:`learn_vam_mjx` pairs them) and ``θ_v = θ_end + L_eff(θ_end)
    F / κ(K)`` the angle those tensions would have held without the object
    (the force channel of :func:`virtual_angle` run backwards on the
    measured angle and force).  What else moved the joint (an external load,
    a weakened muscle) stays in ``θ_v``: that is what the VAM has to learn.
    One Eq. 7 step per pair, in object order (:func:`stiffjax.vam_adapt`);
    flagged grasps are skipped.

    Args:
      plat: ``sims.load("finger")``.
      vam: the VAM that commanded ``out``.
      out: :func:`grasp_mjx`'s result.
      channel, params: as given to :func:`grasp_mjx`.
      lr: η of Eq. 7 (stable while ``lr |s̃|² < 2``, ``|s̃|² = 1 + K² + θ_v²``).

    Returns:
      ``(vam, used)``: the adapted :class:`stiffjax.VAM` and the number of
      grasps it learned from.

    Raises:
      StiffjaxInputError: not the finger, a VAM that is not 2 -> 2, a
        learning rate that is not a positive number or would diverge on these
        pairs, or no usable grasp.
    """
    check_finger(plat)
    if not isinstance(vam, VAM) or vam.inputs != 2 or vam.outputs != 2:
        fail("vam must be a stiffjax VAM mapping (K, theta) -> (A1, A2) (W of shape [2, 3]).")
    if not isinstance(lr, (int, float, np.floating, np.integer)) or not lr > 0:
        fail(f"lr (Eq. 7 learning rate) must be a positive number, got {lr!r}.")
    use = (np.asarray(out.status) == 0) & np.isfinite(out.theta_end) & np.isfinite(out.force)
    if not use.any():
        fail(
            "no settled, unflagged grasp to adapt the VAM on (out.status is non-zero for every "
            "object)."
        )
    th = out.theta_end[use]
    K = np.asarray(out.A_target, np.float64)[use].mean(axis=1)
    kap = np.asarray(joint.stiffness_at(params, jnp.asarray(K, jnp.float32)), np.float64)
    th_v = th + np.asarray(lever(channel, th)) * (out.force[use] + plat.contact_force) / kap
    s = np.stack([K, th_v], axis=1).astype(np.float32)
    lam = float(np.max(np.sum(s**2, axis=1) + 1.0))  # one step per pair: the rank-one bound |s~|^2
    if not (np.isfinite(lr) and lr * lam < 2.0):
        fail(
            f"lr {lr!r} diverges on these pairs: Eq. 7 needs 0 < lr * |s~|^2 < 2 (|s~|^2 up to "
            f"{lam:.3g}, "
            f"so lr < {2.0 / lam:.3g})."
        )
    return vam_adapt(vam, s, np.asarray(out.A_target, np.float32)[use], lr), int(use.sum())

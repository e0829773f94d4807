"""The opponent-muscle finger driven directly by its two tensions (A1, A2).

This is the hook for the joint controller (VAM + FLETE, paper Sections
3.2-3.3): instead of the built-in position servo, the caller supplies the
agonist / antagonist tensions every step.

* agonist tension A1 >= 0 flexes the finger (fingertip down onto the plate),
  antagonist A2 >= 0 extends it; net torque ``r (A1 - A2)`` with the moment
  arm ``r = plat.moment_arm`` (1 cm); tensions are clipped to
  ``[0, plat.tension_max]`` by the model (pull-only actuators).
* equal increments of both tensions (co-contraction K) do not move the free
  joint; against the object they do not change the force either: the joint
  has no intrinsic stiffness, a FLETE-type controller supplies it.
* the object is a law object (``sims.load("finger")``, its force through
  ``qfrc_applied``) or a pin bed (``sims.load("finger", objects="physics")``,
  its force MuJoCo's contact solver's; the finger reads the hinge's
  constraint load over ``plat.lever``, as its presses do).

Functions are pure and un-jitted (``finger_step``) or one jitted batch call
(``finger_rollout``, ``finger_closed_loop``).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from stiffjax.laws import Objects

from . import physical as PH
from .objects import check_objects, fail
from .platforms import Platform, _import_mjx, physics_step
from .press import SPIKE_RATIO
from .scene import object_model


class FingerObs(NamedTuple):
    """What the finger reports after a step (add axes for batch / time).

    Attributes:
      theta: hinge angle at the start of the step [deg] (flexion positive).
      omega: hinge angular velocity [deg/s].
      length: ``[2]`` agonist / antagonist tendon lengths [m] (agonist
        shortens with flexion; both 0 at theta = 0).
      velocity: ``[2]`` tendon velocities [m/s].
      force: fingertip touch-sensor force [N] (true, noise-free).
      delta: object (plate) deformation [mm].
      torque: net actuator torque on the hinge [N·m].
      at_rest: physics platforms: the hinge and every pin move slower than
        ``plat.rest_speed`` at the start of the step (:meth:`Platform.at_rest`,
        the settling rule of every settled reading); law platforms, which
        have no such rule: False.
      near_rest: physics platforms: slower than :data:`sims.press.SPIKE_RATIO` times
        ``rest_speed`` (a step the settling window forgives between steps at rest,
        :func:`sims.press.settle_update`); law platforms: False.
    """

    theta: jax.Array
    omega: jax.Array
    length: jax.Array
    velocity: jax.Array
    force: jax.Array
    delta: jax.Array
    torque: jax.Array
    at_rest: jax.Array
    near_rest: jax.Array


@functools.cache
def _tendon_jacobian(plat: Platform):
    """``[2, nv]`` Jacobian of the two muscle tendons (length = J · qpos, velocity = J · qvel).

    Each muscle is a hinge motor of gear g (finger.xml): a tendon over a
    moment arm |g| that shortens in the direction it pulls, so its length is
    -g times the hinge angle (nq = nv here: hinge and slide joints only).
    """
    mj = plat.mj_model
    if mj.nq != mj.nv or np.any(mj.actuator_trntype != 0):  # 0: mjTRN_JOINT
        fail(
            "the finger model's muscles must be joint motors on hinge/slide joints "
            "(sims/finger.xml)."
        )
    jac = np.zeros((mj.nu, mj.nv), np.float32)
    for a in range(mj.nu):
        joint = mj.actuator_trnid[a, 0]
        jac[a, mj.jnt_dofadr[joint]] = -mj.actuator_gear[a, 0]
    return jac


def check_finger(plat):
    if not isinstance(plat, Platform) or plat.name != "finger":
        fail("the opponent-muscle functions need sims.load('finger').")


def check_finger_objects(plat: Platform, objs) -> int:
    """The batch size of ``objs``, which must be of the finger's object source (laws, pin beds)."""
    if plat.physics:
        if not PH.is_physics(objs):
            fail(
                "this finger presses physics objects (sims.load('finger', objects='physics')): "
                "draw them with sims.make_objects(key, n, families=('foam', 'layered', "
                "'viscoelastic')), or load sims.load('finger') for law objects."
            )
        return PH.check_beds(objs, grid=plat.grid)
    if PH.is_physics(objs):
        fail("physics objects need the pin-bed finger: sims.load('finger', objects='physics').")
    return check_objects(objs)


def finger_init(plat: Platform, theta: float = 0.0):
    """Finger state at rest at hinge angle ``theta`` [deg] (0: tip touching the plate).

    Returns:
      ``mjx.Data`` (one object; broadcast or vmap it for a batch).
    """
    _, mjx = _import_mjx()
    d = mjx.make_data(plat.model)
    return d.replace(
        qpos=d.qpos.at[plat.qpos_act[0]].set(jnp.asarray(theta, jnp.float32) / plat.scale)
    )


def finger_step(plat: Platform, data, obj: Objects, tensions, model=None):
    """One physics step of the finger under tensions ``(A1, A2)`` [N].

    Args:
      plat: ``sims.load("finger")``.
      data: ``mjx.Data`` of one finger (from :func:`finger_init` or a
        previous step).
      obj: the object pressed (scalar fields of :class:`stiffjax.laws.Objects`).
      tensions: ``[2]`` agonist, antagonist tensions (clipped to
        ``[0, tension_max]``).
      model: physics objects: the object's ``mjx.Model``
        (:func:`sims.object_model`; built here when not given).

    Returns:
      ``(new data, FingerObs)``.
    """
    tensions = jnp.clip(jnp.asarray(tensions, jnp.float32), 0.0, plat.tension_max)
    omega = data.qvel[plat.dof_act[0]] * plat.scale
    jac = jnp.asarray(_tendon_jacobian(plat))
    length, velocity = jac @ data.qpos, jac @ data.qvel  # at the step's start, as theta
    rest = plat.at_rest(data.qvel) if plat.physics else jnp.asarray(False)
    near = (
        plat.at_rest(data.qvel, limit=SPIKE_RATIO * plat.rest_speed)
        if plat.physics
        else jnp.asarray(False)
    )
    new, out = physics_step(plat, data, obj, tensions, model)
    torque = plat.moment_arm * (tensions[0] - tensions[1])
    return new, FingerObs(
        out.theta, omega, length, velocity, out.force, out.delta, torque, rest, near
    )


@functools.cache
def _rollout_fn(plat: Platform):
    def one(obj, tensions, d0):
        m = object_model(plat, obj) if plat.physics else None

        def body(d, a):
            return finger_step(plat, d, obj, a, m)

        return jax.lax.scan(body, d0, tensions)[1]

    return jax.jit(jax.vmap(one, in_axes=(0, 0, None)))


def finger_rollout(plat: Platform, objs: Objects, tensions, *, theta0: float = 0.0) -> FingerObs:
    """Open-loop rollout of a batch of fingers under given tension sequences.

    Args:
      plat: ``sims.load("finger")``.
      objs: ``[n]`` objects (one finger presses each).
      tensions: ``[T, 2]`` (same for all) or ``[n, T, 2]`` tensions [N].
      theta0: start angle at rest [deg].

    Returns:
      :class:`FingerObs` with ``[n, T]`` fields (``[n, T, 2]`` for tendons).
    """
    check_finger(plat)
    n = check_finger_objects(plat, objs)
    a = np.asarray(tensions, np.float32)
    if a.ndim == 2:
        a = np.broadcast_to(a, (n,) + a.shape)
    if a.ndim != 3 or a.shape[0] != n or a.shape[2] != 2 or a.shape[1] < 1:
        fail(f"tensions must be [T, 2] or [n_objects={n}, T, 2], got shape {np.shape(tensions)}.")
    if not np.all(np.isfinite(a)):
        fail("tensions must be finite.")
    return _rollout_fn(plat)(objs, jnp.asarray(a), finger_init(plat, theta0))


@functools.cache
def _closed_loop_fn(plat: Platform, controller: Callable, steps: int):
    def one(obj, c0, d0):
        jac = jnp.asarray(_tendon_jacobian(plat))
        m = object_model(plat, obj) if plat.physics else None
        zero = jnp.asarray(0.0)
        no = jnp.asarray(False)
        obs0 = FingerObs(zero, zero, jac @ d0.qpos, jac @ d0.qvel, zero, zero, zero, no, no)
        obs0 = obs0._replace(theta=d0.qpos[plat.qpos_act[0]] * plat.scale)

        def body(carry, _):
            d, c, obs = carry
            c, a = controller(c, obs)
            d, obs = finger_step(plat, d, obj, a, m)
            return (d, c, obs), obs

        (_, c, _), traj = jax.lax.scan(body, (d0, c0, obs0), None, length=steps)
        return c, traj

    return jax.jit(jax.vmap(one, in_axes=(0, 0, None)))


def finger_closed_loop(
    plat: Platform, objs: Objects, controller: Callable, state0, steps: int, *, theta0: float = 0.0
):
    """Closed-loop rollout: ``controller(state, obs) -> (state, tensions)`` every step.

    ``controller`` must be a pure JAX function (it is traced once per
    platform / controller / ``steps``; pass the same function object to reuse
    the compile).  ``obs`` is the :class:`FingerObs` of the previous step
    (at the first step: the start angle, zero force).

    Args:
      plat: ``sims.load("finger")``.
      objs: ``[n]`` objects.
      controller: the joint controller (e.g. FLETE driven by VAM's A1, A2).
      state0: controller state pytree with a leading ``[n]`` axis.
      steps: number of steps (static).

    Returns:
      ``(final controller state, FingerObs [n, steps])``.
    """
    check_finger(plat)
    check_finger_objects(plat, objs)
    if not isinstance(steps, (int, np.integer)) or steps < 1:
        fail(f"steps must be a positive integer, got {steps!r}.")
    return _closed_loop_fn(plat, controller, int(steps))(objs, state0, finger_init(plat, theta0))

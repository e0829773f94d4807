"""The FLETE joint controller on the MJX finger, and holding it at constant tensions.

Muscle model on MJX.  The MJX finger has no stiffness of its own (its
muscles are hinge motors, torque ``0.01 (T1 - T2)``), so the FLETE muscle
pair is computed in JAX and applied as that net torque:
``τ = κ(S) (θ_c(A) - θ) - b(S) ω`` with ``κ = k0 + k1 (A1 + A2)`` [N·mm/rad],
``θ_c = θ_s (A1 - A2)``, ``b = b0 + b1 (A1 + A2)``; parameters
:data:`MJX_PARAMS` (k0 = 4000, k1 = 20000 N·mm/rad: κ = 12 N·m/rad at the
paper's K = 0.2, a 1.2 N/mm fingertip at the 100 mm lever; θ_s = 1.5 rad;
b0 = 200, b1 = 500 N·mm·s/rad on top of the model's 0.75 N·m·s/rad joint
damping).  The muscle viscosity is explicit (the controller sees the state
one step late and predicts θ one step ahead), stable for b·dt/I < 1, i.e.
b < 2 N·m·s/rad here.  The MJX tendon tensions are
``T = K_N + max(±τ, 0) / r`` (``K_N = plat.co_contraction``, 2 N): they
carry the torque, the stiffness lives in the muscle law.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from stiffjax import joint, laws
from stiffjax.go import go_progress

from .finger import FingerObs, finger_closed_loop
from .platforms import Platform, finger_tensions

MJX_PARAMS = joint.JointParams(
    theta_span=1.5, k0=4000.0, k1=20000.0, b0=200.0, b1=500.0, inertia=2.0, lever=100.0
)
TIP_MM = 100.0  # hinge to fingertip-sphere centre [mm] (finger.xml)
STEPS = 800  # default run length [steps of 1 ms]
TAIL = 20  # steps averaged for the reached value (float32 jitter ~0.1 %)


class LoopState(NamedTuple):
    """Controller state of one finger (add a leading ``[n]`` axis for a batch).

    Attributes:
      i: step counter.
      a0, a1: ``[2]`` GO start and target tensions (A1, A2) in [0, 1].
      go_A: GO coefficient [s].
      load: external torque opposing flexion [N·mm]; load_onset [s].
      k_newton: common tendon tension of the MJX actuators [N].
      params: the muscle model (:class:`stiffjax.joint.JointParams` of arrays).
    """

    i: jax.Array
    a0: jax.Array
    a1: jax.Array
    go_A: jax.Array
    load: jax.Array
    load_onset: jax.Array
    k_newton: jax.Array
    params: joint.JointParams


@functools.cache
def controller(plat: Platform):
    """The FLETE joint controller for :func:`sims.finger_closed_loop` (one function per platform).

    ``ctrl(state: LoopState, obs: FingerObs) -> (state, tendon tensions [2] N)``:
    GO-shaped tensions, muscle torque on the predicted present state, minus
    the external load, split into the two pull-only tendons.
    """
    dt, scale = plat.dt, plat.scale

    def ctrl(c: LoopState, obs: FingerObs):
        t = c.i.astype(jnp.float32) * dt
        A = c.a0 + go_progress(t, c.go_A) * (c.a1 - c.a0)
        om = obs.omega / scale
        th = obs.theta / scale + om * dt  # obs is the previous step's start: predict this one
        tau = joint.joint_torque(c.params, A[0], A[1], th, om)
        tau = tau - jnp.where(t >= c.load_onset, c.load, 0.0)
        return c._replace(i=c.i + 1), finger_tensions(plat, tau / 1000.0, c.k_newton)

    return ctrl


def loop_state(
    n: int,
    a0,
    a1,
    *,
    go_A=0.05,
    load=0.0,
    load_onset=0.0,
    k_newton=2.0,
    params: joint.JointParams = MJX_PARAMS,
) -> LoopState:
    """A batch of ``n`` controller states (every field broadcast to a leading ``[n]``)."""
    f = lambda x, shape=(): jnp.broadcast_to(jnp.asarray(x, jnp.float32), (n,) + shape)  # noqa: E731
    return LoopState(
        i=jnp.zeros((n,), jnp.int32),
        a0=f(a0, (2,)),
        a1=f(a1, (2,)),
        go_A=f(go_A),
        load=f(load),
        load_onset=f(load_onset),
        k_newton=f(k_newton),
        params=joint.JointParams(*(f(p) for p in params)),
    )


def run_chunks(plat, objs, state, steps, batch):
    """finger_closed_loop over chunks of ``batch`` objects (one compile per chunk shape).

    Physics objects run at most ``plat.chunk`` per call (a pin bed's step vmapped over more
    than 6 objects has hung XLA:CPU, see :func:`sims.load`).
    """
    n = int(objs.family.shape[0])
    if plat.physics:
        batch = min(int(batch), int(plat.chunk))
    ctrl = controller(plat)
    outs = []
    for s in range(0, n, batch):
        sl = slice(s, min(s + batch, n))
        m = sl.stop - sl.start
        take = lambda x: x[sl]  # noqa: E731
        o, st = jax.tree_util.tree_map(take, objs), jax.tree_util.tree_map(take, state)
        if m < batch:  # pad with the last object so the compiled shape is reused
            pad = lambda x: jnp.concatenate([x, jnp.repeat(x[-1:], batch - m, axis=0)])  # noqa: E731
            o, st = jax.tree_util.tree_map(pad, o), jax.tree_util.tree_map(pad, st)
        _, tr = finger_closed_loop(plat, o, ctrl, st, steps)
        outs.append(jax.tree_util.tree_map(lambda x: np.asarray(x)[:m], tr))
    return jax.tree_util.tree_map(lambda *xs: np.concatenate(xs), *outs)


def free_objects(n):
    """Objects of 1 µN/mm: the plate offers no resistance (free-joint settles)."""
    return laws.Objects(
        jnp.full((n,), laws.LINEAR, jnp.int32),
        jnp.full((n,), 1e-6, jnp.float32),
        jnp.ones((n,), jnp.float32),
    )


def linear_objects(k):
    """Linear objects of stiffness ``k`` [N/mm] (the force channel's settles)."""
    k = jnp.asarray(k, jnp.float32)
    return laws.Objects(
        jnp.full(k.shape, laws.LINEAR, jnp.int32), k, jnp.ones(k.shape, jnp.float32)
    )


def settle(
    plat: Platform,
    objs,
    A,
    *,
    params: joint.JointParams = MJX_PARAMS,
    steps: int = STEPS,
    batch: int | None = None,
    load=0.0,
):
    """Hold constant tensions ``A [n, 2]`` on the MJX finger and read where it settles.

    Returns:
      ``(theta [n] rad, force [n] N (absolute touch force), settled [n] bool)``:
      means over the last 20 steps; settled when θ moved less than 1e-4 rad
      over the last 10 % of the run.
    """
    n = int(A.shape[0])
    state = loop_state(n, A, A, load=load, params=params)
    tr = run_chunks(plat, objs, state, steps, batch or n)
    th = tr.theta / plat.scale
    theta = th[:, -TAIL:].mean(axis=1)
    settled = np.abs(th[:, -1] - th[:, -(steps // 10)]) < 1e-4
    return theta, tr.force[:, -TAIL:].mean(axis=1), settled & np.isfinite(theta)

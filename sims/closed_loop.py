"""The paper's closed loop on the MJX finger: estimator -> VAM -> GO -> opponent muscles (Sections
3.2-3.3).

:func:`grasp_mjx` takes a target force F_T and a co-contraction K and, for a
batch of unknown objects:

1. samples each object on the MJX finger by force control (one press per
   object through :mod:`sims.program`, the same program as
   :func:`sims.acquire_samples`; it also gives the measured first-contact
   angle θ_0);
2. estimates Δθ_T with the topographic map (Eqs. 3-6);
3. turns ``(K, θ_c)`` into target tensions ``(A1, A2)`` in [0, 1] with the
   VAM, where θ_c is the virtual angle of the force channel (below);
4. shapes the move from the rest tensions ``VAM(K, 0)`` to the target with
   the GO signal (:func:`stiffjax.go.go_progress`);
5. every 1 ms step, turns the tensions into a joint torque with the
   opponent-muscle model (:func:`stiffjax.joint.joint_torque`: position from
   ``A1 - A2``, stiffness from ``A1 + A2``) and drives the MJX finger's two
   tendon actuators with it (:func:`sims.finger_tensions`), through
   :func:`sims.finger_closed_loop`;

and returns the reached force, the A1, A2, θ, F trajectories, the error
``|ΔF - F_T| / F_T``, overshoot and settling time (:class:`stiffjax.grasp_metrics.GraspOut`).

Muscle model on MJX.  The MJX finger has no stiffness of its own (its
tendons are pure motors, torque ``0.01 m (T1 - T2)``), so the FLETE muscle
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

VAM.  Learned on MJX (:func:`learn_vam_mjx`): the ERG draws random tension
pairs, each held constant on the MJX finger pressing a null object
(1 µN/mm, the plate moves freely) until it settles; least squares on
``(K, θ_settled [rad]) -> (A1, A2)`` (``stiffjax.vam_fit``).  Adapted online
by Eq. 7 from the grasps it commands (:func:`adapt_vam_mjx`): each settled
grasp gives the pair (K, the angle its tensions would have held without the
object) -> its tensions, so an unmodelled load is learned within a round of
grasps.

Force channel.  At rest the muscle torque balances the contact:
``κ(K) (θ_c - θ) = L_eff(θ) F`` [L_eff in mm].  The effective lever of the
fingertip force is identified on MJX by settles against linear objects
(:func:`identify_force_channel`, least squares ``L_eff = c0 + c2 θ²``;
geometry predicts ``100 cos θ`` mm: the contact normal stays vertical and
passes through the tip sphere's centre).  The joint then aims at
``θ_c = θ_T + L_eff(θ_T) (F_T + F_0) / κ(K)`` with ``θ_T = θ_0 + Δθ_T``
(:func:`virtual_angle`): a compliant joint holds a force by aiming past the
surface.  So the reached force is exact when Δθ_T is; an error of Δθ_T is
shared between joint and object springs, and shows up less at small K.

External load.  ``load`` [N·mm] is a torque opposing flexion added to the
joint from ``load_onset`` on (unmodelled by the controller).  The joint
settles where ``κ (θ_c - θ) - τ_ext = L_eff(θ) F(δ(θ))``, δ = 100 sin θ mm
(:func:`predicted_force`): the force drops by about
``τ_ext / L_eff · k_o / (k_o + κ/L_eff²)`` (k_o the object's tip
stiffness), less for larger K (a stiffer joint).

Units: Δθ in degrees (the finger's API unit) outside, joint angles in rad
inside the muscle model, forces in N above the contact force F_0 = 0.05 N
(``ΔF``), torques in N·mm, time in s.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from stiffjax import grasp_metrics, laws
from stiffjax import joint as J
from stiffjax.estimator import check_options, estimate_unchecked
from stiffjax.go import go_progress
from stiffjax.grasp_metrics import GraspOut, learned_fields, overshoot, settle_time
from stiffjax.sampling import force_levels
from stiffjax.sensor import SensorModel
from stiffjax.status import Status
from stiffjax.stream import run_stream
from stiffjax.topomap import validate_map
from stiffjax.types import PositionPolicy, Stream, TopoMap
from stiffjax.vam import VAM, vam_adapt, vam_apply, vam_fit

from . import program as G
from .acquire import DEFAULT_SENSOR, _f_safe
from .acquire import learning_curves as press_curves
from .finger import FingerObs, _check_finger, finger_closed_loop
from .objects import check_objects, fail, stiffness
from .platforms import Platform, finger_tensions

MJX_PARAMS = J.JointParams(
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
    params: J.JointParams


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


# ------------------------------------------------------------ controller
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
        tau = J.joint_torque(c.params, A[0], A[1], th, om)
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
    params: J.JointParams = MJX_PARAMS,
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
        params=J.JointParams(*(f(p) for p in params)),
    )


def _run_chunks(plat, objs, state, steps, batch):
    """finger_closed_loop over chunks of ``batch`` objects (one compile per chunk shape)."""
    n = int(objs.family.shape[0])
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


def _null_objects(n):
    """Objects of 1 µN/mm: the plate offers no resistance (free-joint settles)."""
    return laws.Objects(
        jnp.full((n,), laws.LINEAR, jnp.int32),
        jnp.full((n,), 1e-6, jnp.float32),
        jnp.ones((n,), jnp.float32),
    )


def _linear_objects(k):
    k = jnp.asarray(k, jnp.float32)
    return laws.Objects(
        jnp.full(k.shape, laws.LINEAR, jnp.int32), k, jnp.ones(k.shape, jnp.float32)
    )


# ------------------------------------------------------------- learning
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


def settle_mjx(
    plat: Platform,
    objs,
    A,
    *,
    params: J.JointParams = MJX_PARAMS,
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
    tr = _run_chunks(plat, objs, state, steps, batch or n)
    th = tr.theta / plat.scale
    theta = th[:, -TAIL:].mean(axis=1)
    settled = np.abs(th[:, -1] - th[:, -(steps // 10)]) < 1e-4
    return theta, tr.force[:, -TAIL:].mean(axis=1), settled & np.isfinite(theta)


def learn_vam_mjx(
    plat: Platform,
    key,
    n: int = 64,
    *,
    params: J.JointParams = MJX_PARAMS,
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
    _check_finger(plat)
    A = erg_tensions_mjx(key, n, K_range, diff_range)
    theta, _, ok = settle_mjx(plat, _null_objects(n), A, params=params, steps=steps, batch=batch)
    if ok.sum() < 3:
        fail(f"only {int(ok.sum())} of {n} ERG movements settled in {steps} steps: raise steps.")
    s = np.stack([np.asarray(A).mean(axis=1), theta], axis=1)[ok]
    r = np.asarray(A)[ok]
    vam = vam_fit(s, r)
    res = np.sqrt(np.mean((r - np.asarray(vam_apply(vam, s))) ** 2, axis=0))
    return vam, res, int(ok.sum())


def identify_force_channel(
    plat: Platform,
    *,
    params: J.JointParams = MJX_PARAMS,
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
    _check_finger(plat)
    K = np.repeat([c[0] for c in commands], len(k_obj)).astype(np.float32)
    th_c = np.repeat([c[1] for c in commands], len(k_obj)).astype(np.float32)
    ks = np.tile(np.asarray(k_obj, np.float32), len(commands))
    A = np.asarray(J.tensions_for(params, jnp.asarray(K), jnp.asarray(th_c)))
    theta, F, ok = settle_mjx(
        plat, _linear_objects(ks), jnp.asarray(A), params=params, steps=steps, batch=batch
    )
    kap = np.asarray(J.stiffness_at(params, jnp.asarray(K)))
    ok &= (F > 0.5) & (F < plat.force_limit)  # above it the tendons saturate (300 N)
    lev = kap * (th_c - theta) / np.maximum(F, 1e-9)
    X = np.stack([np.ones_like(theta), theta**2], axis=1)[ok]
    c = np.linalg.lstsq(X, lev[ok], rcond=None)[0]
    res = float(np.sqrt(np.mean((X @ c - lev[ok]) ** 2)))
    return ForceChannel(float(c[0]), float(c[1]), res, int(ok.sum()))


def lever(channel: ForceChannel, theta):
    """L_eff(θ) [mm]."""
    return channel.c0 + channel.c2 * theta**2


def virtual_angle(params: J.JointParams, channel: ForceChannel, K, theta_T, F_abs):
    """Force channel: ``θ_c = θ_T + L_eff(θ_T) F / κ(K)`` [rad] (F absolute touch force, N)."""
    return theta_T + lever(channel, theta_T) * F_abs / J.stiffness_at(params, K)


def predicted_force(
    params: J.JointParams,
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
    kap = J.stiffness_at(params, jnp.asarray(K, jnp.float32))

    def g(th):
        return (
            kap * (theta_c - th) - load - lever(channel, th) * laws.force(obj, TIP_MM * jnp.sin(th))
        )

    lo = jnp.zeros_like(kap * theta_c)
    th = J.bisect_root(g, lo, jnp.maximum(jnp.asarray(theta_c, jnp.float32) + lo, 0.0), iters)
    return laws.force(obj, TIP_MM * jnp.sin(th))


# ---------------------------------------------------------------- grasp
def max_force(params: J.JointParams, K, channel: ForceChannel = GEOMETRIC_CHANNEL):
    """Largest absolute force the muscles can hold at first contact (θ = 0) with co-contraction K
    [N]."""
    top = 2.0 * params.theta_span * np.minimum(K, 1.0 - K)
    return top * np.asarray(J.stiffness_at(params, jnp.asarray(K, jnp.float32))) / channel.c0


def grasp_mjx(
    plat: Platform,
    tmap: TopoMap,
    vam: VAM,
    objs: laws.Objects,
    target_F,
    K,
    *,
    channel: ForceChannel = GEOMETRIC_CHANNEL,
    params: J.JointParams = MJX_PARAMS,
    key=None,
    n_samples: int = 3,
    span: float = 0.5,
    policy: PositionPolicy | None = None,
    umbral=10.0,
    order: int = 2,
    generator: str = "monotone",
    learn_novel: bool = True,
    learn_points: int = 32,
    go_A=0.05,
    steps: int = STEPS,
    load=0.0,
    load_onset=0.0,
    sensor: SensorModel = DEFAULT_SENSOR,
    settle_tol: float = 0.02,
    batch: int | None = None,
    record_every: int = 1,
) -> GraspOut:
    """Grasp a batch of unknown objects with ΔF = F_T at co-contraction K on the MJX finger.

    Eager driver (sampling press, estimator, then one compiled closed loop
    per chunk of ``batch`` objects).

    Args:
      plat: ``sims.load("finger")``.
      tmap: topographic map learned on finger curves (Δθ in degrees).
      vam: ``(K, θ [rad]) -> (A1, A2)`` (:func:`learn_vam_mjx`).
      objs: ``[n]`` objects.
      target_F: F_T [N] above F_0, scalar or ``[n]``.
      K: co-contraction in (0, 1), scalar or ``[n]`` (the paper: 0.2).
      channel: the force lever (:func:`identify_force_channel`; default the
        geometric ``100 cos θ`` mm).
      params: the muscle model.
      key: ``jax.random`` key of the sampling sensor noise.
      n_samples, span: force-control samples at n levels over the lower
        ``span`` of the map's force range.
      policy: ``None`` for those force-control samples; a
        :class:`stiffjax.PositionPolicy` (``stiffjax.fit_position_policy``
        on the map's training curves, ``n = n_samples``) for position-control
        samples instead: each increment chosen online by Eq. 1 from the
        measured slope of Eq. 2 (Section 3.1), ``span`` unused.
      umbral, order, generator: estimator settings (:func:`stiffjax.estimate`).
      learn_novel: the paper's rule (default): the objects come in order and
        one the map finds novel (DP > U) is pressed through the map's force
        range on the finger (``learn_points`` readings), added as a column
        and grasped from it (the result's ``learned``, ``presses``, ``tmap``);
        ``False``: every object is grasped from the map as given.
      go_A: GO coefficient [s] (the move is done at about 5.3 A).
      steps: closed-loop steps (1 ms each).
      load, load_onset: external torque opposing flexion [N·mm] from
        ``load_onset`` [s] on (scalar or ``[n]``).
      sensor: the sampling sensor.
      settle_tol: relative band of the settling time.
      batch: objects per compiled run of the sampling press and of the
        closed loop (default all).
      record_every: keep every k-th step of the trajectories.

    Returns:
      :class:`stiffjax.grasp_metrics.GraspOut` (NumPy fields).

    Raises:
      StiffjaxInputError: not the finger; K outside (0, 1); F_T not positive,
        above the map's range, the sensor's or the platform's force limit,
        or above what the muscles can hold at this K even at first contact;
        objects too stiff for the 1 ms step; a VAM that is not 2 -> 2.
    """
    _check_finger(plat)
    validate_map(tmap)
    n = check_objects(objs)
    if not isinstance(n_samples, (int, np.integer)) or n_samples < 2:
        fail(f"n_samples must be an integer >= 2 (Eq. 5 needs two samples), got {n_samples!r}.")
    check_options(int(n_samples), order, "training", generator)
    if not isinstance(vam, VAM) or vam.inputs != 2 or vam.outputs != 2:
        fail("vam must be a stiffjax VAM mapping (K, theta) -> (A1, A2) (W of shape [2, 3]).")
    J.check_K(K)
    if not isinstance(steps, (int, np.integer)) or steps < 10 * TAIL:
        fail(f"steps must be an integer >= {10 * TAIL}, got {steps!r}.")
    if not (np.isfinite(go_A) and go_A > 0):
        fail(f"go_A (GO coefficient, s) must be > 0, got {go_A!r}.")
    F0 = plat.contact_force
    fT = np.broadcast_to(np.asarray(target_F, np.float64), (n,)).copy()
    Kv = np.broadcast_to(np.asarray(K, np.float64), (n,)).astype(np.float32)
    if not np.all(np.isfinite(fT)) or np.any(fT <= 0):
        fail(f"target_F must be positive and finite (ΔF above F_0 = {F0:g} N), got {target_F!r}.")
    top = float(tmap.row_dF[-1])
    if np.any(fT > top):
        fail(f"target_F {fT.max():.4g} N is above the map's learned force range {top:.4g} N.")
    if np.any(fT + F0 > min(plat.force_limit, sensor.saturation)):
        fail(
            f"target_F {fT.max():.4g} N (+F_0) is above the finger's force limit "
            f"{plat.force_limit:g} N "
            f"or the sensor's saturation {sensor.saturation:g} N."
        )
    fmax = max_force(params, Kv, channel)
    if np.any(fT + F0 >= fmax):
        i = int(np.argmax(fT + F0 - fmax))
        fail(
            f"target_F {fT[i]:.4g} N cannot be held at K = {Kv[i]:g}: the muscles saturate at "
            f"{fmax[i]:.4g} N even at first contact (tensions in [0, 1], stiffness k(2K)). Raise K "
            "towards 0.5 or lower F_T."
        )
    delta = np.asarray(laws.displacement(objs, jnp.asarray(fT + F0, jnp.float32)))
    kst = np.asarray(stiffness(objs, delta))
    if np.any(~(kst <= plat.k_stable)):
        fail(
            f"object {int(np.argmax(kst))} is too stiff for the finger at F_T: dF/dδ = "
            f"{kst.max():.3g} N/mm "
            f"> {plat.k_stable:g} N/mm."
        )
    load_v = np.broadcast_to(np.asarray(load, np.float32), (n,))
    if not np.all(np.isfinite(load_v)):
        fail("load must be finite (N·mm).")

    # 1. the initial samples (force or position control) and the measured first contact.
    key = jax.random.PRNGKey(0) if key is None else key
    if policy is None:
        if not isinstance(n_samples, (int, np.integer)) or not 2 <= n_samples <= G.N_LEVELS:
            fail(
                f"force-control n_samples must be an integer in [2, {G.N_LEVELS}], got "
                f"{n_samples!r}."
            )
        levels = np.asarray(force_levels(top, int(n_samples), span), np.float32)
        jobs = G.make_jobs(
            objs, key, levels=levels, f_safe=_f_safe(plat, float(levels[-1]), sensor)
        )
        shared = G.make_shared(None, sensor, F0)
    else:
        if not isinstance(policy, PositionPolicy):
            fail(
                f"policy must be a stiffjax.PositionPolicy (stiffjax.fit_position_policy) or None, "
                f"got {type(policy).__name__}."
            )
        if not isinstance(n_samples, (int, np.integer)) or not 2 <= n_samples <= G.N_POS:
            fail(
                f"position-control n_samples must be an integer in [2, {G.N_POS}], got "
                f"{n_samples!r}."
            )
        # stop pressing only at the sensor's or the platform's limit, as sims.acquire_samples does
        jobs = G.make_jobs(
            objs, key, n_pos=int(n_samples), f_safe=min(sensor.saturation, plat.force_limit)
        )
        shared = G.make_shared(policy, sensor, F0)
    res = G.run(plat, jobs, shared, batch=batch)
    press_ok = np.asarray(res.status) == 0
    theta0 = np.asarray(res.theta0, np.float32)
    if policy is None:
        s_dt = np.asarray(res.levels_dtheta[:, : levels.size], np.float32)
        s_dF = np.broadcast_to(levels, s_dt.shape)
    else:
        s_dt = np.asarray(res.pos_dtheta[:, :n_samples], np.float32)
        s_dF = np.where(press_ok[:, None], np.asarray(res.pos_dF[:, :n_samples], np.float32), 1.0)
    # 2. estimate Δθ_T [deg], objects in order: a novel one is pressed through the range,
    # added to the map and grasped from its own column (the paper's rule).
    s_dt = np.where(press_ok[:, None], s_dt, 1.0)
    if learn_novel:
        k_press = jax.random.fold_in(key, 1)
        cdF, cdt = press_curves(
            plat,
            objs,
            max_force=top,
            points=int(learn_points),
            sensor=sensor,
            key=k_press,
            on_unreachable="nan",
            batch=batch,
        )
        # (an object the finger cannot press through has NaN rows: the stream never adds it)
        stream = Stream(
            np.asarray(s_dF, np.float32),
            s_dt,
            cdF.astype(np.float32),
            cdt.astype(np.float32),
            fT.astype(np.float32),
        )
        est = run_stream(tmap, stream, umbral, order=order, generator=generator)
        novel, learned, map_size, presses = (np.asarray(x) for x in learned_fields(est))
        tmap_out = est.tmap
    else:
        one = functools.partial(estimate_unchecked, order=order, generator=generator)
        est = jax.vmap(one, in_axes=(None, 0, 0, 0, None))(
            tmap, jnp.asarray(s_dF), jnp.asarray(s_dt), jnp.asarray(fT, jnp.float32), umbral
        )
        novel, learned = np.asarray(est.novel), np.zeros(n, bool)
        map_size, presses = np.full(n, int(tmap.size)), np.ones(n, np.int32)
        tmap_out = tmap
    dth = np.asarray(est.dtheta)
    ok = press_ok & np.isfinite(dth) & np.isfinite(theta0)
    theta_T = np.where(ok, (np.where(ok, theta0, 0.0) + np.where(ok, dth, 0.0)) / plat.scale, 0.0)
    # 3. VAM target tensions through the force channel.
    th_c = np.asarray(
        virtual_angle(
            params,
            channel,
            jnp.asarray(Kv),
            jnp.asarray(theta_T, jnp.float32),
            jnp.asarray(fT + F0, jnp.float32),
        )
    )
    a0, st0 = J.clip_tensions(vam_apply(vam, jnp.stack([Kv, np.zeros_like(Kv)], axis=-1)))
    a1, st1 = J.clip_tensions(vam_apply(vam, jnp.stack([Kv, th_c.astype(np.float32)], axis=-1)))
    # 4-5. GO + muscles on MJX.
    state = loop_state(
        n,
        a0,
        a1,
        go_A=go_A,
        load=load_v,
        load_onset=load_onset,
        k_newton=plat.co_contraction,
        params=params,
    )
    tr = _run_chunks(plat, objs, state, int(steps), batch or n)

    t = plat.dt * np.arange(steps, dtype=np.float32)
    prog = np.asarray(go_progress(t, go_A))[None, :, None]
    A = np.asarray(a0)[:, None, :] + prog * (np.asarray(a1) - np.asarray(a0))[:, None, :]
    dF = tr.force - F0
    force = dF[:, -TAIL:].mean(axis=1)
    st_F, ok_F = (np.asarray(x) for x in settle_time(dF, t, settle_tol))
    st_th, ok_th = (np.asarray(x) for x in settle_time(tr.theta, t, settle_tol))
    finite = ok & np.isfinite(force)
    status = (
        np.asarray(est.status)
        | np.asarray(st0)
        | np.asarray(st1)
        | np.where(ok_F & ok_th, 0, int(Status.NOT_SETTLED))
        | np.where(finite, 0, int(Status.NONFINITE))
        | np.where(press_ok, 0, int(Status.UNREACHABLE))
    ).astype(np.int32)
    sl = slice(record_every - 1, None, record_every)
    # The commanded tendon tensions of the step (FingerObs carries the net torque).
    ten = np.clip(
        plat.co_contraction
        + np.stack([np.maximum(tr.torque, 0), np.maximum(-tr.torque, 0)], -1) / plat.moment_arm,
        0.0,
        plat.tension_max,
    )
    return GraspOut(
        force=np.where(finite, force, 0.0),
        rel_error=np.where(finite, np.abs(force - fT) / fT, np.inf),
        target_F=fT,
        K=Kv,
        dtheta_T=dth,
        theta0=theta0,
        theta_cmd=th_c,
        theta_end=np.where(finite, tr.theta[:, -TAIL:].mean(axis=1) / plat.scale, np.nan),
        A_start=np.asarray(a0),
        A_target=np.asarray(a1),
        overshoot_theta=np.asarray(overshoot(tr.theta)),
        overshoot_F=np.asarray(overshoot(dF)),
        settle_time=st_F,
        settle_time_theta=st_th,
        t=t[sl],
        A1=A[:, sl, 0],
        A2=A[:, sl, 1],
        theta=tr.theta[:, sl],
        F=dF[:, sl],
        tension=ten[:, sl],
        status=status,
        novel=novel,
        learned=learned,
        map_size=map_size,
        presses=presses,
        tmap=tmap_out,
    )


def adapt_vam_mjx(
    plat: Platform,
    vam: VAM,
    out: GraspOut,
    *,
    channel: ForceChannel = GEOMETRIC_CHANNEL,
    params: J.JointParams = MJX_PARAMS,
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
    _check_finger(plat)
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
    kap = np.asarray(J.stiffness_at(params, jnp.asarray(K, jnp.float32)), np.float64)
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


summarize = grasp_metrics.summarize

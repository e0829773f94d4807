"""The paper's closed loop on the MJX finger: :func:`grasp_mjx`.

:func:`grasp_mjx` takes a target force F_T and a co-contraction K and, for a
batch of unknown objects (force laws on ``sims.load("finger")``, or pin beds
whose stiffness comes from MuJoCo's contact solver on
``sims.load("finger", objects="physics")``):

1. samples each object on the MJX finger (force control at n levels, or the
   Eq. 1 position policy), through the press program of
   :func:`sims.acquire_samples` (physics objects: read ``sensing="moving"``
   or ``"held"``), which also gives the first-contact angle θ_0 (physics
   objects: their contact point, :func:`sims.acquire.contact_points`, the
   one their ground truth measures from);
2. estimates Δθ_T with the topographic map (Eqs. 3-6); an object the map
   finds novel (DP > U) is pressed through the map's range (the same
   sensing), added as a column and grasped from it (the paper's rule);
3. turns ``(K, θ_c)`` into target tensions ``(A1, A2)`` with the VAM, θ_c
   the virtual angle of the force channel (:mod:`sims.force_channel`);
4. shapes the move from the rest tensions ``VAM(K, 0)`` to the target with
   GO (:func:`stiffjax.go.go_progress`);
5. every 1 ms step, turns the tensions into a hinge torque with the
   opponent-muscle model and drives the MJX finger's two tendons with it
   (:mod:`sims.finger_control`) against the object's contact;

and reads the reached force: law objects, the touch sensor's mean over the
run's last :data:`sims.finger_control.TAIL` steps; physics objects, the
settled reading of their ground truth (the hinge's constraint load over the
lever; the mean over the ``plat.settle_steps`` steps at rest by
:meth:`sims.platforms.Platform.at_rest` of a settling window, the press's
rule (:func:`sims.press.settle_update`: one step just above rest between
steps at rest forgiven), the run's last such window once GO is done,
:func:`settled_window`; a grasp with none is flagged ``NOT_SETTLED``).  The
error is ``|ΔF - F_T| / F_T`` (:class:`stiffjax.grasp_metrics.GraspOut`).

Units: Δθ in degrees (the finger's API unit) outside, joint angles in rad
inside the muscle model, forces in N above the contact force F_0 = 0.05 N
(``ΔF``), torques in N·mm, time in s.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from stiffjax import joint, laws
from stiffjax.estimator import check_options, estimate_unchecked
from stiffjax.go import go_progress
from stiffjax.grasp_metrics import GraspOut, learned_fields, overshoot, settle_time
from stiffjax.grasp_options import GraspOptions, grasp_options
from stiffjax.sampling import force_levels
from stiffjax.status import Status
from stiffjax.stream import run_stream
from stiffjax.topomap import validate_map
from stiffjax.types import PositionPolicy, Stream, TopoMap
from stiffjax.vam import VAM, vam_apply

from . import program
from .acquire import DEFAULT_SENSOR, contact_points, safe_force, sample_stop_dF
from .acquire import learning_curves as press_curves
from .finger import check_finger, check_finger_objects
from .finger_control import MJX_PARAMS, STEPS, TAIL, loop_state, run_chunks
from .force_channel import ForceChannel, default_channel, virtual_angle
from .objects import fail, stiffness
from .platforms import Platform
from .press import settle_update

# The MJX loop's settings when none are given: GO done at ~0.27 s, 800 steps
# of the platform's 1 ms, the robot's tactile sensor, every step recorded
# (``dt`` is the analytic joint's step: the MJX finger steps at ``plat.dt``).
MJX_OPTIONS = GraspOptions(
    go_A=0.05, t_end=STEPS * 1e-3, dt=1e-3, sensor=DEFAULT_SENSOR, record_every=1
)


def grasp_mjx(
    plat: Platform,
    tmap: TopoMap,
    vam: VAM,
    objs,
    target_F,
    K,
    options: GraspOptions | None = None,
    *,
    channel: ForceChannel | None = None,
    params: joint.JointParams = MJX_PARAMS,
    key=None,
    policy: PositionPolicy | None = None,
    sensing: str = "moving",
    batch: int | None = None,
    **changes,
) -> GraspOut:
    """Grasp a batch of unknown objects with ΔF = F_T at co-contraction K on the MJX finger.

    Eager driver (sampling press, estimator, then one compiled closed loop
    per chunk of ``batch`` objects).

    Args:
      plat: ``sims.load("finger")`` (law objects) or
        ``sims.load("finger", objects="physics")`` (pin beds).
      tmap: topographic map learned on finger curves (Δθ in degrees) of the
        same object source.
      vam: ``(K, θ [rad]) -> (A1, A2)`` (:func:`sims.vam_learning.learn_vam_mjx`).
      objs: ``[n]`` objects (:class:`stiffjax.laws.Objects` or
        :class:`sims.types.PhysicsObjects`, as ``plat`` presses).
      target_F: F_T [N] above F_0, scalar or ``[n]``.
      K: co-contraction in (0, 1), scalar or ``[n]`` (the paper: 0.2).
      options: :class:`stiffjax.GraspOptions` (default :data:`MJX_OPTIONS`):
        ``n_samples``, ``span`` (force-control samples at n levels over the
        lower ``span`` of the map's force range), ``umbral``, ``order``,
        ``generator`` (the estimator), ``learn_novel``, ``learn_points``
        (the paper's rule: a novel object is pressed through the map's range
        with ``learn_points`` readings and grasped from its own column;
        ``False``: every object from the map as given), ``go_A`` (GO
        coefficient [s]), ``t_end`` (run length [s]: ``t_end / plat.dt``
        steps), ``load``, ``load_onset`` (external torque opposing flexion
        [N·mm] from ``load_onset`` [s] on, scalar or ``[n]``), ``sensor``
        (the sampling sensor), ``settle_tol`` (band of the settling time),
        ``record_every`` (keep every k-th step).  ``dt`` is the analytic
        joint's and unused here; ``extrapolate`` must stay False.
      channel: the force lever (:mod:`sims.force_channel`; default
        :func:`sims.force_channel.default_channel`: the geometric
        ``100 cos θ`` mm on law objects, the reading's own lever on physics
        objects).
      params: the muscle model.
      key: ``jax.random`` key of the sensor noise (samples; the press
        through the range uses ``fold_in(key, 1)``).
      policy: ``None`` for force-control samples; a
        :class:`stiffjax.PositionPolicy` (``stiffjax.fit_position_policy``
        on the map's training curves, ``n = n_samples``) for position-control
        samples: each increment chosen online by Eq. 1 (Section 3.1).
      sensing: physics objects: ``"moving"`` (read while pressing) or
        ``"held"`` (every sample and every row of the press through the
        range read settled, :func:`sims.learning_curves`); law objects:
        ``"moving"``.
      batch: objects per compiled run of the presses and of the closed
        loop (default all).
      **changes: option fields to replace (``grasp_mjx(..., umbral=0.0)``).

    Returns:
      :class:`stiffjax.grasp_metrics.GraspOut` (NumPy fields).

    Raises:
      StiffjaxInputError: not the finger, or objects of the other source;
        K outside (0, 1); F_T not positive, above the map's range, the
        sensor's or the platform's force limit, or above what the muscles
        can hold at this K even at first contact; law objects too stiff for
        the 1 ms step; a VAM that is not 2 -> 2; bad options or sensing.
    """
    o = grasp_options(MJX_OPTIONS if options is None else options, **changes)
    check_finger(plat)
    validate_map(tmap)
    n = check_finger_objects(plat, objs)
    n_samples, sensor, go_A = o.n_samples, o.sensor, o.go_A
    if not isinstance(n_samples, (int, np.integer)) or n_samples < 2:
        fail(f"n_samples must be an integer >= 2 (Eq. 5 needs two samples), got {n_samples!r}.")
    check_options(int(n_samples), o.order, "training", o.generator)
    if not isinstance(vam, VAM) or vam.inputs != 2 or vam.outputs != 2:
        fail("vam must be a stiffjax VAM mapping (K, theta) -> (A1, A2) (W of shape [2, 3]).")
    if sensing not in program.SENSING:
        fail(f"sensing must be one of {tuple(program.SENSING)}, got {sensing!r}.")
    if sensing == "held" and not plat.physics:
        fail(
            "sensing='held' reads settled presses of physics objects: load the finger with "
            "sims.load('finger', objects='physics'), or use sensing='moving'."
        )
    if o.extrapolate:
        fail("extrapolate=True: the MJX loop grasps within the map's learned force range only.")
    if not isinstance(o.record_every, (int, np.integer)) or o.record_every < 1:
        fail(f"record_every must be an integer >= 1, got {o.record_every!r}.")
    if not isinstance(o.learn_points, (int, np.integer)) or o.learn_points < 2:
        fail(f"learn_points must be an integer >= 2, got {o.learn_points!r}.")
    joint.check_K(K)
    steps = int(round(float(o.t_end) / plat.dt)) if np.isfinite(o.t_end) else 0
    if steps < 10 * TAIL:
        fail(
            f"t_end must be at least {10 * TAIL * plat.dt:g} s ({10 * TAIL} steps of "
            f"{plat.dt:g} s), got {o.t_end!r}."
        )
    if np.ndim(go_A) != 0 or not (np.isfinite(go_A) and go_A > 0):
        fail(f"go_A (GO coefficient, s) must be > 0, got {go_A!r}.")
    if channel is None:
        channel = default_channel(plat)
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
    fmax = np.asarray(joint.max_force(params, jnp.asarray(Kv), lever=channel.c0))
    if np.any(fT + F0 >= fmax):
        i = int(np.argmax(fT + F0 - fmax))
        fail(
            f"target_F {fT[i]:.4g} N cannot be held at K = {Kv[i]:g}: the muscles saturate at "
            f"{fmax[i]:.4g} N even at first contact (tensions in [0, 1], stiffness k(2K)). Raise K "
            "towards 0.5 or lower F_T."
        )
    if not plat.physics:  # a pin bed's springs are checked against the step by its own check
        delta = np.asarray(laws.displacement(objs, jnp.asarray(fT + F0, jnp.float32)))
        kst = np.asarray(stiffness(objs, delta))
        if np.any(~(kst <= plat.k_stable)):
            fail(
                f"object {int(np.argmax(kst))} is too stiff for the finger at F_T: dF/dδ = "
                f"{kst.max():.3g} N/mm "
                f"> {plat.k_stable:g} N/mm."
            )
    load_v = np.broadcast_to(np.asarray(o.load, np.float32), (n,))
    if not np.all(np.isfinite(load_v)):
        fail("load must be finite (N·mm).")
    umbral, order, generator = o.umbral, o.order, o.generator
    code = program.SENSING[sensing]
    # physics objects: every press measures from the contact point of their ground truth
    th0_jobs = {"theta0": contact_points(plat, objs, batch=batch)} if plat.physics else {}

    # 1. the initial samples (force or position control) and the measured first contact.
    key = jax.random.PRNGKey(0) if key is None else key
    if policy is None:
        if not isinstance(n_samples, (int, np.integer)) or not 2 <= n_samples <= program.N_LEVELS:
            fail(
                f"force-control n_samples must be an integer in [2, {program.N_LEVELS}], got "
                f"{n_samples!r}."
            )
        levels = np.asarray(force_levels(top, int(n_samples), o.span), np.float32)
        jobs = program.make_jobs(
            objs,
            key,
            levels=levels,
            f_safe=safe_force(plat, float(levels[-1]), sensor),
            sensing=code,
            stop_dF=sample_stop_dF(levels),
            **th0_jobs,
        )
        shared = program.make_shared(None, sensor, F0)
    else:
        if not isinstance(policy, PositionPolicy):
            fail(
                f"policy must be a stiffjax.PositionPolicy (stiffjax.fit_position_policy) or None, "
                f"got {type(policy).__name__}."
            )
        if not isinstance(n_samples, (int, np.integer)) or not 2 <= n_samples <= program.N_POS:
            fail(
                f"position-control n_samples must be an integer in [2, {program.N_POS}], got "
                f"{n_samples!r}."
            )
        # stop pressing only at the sensor's or the platform's limit, as sims.acquire_samples does
        jobs = program.make_jobs(
            objs,
            key,
            n_pos=int(n_samples),
            f_safe=min(sensor.saturation, plat.force_limit),
            sensing=code,
            **th0_jobs,
        )
        shared = program.make_shared(policy, sensor, F0)
    res = program.run(plat, jobs, shared, batch=batch)
    press_ok = np.asarray(res.status) == 0
    theta0 = np.asarray(th0_jobs.get("theta0", res.theta0), np.float32)
    if policy is None:
        s_dt = np.asarray(res.levels_dtheta[:, : levels.size], np.float32)
        s_dF = np.broadcast_to(levels, s_dt.shape)
    else:
        s_dt = np.asarray(res.pos_dtheta[:, :n_samples], np.float32)
        s_dF = np.where(press_ok[:, None], np.asarray(res.pos_dF[:, :n_samples], np.float32), 1.0)
    # 2. estimate Δθ_T [deg], objects in order: a novel one is pressed through the range,
    # added to the map and grasped from its own column (the paper's rule).
    s_dt = np.where(press_ok[:, None], s_dt, 1.0)
    if o.learn_novel:
        k_press = jax.random.fold_in(key, 1)
        cdF, cdt = press_curves(
            plat,
            objs,
            max_force=top,
            points=int(o.learn_points),
            sensor=sensor,
            key=k_press,
            on_unreachable="nan",
            sensing=sensing,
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
        est = _estimates(int(order), generator)(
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
    a0, st0 = joint.clip_tensions(vam_apply(vam, jnp.stack([Kv, np.zeros_like(Kv)], axis=-1)))
    a1, st1 = joint.clip_tensions(vam_apply(vam, jnp.stack([Kv, th_c.astype(np.float32)], axis=-1)))
    # 4-5. GO + muscles on MJX.
    state = loop_state(
        n,
        a0,
        a1,
        go_A=go_A,
        load=load_v,
        load_onset=o.load_onset,
        k_newton=plat.co_contraction,
        params=params,
    )
    tr = run_chunks(plat, objs, state, steps, batch or n)

    t = plat.dt * np.arange(steps, dtype=np.float32)
    prog = np.asarray(go_progress(t, go_A))[None, :, None]
    A = np.asarray(a0)[:, None, :] + prog * (np.asarray(a1) - np.asarray(a0))[:, None, :]
    dF = tr.force - F0
    # the reading: physics objects, their truth's settled reading; law objects, the touch
    # sensor's mean over the last TAIL steps
    if plat.physics:
        _, settled, win = settled_window(
            tr.at_rest, prog[0, :, 0], plat.settle_steps, near_rest=tr.near_rest
        )
    else:
        settled = np.ones(n, bool)
        win = np.broadcast_to(steps - TAIL + np.arange(TAIL), (n, TAIL))
    rows = np.arange(n)[:, None]
    force = dF[rows, win].mean(axis=1)
    theta_end = tr.theta[rows, win].mean(axis=1) / plat.scale
    st_F, ok_F = (np.asarray(x) for x in settle_time(dF, t, o.settle_tol))
    st_th, ok_th = (np.asarray(x) for x in settle_time(tr.theta, t, o.settle_tol))
    if plat.physics:  # one settling rule, the truth's: at rest (Platform.at_rest)
        ok_F = ok_th = settled
    finite = ok & np.isfinite(force)
    status = (
        np.asarray(est.status)
        | np.asarray(st0)
        | np.asarray(st1)
        | np.where(ok_F & ok_th, 0, int(Status.NOT_SETTLED))
        | np.where(finite, 0, int(Status.NONFINITE))
        | np.where(press_ok, 0, int(Status.UNREACHABLE))
    ).astype(np.int32)
    sl = slice(o.record_every - 1, None, o.record_every)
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
        theta_end=np.where(finite, theta_end, np.nan),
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


@functools.cache
def _estimates(order: int, generator: str):
    """The estimator over a batch of objects, one compiled program per (order, generator)."""
    one = functools.partial(estimate_unchecked, order=order, generator=generator)
    return jax.jit(jax.vmap(one, in_axes=(None, 0, 0, 0, None)))


GO_DONE = 0.999  # GO progress from which a physics grasp may read its settled state


def settled_window(at_rest, progress, window: int, near_rest=None):
    """Where a physics grasp reads its settled state: the run's last settling window of
    ``window`` steps at rest once GO has reached :data:`GO_DONE`.

    The settling rule of the objects' ground truth and of every held reading
    (:func:`sims.press.settle_update`: steps at rest by
    :meth:`sims.platforms.Platform.at_rest` counted, one step just above rest, at most
    :data:`sims.press.SPIKE_RATIO` times ``rest_speed``, between them forgiven, anything
    else restarting the count; the reading the mean over the counted steps), applied to the
    closed loop's run.

    Args:
      at_rest: ``[n, T]`` bool, :attr:`sims.finger.FingerObs.at_rest` of each step.
      progress: ``[T]`` GO progress of each step.
      window: steps the reading averages (``plat.settle_steps``).
      near_rest: ``[n, T]`` bool, :attr:`sims.finger.FingerObs.near_rest` (``None``: no step
        is forgiven).

    Returns:
      ``(end [n] int, settled [n] bool, steps [n, window] int)``: ``end`` is one past the
      window's last step (``T`` where no window settled, ``settled`` False), ``steps`` the
      steps it counted (the run's last ``window`` steps where none settled).
    """
    r = np.asarray(at_rest, bool)
    n, T = r.shape
    near = np.zeros_like(r) if near_rest is None else np.asarray(near_rest, bool)
    going = np.asarray(progress) >= GO_DONE
    settle, spike = np.zeros(n, np.int64), np.zeros(n, bool)
    ring = np.zeros((n, window), np.int64)  # the current run's last counted steps
    steps = np.broadcast_to(T - window + np.arange(window), (n, window)).copy()
    end, settled = np.full(n, T), np.zeros(n, bool)
    rows = np.arange(n)
    for t in range(T):
        settle, spike, counted = settle_update(going[t], r[:, t], near[:, t], settle, spike, np)
        ring[rows[counted], (settle[counted] - 1) % window] = t
        full = counted & (settle >= window)
        steps[full] = ring[full]
        end[full], settled[full] = t + 1, True
    return end, settled, steps

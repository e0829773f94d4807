"""The paper's closed loop on the MJX finger: :func:`grasp_mjx` (see :mod:`sims.closed_loop`)."""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from stiffjax import joint, laws
from stiffjax.estimator import check_options, estimate_unchecked
from stiffjax.go import go_progress
from stiffjax.grasp_metrics import GraspOut, learned_fields, overshoot, settle_time
from stiffjax.sampling import force_levels
from stiffjax.sensor import SensorModel
from stiffjax.status import Status
from stiffjax.stream import run_stream
from stiffjax.topomap import validate_map
from stiffjax.types import PositionPolicy, Stream, TopoMap
from stiffjax.vam import VAM, vam_apply

from . import program
from .acquire import DEFAULT_SENSOR, safe_force
from .acquire import learning_curves as press_curves
from .finger import check_finger
from .finger_control import MJX_PARAMS, STEPS, TAIL, loop_state, run_chunks
from .force_channel import GEOMETRIC_CHANNEL, ForceChannel, virtual_angle
from .objects import check_objects, fail, stiffness
from .platforms import Platform


def grasp_mjx(
    plat: Platform,
    tmap: TopoMap,
    vam: VAM,
    objs: laws.Objects,
    target_F,
    K,
    *,
    channel: ForceChannel = GEOMETRIC_CHANNEL,
    params: joint.JointParams = MJX_PARAMS,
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
    check_finger(plat)
    validate_map(tmap)
    n = check_objects(objs)
    if not isinstance(n_samples, (int, np.integer)) or n_samples < 2:
        fail(f"n_samples must be an integer >= 2 (Eq. 5 needs two samples), got {n_samples!r}.")
    check_options(int(n_samples), order, "training", generator)
    if not isinstance(vam, VAM) or vam.inputs != 2 or vam.outputs != 2:
        fail("vam must be a stiffjax VAM mapping (K, theta) -> (A1, A2) (W of shape [2, 3]).")
    joint.check_K(K)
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
    fmax = np.asarray(joint.max_force(params, jnp.asarray(Kv), lever=channel.c0))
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
        if not isinstance(n_samples, (int, np.integer)) or not 2 <= n_samples <= program.N_LEVELS:
            fail(
                f"force-control n_samples must be an integer in [2, {program.N_LEVELS}], got "
                f"{n_samples!r}."
            )
        levels = np.asarray(force_levels(top, int(n_samples), span), np.float32)
        jobs = program.make_jobs(
            objs, key, levels=levels, f_safe=safe_force(plat, float(levels[-1]), sensor)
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
            objs, key, n_pos=int(n_samples), f_safe=min(sensor.saturation, plat.force_limit)
        )
        shared = program.make_shared(policy, sensor, F0)
    res = program.run(plat, jobs, shared, batch=batch)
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
    a0, st0 = joint.clip_tensions(vam_apply(vam, jnp.stack([Kv, np.zeros_like(Kv)], axis=-1)))
    a1, st1 = joint.clip_tensions(vam_apply(vam, jnp.stack([Kv, th_c.astype(np.float32)], axis=-1)))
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
    tr = run_chunks(plat, objs, state, int(steps), batch or n)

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

"""One object's press, step by step: the controller, the physics step and the recorder.

A robot acquires everything the estimator needs in *one continuous press*
per object, so that is what is simulated (few steps per object, paper
Section 3.1 and the throughput goals of the benchmark issue):

* the pad starts touching the object, pad and object face already moving at
  the object's press speed (a warm start: no approach, no acceleration
  transient); the press runs at constant speed and is quasi-static (light
  object faces, load-compensated servo), which the tests check against
  settled reaches.  The speed is :func:`sims.platforms.press_speeds`:
  ``press_speed`` for stiff objects, proportionally faster for soft ones, so
  every press meets about the same force rate and takes about the same
  number of steps (a chunk runs until its slowest object is done);
* first contact is the reading crossing ``contact_force`` = F_0, with θ_0
  interpolated between the two steps around the crossing; ΔF = F - F_0 and
  Δθ = θ - θ_0 from there;
* while pressing, the program records the Δθ at which the running maximum of
  the reading crosses each requested ΔF level (learning-curve points and
  force-control samples), the Δθ at which the *true* force crosses each
  ground-truth level, and takes position-control samples online: at each
  commanded Δθ it reads ΔF and asks :func:`stiffjax.next_step` (Eq. 1, with
  the measured slope of Eq. 2) for the next increment;
* an object is done (and holds still) once every level is crossed and every
  sample taken, or when the press leaves the stroke or exceeds the force
  limit (flagged, never a made-up number);
* in *reach* mode the servo approaches like a press (same speed, hence the
  same θ_0), brakes onto ``θ_0 + Δθ_target`` and the program waits until
  position and force have settled (settle detection), then reads the true
  force.  A reach whose target needs more force than the actuators give
  stalls short of it: it stops once stalled for ``stall_steps`` (flagged
  ``NOT_SETTLED``, as it was when it ran out the step budget, but a chunk no
  longer runs its full budget for it).

Physics objects (pin beds) step through :func:`_step_physics`: every Δθ from the
object's settled contact point, read while pressing (``MOVING``) or settled,
stop by stop (``HELD``).

:func:`run_one` runs one job: ``lax.while_loop`` over blocks of ``lax.scan``
steps, so a chunk of objects (``vmap``, :mod:`sims.program`) stops as soon as
all of its objects are done.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from stiffjax.sampling import next_step
from stiffjax.sensor import SensorModel, read_force
from stiffjax.status import Status

from .platforms import Platform, initial_data, physics_step, press_speeds
from .scene import object_model
from .types import (
    HELD,
    N_LEVELS,
    N_POS,
    N_TRUTH,
    PRESS,
    REACH,
    PressJob,
    PressRecorder,
    PressResult,
    PressShared,
)

# Status bits of a program run (per object): the one vocabulary, stiffjax.Status.
OK = int(Status.OK)
NO_CONTACT = int(Status.NO_CONTACT)  # the reading never reached the contact force
STROKE = int(Status.STROKE)  # the press reached the end of the stroke before finishing
FORCE_LIMIT = int(Status.FORCE_LIMIT)  # the press reached the force limit before finishing
NOT_SETTLED = int(Status.NOT_SETTLED)  # reach: not settled, or stalled at the actuators' limit
NONFINITE = int(Status.NONFINITE)  # the simulation produced a non-finite state
UNFINISHED = int(Status.UNFINISHED)  # press: step budget spent before every level was crossed

# Steps between two checks of the while loop: a chunk runs a whole number of
# blocks, so it wastes BLOCK / 2 steps on average past its slowest object.
# With presses of <= 53 steps (press_speeds) 10 wasted ~10 %; a check is one
# reduction over the chunk and a loop iteration, small against 5 MJX steps.
BLOCK = 5


def _cross(a0, f0, a1, f1, level):
    """Δθ where the segment (a0, f0)-(a1, f1) reaches ``level`` (f1 > f0 where it matters)."""
    den = f1 - f0
    s = jnp.clip((level - f0) / jnp.where(den > 0, den, 1.0), 0.0, 1.0)
    return a0 + s * (a1 - a0)


def _crossings(was_in_contact, in_contact, prev_th, th, th0, prev_max, dF, levels, crossed):
    """This step's segment in (Δθ, ΔF) from contact, the running maximum of
    ΔF, and the Δθ of each level it crosses first (NaN entries of ``crossed``).

    A step that makes contact starts at the contact point (0, 0).

    Returns:
      ``(a0, a1, max, crossed)``: the segment's Δθ ends, the new running
      maximum (0 before contact) and the updated crossings.
    """
    a0 = jnp.where(was_in_contact, prev_th - th0, 0.0)
    a1 = th - th0
    m0 = jnp.where(was_in_contact, prev_max, 0.0)
    top = jnp.where(in_contact, jnp.maximum(m0, dF), 0.0)
    hit = in_contact & jnp.isnan(crossed) & (top >= levels)
    return a0, a1, top, jnp.where(hit, _cross(a0, m0, a1, top, levels), crossed)


def _init_rec(dtype=jnp.float32):
    z = jnp.zeros((), dtype)
    nan = jnp.full((), jnp.nan, dtype)
    return PressRecorder(
        t=jnp.zeros((), jnp.int32),
        ref=z,
        cont_m=jnp.zeros((), bool),
        th0_m=nan,
        cont_t=jnp.zeros((), bool),
        th0_t=nan,
        prev_th=z,
        prev_fm=z,
        prev_ft=z,
        max_m=z,
        max_t=z,
        lev=jnp.full((N_LEVELS,), jnp.nan, dtype),
        tru=jnp.full((N_TRUTH,), jnp.nan, dtype),
        ps_i=jnp.zeros((), jnp.int32),
        ps_target=z,
        ps_dF=jnp.full((N_POS,), jnp.nan, dtype),
        ps_dth=jnp.full((N_POS,), jnp.nan, dtype),
        held=jnp.zeros((), jnp.int32),
        settle=jnp.zeros((), jnp.int32),
        spike=jnp.zeros((), bool),
        stall=jnp.zeros((), jnp.int32),
        f_acc=z,
        f_end=nan,
        th_end=nan,
        delta_end=nan,
        done=jnp.zeros((), bool),
        status=jnp.zeros((), jnp.int32),
        steps=jnp.zeros((), jnp.int32),
        seek=jnp.ones((), bool),
        goal=z,
        step=z,
        fm_acc=z,
        pt_dth=z,
        pt_fm=z,
        pt_ft=z,
    )


def _advance(rec: PressRecorder, **fields) -> PressRecorder:
    """The recorder after one step: ``fields`` replaced (the others as they were) while the
    object presses; a done object keeps its records (and, in press mode, holds its
    reference).  ``t`` counts every step, ``steps`` those until done."""
    new = rec._replace(steps=rec.t + 1, **fields)
    kept = jax.tree_util.tree_map(lambda a, b: jnp.where(rec.done, a, b), rec, new)
    return kept._replace(t=rec.t + 1)


def _step(
    plat: Platform, shared: PressShared, job: PressJob, speed, d, rec: PressRecorder, model=None
):
    """One control + physics + recording step of one object (``speed``: its
    :func:`~sims.platforms.press_speeds`, API units / s; ``model``: a physics
    object's own ``mjx.Model``)."""
    sensor = SensorModel(shared.noise_std, shared.resolution, shared.saturation)
    fc = shared.contact_force
    dt = plat.dt
    is_reach = job.mode == REACH
    # ---- reference: constant speed from the first step (the warm start moves
    # at that speed already); held once a press is done; a reach brakes at
    # constant deceleration onto its target once contact gives θ_0.  The
    # deceleration scales with the speed, so braking takes the same time at
    # every speed (stop_accel at press_speed would stretch a 2.5x faster
    # approach's braking 2.5x; measured: reaches 2-5 steps shorter on average).
    v = speed / plat.scale
    goal = (rec.th0_m + job.target) / plat.scale
    room = jnp.maximum(goal - rec.ref, 0.0)
    accel = plat.stop_accel * (speed / plat.press_speed)
    v_brake = jnp.sqrt(2.0 * accel / plat.scale * room)
    vref = jnp.where(is_reach & rec.cont_m, jnp.minimum(v, v_brake), v)
    vref = jnp.where(rec.done & ~is_reach, 0.0, vref)
    ref = rec.ref + vref * dt
    ref = jnp.where(is_reach & rec.cont_m, jnp.minimum(ref, goal), ref)
    vref = (ref - rec.ref) / dt
    # The P term compares with the reference *now* (the step integrates
    # towards the next one at vref); comparing with the next reference would
    # kick the warm start.
    ctrl = plat.servo(d, rec.ref, vref)
    d, out = physics_step(plat, d, job.objs, ctrl, model)
    th, ft = out.theta, out.force
    fm = read_force(sensor, jax.random.fold_in(job.key, rec.t), ft)

    # ---- first contact (F_0 = fc by definition; θ_0 interpolated at the crossing)
    new_m = ~rec.cont_m & (fm >= fc)
    th0_m = jnp.where(new_m, _cross(rec.prev_th, rec.prev_fm, th, fm, fc), rec.th0_m)
    new_t = ~rec.cont_t & (ft >= fc)
    th0_t = jnp.where(new_t, _cross(rec.prev_th, rec.prev_ft, th, ft, fc), rec.th0_t)
    cont_m, cont_t = rec.cont_m | new_m, rec.cont_t | new_t

    # Level crossings of the running maximum, on the reading (curve points,
    # force samples) and on the true force (ground truth).
    a0_m, a1_m, max_m, lev = _crossings(
        rec.cont_m, cont_m, rec.prev_th, th, th0_m, rec.max_m, fm - fc, job.levels, rec.lev
    )
    _, _, max_t, tru = _crossings(
        rec.cont_t, cont_t, rec.prev_th, th, th0_t, rec.max_t, ft - fc, job.truth, rec.tru
    )

    # ---- position-control samples (Eqs. 1-2), interpolated at the commanded Δθ.
    # The raw reading is used (what the robot reads there); up to two
    # samples fit in one step.
    f0_raw = jnp.where(rec.cont_m, rec.prev_fm - fc, 0.0)
    f1_raw = fm - fc
    ps_i, ps_target, ps_dF, ps_dth = rec.ps_i, rec.ps_target, rec.ps_dF, rec.ps_dth
    ps_target = jnp.where(cont_m & (ps_i == 0) & ~rec.cont_m, shared.policy.first_step, ps_target)
    for _ in range(2):
        take = cont_m & (ps_i < job.n_pos) & (a1_m >= ps_target) & (a1_m > a0_m)
        s = jnp.clip((ps_target - a0_m) / jnp.where(a1_m > a0_m, a1_m - a0_m, 1.0), 0.0, 1.0)
        # a reading just after contact can fall below F_0 by the sensor noise:
        # the increment is zero, not negative (which the estimator rejects)
        dF_s = jnp.maximum(f0_raw + s * (f1_raw - f0_raw), 0.0)
        slot = jnp.arange(N_POS) == ps_i
        ps_dF = jnp.where(take & slot, dF_s, ps_dF)
        ps_dth = jnp.where(take & slot, ps_target, ps_dth)
        nxt = ps_target + next_step(shared.policy, dF_s, ps_target)
        ps_target = jnp.where(take, nxt, ps_target)
        ps_i = ps_i + take.astype(jnp.int32)

    # ---- termination
    travel = jnp.where(cont_m, th - th0_m, th)
    finite = jnp.all(jnp.isfinite(d.qpos)) & jnp.isfinite(ft)
    levels_done = jnp.all(~jnp.isnan(lev) | ~jnp.isfinite(job.levels))
    truth_done = jnp.all(~jnp.isnan(tru) | ~jnp.isfinite(job.truth))
    press_done = levels_done & truth_done & (ps_i >= job.n_pos)
    stroke = travel > plat.stroke
    force_lim = ft > job.f_safe
    # reach: settled when the position is on target and the force stays put
    # (to float32 jitter, ~1e-3 relative) for settle_steps steps, counted once
    # the position has been on target for the job's hold; the force reported
    # is the mean over those steps.
    on_target = jnp.abs(a1_m - job.target) < 1e-3
    still = on_target & (jnp.abs(ft - rec.prev_ft) < 5e-3 * (1.0 + ft))
    held = jnp.where(is_reach & cont_m & on_target, rec.held + 1, 0)
    settle = jnp.where(is_reach & cont_m & still & (held > job.hold), rec.settle + 1, 0)
    f_acc = jnp.where(settle > 0, rec.f_acc + ft, 0.0)
    settled = settle >= plat.settle_steps
    # reach: stalled when off target with the actuators at their limit (the
    # target needs more force than they give: it would never settle and held
    # its chunk for the whole step budget).
    stall = jnp.where(is_reach & cont_m & ~still & plat.saturated(ctrl), rec.stall + 1, 0)
    stalled = stall >= plat.stall_steps
    status = (
        jnp.where(~cont_m & stroke, NO_CONTACT, 0)
        | jnp.where(cont_m & stroke & ~press_done, STROKE, 0)
        | jnp.where(force_lim & ~press_done, FORCE_LIMIT, 0)
        | jnp.where(finite, 0, NONFINITE)
    )
    status = jnp.where(
        is_reach, (status & ~FORCE_LIMIT) | jnp.where(stalled, NOT_SETTLED, 0), status
    )
    done_now = jnp.where(is_reach, settled, press_done) | (status != 0)

    return d, _advance(
        rec,
        ref=ref,
        cont_m=cont_m,
        th0_m=th0_m,
        cont_t=cont_t,
        th0_t=th0_t,
        prev_th=th,
        prev_fm=fm,
        prev_ft=ft,
        max_m=max_m,
        max_t=max_t,
        lev=lev,
        tru=tru,
        ps_i=ps_i,
        ps_target=ps_target,
        ps_dF=ps_dF,
        ps_dth=ps_dth,
        held=held,
        settle=settle,
        stall=stall,
        f_acc=f_acc,
        f_end=jnp.where(settled, f_acc / jnp.maximum(settle, 1), rec.f_end),
        th_end=jnp.where(settled, a1_m, rec.th_end),
        delta_end=jnp.where(settled, out.delta, rec.delta_end),
        done=done_now,
        status=status,
    )


# Held presses: the smallest and largest Δθ step between two stops, as
# fractions of the stroke, and how much a step may grow from the last one.
STOP_MIN, STOP_MAX, STOP_GROWTH = 2e-4, 0.05, 1.5
# A press's stop (a held stop, the contact point) on its goal ``plat.stop_wait`` seconds past its
# hold and still not at rest is taken as one that will not settle: the press is flagged
# NOT_SETTLED and over instead of running to its step budget.  Off by default (0) until
# measured on a GPU: on an H100, 22 of 4,096 held presses never came to rest, and 1 s (on
# reaches too) pressed 98.6 % of the beds through against 99.3 %; at 2 s the finger's CPU
# Fig. 6 at 24 x 3 is unchanged.
NO_WAIT = 2**30


# A stop's settling window: ``plat.settle_steps`` steps at rest (Platform.at_rest), counted once
# the joint has been on its goal for the job's hold.  One step whose speeds exceed rest_speed by
# at most SPIKE_RATIO, between steps at rest, neither counts nor restarts the window: some beds'
# pins chatter against the pad in a float32 limit cycle (one step in every 5 or 10 at 1.2-3x
# rest_speed, ~1 µm, the force steady to 1 mN), and a window of 10 consecutive steps at rest
# then never completed: the press ran out its budget (4 of 24 beds of a CPU seed; on an H100,
# 122 of 12,288 held presses with impl="jax" were not pressed through, 3 with Warp).  Two such
# steps in a row, or a faster one, restart it.
SPIKE_RATIO = 4.0


def settle_update(counting, rest, near, settle, spike, xp=jnp):
    """One step of a settling window (MJX and the C twin, ``xp`` ``jax.numpy`` or ``numpy``).

    Args:
      counting: the joint on its goal past the hold (the window may run).
      rest: every speed at most ``rest_speed``; ``near``: at most SPIKE_RATIO times it.
      settle: steps counted so far; ``spike``: whether the last step was forgiven.

    Returns:
      ``(settle, spike, counted)``: the new count, whether this step was forgiven, and whether
      it counts (its readings enter the window's means).
    """
    counted = counting & rest
    forgiven = counting & ~rest & near & (settle > 0) & ~spike
    return xp.where(counted, settle + 1, xp.where(forgiven, settle, 0)), forgiven, counted


def stop_wait_steps(plat: Platform) -> int:
    """``plat.stop_wait`` [s] in steps of ``plat.dt`` (no limit when it is 0)."""
    wait = float(getattr(plat, "stop_wait", 0.0))
    return int(round(wait / plat.dt)) if wait > 0 else NO_WAIT


def _step_physics(
    plat: Platform, shared: PressShared, job: PressJob, speed, d, rec: PressRecorder, model
):
    """One control + physics + recording step of a physics object (pin bed).

    Every Δθ is from the object's contact position ``job.theta0`` (found once
    per object from settled readings, :func:`sims.acquire.contact_points`),
    so every press and reach of an object shares one contact point.  The
    servo's goal is a reach's target; a press first settles onto the contact
    point (``seek``), then presses at constant speed (``MOVING``: the
    crossings of the running maximum of the reading, as :func:`_step`) or
    moves from stop to stop (``HELD``): at each stop it holds the job's hold,
    waits until the robot's joint and the pins are at rest
    (:meth:`sims.platforms.Platform.at_rest`) for ``settle_steps``, and takes
    the mean reading over those steps; level crossings and position samples
    are read from these settled points (linear between two of them).  The
    next stop aims ``stop_dF`` above the last (the settled slope of the last
    two points), or is the next position-control target (Eq. 1) when that
    comes first.
    """
    sensor = SensorModel(shared.noise_std, shared.resolution, shared.saturation)
    fc = shared.contact_force
    dt = plat.dt
    is_reach = job.mode == REACH
    held_mode = (job.sensing == HELD) & ~is_reach
    # an object whose contact search failed (NaN) is flagged on its first step
    found = jnp.isfinite(job.theta0)
    th0 = jnp.where(found, job.theta0, 0.0)
    seek = rec.seek & ~is_reach
    moving = ~is_reach & ~seek & ~held_mode
    # ---- reference: onto the goal (reach target, contact point, held stop) at
    # constant deceleration; at constant speed while a moving press runs
    goal_dth = jnp.where(is_reach, job.target, jnp.where(seek, 0.0, rec.goal))
    v = speed / plat.scale
    goal = (th0 + goal_dth) / plat.scale
    room = jnp.maximum(goal - rec.ref, 0.0)
    accel = plat.stop_accel * (speed / plat.press_speed)
    v_brake = jnp.sqrt(2.0 * accel / plat.scale * room)
    vref = jnp.where(moving, v, jnp.minimum(v, v_brake))
    vref = jnp.where(rec.done & ~is_reach, 0.0, vref)
    ref = rec.ref + vref * dt
    ref = jnp.where(moving, ref, jnp.minimum(ref, goal))
    vref = (ref - rec.ref) / dt
    ctrl = plat.servo(d, rec.ref, vref)
    d, out = physics_step(plat, d, job.objs, ctrl, model)
    th, ft = out.theta, out.force
    fm = read_force(sensor, jax.random.fold_in(job.key, rec.t), ft)
    a1 = th - th0

    # ---- settling (reach, contact point, held stop): on the goal for the
    # job's hold, then at rest for settle_steps; the readings' means over those
    stopping = ~moving
    on_target = jnp.abs(a1 - goal_dth) < 1e-3
    rest = plat.at_rest(d.qvel)
    still = on_target & rest
    held = jnp.where(stopping & on_target, rec.held + 1, 0)
    settle, spike, counted = settle_update(
        stopping & on_target & (held > job.hold),
        rest,
        plat.at_rest(d.qvel, limit=SPIKE_RATIO * plat.rest_speed),
        rec.settle,
        rec.spike,
    )
    f_acc = jnp.where(counted, rec.f_acc + ft, jnp.where(spike, rec.f_acc, 0.0))
    fm_acc = jnp.where(counted, rec.fm_acc + fm, jnp.where(spike, rec.fm_acc, 0.0))
    settled = settle >= plat.settle_steps
    n_set = jnp.maximum(settle, 1)
    f_set, m_set = f_acc / n_set - fc, fm_acc / n_set - fc  # settled true / read ΔF
    stall = jnp.where(stopping & ~still & plat.saturated(ctrl), rec.stall + 1, 0)
    stalled = stall >= plat.stall_steps
    # a press's stop on its goal past its hold for plat.stop_wait, not at rest: it will not settle
    unsettled = stopping & ~is_reach & ~settled & (held > job.hold + stop_wait_steps(plat))

    # ---- contact: the press has settled on the contact point
    touch = seek & settled
    cont = rec.cont_m | touch
    new_seek = seek & ~settled
    slope0 = fc / jnp.maximum(th0, 1e-6)  # settled ΔF per Δθ from the start pose to contact
    h0 = jnp.clip(0.5 * job.stop_dF / slope0, STOP_MIN * plat.stroke, STOP_MAX * plat.stroke)

    # ---- moving press: crossings of the running maximum from contact on
    # (Δθ >= 0: the settle onto θ_0 leaves the joint within 1e-3 of it, either side)
    run_m = moving & rec.cont_m
    th_m, prev_m = jnp.maximum(th, th0), jnp.maximum(rec.prev_th, th0)
    _, a1_m, max_m_mv, lev_mv = _crossings(
        rec.cont_m, run_m, prev_m, th_m, th0, rec.max_m, fm - fc, job.levels, rec.lev
    )
    _, _, max_t_mv, tru_mv = _crossings(
        rec.cont_m, run_m, prev_m, th_m, th0, rec.max_t, ft - fc, job.truth, rec.tru
    )
    a0_m = jnp.where(rec.cont_m, prev_m - th0, 0.0)
    # ---- held press: a settled point at the stop
    read = held_mode & ~seek & settled
    stop_th = th0 + rec.goal
    _, _, max_m_h, lev_h = _crossings(
        True, read, rec.pt_dth + th0, stop_th, th0, rec.max_m, m_set, job.levels, rec.lev
    )
    _, _, max_t_h, tru_h = _crossings(
        True, read, rec.pt_dth + th0, stop_th, th0, rec.max_t, f_set, job.truth, rec.tru
    )
    lev = jnp.where(read, lev_h, lev_mv)
    tru = jnp.where(read, tru_h, tru_mv)
    max_m = jnp.where(held_mode, jnp.where(read, max_m_h, rec.max_m), max_m_mv)
    max_t = jnp.where(held_mode, jnp.where(read, max_t_h, rec.max_t), max_t_mv)

    # ---- position-control samples (Eqs. 1-2)
    ps_i, ps_target, ps_dF, ps_dth = rec.ps_i, rec.ps_target, rec.ps_dF, rec.ps_dth
    ps_target = jnp.where(touch, shared.policy.first_step, ps_target)
    # moving: the raw reading interpolated at the commanded Δθ (up to two per step)
    f0_raw = jnp.where(rec.cont_m, rec.prev_fm - fc, 0.0)
    f1_raw = fm - fc
    for _ in range(2):
        take = run_m & (ps_i < job.n_pos) & (a1_m >= ps_target) & (a1_m > a0_m)
        s = jnp.clip((ps_target - a0_m) / jnp.where(a1_m > a0_m, a1_m - a0_m, 1.0), 0.0, 1.0)
        dF_s = jnp.maximum(f0_raw + s * (f1_raw - f0_raw), 0.0)
        slot = jnp.arange(N_POS) == ps_i
        ps_dF = jnp.where(take & slot, dF_s, ps_dF)
        ps_dth = jnp.where(take & slot, ps_target, ps_dth)
        ps_target = jnp.where(
            take, ps_target + next_step(shared.policy, dF_s, ps_target), ps_target
        )
        ps_i = ps_i + take.astype(jnp.int32)
    # held: the settled reading at a stop on the commanded Δθ
    pending = ps_i < job.n_pos
    take = read & pending & (rec.goal >= ps_target - 1e-6)
    dF_s = jnp.maximum(m_set, 0.0)
    slot = jnp.arange(N_POS) == ps_i
    ps_dF = jnp.where(take & slot, dF_s, ps_dF)
    ps_dth = jnp.where(take & slot, ps_target, ps_dth)
    ps_target = jnp.where(take, ps_target + next_step(shared.policy, dF_s, ps_target), ps_target)
    ps_i = ps_i + take.astype(jnp.int32)
    # held: the next stop, stop_dF above this one on the settled slope
    rise = m_set - rec.pt_fm
    slope = rise / jnp.maximum(rec.goal - rec.pt_dth, 1e-9)
    h = jnp.where(rise > 0, job.stop_dF / jnp.maximum(slope, 1e-9), STOP_GROWTH * rec.step)
    h = jnp.clip(
        jnp.minimum(h, STOP_GROWTH * rec.step), STOP_MIN * plat.stroke, STOP_MAX * plat.stroke
    )
    nxt = rec.goal + h
    nxt = jnp.where((ps_i < job.n_pos) & (ps_target > rec.goal), jnp.minimum(nxt, ps_target), nxt)
    goal_new = jnp.where(touch, jnp.where(job.n_pos > 0, jnp.minimum(h0, ps_target), h0), rec.goal)
    goal_new = jnp.where(read, nxt, goal_new)
    step_new = jnp.where(touch, goal_new, jnp.where(read, goal_new - rec.goal, rec.step))

    # ---- termination
    finite = jnp.all(jnp.isfinite(d.qpos)) & jnp.isfinite(ft)
    levels_done = jnp.all(~jnp.isnan(lev) | ~jnp.isfinite(job.levels))
    truth_done = jnp.all(~jnp.isnan(tru) | ~jnp.isfinite(job.truth))
    press_done = levels_done & truth_done & (ps_i >= job.n_pos) & cont
    stroke = (a1 > plat.stroke) | (held_mode & (goal_new > plat.stroke))
    force_lim = ft > job.f_safe
    status = (
        jnp.where(stroke & ~press_done, STROKE, 0)
        | jnp.where(force_lim & ~press_done, FORCE_LIMIT, 0)
        | jnp.where(stalled & ~is_reach, FORCE_LIMIT, 0)
        | jnp.where(finite, 0, NONFINITE)
    )
    status = (
        jnp.where(is_reach, (status & ~FORCE_LIMIT) | jnp.where(stalled, NOT_SETTLED, 0), status)
        | jnp.where(found, 0, NO_CONTACT)
        | jnp.where(unsettled, NOT_SETTLED, 0)
    )
    done_now = jnp.where(is_reach, settled, press_done) | (status != 0)
    end = is_reach & settled
    return d, _advance(
        rec,
        ref=ref,
        cont_m=cont,
        th0_m=th0,
        cont_t=cont,
        th0_t=th0,
        prev_th=th,
        prev_fm=fm,
        prev_ft=ft,
        max_m=max_m,
        max_t=max_t,
        lev=lev,
        tru=tru,
        ps_i=ps_i,
        ps_target=ps_target,
        ps_dF=ps_dF,
        ps_dth=ps_dth,
        held=jnp.where(read, 0, held),
        settle=jnp.where(read | touch, 0, settle),
        spike=spike & ~(read | touch),
        stall=stall,
        f_acc=jnp.where(read | touch, 0.0, f_acc),
        f_end=jnp.where(end, f_acc / n_set, rec.f_end),
        th_end=jnp.where(end, a1, rec.th_end),
        delta_end=jnp.where(end, out.delta, rec.delta_end),
        done=done_now,
        status=status,
        seek=new_seek,
        goal=goal_new,
        step=step_new,
        fm_acc=jnp.where(read | touch, 0.0, fm_acc),
        pt_dth=jnp.where(read, rec.goal, jnp.where(touch, 0.0, rec.pt_dth)),
        pt_fm=jnp.where(read, m_set, jnp.where(touch, 0.0, rec.pt_fm)),
        pt_ft=jnp.where(read, f_set, jnp.where(touch, 0.0, rec.pt_ft)),
    )


def _batched_like(ref, tree):
    """``tree`` unchanged in value, but batched wherever ``ref`` is (under ``vmap``).

    ``select(p, x, x)`` with ``p`` derived from ``ref``: exact for every
    dtype (-0.0 and NaN included), and XLA folds it to ``x``.  Outside
    ``vmap`` it is the identity.
    """
    never = ref != ref  # False, as a value of ref's batching (ref: an integer)
    return jax.tree_util.tree_map(lambda x: jnp.where(never, x, x), tree)


def start(plat: Platform, job: PressJob):
    """``(mjx.Data, PressRecorder)`` of one job before its first step."""
    return initial_data(plat, press_speeds(plat, job.objs)), _init_rec()


def advance(plat: Platform, shared: PressShared, job: PressJob, d, rec: PressRecorder, n: int):
    """``(d, rec)`` after ``n`` more steps of one job (a done job keeps its records)."""
    # a physics object is its own model (batched fields under vmap)
    model = object_model(plat, job.objs) if plat.physics else None
    speed = press_speeds(plat, job.objs)  # per object, fixed for the whole run
    step = _step_physics if plat.physics else _step

    def body(carry, _):
        d, rec = carry
        return step(plat, shared, job, speed, d, rec, model), None

    return jax.lax.scan(body, (d, rec), None, length=n)[0]


def finished(job: PressJob, rec: PressRecorder, max_blocks: int):
    """Whether a job's run is over: done, or out of its step budget (checked every
    :data:`BLOCK` steps, so a job runs a whole number of blocks)."""
    return rec.done | (rec.t >= job.budget) | (rec.t >= max_blocks * BLOCK)


def result(shared: PressShared, job: PressJob, rec: PressRecorder) -> PressResult:
    """The :class:`PressResult` of a job whose run is over (:func:`finished`)."""
    unfinished = ~rec.done
    status = (
        rec.status
        | jnp.where(unfinished & (job.mode == REACH), NOT_SETTLED, 0)
        | jnp.where(unfinished & (job.mode == PRESS), UNFINISHED, 0)
    )
    return PressResult(
        levels_dtheta=rec.lev,
        truth_dtheta=rec.tru,
        pos_dF=rec.ps_dF,
        pos_dtheta=rec.ps_dth,
        theta0=rec.th0_m,
        theta0_true=rec.th0_t,
        force_end=rec.f_end - shared.contact_force,
        dtheta_end=rec.th_end,
        delta_end=rec.delta_end,
        status=status,
        steps=jnp.where(rec.done, rec.steps, rec.t),
    )


def run_one(plat: Platform, shared: PressShared, max_blocks: int, job: PressJob) -> PressResult:
    """One job from start to :func:`finished`: ``lax.while_loop`` over blocks of
    :data:`BLOCK` steps (under ``vmap``, until every job of the batch is over)."""
    # The loop's predicate is per object, so under vmap JAX batches all of
    # the loop's carry anyway; batching it from the start skips the rounds
    # in which the while (and the scan inside it) re-batch the whole MJX
    # step to find out which carry becomes batched (~20 % of the trace).
    d0, rec0 = _batched_like(job.mode, start(plat, job))

    def block(state):
        d, rec = state
        return advance(plat, shared, job, d, rec, BLOCK)

    def cond(state):
        return ~finished(job, state[1], max_blocks)

    _, rec = jax.lax.while_loop(cond, block, (d0, rec0))
    return result(shared, job, rec)

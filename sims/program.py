"""One compiled "press program" per platform: every acquisition is a run of it.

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

The step loop is ``lax.while_loop`` over blocks of ``lax.scan`` steps, so a
chunk of objects stops as soon as all of its objects are done.  Chunks of a
big batch run one after another through ``lax.map(batch_size=...)``.  Level
vectors are padded to fixed sizes, so a program's only shape is its batch;
with ``run(..., batch=B)`` every call of a platform, whatever its size, runs
the one compiled program of ``B`` jobs (padded, looped over on the host).
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from stiffjax.laws import Objects, displacement
from stiffjax.sampling import next_step
from stiffjax.sensor import SensorModel, read_force
from stiffjax.status import Status
from stiffjax.types import PositionPolicy

from . import physical as PH
from .platforms import Platform, initial_data, object_model, physics_step, press_speeds
from .trace_cache import TracedProgram, platform_key

# Status bits of a program run (per object): the one vocabulary, stiffjax.Status.
OK = int(Status.OK)
NO_CONTACT = int(Status.NO_CONTACT)  # the reading never reached the contact force
STROKE = int(Status.STROKE)  # the press reached the end of the stroke before finishing
FORCE_LIMIT = int(Status.FORCE_LIMIT)  # the press reached the force limit before finishing
NOT_SETTLED = int(Status.NOT_SETTLED)  # reach: not settled, or stalled at the actuators' limit
NONFINITE = int(Status.NONFINITE)  # the simulation produced a non-finite state
UNFINISHED = int(Status.UNFINISHED)  # press: step budget spent before every level was crossed

PRESS, REACH = 0, 1
MOVING, HELD = 0, 1  # physics presses: how the reading is taken (sims.acquire's ``sensing``)
SENSING = {"moving": MOVING, "held": HELD}

# Fixed program sizes: every call pads to these, so one compile serves all.
N_LEVELS = 64  # ΔF levels read from the measured force (curve points + force samples)
N_TRUTH = 8  # ΔF levels read from the true force (ground truth)
N_POS = 8  # position-control samples
# Steps between two checks of the while loop: a chunk runs a whole number of
# blocks, so it wastes BLOCK / 2 steps on average past its slowest object.
# With presses of <= 53 steps (press_speeds) 10 wasted ~10 %; a check is one
# reduction over the chunk and a loop iteration, small against 5 MJX steps.
BLOCK = 5


class PressJob(NamedTuple):
    """Per-object inputs of a program run (add a leading batch axis)."""

    objs: Objects
    key: jax.Array  # [2] uint32 PRNG key (sensor noise)
    mode: jax.Array  # PRESS or REACH
    levels: jax.Array  # [N_LEVELS] ΔF levels on the measured force (+inf: unused)
    truth: jax.Array  # [N_TRUTH] ΔF levels on the true force (+inf: unused)
    n_pos: jax.Array  # int, position samples to take (<= N_POS)
    target: jax.Array  # reach: Δθ target from contact (API units)
    f_safe: jax.Array  # stop pressing above this true force [N]
    hold: jax.Array  # steps on target before a reach or a held reading may settle
    theta0: jax.Array  # physics: the object's contact position (API units from the start pose)
    sensing: jax.Array  # physics press: MOVING (read while pressing) or HELD (read settled)
    stop_dF: jax.Array  # held press: ΔF rise [N] aimed at between two settled readings
    budget: jax.Array  # int, steps this job may run (at most the program's budget)


class PressShared(NamedTuple):
    """Inputs shared by the whole batch (traced: changing them never recompiles)."""

    policy: PositionPolicy
    noise_std: jax.Array
    resolution: jax.Array
    saturation: jax.Array
    contact_force: jax.Array


class PressRecorder(NamedTuple):
    """Recorder state of one object (scan carry)."""

    t: jax.Array
    ref: jax.Array  # servo reference (model units)
    cont_m: jax.Array
    th0_m: jax.Array
    cont_t: jax.Array
    th0_t: jax.Array
    prev_th: jax.Array
    prev_fm: jax.Array
    prev_ft: jax.Array
    max_m: jax.Array
    max_t: jax.Array
    lev: jax.Array  # [N_LEVELS] Δθ at level crossings (NaN until crossed)
    tru: jax.Array  # [N_TRUTH]
    ps_i: jax.Array
    ps_target: jax.Array
    ps_dF: jax.Array  # [N_POS]
    ps_dth: jax.Array  # [N_POS]
    held: jax.Array  # consecutive steps on target (reach)
    settle: jax.Array  # consecutive settled steps (reach)
    stall: jax.Array  # consecutive steps off target at the actuators' limit (reach)
    f_acc: jax.Array  # sum of the true force over those steps
    f_end: jax.Array  # reach: true force when settled [N]
    th_end: jax.Array  # reach: Δθ when settled
    delta_end: jax.Array  # reach: object deformation when settled [mm]
    done: jax.Array
    status: jax.Array
    steps: jax.Array  # steps used until done
    seek: jax.Array  # physics press: still settling onto the contact point (no readings yet)
    goal: jax.Array  # held press: Δθ of the current stop
    step: jax.Array  # held press: the last stop's increment of Δθ
    fm_acc: jax.Array  # held press: sum of the readings over the settled steps
    pt_dth: jax.Array  # held press: the last settled point (Δθ, reading ΔF, true ΔF)
    pt_fm: jax.Array
    pt_ft: jax.Array


class PressResult(NamedTuple):
    """Per-object outputs of a program run (leading batch axis)."""

    levels_dtheta: jax.Array  # [n, N_LEVELS]
    truth_dtheta: jax.Array  # [n, N_TRUTH]
    pos_dF: jax.Array  # [n, N_POS]
    pos_dtheta: jax.Array  # [n, N_POS]
    theta0: jax.Array  # contact position (measured reading), API units from the start pose
    theta0_true: jax.Array
    force_end: jax.Array  # reach: settled true force [N]
    dtheta_end: jax.Array  # reach: settled Δθ
    delta_end: jax.Array  # reach: object deformation when settled [mm]
    status: jax.Array
    steps: jax.Array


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


# The recorder fields only physics presses use (law objects carry them unchanged).
_PHYSICS_FIELDS = ("seek", "goal", "step", "fm_acc", "pt_dth", "pt_fm", "pt_ft")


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

    new = PressRecorder(
        t=rec.t + 1,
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
        steps=rec.t + 1,
        **{f: getattr(rec, f) for f in _PHYSICS_FIELDS},
    )
    # A done object keeps its records (and, in press mode, holds its position).
    keep = rec.done
    new = jax.tree_util.tree_map(lambda a, b: jnp.where(keep, a, b), rec, new)
    new = new._replace(t=rec.t + 1, ref=jnp.where(keep, rec.ref, ref))
    return d, new


# Held presses: the smallest and largest Δθ step between two stops, as
# fractions of the stroke, and how much a step may grow from the last one.
STOP_MIN, STOP_MAX, STOP_GROWTH = 2e-4, 0.05, 1.5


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
    still = on_target & plat.at_rest(d.qvel)
    held = jnp.where(stopping & on_target, rec.held + 1, 0)
    settle = jnp.where(stopping & still & (held > job.hold), rec.settle + 1, 0)
    f_acc = jnp.where(settle > 0, rec.f_acc + ft, 0.0)
    fm_acc = jnp.where(settle > 0, rec.fm_acc + fm, 0.0)
    settled = settle >= plat.settle_steps
    n_set = jnp.maximum(settle, 1)
    f_set, m_set = f_acc / n_set - fc, fm_acc / n_set - fc  # settled true / read ΔF
    stall = jnp.where(stopping & ~still & plat.saturated(ctrl), rec.stall + 1, 0)
    stalled = stall >= plat.stall_steps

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
    status = jnp.where(
        is_reach, (status & ~FORCE_LIMIT) | jnp.where(stalled, NOT_SETTLED, 0), status
    ) | jnp.where(found, 0, NO_CONTACT)
    done_now = jnp.where(is_reach, settled, press_done) | (status != 0)
    end = is_reach & settled
    new = PressRecorder(
        t=rec.t + 1,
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
        stall=stall,
        f_acc=jnp.where(read | touch, 0.0, f_acc),
        f_end=jnp.where(end, f_acc / n_set, rec.f_end),
        th_end=jnp.where(end, a1, rec.th_end),
        delta_end=jnp.where(end, out.delta, rec.delta_end),
        done=done_now,
        status=status,
        steps=rec.t + 1,
        seek=new_seek,
        goal=goal_new,
        step=step_new,
        fm_acc=jnp.where(read | touch, 0.0, fm_acc),
        pt_dth=jnp.where(read, rec.goal, jnp.where(touch, 0.0, rec.pt_dth)),
        pt_fm=jnp.where(read, m_set, jnp.where(touch, 0.0, rec.pt_fm)),
        pt_ft=jnp.where(read, f_set, jnp.where(touch, 0.0, rec.pt_ft)),
    )
    keep = rec.done
    new = jax.tree_util.tree_map(lambda a, b: jnp.where(keep, a, b), rec, new)
    new = new._replace(t=rec.t + 1, ref=jnp.where(keep, rec.ref, ref))
    return d, new


def _batched_like(ref, tree):
    """``tree`` unchanged in value, but batched wherever ``ref`` is (under ``vmap``).

    ``select(p, x, x)`` with ``p`` derived from ``ref``: exact for every
    dtype (-0.0 and NaN included), and XLA folds it to ``x``.  Outside
    ``vmap`` it is the identity.
    """
    never = ref != ref  # False, as a value of ref's batching (ref: an integer)
    return jax.tree_util.tree_map(lambda x: jnp.where(never, x, x), tree)


def _run_one(plat: Platform, shared: PressShared, max_blocks: int, job: PressJob) -> PressResult:
    speed = press_speeds(plat, job.objs)  # per object, fixed for the whole run
    # a physics object is its own model (batched fields under vmap), built once per run
    model = object_model(plat, job.objs) if plat.physics else None
    # The loop's predicate is per object, so under vmap JAX batches all of
    # the loop's carry anyway; batching it from the start skips the rounds
    # in which the while (and the scan inside it) re-batch the whole MJX
    # step to find out which carry becomes batched (~20 % of the trace).
    d0, rec0 = _batched_like(job.mode, (initial_data(plat, speed), _init_rec()))

    def block(state):
        d, rec, b = state

        def body(carry, _):
            d, rec = carry
            step = _step_physics if plat.physics else _step
            return step(plat, shared, job, speed, d, rec, model), None

        (d, rec), _ = jax.lax.scan(body, (d, rec), None, length=BLOCK)
        return d, rec, b + 1

    def cond(state):
        _, rec, b = state
        return (b < max_blocks) & ~rec.done & (rec.t < job.budget)

    _, rec, _ = jax.lax.while_loop(cond, block, (d0, rec0, jnp.zeros((), jnp.int32)))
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


@functools.cache
def compiled(plat: Platform, chunk: int, max_blocks: int):
    """The jitted batch program of a platform (cached; jax.jit caches per shape)."""

    def run(shared: PressShared, jobs: PressJob) -> PressResult:
        one = functools.partial(_run_one, plat, shared, max_blocks)
        return jax.lax.map(one, jobs, batch_size=chunk)

    # the trace (seconds of Python per process) is kept next to the compile cache
    return TracedProgram(jax.jit(run), PressResult, (platform_key(plat), chunk, max_blocks))


def run(
    plat: Platform, jobs: PressJob, shared: PressShared, chunk=None, max_steps=None, batch=None
) -> PressResult:
    """Run a batch of jobs: sort, pad, run in calls of one shape, unpad.

    Args:
      plat: the platform.
      jobs: :class:`PressJob` with a leading batch axis ``[n]``.
      shared: :class:`PressShared` inputs.
      chunk: objects per vmap chunk (default ``plat.chunk``, at most ``n``,
        or at most ``batch`` when given).
      max_steps: step budget (default ``plat.max_steps``).
      batch: objects per compiled call.  ``None``: one call for the whole
        batch (padded to a multiple of the chunk), so each distinct ``n``
        compiles its own program.  An integer: every call runs exactly
        ``batch`` jobs (rounded up to a multiple of the chunk) whatever
        ``n`` is: a smaller batch is padded up, a larger one runs as several
        calls.  Every call of a platform with the same ``batch`` then shares
        one compiled program (compiling the MJX press costs ~10 s per shape,
        far more than padding a small batch), and one entry of the persistent
        compilation cache serves them all.

    Returns:
      :class:`PressResult` with a leading axis ``[n]``, NumPy arrays.
    """
    n = int(np.shape(jobs.mode)[0])
    if plat.physics:  # make_jobs' -1s: the platform's budget and the family's hold
        jobs = fill_defaults(plat, jobs)
    chunk, per_call, max_blocks = call_shape(plat, n, chunk, max_steps, batch)
    n_pad = -(-n // per_call) * per_call
    # A chunk steps until its slowest object is done: group objects of
    # similar press length (predicted from their law and press speed; only
    # the schedule depends on it, never a result).
    order = np.arange(n)
    if n > chunk:
        order = np.argsort(np.asarray(predicted_steps(plat, jobs)), kind="stable")
    # Sorting, padding (copies of the last job) and splitting are host-side
    # NumPy indexing: eager device ops would compile one small program per
    # op and shape.
    take = np.concatenate([order, np.repeat(order[-1:], n_pad - n)])
    jobs = jax.tree_util.tree_map(lambda x: _host(x)[take], jobs)
    program = compiled(plat, chunk, max_blocks)
    # dispatch every call before reading any result back (asynchronous dispatch)
    outs = [
        program(shared, jax.tree_util.tree_map(lambda x: x[i : i + per_call], jobs))
        for i in range(0, n_pad, per_call)
    ]
    out = jax.tree_util.tree_map(lambda *xs: np.concatenate([np.asarray(x) for x in xs]), *outs)
    inverse = np.empty(n, np.int64)
    inverse[order] = np.arange(n)
    return jax.tree_util.tree_map(lambda x: x[inverse], out)


def fill_defaults(plat: Platform, jobs: PressJob) -> PressJob:
    """Physics jobs' platform-dependent defaults (``-1`` from :func:`make_jobs`): the step
    budget of a reach or moving press (``plat.moving_steps``) and the family's hold
    (:func:`sims.physical.hold_steps` at ``plat.dt``).  NumPy, host side."""
    budget, hold = np.asarray(jobs.budget), np.asarray(jobs.hold)
    fam_hold = PH.hold_steps(np.asarray(jobs.objs.family), plat.dt)
    return jobs._replace(
        budget=np.where(budget < 0, plat.moving_steps, budget).astype(np.int32),
        hold=np.where(hold < 0, fam_hold, hold).astype(np.int32),
    )


def call_shape(plat: Platform, n: int, chunk, max_steps, batch):
    """(vmap chunk, jobs per compiled call, step blocks) of ``run``."""
    chunk = int(min(chunk or plat.chunk, batch or n))
    per_call = -(-int(batch or n) // chunk) * chunk
    return chunk, per_call, -(-int(max_steps or plat.max_steps) // BLOCK)


def precompile(plat: Platform, batch: int, chunk=None, max_steps=None):
    """Trace the program ``run(..., batch=batch)`` calls now, and compile it in the background.

    A sweep calls this first and does its other preparations (object
    draws, small compiles) while the press program compiles (3-7 s cold on
    an H100, after a 3-4 s trace); the first ``run`` waits for it instead
    of compiling again (:meth:`sims.trace_cache.TracedProgram.precompile`).

    Args:
      plat: the platform.
      batch: objects per compiled call, as ``run(..., batch=batch)`` (an
        integer >= 1; the call pads and splits to it).
      chunk, max_steps: as in :func:`run`.

    Returns:
      A ``concurrent.futures.Future`` done when the program is compiled.
    """
    if not isinstance(batch, (int, np.integer)) or batch < 1:
        raise ValueError(
            "precompile needs the fixed call size batch >= 1 of run(..., batch=...), got "
            f"{batch!r}."
        )
    chunk, per_call, max_blocks = call_shape(plat, int(batch), chunk, max_steps, batch)
    return compiled(plat, chunk, max_blocks).precompile(shared_spec(), job_spec(per_call, plat))


def job_spec(n: int, plat: Platform | None = None) -> PressJob:
    """Shapes and dtypes of ``n`` jobs as :func:`make_jobs` builds them (for
    ``plat``'s object source; law objects when not given)."""

    def s(*shape, dtype=np.float32):
        return jax.ShapeDtypeStruct(shape, dtype)

    key = jax.eval_shape(
        lambda: jax.random.split(jax.random.PRNGKey(0), n)
    )  # the key layout of this JAX
    if plat is not None and plat.physics:
        pins = plat.layout.pins
        objs = PH.PhysicsObjects(
            **{
                f: s(n, pins) if f in PH.PIN_FIELDS else s(n)
                for f in PH.PhysicsObjects._fields
                if f != "family"
            },
            family=s(n, dtype=np.int32),
        )
    else:
        objs = Objects(family=s(n, dtype=np.int32), p1=s(n), p2=s(n))
    return PressJob(
        objs=objs,
        key=key,
        mode=s(n, dtype=np.int32),
        levels=s(n, N_LEVELS),
        truth=s(n, N_TRUTH),
        n_pos=s(n, dtype=np.int32),
        target=s(n),
        f_safe=s(n),
        hold=s(n, dtype=np.int32),
        theta0=s(n),
        sensing=s(n, dtype=np.int32),
        stop_dF=s(n),
        budget=s(n, dtype=np.int32),
    )


def shared_spec() -> PressShared:
    """Shapes and dtypes of :func:`make_shared`'s result (float32 scalars, ``N_POS``
    coefficients)."""
    scalar = jax.ShapeDtypeStruct((), np.float32)
    policy = PositionPolicy(
        coeffs=jax.ShapeDtypeStruct((N_POS,), np.float32),
        r_max=scalar,
        r0=scalar,
        first_step=scalar,
        min_step=scalar,
        max_step=scalar,
    )
    return PressShared(
        policy=policy, noise_std=scalar, resolution=scalar, saturation=scalar, contact_force=scalar
    )


def _host(x):
    """A job field as a NumPy array, except JAX arrays NumPy cannot stand in for:
    typed PRNG keys, and arrays split over several devices (a sharded sweep:
    the placement is what partitions the program over the devices)."""
    if isinstance(x, jax.Array) and (
        jax.dtypes.issubdtype(x.dtype, jax.dtypes.prng_key) or len(x.sharding.device_set) > 1
    ):
        return x
    x = np.asarray(x)
    return x.astype(jax.dtypes.canonicalize_dtype(x.dtype), copy=False)


@functools.partial(jax.jit, static_argnums=0)
def predicted_steps(plat: Platform, jobs: PressJob):
    """A sort key proportional to each job's steps: the deformation [mm] a
    press goes to (its largest level) or a reach's Δθ target, over the
    job's press speed relative to ``press_speed`` (a key for ordering
    calls of one mode; its units differ between modes on the finger)."""
    top = jnp.max(jnp.where(jnp.isfinite(jobs.levels), jobs.levels, 0.0), axis=1)
    top = jnp.maximum(top, jnp.max(jnp.where(jnp.isfinite(jobs.truth), jobs.truth, 0.0), axis=1))
    top = jnp.where(top > 0, top, 10.0)
    if plat.physics:  # no law: the design indentation scales the press; a hold adds its steps
        press = jobs.objs.delta_nominal * top / 10.0
        reach = jobs.target + jobs.hold * (plat.press_speed * plat.dt)
        held = (press + 10.0) * (1.0 + jobs.hold)  # ~35 stops, each a hold
        return jnp.where(jobs.mode == REACH, reach, jnp.where(jobs.sensing == HELD, held, press))
    travel = jnp.where(jobs.mode == REACH, jobs.target, displacement(jobs.objs, top))
    return travel / (press_speeds(plat, jobs.objs) / plat.press_speed)


def make_shared(policy, sensor, contact_force) -> PressShared:
    if policy is None:  # a placeholder rule, unused when n_pos = 0 (NumPy: no eager device ops)
        one = np.ones((), np.float32)
        policy = PositionPolicy(
            coeffs=np.zeros(1, np.float32),
            r_max=one,
            r0=one,
            first_step=one,
            min_step=one,
            max_step=one,
        )
    # Eq. 1's coefficients padded with zero high powers to one length (Horner's rule gives the same
    # value
    # to the bit for finite slopes), so every sample count runs the same program shape.
    coeffs = np.asarray(policy.coeffs, np.float32)
    if coeffs.shape[-1] > N_POS:
        raise ValueError(f"at most {N_POS} policy coefficients, got {coeffs.shape[-1]}.")
    policy = policy._replace(coeffs=np.pad(coeffs, (0, N_POS - coeffs.shape[-1])))
    policy = jax.tree_util.tree_map(lambda x: jnp.asarray(x, jnp.float32), policy)
    return PressShared(
        policy=policy,
        noise_std=jnp.asarray(sensor.noise_std, jnp.float32),
        resolution=jnp.asarray(sensor.resolution, jnp.float32),
        saturation=jnp.asarray(sensor.saturation, jnp.float32),
        contact_force=jnp.asarray(contact_force, jnp.float32),
    )


# Small per-request programs (key splits, the stiffness check) run at one of a
# few sizes (a power of two, at least this): each distinct size is a small
# compile (0.1-0.2 s on an H100), and a sweep's requests (8 training objects,
# a chunk, the reach pairs) would each have their own.
BUCKET_MIN = 65536


def bucket(n: int) -> int:
    """The size a request of ``n`` runs its small programs at."""
    return max(BUCKET_MIN, 1 << max(int(n) - 1, 0).bit_length())


def _split(key, n: int):
    """``jax.random.split(key, n)`` as host keys, computed at a bucketed size.

    With partitionable threefry (JAX's default since 0.5) key ``i`` of a
    split does not depend on how many keys are drawn, so the first ``n`` of
    a longer split are exactly ``split(key, n)`` (tested).  Otherwise, or
    for a typed key, it splits at ``n``.
    """
    raw = isinstance(key, np.ndarray) or not jax.dtypes.issubdtype(
        jnp.asarray(key).dtype, jax.dtypes.prng_key
    )
    if not (jax.config.jax_threefry_partitionable and raw):
        return _host(jax.random.split(key, n))
    return np.asarray(jax.random.split(key, bucket(n)))[:n]  # host slice: no compile per n


def make_jobs(
    objs,
    key,
    *,
    mode=PRESS,
    levels=None,
    truth=None,
    n_pos=0,
    target=None,
    f_safe=None,
    hold=None,
    theta0=None,
    sensing=MOVING,
    stop_dF=None,
    budget=None,
) -> PressJob:
    """Batch of jobs, padding level vectors to the program's fixed sizes.

    ``objs``: :class:`stiffjax.laws.Objects` or
    :class:`sims.physical.PhysicsObjects`.  ``hold``: reach steps on target
    before settling (default: a physics object's family hold,
    :func:`sims.physical.hold_steps` at the platform's step, filled in by
    :func:`run`; 0 for law objects).
    Physics objects only: ``theta0`` ``[n]`` their contact positions (API
    units from the start pose; :func:`sims.acquire.contact_points`; 0 makes
    a reach's target absolute), ``sensing`` :data:`MOVING` or :data:`HELD`,
    ``stop_dF`` a held press's ΔF between stops (default: the smallest gap
    of ``levels``), ``budget`` steps per job (default: reaches and moving
    presses ``plat.moving_steps``, filled in by :func:`run`; a held press the
    program's budget).

    Fields are NumPy arrays built on the host (see :func:`_host` for the
    exceptions): :func:`run` sorts, pads and splits them there, and each
    call's inputs go to the device in one transfer.
    """
    n = int(np.shape(objs.family)[0])

    def pad(x, size, what):
        x = np.zeros((n, 0), np.float32) if x is None else np.asarray(x, np.float32)
        x = np.broadcast_to(x, (n, x.shape[-1])) if x.ndim == 1 else x
        if x.shape[-1] > size:
            raise ValueError(f"at most {size} {what} per call, got {x.shape[-1]}.")
        return np.concatenate([x, np.full((n, size - x.shape[-1]), np.inf, np.float32)], axis=1)

    keys = _split(key, n)
    target = (
        np.zeros(n, np.float32)
        if target is None
        else np.broadcast_to(np.asarray(target, np.float32), (n,))
    )
    f_safe = np.broadcast_to(np.asarray(np.inf if f_safe is None else f_safe, np.float32), (n,))
    if hold is None:  # physics: -1, the family's hold at the platform's step (run fills it in)
        hold = -1 if PH.is_physics(objs) else 0
    hold = np.broadcast_to(np.asarray(hold, np.int32), (n,))
    physics = PH.is_physics(objs)
    if physics and theta0 is None:
        raise ValueError("physics jobs need theta0, the objects' contact positions.")
    theta0 = np.broadcast_to(np.asarray(np.nan if theta0 is None else theta0, np.float32), (n,))
    lv = pad(levels, N_LEVELS, "force levels")
    if stop_dF is None:
        fin = np.sort(lv[0][np.isfinite(lv[0])])
        gaps = np.diff(np.concatenate([[0.0], fin]))
        stop_dF = float(gaps.min()) if gaps.size else np.inf
    if budget is None:
        budget = -1 if physics and (mode == REACH or sensing == MOVING) else 2**30
    return PressJob(
        objs=type(objs)(*(_host(x) for x in objs)),
        key=keys,
        mode=np.full((n,), mode, np.int32),
        levels=lv,
        truth=pad(truth, N_TRUTH, "truth levels"),
        n_pos=np.full((n,), n_pos, np.int32),
        target=target,
        f_safe=f_safe,
        hold=hold,
        theta0=theta0,
        sensing=np.full((n,), sensing, np.int32),
        stop_dF=np.full((n,), stop_dF, np.float32),
        budget=np.full((n,), budget, np.int32),
    )

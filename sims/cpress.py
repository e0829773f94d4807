"""The press program on MuJoCo C: the same presses, reaches and truth on ``mujoco.batch``.

A NumPy port of :mod:`sims.program` for physics objects (pin beds): the
same MJCF (:func:`sims.scene.scene_xml`), the same per-object parameters
(written into per-simulation model fields, ``mujoco.batch.Batch.expand``),
the same controller, recorder and termination rules, stepped by
``mujoco.mj_step`` on a thread pool (``mujoco.batch``: bit-identical to a loop
over one ``MjData`` per object, at any thread count).  It serves two
purposes:

* the parity test: MJX's curves against MuJoCo C's on the same model and
  parameters (float32 JAX against float64 C, so agreement is to the
  integrator's sensitivity, not to the bit);
* the CPU baseline of the throughput benchmark: the same work (learning
  curve + samples + settled ground truth) on all cores.

The controller and recorder run vectorised in NumPy between steps (the
step, not the bookkeeping, dominates for these models).  Sensor noise, when
asked for, comes from NumPy's generator, so noisy readings differ from
MJX's draw by draw.

Its functions are the MuJoCo C counterparts of the MJX ones, named with a
``c_`` prefix: :func:`c_run` (:func:`sims.program.run`), :func:`c_contact_points`
(:func:`sims.acquire.contact_points`), :func:`c_reach` (:func:`sims.acquire.reach`),
:func:`c_learning_curves` (:func:`sims.acquire.learning_curves`) and :func:`c_acquire`
(:func:`sims.acquire.acquire`).
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from . import program, scene
from .objects import fail
from .platforms import Platform
from .press import SPIKE_RATIO, STOP_GROWTH, STOP_MAX, STOP_MIN, settle_update, stop_wait_steps
from .settled import object_keys, search_contacts, settled_truth
from .types import PhysicsObjects


def _np(x):
    return np.asarray(x)


class Engine:
    """A ``mujoco.batch.Batch`` of a physics platform's scene, one simulation per job.

    Args:
      plat: a physics platform (``sims.load(name, objects="physics")``); its
        ``mj_model`` is copied, never changed.
      capacity: most simulations of one call.
      nthread: threads (0: every CPU).
      xml: another MJCF of the same scene (same bodies, joints and tendons: a variant of
        :func:`sims.scene.scene_xml`, e.g. :mod:`sims.bias`'s).
    """

    def __init__(self, plat: Platform, capacity: int, nthread: int = 0, xml: str | None = None):
        import mujoco
        from mujoco import batch as mjbatch

        if not plat.physics:
            fail("sims.cpress runs physics platforms: sims.load(name, objects='physics').")
        self.plat = plat
        xml = scene.scene_xml(plat.name, plat.grid) if xml is None else xml
        self.model = mujoco.MjModel.from_xml_string(xml)
        self.model.opt.timestep = plat.dt
        self.capacity = int(capacity)
        self.batch = mjbatch.Batch(self.model, nsim=self.capacity, nthread=nthread)
        self.fields = {f: self.batch.expand(f) for f in scene.MODEL_FIELDS}
        self.base = {f: np.array(getattr(self.model, f)) for f in scene.MODEL_FIELDS}
        self.qpos, self.qvel = self.batch.bind("qpos"), self.batch.bind("qvel")
        self.ctrl = self.batch.bind("ctrl")
        self.qfrc_constraint = self.batch.bind("qfrc_constraint")
        self.nthread = self.batch.nthread
        self.contacts = {}  # object parameters -> contact point (contact_points)

    def set_objects(self, objs: PhysicsObjects):
        """Write each object's parameters into its simulation's model fields."""
        n = int(np.shape(objs.family)[0])
        for i in range(n):
            one = PhysicsObjects(*(np.asarray(x)[i] for x in objs))
            vals = scene.model_fields(self.plat.layout, self.base, one, xp=np)
            for f, v in vals.items():
                self.fields[f][i] = v


def servo(plat: Platform, qpos, load, ref, vref):
    """:meth:`sims.platforms.Platform.servo`, vectorised over simulations."""
    q = qpos[:, list(plat.qpos_act)]
    if plat.name == "gripper":
        u = plat.kp * (0.5 * ref[:, None] - q) + plat.kd * 0.5 * vref[:, None] + load
        return np.clip(u, -plat.effort_max, plat.effort_max)
    tau = plat.kp * (ref - q[:, 0]) + plat.kd * vref + load[:, 0]
    k = plat.co_contraction
    a1 = k + np.maximum(tau, 0.0) / plat.moment_arm
    a2 = k + np.maximum(-tau, 0.0) / plat.moment_arm
    return np.clip(np.stack([a1, a2], 1), 0.0, plat.tension_max)


def _saturated(plat: Platform, ctrl):
    if plat.name == "gripper":
        return np.any(np.abs(ctrl) >= 0.99 * plat.effort_max, axis=1)
    return np.any(ctrl >= 0.99 * plat.tension_max, axis=1)


def _read(shared, z, ft):
    """The sensor's reading of true forces ``ft`` with standard-normal draws ``z`` (or 0.0)."""
    noisy = ft + float(shared.noise_std) * z
    res = float(shared.resolution)
    q = np.round(noisy / res) * res if res > 0 else noisy
    return np.clip(q, 0.0, float(shared.saturation))


def _next_step(policy, dF, dth):
    r = dF / np.maximum(dth, np.finfo(np.float32).tiny)
    coeffs = _np(policy.coeffs)
    acc = np.zeros_like(r)
    x = r / float(policy.r_max)
    for k in range(coeffs.shape[-1] - 1, -1, -1):
        acc = acc * x + coeffs[k]
    step = np.where(r <= float(policy.r_max) / 2, acc, float(policy.r0))
    return np.clip(step, float(policy.min_step), float(policy.max_step))


def _cross(a0, f0, a1, f1, level):
    den = f1 - f0
    s = np.clip((level - f0) / np.where(den > 0, den, 1.0), 0.0, 1.0)
    return a0 + s * (a1 - a0)


def _start(engine: Engine, ids):
    """Every object at rest at the start pose, as :func:`sims.platforms.initial_data` starts
    a physics press: the actuated joint a hair past zero, the pad touching the bed."""
    plat = engine.plat
    n = len(ids)
    q0 = np.zeros((n, engine.model.nq))
    q0[:, list(plat.qpos_act)] = 1e-8 if plat.name == "gripper" else 1e-7
    engine.qpos[ids], engine.qvel[ids] = q0, np.zeros((n, engine.model.nv))


def _crossings(run, a0, m0, a1, top, levels, crossed):
    """:func:`sims.press._crossings` over simulations: the Δθ where the segment
    (a0, m0)-(a1, top) first reaches each level (rows where ``run``)."""
    hit = run[:, None] & np.isnan(crossed) & (top[:, None] >= levels)
    x = _cross(a0[:, None], m0[:, None], a1[:, None], top[:, None], levels)
    return np.where(hit, x, crossed)


# steps of sensor noise drawn at a time from the jobs' keys (c_run, seed=None)
NOISE_BLOCK = 1024


@functools.partial(jax.jit, static_argnums=2)
def _key_normals(keys, t0, steps: int):
    """``[n, steps]`` standard normals: job ``i``'s draw at step ``t0 + j`` is MJX's
    (:func:`sims.press._step`: ``read_force(sensor, fold_in(key_i, t), ft)``, a float32
    scalar from ``fold_in(key_i, t)``)."""
    ts = t0 + jnp.arange(steps, dtype=jnp.int32)

    def one(k, t):
        return jax.random.normal(jax.random.fold_in(k, t), (), jnp.float32)

    return jax.vmap(lambda k: jax.vmap(lambda t: one(k, t))(ts))(keys)


class _Noise:
    """Standard-normal draws of a batch's readings, step by step: NumPy's generator
    (``seed`` an int) or each job's key as MJX draws it (``seed=None``)."""

    def __init__(self, keys, n: int, seed):
        self.rng = np.random.default_rng(seed) if seed is not None else None
        self.keys, self.n, self.t0, self.block = keys, n, -1, None

    def at(self, t: int):
        if self.rng is not None:
            return self.rng.standard_normal(self.n)
        if self.block is None or not self.t0 <= t < self.t0 + NOISE_BLOCK:
            self.t0 = t - t % NOISE_BLOCK
            self.block = np.asarray(_key_normals(self.keys, self.t0, NOISE_BLOCK), np.float64)
        return self.block[:, t - self.t0]


def c_run(
    engine: Engine, jobs: program.PressJob, shared: program.PressShared, max_steps=None, seed=0
) -> program.PressResult:
    """Run a batch of jobs (``program.make_jobs``) on MuJoCo C: the press program's rules
    for physics objects (:func:`sims.press._step_physics`).

    Args:
      engine: an :class:`Engine` with ``capacity >= n``.
      jobs, shared: as for :func:`sims.program.run` (physics objects).
      max_steps: step budget (default ``plat.max_steps``, rounded up to the
        program's blocks as MJX runs it; each job also stops at its ``budget``).
      seed: the sensor noise (unused for a noise-free sensor): an int, NumPy's generator
        with that seed; ``None``, each job's ``key`` drawn as MJX draws it, step by step
        (:func:`_key_normals`), so a reading differs from MJX's only by the force it reads.

    Returns:
      :class:`sims.program.PressResult` (NumPy arrays, float64).
    """
    plat = engine.plat
    n = int(np.shape(jobs.mode)[0])
    if n > engine.capacity:
        fail(f"{n} jobs exceed the engine's capacity {engine.capacity}.")
    jobs = program.bind_jobs(plat, jobs)
    engine.set_objects(jobs.objs)
    b = engine.batch
    ids = np.arange(n)
    b.reset(ids=ids)
    qpos, qvel = engine.qpos, engine.qvel
    _start(engine, ids)
    is_reach = _np(jobs.mode) == program.REACH
    held_mode = (_np(jobs.sensing) == program.HELD) & ~is_reach
    found = np.isfinite(_np(jobs.theta0))
    th0 = np.where(found, _np(jobs.theta0), 0.0).astype(np.float64)
    speed = np.full(n, plat.press_speed, np.float64)  # API units / s
    v = speed / plat.scale
    levels, truth = _np(jobs.levels).astype(np.float64), _np(jobs.truth).astype(np.float64)
    target, f_safe = _np(jobs.target).astype(np.float64), _np(jobs.f_safe).astype(np.float64)
    n_pos, hold = _np(jobs.n_pos), _np(jobs.hold)
    stop_dF, job_budget = _np(jobs.stop_dF).astype(np.float64), _np(jobs.budget)
    policy = shared.policy
    fc = float(shared.contact_force)
    noisy = float(shared.noise_std) > 0
    noise = _Noise(np.asarray(jobs.key), n, seed) if noisy else None
    nan = np.full(n, np.nan)
    z = np.zeros(n)
    ref = z.copy()
    cont, seek = np.zeros(n, bool), ~is_reach
    prev_th, prev_fm = z.copy(), z.copy()
    max_m, max_t = z.copy(), z.copy()
    lev = np.full(levels.shape, np.nan)
    tru = np.full(truth.shape, np.nan)
    ps_i, ps_target = np.zeros(n, int), z.copy()
    ps_dF, ps_dth = np.full((n, program.N_POS), np.nan), np.full((n, program.N_POS), np.nan)
    held, settle, stall = np.zeros(n, int), np.zeros(n, int), np.zeros(n, int)
    spike = np.zeros(n, bool)
    f_acc, fm_acc = z.copy(), z.copy()
    f_end, th_end, delta_end = nan.copy(), nan.copy(), nan.copy()
    goal_h, step_h, pt_dth, pt_fm = z.copy(), z.copy(), z.copy(), z.copy()
    done, status, steps = np.zeros(n, bool), np.zeros(n, int), np.zeros(n, int)
    budget = -(-int(max_steps or plat.max_steps) // program.BLOCK) * program.BLOCK
    load = np.zeros((n, len(plat.dof_act)))
    smin, smax = STOP_MIN * plat.stroke, STOP_MAX * plat.stroke
    wait = stop_wait_steps(plat)
    growth = STOP_GROWTH
    # the bookkeeping a batch needs (a learning press has neither samples nor truth levels)
    has_pos, has_truth = bool(np.any(n_pos > 0)), bool(np.isfinite(truth).any())
    for t in range(budget):
        live = np.flatnonzero(~done & (t < job_budget))
        if live.size == 0:
            break
        # ---- reference (press._step_physics)
        moving = ~is_reach & ~seek & ~held_mode
        goal_dth = np.where(is_reach, target, np.where(seek, 0.0, goal_h))
        goal = (th0 + goal_dth) / plat.scale
        room = np.maximum(goal - ref, 0.0)
        accel = plat.stop_accel * (speed / plat.press_speed)
        v_brake = np.sqrt(2.0 * accel / plat.scale * room)
        vref = np.where(moving, v, np.minimum(v, v_brake))
        new_ref = ref + vref * plat.dt
        new_ref = np.where(moving, new_ref, np.minimum(new_ref, goal))
        vref = (new_ref - ref) / plat.dt
        qp = qpos[:n]
        ctrl = servo(plat, qp, load, ref, vref)
        qa = qp[:, list(plat.qpos_act)]
        th = plat.scale * (qa.sum(1) if plat.name == "gripper" else qa[:, 0])
        delta = 1e3 * np.max(qp[:, list(plat.qpos_obj)], axis=1)
        engine.ctrl[live] = ctrl[live]
        b.step(ids=live)
        con = engine.qfrc_constraint[:n]
        load_new = -con[:, list(plat.dof_act)]
        ft = load_new.mean(1) if plat.name == "gripper" else load_new[:, 0] / plat.lever
        fm = _read(shared, noise.at(t) if noisy else 0.0, ft)
        a1 = th - th0
        # ---- settling
        stopping = ~moving
        on_target = np.abs(a1 - goal_dth) < 1e-3
        rest = plat.at_rest(qvel[:n], xp=np)
        still = on_target & rest
        held_n = np.where(stopping & on_target, held + 1, 0)
        near = plat.at_rest(qvel[:n], xp=np, limit=SPIKE_RATIO * plat.rest_speed)
        settle_n, spike_n, counted = settle_update(
            stopping & on_target & (held_n > hold), rest, near, settle, spike, xp=np
        )
        f_acc_n = np.where(counted, f_acc + ft, np.where(spike_n, f_acc, 0.0))
        fm_acc_n = np.where(counted, fm_acc + fm, np.where(spike_n, fm_acc, 0.0))
        settled = settle_n >= plat.settle_steps
        n_set = np.maximum(settle_n, 1)
        f_set, m_set = f_acc_n / n_set - fc, fm_acc_n / n_set - fc
        stall_n = np.where(stopping & ~still & _saturated(plat, ctrl), stall + 1, 0)
        stalled = stall_n >= plat.stall_steps
        unsettled = stopping & ~is_reach & ~settled & (held_n > hold + wait)
        touch = seek & settled
        cont_n = cont | touch
        seek_n = seek & ~settled
        slope0 = fc / np.maximum(th0, 1e-6)
        h0 = np.clip(0.5 * stop_dF / slope0, smin, smax)
        # ---- moving press
        run_m = moving & cont
        a0_m = np.where(cont, np.maximum(prev_th - th0, 0.0), 0.0)
        a1_m = np.maximum(a1, 0.0)
        m0 = np.where(cont, max_m, 0.0)
        top_m = np.where(run_m, np.maximum(m0, fm - fc), 0.0)
        lev_n = _crossings(run_m, a0_m, m0, a1_m, top_m, levels, lev)
        t0 = np.where(cont, max_t, 0.0)
        top_t = np.where(run_m, np.maximum(t0, ft - fc), 0.0)
        tru_n = _crossings(run_m, a0_m, t0, a1_m, top_t, truth, tru) if has_truth else tru
        # ---- held press
        read = held_mode & ~seek & settled
        top_mh = np.maximum(max_m, m_set)
        top_th = np.maximum(max_t, f_set)
        lev_n = np.where(
            read[:, None], _crossings(read, pt_dth, max_m, goal_h, top_mh, levels, lev), lev_n
        )
        if has_truth:
            tru_n = np.where(
                read[:, None], _crossings(read, pt_dth, max_t, goal_h, top_th, truth, tru), tru_n
            )
        max_m_n = np.where(held_mode, np.where(read, top_mh, max_m), top_m)
        max_t_n = np.where(held_mode, np.where(read, top_th, max_t), top_t)
        # ---- position samples (Eqs. 1-2); none asked: they stay as they are
        psi, pst, psf, psd = ps_i, ps_target, ps_dF, ps_dth
        if has_pos:
            psi, pst, psf, psd = ps_i.copy(), ps_target.copy(), ps_dF.copy(), ps_dth.copy()
            pst = np.where(touch, float(policy.first_step), pst)
            f0_raw = np.where(cont, prev_fm - fc, 0.0)
            f1_raw = fm - fc
            slots = np.arange(program.N_POS)[None, :]
            for _ in range(2):
                take = run_m & (psi < n_pos) & (a1_m >= pst) & (a1_m > a0_m)
                s = np.clip((pst - a0_m) / np.where(a1_m > a0_m, a1_m - a0_m, 1.0), 0.0, 1.0)
                dF_s = np.maximum(f0_raw + s * (f1_raw - f0_raw), 0.0)
                slot = slots == psi[:, None]
                psf = np.where(take[:, None] & slot, dF_s[:, None], psf)
                psd = np.where(take[:, None] & slot, pst[:, None], psd)
                pst = np.where(take, pst + _next_step(policy, dF_s, pst), pst)
                psi = psi + take.astype(int)
            take = read & (psi < n_pos) & (goal_h >= pst - 1e-6)
            dF_s = np.maximum(m_set, 0.0)
            slot = slots == psi[:, None]
            psf = np.where(take[:, None] & slot, dF_s[:, None], psf)
            psd = np.where(take[:, None] & slot, pst[:, None], psd)
            pst = np.where(take, pst + _next_step(policy, dF_s, pst), pst)
            psi = psi + take.astype(int)
        rise = m_set - pt_fm
        slope = rise / np.maximum(goal_h - pt_dth, 1e-9)
        with np.errstate(divide="ignore", invalid="ignore"):
            h = np.where(rise > 0, stop_dF / np.maximum(slope, 1e-9), growth * step_h)
        h = np.clip(np.minimum(h, growth * step_h), smin, smax)
        nxt = goal_h + h
        nxt = np.where((psi < n_pos) & (pst > goal_h), np.minimum(nxt, pst), nxt)
        goal_n = np.where(touch, np.where(n_pos > 0, np.minimum(h0, pst), h0), goal_h)
        goal_n = np.where(read, nxt, goal_n)
        step_n = np.where(touch, goal_n, np.where(read, goal_n - goal_h, step_h))
        # ---- termination
        finite = np.all(np.isfinite(qp), axis=1) & np.isfinite(ft)
        levels_done = np.all(~np.isnan(lev_n) | ~np.isfinite(levels), axis=1)
        truth_done = np.all(~np.isnan(tru_n) | ~np.isfinite(truth), axis=1)
        press_done = levels_done & truth_done & (psi >= n_pos) & cont_n
        stroke = (a1 > plat.stroke) | (held_mode & (goal_n > plat.stroke))
        force_lim = ft > f_safe
        st = (
            np.where(stroke & ~press_done, program.STROKE, 0)
            | np.where(force_lim & ~press_done, program.FORCE_LIMIT, 0)
            | np.where(stalled & ~is_reach, program.FORCE_LIMIT, 0)
            | np.where(finite, 0, program.NONFINITE)
        )
        st = (
            np.where(
                is_reach,
                (st & ~program.FORCE_LIMIT) | np.where(stalled, program.NOT_SETTLED, 0),
                st,
            )
            | np.where(found, 0, program.NO_CONTACT)
            | np.where(unsettled, program.NOT_SETTLED, 0)
        )
        done_now = np.where(is_reach, settled, press_done) | (st != 0)
        end = is_reach & settled
        upd = np.zeros(n, bool)
        upd[live] = True

        def sel(new, old):
            m = upd if new.ndim == 1 else upd[:, None]
            return np.where(m, new, old)

        reset = read | touch
        ref = sel(new_ref, ref)
        cont, seek = sel(cont_n, cont), sel(seek_n, seek)
        prev_th, prev_fm = sel(th, prev_th), sel(fm, prev_fm)
        max_m, max_t, lev, tru = (
            sel(max_m_n, max_m),
            sel(max_t_n, max_t),
            sel(lev_n, lev),
            sel(tru_n, tru),
        )
        ps_i, ps_target, ps_dF, ps_dth = (
            sel(psi, ps_i),
            sel(pst, ps_target),
            sel(psf, ps_dF),
            sel(psd, ps_dth),
        )
        held = sel(np.where(read, 0, held_n), held)
        settle = sel(np.where(reset, 0, settle_n), settle)
        spike = sel(spike_n & ~reset, spike)
        stall = sel(stall_n, stall)
        f_acc = sel(np.where(reset, 0.0, f_acc_n), f_acc)
        fm_acc = sel(np.where(reset, 0.0, fm_acc_n), fm_acc)
        f_end = np.where(upd & end, f_acc_n / n_set, f_end)
        th_end = np.where(upd & end, a1, th_end)
        delta_end = np.where(upd & end, delta, delta_end)
        pt_dth = sel(np.where(read, goal_h, np.where(touch, 0.0, pt_dth)), pt_dth)
        pt_fm = sel(np.where(read, m_set, np.where(touch, 0.0, pt_fm)), pt_fm)
        goal_h, step_h = sel(goal_n, goal_h), sel(step_n, step_h)
        status = sel(st, status)
        steps = np.where(upd, t + 1, steps)
        done = done | (upd & done_now)
        load = load_new
    unfinished = ~done
    status = (
        status
        | np.where(unfinished & is_reach, program.NOT_SETTLED, 0)
        | np.where(unfinished & ~is_reach, program.UNFINISHED, 0)
    )
    return program.PressResult(
        levels_dtheta=lev,
        truth_dtheta=tru,
        pos_dF=ps_dF,
        pos_dtheta=ps_dth,
        theta0=th0,
        theta0_true=th0,
        force_end=f_end - fc,
        dtheta_end=th_end,
        delta_end=delta_end,
        status=status,
        steps=steps,
    )


def _chunks(engine, jobs, shared, max_steps=None, seed=0):
    """:func:`c_run` over a batch larger than the engine, in capacity-sized parts."""
    n = int(np.shape(jobs.mode)[0])
    outs = []
    for i in range(0, n, engine.capacity):
        part = type(jobs)(
            *(
                type(x)(*(np.asarray(y)[i : i + engine.capacity] for y in x))
                if isinstance(x, tuple)
                else np.asarray(x)[i : i + engine.capacity]
                for x in jobs
            )
        )
        outs.append(c_run(engine, part, shared, max_steps, None if seed is None else seed + i))
    return program.PressResult(*(np.concatenate(parts) for parts in zip(*outs)))


def _reach(engine: Engine, objs, dtheta, theta0):
    plat = engine.plat
    jobs = program.make_jobs(
        objs,
        np.zeros(2, np.uint32),
        mode=program.REACH,
        target=np.asarray(dtheta, np.float32),
        theta0=theta0,
    )
    res = _chunks(engine, jobs, _shared(None, None, plat))
    return np.asarray(res.force_end, np.float64), np.asarray(res.status)


def c_presses(engine: Engine, objs, key, shared, **job_kw) -> program.PressResult:
    """``program.make_jobs(objs, key, **job_kw)`` from each object's contact point
    (:func:`c_contact_points`) on this engine, each reading drawn from its job's key as MJX
    draws it (:func:`c_run` with ``seed=None``): :func:`sims.acquire.learning_curves`'
    ``engine="c"``.  NumPy results."""
    theta0 = c_contact_points(engine, objs)
    jobs = program.make_jobs(objs, key, theta0=theta0, **job_kw)
    if jax.dtypes.issubdtype(jobs.key.dtype, jax.dtypes.prng_key):  # (typed: its raw bits)
        jobs = jobs._replace(key=np.asarray(jax.random.key_data(jobs.key)))
    res = _chunks(engine, jobs, jax.tree_util.tree_map(np.asarray, shared), seed=None)
    return program.PressResult(*(np.asarray(x) for x in res))


def c_contact_points(engine: Engine, objs):
    """As :func:`sims.acquire.contact_points` on MuJoCo C (the same search, its reaches on
    this engine; kept per engine and object)."""

    keys = object_keys(objs)
    idx = np.array([i for i, k in enumerate(keys) if k not in engine.contacts], int)
    if idx.size:
        sub = type(objs)(*(np.asarray(f)[idx] for f in objs))
        x = search_contacts(engine.plat, sub, lambda o, x: _reach(engine, o, x, np.zeros(len(x))))
        engine.contacts.update(zip((keys[i] for i in idx), x))
    return np.array([engine.contacts[k] for k in keys], np.float64)


def c_reach(engine: Engine, objs, dtheta, theta0=None):
    """Settled ΔF reached at each Δθ (as :func:`sims.reach`) and the statuses
    (``theta0``: the contact points, default :func:`c_contact_points`)."""
    theta0 = c_contact_points(engine, objs) if theta0 is None else theta0
    return _reach(engine, objs, dtheta, theta0)


def _shared(policy, sensor, plat):
    from stiffjax.sensor import IDEAL

    sh = program.make_shared(policy, IDEAL if sensor is None else sensor, plat.contact_force)
    import jax

    return jax.tree_util.tree_map(np.asarray, sh)


def c_learning_curves(
    engine: Engine, objs, max_force=10.0, points=32, sensor=None, sensing="moving", theta0=None
):
    """As :func:`sims.learning_curves` (ideal sensor by default): ``(dF, dtheta)``, NaN rows
    where the press did not finish."""
    theta0 = c_contact_points(engine, objs) if theta0 is None else theta0
    levels = float(max_force) * np.arange(1, points + 1) / points
    jobs = program.make_jobs(
        objs,
        np.zeros(2, np.uint32),
        levels=levels,
        f_safe=np.inf,
        theta0=theta0,
        sensing=program.SENSING[sensing],
    )
    res = _chunks(engine, jobs, _shared(None, sensor, engine.plat))
    dth = np.array(res.levels_dtheta[:, :points])
    dth[np.asarray(res.status) != 0] = np.nan
    return np.broadcast_to(levels, dth.shape).copy(), dth


def c_acquire(
    engine: Engine,
    objs,
    *,
    max_force=10.0,
    points=32,
    policy=None,
    n=3,
    target_force=5.0,
    sensor=None,
    seed=0,
    sensing="moving",
):
    """As :func:`sims.acquire` on MuJoCo C: the contact search, one press (curve, samples,
    the truth's first guess), then the settled-reach search
    (:func:`sims.settled.settled_truth`, the same rules, its reaches on this engine).

    Returns:
      ``(curves_dtheta, samples_dF, samples_dtheta, truth, ok, press_steps)``
      (``press_steps``: the press's steps, the contact search's excluded).
    """
    plat = engine.plat
    n_obj = int(np.shape(objs.family)[0])
    target = np.broadcast_to(np.asarray(target_force, np.float64), (n_obj,))
    curve = float(max_force) * np.arange(1, points + 1) / points
    f_safe = min(25.0, plat.force_limit)
    theta0 = c_contact_points(engine, objs)
    jobs = program.make_jobs(
        objs,
        np.zeros(2, np.uint32),
        levels=curve,
        truth=target[:, None],
        n_pos=0 if policy is None else int(n),
        f_safe=f_safe,
        theta0=theta0,
        sensing=program.SENSING[sensing],
        stop_dF=float(max_force) / points,
    )
    res = _chunks(engine, jobs, _shared(policy, sensor, plat), seed=seed)
    ok = np.asarray(res.status) == 0
    truth, found = settled_truth(
        plat,
        objs,
        target,
        np.asarray(res.truth_dtheta[:, 0]),
        ok,
        reach_fn=lambda o, x: c_reach(engine, o, x),
    )
    return (
        np.asarray(res.levels_dtheta[:, :points]),
        np.asarray(res.pos_dF[:, :n]),
        np.asarray(res.pos_dtheta[:, :n]),
        truth,
        ok & found,
        np.asarray(res.steps),
    )


def cycle(engine: Engine, objs, depth, hold_s: float = 0.0):
    """Press each object to ``depth`` past first contact, hold, and release, at the press speed.

    The servo follows a reference that moves in at ``press_speed`` from the
    start pose (at rest), holds ``hold_s`` at ``depth`` (API units past the start
    pose), then moves out at the same speed until the pad has come back to
    the start; the loading and unloading branches of a viscoelastic object
    differ (hysteresis), an elastic one's nearly coincide.

    Args:
      engine: an :class:`Engine`.
      objs: ``[n]`` physics objects.
      depth: ``[n]`` or scalar travel [API units] from the start pose.
      hold_s: hold at the depth [s].

    Returns:
      ``(theta [n, T], force [n, T])``: the displacement (API units from the
      start pose) and the force channel [N] at every step.
    """
    plat = engine.plat
    n = int(np.shape(objs.family)[0])
    engine.set_objects(objs)
    b = engine.batch
    ids = np.arange(n)
    b.reset(ids=ids)
    v = np.full(n, plat.press_speed / plat.scale)
    _start(engine, ids)
    top = np.broadcast_to(np.asarray(depth, np.float64), (n,)) / plat.scale
    t_in = top / v
    t_hold = t_in + hold_s
    t_out = t_hold + t_in
    steps = int(np.ceil(t_out.max() / plat.dt)) + 1
    theta, force = np.zeros((n, steps)), np.zeros((n, steps))
    load = np.zeros((n, len(plat.dof_act)))
    for k in range(steps):
        t = k * plat.dt
        ref = np.where(
            t < t_in, v * t, np.where(t < t_hold, top, np.maximum(top - v * (t - t_hold), 0))
        )
        vref = np.where(t < t_in, v, np.where(t < t_hold, 0.0, np.where(t < t_out, -v, 0.0)))
        qp = engine.qpos[:n]
        qa = qp[:, list(plat.qpos_act)]
        theta[:, k] = plat.scale * (qa.sum(1) if plat.name == "gripper" else qa[:, 0])
        engine.ctrl[:n] = servo(plat, qp, load, ref, vref)
        b.step(ids=ids)
        load = -engine.qfrc_constraint[:n][:, list(plat.dof_act)]
        force[:, k] = load.mean(1) if plat.name == "gripper" else load[:, 0] / plat.lever
    return theta, force

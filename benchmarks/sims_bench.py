"""Simulation throughput of the MJX platforms against plain MuJoCo C.

Measures, for one platform and a list of batch sizes:

* ``mjx_step``: plain MJX stepping (object law + servo, ``lax.scan`` of
  ``--steps`` steps, ``lax.map`` chunks of ``--chunk``): steps/s, compile s;
* ``mjx_onepress``: ``sims.acquire`` -- learning curve (32 points) + 3
  position-control samples (Eq. 1) + ground truth at 5 N, all from one press
  per object: objects/s, physics steps per object (mean, max, and executed:
  every vmapped chunk runs until its slowest object is done), compile s;
* ``mjx_separate``: the same work as separate calls (``learning_curves``,
  ``acquire_samples``, ``ground_truth`` with one settled refinement):
  objects/s;
* MuJoCo C on this machine's CPU cores, for the same model and the same
  one-press work (a NumPy port of the press program, at the same per-object
  press speeds, :func:`sims.platforms.press_speeds`):
  ``c_loop`` a Python loop over ``mujoco.mj_step``, one object after another,
  with the press logic in Python (closed loop); ``c_loop_raw`` the same
  presses replayed open loop by a bare ``mj_step`` loop (stepping cost only);
  ``c_batch`` ``mujoco.batch.Batch`` on all threads, closed loop (law and
  controller vectorised in NumPy between steps);
  ``c_rollout`` ``mujoco.rollout`` on all threads, open loop, replaying the
  recorded controls and object forces (``control_spec = CTRL | QFRC_APPLIED``):
  raw stepping, objects/s at the same steps per object.

Usage::

    python -m benchmarks.sims_bench --platform gripper --batch 64 1024 --out sims_gripper.json
    python -m benchmarks.sims_bench --platform finger --batch 4096 65536 --chunk 65536 \\
        --c-batch 4096 --skip-separate --out sims_finger.json

It prints a table and writes JSON (``--out``).  Compile times are reported
separately from run times; pass ``--cache DIR`` to enable JAX's persistent
compilation cache.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform as pyplatform
import statistics
import time

import jax
import jax.numpy as jnp
import numpy as np

import sims
import stiffjax as sj
from sims import program

LEVELS = 32
TARGET = 5.0
N_POS = 3


# ------------------------------------------------------------------ helpers
def _median_time(fn, repeats):
    times = []
    out = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        jax.block_until_ready(out)
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def _lane_steps(steps, chunk, order_key):
    """Steps the vmapped program executes: each chunk runs to its slowest object."""
    n = len(steps)
    chunk = min(chunk, n)
    s = np.asarray(steps)[np.argsort(order_key, kind="stable")] if n > chunk else np.asarray(steps)
    pad = -(-n // chunk) * chunk - n
    s = np.concatenate([s, np.repeat(s[-1:], pad)]).reshape(-1, chunk)
    return int((np.ceil(s.max(axis=1) / program.BLOCK) * program.BLOCK * chunk).sum())


def _setup(plat, n):
    train = sims.make_objects(jax.random.PRNGKey(0), 8)
    cdF, cdt = sims.learning_curves(plat, train, max_force=10.0, points=LEVELS)
    policy = sj.fit_position_policy(cdF, cdt, n=N_POS)
    objs = sims.make_objects(jax.random.PRNGKey(1), n)
    return policy, objs


# ------------------------------------------------------------------ MJX
def bench_mjx_step(plat, n, chunk, steps, repeats):
    from sims.platforms import initial_data, physics_step

    objs = sims.make_objects(jax.random.PRNGKey(1), n)
    v = plat.press_speed / plat.scale

    def one(obj):
        def body(carry, _):
            d, ref = carry
            ctrl = plat.servo(d, ref, v)
            d, out = physics_step(plat, d, obj, ctrl)
            return (d, ref + v * plat.dt), out.force

        (_, _), f = jax.lax.scan(body, (initial_data(plat), jnp.zeros(())), None, length=steps)
        return f[-1]

    c = min(chunk, n)
    fn = jax.jit(lambda o: jax.lax.map(one, o, batch_size=c))
    t0 = time.perf_counter()
    jax.block_until_ready(fn(objs))
    first = time.perf_counter() - t0
    run, _ = _median_time(lambda: fn(objs), repeats)
    return dict(
        steps_per_s=n * steps / run,
        run_s=run,
        compile_s=max(first - run, 0.0),
        steps=steps,
        chunk=c,
    )


def bench_mjx_onepress(plat, policy, objs, chunk, repeats):
    n = int(objs.family.shape[0])
    call = lambda: sims.acquire(
        plat,
        objs,
        policy=policy,
        n=N_POS,
        points=LEVELS,  # noqa: E731
        target_force=TARGET,
        chunk=chunk,
    )
    t0 = time.perf_counter()
    acq = call()
    first = time.perf_counter() - t0
    run, acq = _median_time(call, repeats)
    levels = np.r_[10.0 * np.arange(1, LEVELS + 1) / LEVELS]
    key = np.asarray(
        program.predicted_steps(
            plat, program.make_jobs(objs, jax.random.PRNGKey(0), levels=levels, truth=[TARGET])
        )
    )
    lane = _lane_steps(acq.steps, chunk, key)
    return dict(
        objects_per_s=n / run,
        run_s=run,
        compile_s=max(first - run, 0.0),
        steps_per_object=float(np.mean(acq.steps)),
        max_steps=int(np.max(acq.steps)),
        executed_steps_per_object=lane / n,
        executed_steps_per_s=lane / run,
        useful_steps_per_s=float(np.sum(acq.steps)) / run,
        reachable=float(np.mean(acq.reachable)),
    )


def bench_mjx_separate(plat, policy, objs, chunk, repeats):
    n = int(objs.family.shape[0])

    def call():
        c = sims.learning_curves(plat, objs, max_force=10.0, points=LEVELS, chunk=chunk)
        s = sims.acquire_samples(plat, objs, mode="position", n=N_POS, policy=policy, chunk=chunk)
        t = sims.ground_truth(plat, objs, TARGET, refine=1, chunk=chunk)
        return c, s, t

    call()
    run, _ = _median_time(call, repeats)
    return dict(objects_per_s=n / run, run_s=run)


# ----------------------------------------------------- MuJoCo C (NumPy port of the press)
def _law(fam, p1, p2, delta):
    delta = np.maximum(delta, 0.0)
    is_exp = fam == 1
    power = p1 * delta ** np.where(is_exp, 1.0, p2)
    expo = p1 * np.expm1(np.where(is_exp, p2, 0.0) * delta)
    return np.where(is_exp, expo, power)


class _NumpyPress:
    """The press program of sims.program (press mode, ideal sensor) in NumPy, for n sims at once."""

    def __init__(self, plat, objs, policy, levels, truth, n_pos, f_safe):
        self.p = plat
        self.fam, self.p1, self.p2 = (np.asarray(x, np.float64) for x in objs)
        n = self.fam.shape[0]
        self.levels, self.truth = np.asarray(levels, np.float64), np.asarray(truth, np.float64)
        self.pol = {k: np.asarray(getattr(policy, k), np.float64) for k in policy._fields}
        self.n_pos, self.f_safe = n_pos, f_safe
        self.ref = np.zeros(n)
        self.cont = np.zeros(n, bool)
        self.th0 = np.full(n, np.nan)
        self.prev_th, self.prev_f, self.maxf = np.zeros(n), np.zeros(n), np.zeros(n)
        self.lev = np.full((n, self.levels.size), np.nan)
        self.tru = np.full((n, self.truth.size), np.nan)
        self.ps_i, self.ps_t = np.zeros(n, int), np.zeros(n)
        self.done, self.steps = np.zeros(n, bool), np.zeros(n, int)
        self.fc = plat.contact_force
        self.qa, self.qo = list(plat.qpos_act), list(plat.qpos_obj)
        self.da, self.do = list(plat.dof_act), list(plat.dof_obj)
        self.v = _speeds(plat, objs)  # [n] model units / s, as sims.program

    def initial_state(self, qpos, qvel):
        qpos[:, self.qa] = 1e-8 if self.p.name == "gripper" else 1e-7
        if self.p.name == "gripper":
            qvel[:, self.da + self.do] = 0.5 * self.v[:, None]
        else:
            qvel[:, self.da[0]] = self.v
            qvel[:, self.do[0]] = 0.1 * self.v

    def control(self, qpos, qfrc_constraint):
        """ctrl and qfrc_applied for the next step (all sims)."""
        p = self.p
        vref = np.where(self.done, 0.0, self.v)
        q = qpos[:, self.qa]
        load = -qfrc_constraint[:, self.da]
        if p.name == "gripper":
            ctrl = np.clip(
                p.kp * (0.5 * self.ref[:, None] - q) + p.kd * 0.5 * vref[:, None] + load,
                -p.effort_max,
                p.effort_max,
            )
        else:
            tau = p.kp * (self.ref - q[:, 0]) + p.kd * vref + load[:, 0]
            a1 = p.co_contraction + np.maximum(tau, 0.0) / p.moment_arm
            a2 = p.co_contraction + np.maximum(-tau, 0.0) / p.moment_arm
            ctrl = np.clip(np.stack([a1, a2], 1), 0.0, p.tension_max)
        delta = p.obj_gain * qpos[:, self.qo]
        frc = -(
            _law(self.fam[:, None], self.p1[:, None], self.p2[:, None], delta)
            + 10.0 * np.minimum(delta, 0.0)
        )
        self.ref = self.ref + vref * p.dt
        return ctrl, frc

    def theta(self, qpos):
        q = qpos[:, self.qa]
        return self.p.scale * (q.sum(1) if self.p.name == "gripper" else q[:, 0])

    def record(self, th, f):
        """Update the recorder with this step's (θ, force); returns the done mask."""
        live = ~self.done
        fc = self.fc
        touch = ~self.cont & (f >= fc) & live  # first contact at this step
        den = np.where(f - self.prev_f > 0, f - self.prev_f, 1.0)
        cross0 = self.prev_th + np.clip((fc - self.prev_f) / den, 0, 1) * (th - self.prev_th)
        self.th0 = np.where(touch, cross0, self.th0)
        a0 = np.where(self.cont, self.prev_th - self.th0, 0.0)
        a1 = th - self.th0
        m0 = np.where(self.cont, self.maxf, 0.0)
        f0 = np.where(self.cont, self.prev_f - fc, 0.0)
        cont = self.cont | touch
        m1 = np.where(cont, np.maximum(m0, f - fc), 0.0)
        for arr, lv in ((self.lev, self.levels), (self.tru, self.truth)):
            hit = cont[:, None] & live[:, None] & np.isnan(arr) & (m1[:, None] >= lv[None, :])
            dm = np.where(m1 - m0 > 0, m1 - m0, 1.0)[:, None]
            x = a0[:, None] + np.clip((lv[None, :] - m0[:, None]) / dm, 0, 1) * (a1 - a0)[:, None]
            arr[hit] = x[hit]
        # position samples (Eq. 1), up to two per step; the first target is set at contact
        self.ps_t = np.where(touch & (self.ps_i == 0), self.pol["first_step"], self.ps_t)
        for _ in range(2):
            take = cont & live & (self.ps_i < self.n_pos) & (a1 >= self.ps_t) & (a1 > a0)
            s = np.clip((self.ps_t - a0) / np.where(a1 > a0, a1 - a0, 1.0), 0, 1)
            dF = np.maximum(f0 + s * (f - fc - f0), 0.0)
            r = dF / np.maximum(self.ps_t, 1e-30)
            poly = sum(c * (r / self.pol["r_max"]) ** i for i, c in enumerate(self.pol["coeffs"]))
            step = np.clip(
                np.where(r <= self.pol["r_max"] / 2, poly, self.pol["r0"]),
                self.pol["min_step"],
                self.pol["max_step"],
            )
            self.ps_t = np.where(take, self.ps_t + step, self.ps_t)
            self.ps_i = self.ps_i + take
        self.cont, self.maxf = cont, m1
        self.prev_th, self.prev_f = np.where(live, th, self.prev_th), np.where(live, f, self.prev_f)
        travel = np.where(cont, th - self.th0, th)
        finished = (
            ~np.isnan(self.lev).any(1) & ~np.isnan(self.tru).any(1) & (self.ps_i >= self.n_pos)
        )
        stop = finished | (travel > self.p.stroke) | (f > self.f_safe)
        self.steps = self.steps + live
        self.done = self.done | (live & stop)
        return self.done


def _speeds(plat, objs):
    """Per-object press speeds of sims.program (model units / s), float64 NumPy."""
    return np.asarray(sims.platforms.press_speeds(plat, objs), np.float64).reshape(-1) / plat.scale


def _c_problem(plat, policy, objs):
    levels = 10.0 * np.arange(1, LEVELS + 1) / LEVELS
    f_safe = min(25.0, plat.force_limit)
    return lambda o: _NumpyPress(plat, o, policy, levels, [TARGET], N_POS, f_safe)


def bench_c_loop(plat, policy, objs, n_objects):
    import mujoco

    make = _c_problem(plat, policy, objs)
    m = plat.mj_model
    d = mujoco.MjData(m)
    total_steps, traces = 0, []
    t0 = time.perf_counter()
    for i in range(n_objects):
        o = jax.tree_util.tree_map(lambda x: np.asarray(x)[i : i + 1], objs)
        pr = make(o)
        mujoco.mj_resetData(m, d)
        qpos, qvel = d.qpos[None].copy(), d.qvel[None].copy()
        pr.initial_state(qpos, qvel)
        d.qpos[:], d.qvel[:] = qpos[0], qvel[0]
        ctrls, frcs = [], []
        for _ in range(plat.max_steps):
            ctrl, frc = pr.control(d.qpos[None], d.qfrc_constraint[None])
            d.ctrl[:] = ctrl[0]
            d.qfrc_applied[:] = 0.0
            d.qfrc_applied[pr.do] = frc[0]
            ctrls.append(ctrl[0].copy())
            frcs.append(d.qfrc_applied.copy())
            th = pr.theta(d.qpos[None])
            mujoco.mj_step(m, d)
            if pr.record(th, np.array([d.sensordata.mean()]))[0]:
                break
        total_steps += int(pr.steps[0])
        traces.append((np.array(ctrls), np.array(frcs), float(pr.v[0])))
    run = time.perf_counter() - t0
    return dict(
        objects_per_s=n_objects / run,
        steps_per_s=total_steps / run,
        run_s=run,
        objects=n_objects,
        steps_per_object=total_steps / n_objects,
    ), traces


def bench_c_loop_raw(plat, traces, repeats):
    """The recorded presses replayed open loop by a bare Python loop over mj_step."""
    import mujoco

    m = plat.mj_model
    d = mujoco.MjData(m)
    tmp = _NumpyPress.__new__(_NumpyPress)
    tmp.p = plat
    tmp.qa, tmp.da, tmp.do = list(plat.qpos_act), list(plat.dof_act), list(plat.dof_obj)

    def call():
        steps = 0
        for c, f, v in traces:
            mujoco.mj_resetData(m, d)
            qpos, qvel = d.qpos[None].copy(), d.qvel[None].copy()
            tmp.v = np.array([v])
            tmp.initial_state(qpos, qvel)
            d.qpos[:], d.qvel[:] = qpos[0], qvel[0]
            for t in range(len(c)):
                d.ctrl[:] = c[t]
                d.qfrc_applied[:] = f[t]
                mujoco.mj_step(m, d)
            steps += len(c)
        return steps

    steps = call()
    run, _ = _median_time(call, repeats)
    return dict(
        objects_per_s=len(traces) / run,
        steps_per_s=steps / run,
        run_s=run,
        objects=len(traces),
        steps_per_object=steps / len(traces),
    )


def bench_c_batch(plat, policy, objs, n, threads):
    from mujoco import batch as mjbatch

    make = _c_problem(plat, policy, objs)
    o = jax.tree_util.tree_map(lambda x: np.asarray(x)[:n], objs)
    pr = make(o)
    b = mjbatch.Batch(plat.mj_model, nsim=n, nthread=threads)
    qpos, qvel, ctrl, qfrc = b.bind("qpos"), b.bind("qvel"), b.bind("ctrl"), b.bind("qfrc_applied")
    sens, qcon = b.bind("sensordata"), b.bind("qfrc_constraint")
    t0 = time.perf_counter()
    p0, v0 = qpos.copy(), qvel.copy()
    pr.initial_state(p0, v0)
    qpos[:], qvel[:] = p0, v0
    con = np.zeros((n, plat.mj_model.nv))
    executed = 0
    for _ in range(plat.max_steps):
        live = np.flatnonzero(~pr.done)
        if live.size == 0:
            break
        c, f = pr.control(qpos, con)
        ctrl[:] = c
        qfrc[:] = 0.0
        qfrc[:, pr.do] = f
        th = pr.theta(qpos)
        b.step(ids=live)
        executed += live.size
        con[live] = qcon[live]
        fr = sens.mean(axis=1)
        pr.record(th, fr)
    run = time.perf_counter() - t0
    return dict(
        objects_per_s=n / run,
        steps_per_s=executed / run,
        run_s=run,
        objects=n,
        threads=b.nthread,
        steps_per_object=float(np.mean(pr.steps)),
    )


def bench_c_rollout(plat, traces, n, threads, repeats):
    import mujoco
    from mujoco import rollout

    m = plat.mj_model
    nthread = threads or os.cpu_count()
    spec = int(mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_QFRC_APPLIED)
    nstep = max(len(c) for c, _, _ in traces)
    ncontrol = mujoco.mj_stateSize(m, spec)
    control = np.zeros((n, nstep, ncontrol))
    for i in range(n):
        c, f, _ = traces[i % len(traces)]
        k = len(c)
        control[i, :k, : m.nu] = c
        control[i, :k, m.nu :] = f
        control[i, k:, : m.nu] = c[-1]
        control[i, k:, m.nu :] = f[-1]
    d = mujoco.MjData(m)
    tmp = _NumpyPress.__new__(_NumpyPress)
    tmp.p = plat
    tmp.qa, tmp.da, tmp.do = list(plat.qpos_act), list(plat.dof_act), list(plat.dof_obj)
    full = mujoco.mjtState.mjSTATE_FULLPHYSICS
    states = []
    for _, _, v in traces:  # each trace starts at its object's press speed
        mujoco.mj_resetData(m, d)
        qpos, qvel = d.qpos[None].copy(), d.qvel[None].copy()
        tmp.v = np.array([v])
        tmp.initial_state(qpos, qvel)
        d.qpos[:], d.qvel[:] = qpos[0], qvel[0]
        state0 = np.zeros(mujoco.mj_stateSize(m, full))
        mujoco.mj_getState(m, d, state0, full)
        states.append(state0)
    datas = [mujoco.MjData(m) for _ in range(nthread)]
    init = np.stack([states[i % len(traces)] for i in range(n)])
    call = lambda: rollout.rollout(m, datas, init, control, control_spec=spec)  # noqa: E731
    call()
    run, _ = _median_time(call, repeats)
    mean_steps = float(np.mean([len(c) for c, _, _ in traces]))
    return dict(
        steps_per_s=n * nstep / run,
        objects_per_s=(n * nstep / run) / mean_steps,
        run_s=run,
        objects=n,
        threads=nthread,
        nstep=nstep,
        steps_per_object=mean_steps,
    )


# ------------------------------------------------------------------ main
def main(argv=None):
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--platform", default="gripper", choices=sims.PLATFORMS)
    ap.add_argument("--batch", type=int, nargs="+", default=[64, 1024])
    ap.add_argument(
        "--chunk", type=int, default=None, help="objects per vmap chunk (default: the platform's)"
    )
    ap.add_argument("--steps", type=int, default=200, help="steps of the plain-MJX stepping test")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--c-objects", type=int, default=16, help="objects for the Python mj_step loop")
    ap.add_argument(
        "--c-batch", type=int, default=1024, help="largest batch for mujoco.batch / rollout"
    )
    ap.add_argument("--threads", type=int, default=0, help="MuJoCo C threads (0: all cores)")
    ap.add_argument("--skip-c", action="store_true")
    ap.add_argument("--skip-separate", action="store_true")
    ap.add_argument("--cache", default=None, help="JAX persistent compilation cache directory")
    ap.add_argument("--out", default=None, help="JSON output path")
    args = ap.parse_args(argv)
    if args.cache:
        jax.config.update("jax_compilation_cache_dir", args.cache)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)

    import mujoco

    plat = sims.load(args.platform)
    chunk = args.chunk or plat.chunk
    dev = jax.devices()[0]
    meta = dict(
        date=datetime.datetime.now().isoformat(timespec="seconds"),
        platform=args.platform,
        device=f"{dev.platform}:{getattr(dev, 'device_kind', '')}",
        jax=jax.__version__,
        mujoco=mujoco.__version__,
        python=pyplatform.python_version(),
        cpu_count=os.cpu_count(),
        processor=pyplatform.processor() or pyplatform.machine(),
        chunk=chunk,
        levels=LEVELS,
        n_pos=N_POS,
        target_force=TARGET,
        dt=plat.dt,
    )
    rows = []
    policy, objs_all = _setup(plat, max(args.batch))
    for n in args.batch:
        objs = jax.tree_util.tree_map(lambda x: x[:n], objs_all)
        row = dict(batch=n)
        row["mjx_step"] = bench_mjx_step(plat, n, chunk, args.steps, args.repeats)
        row["mjx_onepress"] = bench_mjx_onepress(plat, policy, objs, chunk, args.repeats)
        if not args.skip_separate:
            row["mjx_separate"] = bench_mjx_separate(plat, policy, objs, chunk, args.repeats)
        rows.append(row)
        _print_row(row)
    c = {}
    if not args.skip_c:
        c["c_loop"], traces = bench_c_loop(
            plat, policy, objs_all, min(args.c_objects, max(args.batch))
        )
        c["c_loop_raw"] = bench_c_loop_raw(plat, traces, args.repeats)
        nb = min(args.c_batch, max(args.batch))
        c["c_batch"] = bench_c_batch(plat, policy, objs_all, nb, args.threads)
        c["c_rollout"] = bench_c_rollout(plat, traces, nb, args.threads, args.repeats)
        for k, v in c.items():
            print(
                f"{k:12s} objects/s {v['objects_per_s']:12.0f}   steps/s {v['steps_per_s']:12.0f}  "
                " "
                f"(objects {v['objects']}, steps/object {v['steps_per_object']:.0f}"
                f"{', threads ' + str(v['threads']) if 'threads' in v else ''})"
            )
        best_c = max(v["objects_per_s"] for v in c.values())
        for row in rows:
            row["ratio_onepress_to_best_c"] = row["mjx_onepress"]["objects_per_s"] / best_c
    out = dict(meta=meta, mjx=rows, c=c)
    if args.out:
        with open(args.out, "w") as f:
            json.dump(out, f, indent=2)
        print(f"wrote {args.out}")
    return out


def _print_row(row):
    s, o = row["mjx_step"], row["mjx_onepress"]
    sep = row.get("mjx_separate", {}).get("objects_per_s", float("nan"))
    print(
        f"batch {row['batch']:>7d} | mjx step {s['steps_per_s']:11.0f} steps/s (compile "
        f"{s['compile_s']:5.1f}s) | "
        f"one press {o['objects_per_s']:9.0f} obj/s, {o['steps_per_object']:5.1f} steps/obj (max "
        f"{o['max_steps']}, "
        f"executed {o['executed_steps_per_object']:5.1f}/obj), "
        f"{o['executed_steps_per_s']:10.0f} steps/s (compile {o['compile_s']:5.1f}s) | separate "
        f"{sep:8.0f} obj/s"
    )


if __name__ == "__main__":
    main()

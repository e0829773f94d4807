"""A 1 kHz control loop with the estimator in it: MuJoCo C finger (or gripper), wall-clock paced.

    python -m benchmarks.control_loop                       # finger, 60 s, ~70 s in all
    python -m benchmarks.control_loop --platform gripper --seconds 10
    python -m benchmarks.control_loop --load 2              # with 2 CPU-bound processes beside it

Every tick (1 ms of wall time, one MuJoCo step of the model's 1 ms timestep):
read the joint and the fingertip touch sensor, apply the object's law
(``qfrc_applied``, as :mod:`sims.platforms`), run the state machine below, set
the actuators (the platform's load-compensated position servo; the finger's
two pull-only tendons), ``mj_step``.  Then wait for the next tick.

Per object of a stream (:func:`stiffjax.laws.sample_objects`): from first
contact, press at the object's press speed recording Δθ where ΔF crosses the
three force-control levels (and the 32 curve levels); at the third sample
**estimate** (:class:`stiffjax.RealtimeEstimator`, one call in that tick);
a novel object presses on through the learned range and is **learned**
(``add_curve``, in that tick) and reaches from its own curve, a known one
reaches Δθ_T at once; hold, read the force reached, release, next object.
The map is first learned from 8 training objects pressed by the same loop
(unpaced, before the clock starts).

Reported: ticks, deadline misses (a tick whose work ends more than 1 ms after
its scheduled start), the distribution of the tick's work time (all ticks,
and the ticks that estimated or learned) and of the start lateness, objects
met, learned, and the median force error at the reach.  Python's garbage
collector is off during the paced loop; ``--fifo P`` runs it under the
real-time scheduler (SCHED_FIFO, priority P), as a robot's loop would run.
``--load K`` starts K busy processes for the run (ended by their pid at the
end) to report the figures under load.  Results go to ``OUT/control_loop_PLATFORM.json``.
"""

from __future__ import annotations

import argparse
import functools
import gc
import json
import math
import multiprocessing
import os
import time

import jax
import numpy as np

import stiffjax as sj
from stiffjax import laws

from .realtime_latency import machine

PERIOD = 1e-3
PRESS, REACH, HOLD = 0, 1, 2
MAX_TICKS = 3000  # an object not done by then is given up
HOLD_TICKS = 60  # settle at the target, then average the force over the last 10
CURVE_POINTS = 32
TOP = 10.0  # learned ΔF range [N]
KIND_STEP, KIND_ESTIMATE, KIND_LEARN = 0, 1, 2


def law_force(family, p1, p2, delta):
    """:func:`stiffjax.laws.force` for one object (NumPy scalars; δ in mm)."""
    delta = max(delta, 0.0)
    if family == laws.EXPONENTIAL:
        return p1 * math.expm1(p2 * delta)
    return p1 * delta**p2


def law_displacement(family, p1, p2, f):
    if family == laws.EXPONENTIAL:
        return math.log1p(f / p1) / p2
    return (f / p1) ** (1.0 / p2)


class Loop:
    """One platform in MuJoCo C with the press / estimate / reach state machine."""

    def __init__(self, plat_name, seed=0, noise=0.0):
        import mujoco

        import sims

        self.mujoco = mujoco
        p = sims.load(plat_name)
        self.p = p
        self.m = p.mj_model
        self.d = mujoco.MjData(self.m)
        self.gripper = plat_name == "gripper"
        self.qa, self.da = list(p.qpos_act), list(p.dof_act)
        self.qo, self.do = list(p.qpos_obj), list(p.dof_obj)
        self.levels = [float(x) for x in np.asarray(sj.force_levels(TOP, 3))]
        self.curve_levels = [TOP * (k + 1) / CURVE_POINTS for k in range(CURVE_POINTS)]
        self.rng = np.random.default_rng(seed)
        self.noise = noise

    # ------------------------------------------------------------ one object
    def start(self, obj, target=None):
        """Reset to the warm start of a press (pad touching, moving at the press speed)."""
        p, d = self.p, self.d
        self.mujoco.mj_resetData(self.m, d)
        self.obj = obj
        fam, p1, p2 = obj
        travel = law_displacement(fam, p1, p2, p.speed_force)
        ratio = min(max(travel / p.speed_travel, 1.0), max(1.0, p.press_speed_max / p.press_speed))
        self.v = p.press_speed * ratio / p.scale  # model units / s
        if self.gripper:
            for q in self.qa:
                d.qpos[q] = 1e-8
            for dof in self.da + self.do:
                d.qvel[dof] = 0.5 * self.v
        else:
            d.qpos[self.qa[0]] = 1e-7
            d.qvel[self.da[0]] = self.v
            d.qvel[self.do[0]] = self.v * 0.1
        self.ref = sum(d.qpos[q] for q in self.qa) if self.gripper else d.qpos[self.qa[0]]
        self.vref = self.v
        self.phase = PRESS
        self.theta0 = None
        self.prev = None  # (theta, force) of the last tick
        self.samples, self.curve = [], []
        self.target = target
        self.goal = None
        self.hold = 0
        self.forces = []
        self.novel = False
        self.estimated = False
        self.ticks = 0

    def displacement(self):
        d, s = self.d, self.p.scale
        if self.gripper:
            return s * (d.qpos[self.qa[0]] + d.qpos[self.qa[1]])
        return s * d.qpos[self.qa[0]]

    def controls(self):
        """The platform's servo (sims.platforms.Platform.servo), in Python scalars."""
        p, d = self.p, self.d
        if self.gripper:
            for k, (q, dof) in enumerate(zip(self.qa, self.da)):
                u = p.kp * (0.5 * self.ref - d.qpos[q]) + p.kd * 0.5 * self.vref
                u -= d.qfrc_constraint[dof]
                d.ctrl[k] = min(max(u, -p.effort_max), p.effort_max)
            return
        tau = p.kp * (self.ref - d.qpos[self.qa[0]]) + p.kd * self.vref
        tau -= d.qfrc_constraint[self.da[0]]
        k, r, hi = p.co_contraction, p.moment_arm, p.tension_max
        d.ctrl[0] = min(max(k + max(tau, 0.0) / r, 0.0), hi)
        d.ctrl[1] = min(max(k + max(-tau, 0.0) / r, 0.0), hi)

    def physics(self):
        """Apply the object's law and step; returns (θ before the step, touch force)."""
        p, d = self.p, self.d
        fam, p1, p2 = self.obj
        for q, dof in zip(self.qo, self.do):
            delta = p.obj_gain * d.qpos[q]
            d.qfrc_applied[dof] = -(law_force(fam, p1, p2, delta) + 10.0 * min(delta, 0.0))
        theta = self.displacement()
        self.mujoco.mj_step(self.m, d)
        f = float(d.sensordata.mean()) if self.gripper else float(d.sensordata[0])
        if self.noise:
            f += self.noise * self.rng.standard_normal()
        return theta, f

    def crossings(self, theta, f, levels, out):
        """Append (ΔF level, Δθ) for each level the reading crossed since the last tick."""
        th_p, f_p = self.prev
        f0 = self.p.contact_force
        while len(out) < len(levels) and f - f0 >= levels[len(out)]:
            lv = levels[len(out)] + f0
            w = (lv - f_p) / (f - f_p) if f > f_p else 1.0
            out.append((levels[len(out)], th_p + (theta - th_p) * w - self.theta0))

    def tick(self, rt=None):
        """One control period.  Returns what it did (KIND_*) and whether the object is done."""
        kind = KIND_STEP
        self.ticks += 1
        if self.ticks > MAX_TICKS:  # never reached the range (stroke or force limit)
            return kind, True
        self.controls()
        theta, f = self.physics()
        f0 = self.p.contact_force
        if self.prev is None:
            self.prev = (theta, f)
        if self.theta0 is None and f >= f0:
            th_p, f_p = self.prev
            w = (f0 - f_p) / (f - f_p) if f > f_p else 1.0
            self.theta0 = th_p + (theta - th_p) * w
        if self.phase == PRESS:
            self.ref += self.v * PERIOD
            if self.theta0 is not None:
                self.crossings(theta, f, self.curve_levels, self.curve)
                self.crossings(theta, f, self.levels, self.samples)
            if rt is not None and not self.estimated and len(self.samples) == len(self.levels):
                s_dF = np.array([s[0] for s in self.samples])
                s_dt = np.array([s[1] for s in self.samples])
                r = rt(s_dF, s_dt, self.target)
                self.estimated, kind = True, KIND_ESTIMATE
                self.novel = r.novel and rt.size < rt.capacity
                if not self.novel:
                    self.reach(r.dtheta)
            if len(self.curve) == CURVE_POINTS and (rt is None or self.novel):
                if rt is None:
                    self.prev = (theta, f)
                    return kind, True  # a training press: the curve is all it needs
                c = np.array(self.curve)
                rt.add_curve(c[:, 0], c[:, 1], extrapolate=True)
                kind = KIND_LEARN
                self.reach(float(np.interp(self.target, np.r_[0.0, c[:, 0]], np.r_[0.0, c[:, 1]])))
        elif self.phase == REACH:
            step = self.v * PERIOD
            gap = self.goal - self.ref
            self.ref += min(max(gap, -step), step)
            self.vref = 0.0
            if abs(gap) <= step:
                self.phase, self.hold = HOLD, 0
        else:
            self.hold += 1
            if self.hold > HOLD_TICKS - 10:
                self.forces.append(f - f0)
            if self.hold >= HOLD_TICKS:
                self.prev = (theta, f)
                return kind, True
        self.prev = (theta, f)
        return kind, False

    def reach(self, dtheta):
        self.phase = REACH
        theta_goal = self.theta0 + dtheta
        self.goal = theta_goal / self.p.scale  # ref in model units (gripper: closing)
        self.dtheta_T = dtheta


@functools.partial(jax.jit, static_argnames=("n",))
def _draw(key, n):  # (one compile instead of a few dozen eager ops)
    k1, k2 = jax.random.split(key)
    return laws.sample_objects(k1, n), jax.random.uniform(k2, (n,), minval=1.0, maxval=9.5)


def stream(seed, n):
    """``n`` objects (family, p1, p2) and their target ΔF_T [N], drawn from ``seed``."""
    objs, tgt = _draw(jax.random.PRNGKey(seed), n)
    fam, p1, p2 = (np.asarray(x) for x in objs)
    tgt = np.asarray(tgt)
    return [(int(a), float(b), float(c)) for a, b, c in zip(fam, p1, p2)], [float(t) for t in tgt]


def learn(loop, train=8, capacity=512):
    """Press the training objects (unpaced) and learn the map from their curves."""
    tobj = laws.training_objects(train)
    curves = []
    for fam, p1, p2 in zip(*(np.asarray(x) for x in tobj)):
        loop.start((int(fam), float(p1), float(p2)))
        for _ in range(5000):
            _, done = loop.tick()
            if done:
                break
        else:
            raise RuntimeError("a training press did not finish")
        curves.append(np.array(loop.curve))
    c = np.stack(curves)
    sj.check_curves(c[:, :, 0], c[:, :, 1])
    learn_map = jax.jit(sj.learn_map, static_argnames=("rows", "capacity"))
    return learn_map(c[:, :, 0], c[:, :, 1], rows=64, capacity=train + capacity)


def burn(stop_at):  # a CPU-bound process for --load
    x = np.random.default_rng(0).random((200, 200))
    while time.time() < stop_at:
        x = x @ x
        x /= np.abs(x).max()


def run(args):
    loop = Loop(args.platform, seed=args.seed, noise=args.noise)
    tmap = learn(loop, capacity=args.capacity)
    rt = sj.RealtimeEstimator(tmap, args.umbral)
    objs, targets = stream(args.seed + 100, int(args.seconds * 20) + 16)  # > 1 per 50 ms
    n_ticks = int(round(args.seconds / PERIOD))
    work = np.zeros(n_ticks)
    late = np.zeros(n_ticks)
    kinds = np.zeros(n_ticks, np.int8)
    burners = []
    if args.load:
        ctx = multiprocessing.get_context("spawn")
        burners = [
            ctx.Process(target=burn, args=(time.time() + args.seconds + 30,), daemon=True)
            for _ in range(args.load)
        ]
        for b in burners:
            b.start()
        time.sleep(1.0)
    before = machine()
    k_obj, met, ferr = 0, 0, []
    loop.start(objs[0], targets[0])
    clock = time.perf_counter
    pace = not args.no_pace
    gc.collect()
    gc.disable()
    policy = os.sched_getscheduler(0), os.sched_getparam(0)
    if args.fifo:  # the loop's thread at a real-time priority, as a robot's control loop runs
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(args.fifo))
    try:
        t_start = clock()
        for k in range(n_ticks):
            sched = t_start + k * PERIOD
            if pace:
                now = clock()
                if sched - now > 3e-4:
                    time.sleep(sched - now - 2e-4)
                while clock() < sched:
                    pass
            t0 = clock()
            kind, done = loop.tick(rt)
            if done:
                met += 1
                if loop.forces:
                    ferr.append(abs(np.mean(loop.forces) - loop.target) / loop.target * 100.0)
                k_obj += 1
                loop.start(objs[k_obj], targets[k_obj])
            t1 = clock()
            work[k] = t1 - t0
            late[k] = t0 - sched
            kinds[k] = kind
    finally:
        if args.fifo:
            os.sched_setscheduler(0, *policy)
        gc.enable()
        for b in burners:
            b.terminate()
            b.join()
    after = machine()["load_average"]
    # a miss: the tick's work ended past its deadline (scheduled start + 1 ms)
    end_late = late + work
    misses = int(np.sum(end_late > PERIOD)) if pace else None

    def dist(x):
        if len(x) == 0:
            return None
        return {
            "median_us": float(np.median(x) * 1e6),
            "p99_us": float(np.percentile(x, 99) * 1e6),
            "p99.9_us": float(np.percentile(x, 99.9) * 1e6),
            "max_us": float(np.max(x) * 1e6),
        }

    return {
        "platform": args.platform,
        "seconds": args.seconds,
        "paced": pace,
        "load_processes": args.load,
        "sched_fifo_priority": args.fifo,
        "machine": before,
        "load_average_after": after,
        "ticks": n_ticks,
        "deadline_misses": misses,
        "tick_work": dist(work),
        "tick_work_estimate": dist(work[kinds == KIND_ESTIMATE]),
        "tick_work_learn": dist(work[kinds == KIND_LEARN]),
        "start_lateness": dist(late) if pace else None,
        "end_lateness_over_deadline": dist(end_late[end_late > PERIOD]) if pace else None,
        "objects": met,
        "learned": rt.size - int(tmap.size),
        "estimates": int(np.sum(kinds == KIND_ESTIMATE)),
        "map_columns": rt.size,
        "force_error_percent_median": float(np.median(ferr)) if ferr else None,
        "umbral": args.umbral,
    }


def print_report(r):
    m = r["machine"]
    print(
        f"{r['platform']} at 1 kHz for {r['seconds']} s on {m['cpu']} ({m['cores']} cores), "
        f"{r['load_processes']} load process(es), SCHED_FIFO {r['sched_fifo_priority'] or 'off'}, "
        f"load average {m['load_average'][0]:.1f} -> "
        f"{r['load_average_after'][0]:.1f}, {m['date']}, commit {m['commit']}"
    )
    print(
        f"ticks {r['ticks']}, deadline misses {r['deadline_misses']}; objects {r['objects']} "
        f"({r['learned']} learned, map {r['map_columns']} columns), "
        f"median force error {r['force_error_percent_median']:.2f} %"
    )
    for name in ("tick_work", "tick_work_estimate", "tick_work_learn", "start_lateness"):
        x = r[name]
        if x:
            print(
                f"  {name:20s} median {x['median_us']:8.1f} us  p99 {x['p99_us']:8.1f}  "
                f"p99.9 {x['p99.9_us']:8.1f}  max {x['max_us']:8.1f}"
            )


def build_parser():
    p = argparse.ArgumentParser(prog="python -m benchmarks.control_loop", description=__doc__)
    p.add_argument("--platform", choices=("finger", "gripper"), default="finger")
    p.add_argument("--seconds", type=float, default=60.0, help="wall time of the paced loop")
    p.add_argument("--umbral", type=float, default=10.0, help="U in percent")
    p.add_argument("--capacity", type=int, default=512, help="room in the map for learned objects")
    p.add_argument("--noise", type=float, default=0.0, help="touch sensor noise std [N]")
    p.add_argument("--load", type=int, default=0, help="CPU-bound processes to run beside it")
    p.add_argument(
        "--fifo",
        type=int,
        default=0,
        help="run the paced loop under SCHED_FIFO at this priority (1-99; needs CAP_SYS_NICE)",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--no-pace", action="store_true", help="run the ticks back to back (tests)")
    p.add_argument("--out", default="results/bench", help="folder for the JSON result")
    return p


def main(argv=None):
    args = build_parser().parse_args(argv)
    if args.seconds <= 0 or args.load < 0 or args.capacity < 1 or not 0 <= args.fifo <= 99:
        raise SystemExit(
            "error: --seconds must be > 0, --load >= 0, --capacity >= 1, --fifo in 0..99"
        )
    if args.fifo:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(args.fifo))
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
        except (PermissionError, OSError) as e:
            raise SystemExit(
                f"error: --fifo {args.fifo}: SCHED_FIFO refused ({e}); run without it"
            ) from None
    res = run(args)
    from stiffjax.io import atomic_write_bytes

    os.makedirs(args.out, exist_ok=True)
    atomic_write_bytes(
        os.path.join(args.out, f"control_loop_{args.platform}.json"),
        (json.dumps(res, indent=2) + "\n").encode(),
    )
    print_report(res)
    return res


if __name__ == "__main__":
    main()

"""Where a physics acquisition's time goes: raw step rates, stages, steps run against steps needed.

    python -m benchmarks.physics_speed --out DIR                     # CPU sizes
    python -m benchmarks.physics_speed --out DIR --size gpu          # GPU sizes
    python -m benchmarks.physics_speed --out DIR --sections raw,c    # some sections

Sections (``--sections``, comma-separated; each writes ``physics_speed.json`` as it ends, so
a run stopped mid-way keeps what it measured):

* ``raw``: the pin bed in contact, ``mjx.step`` vmapped over ``--raw-sizes`` objects (each
  its own model fields, as the press program runs them) for ``--raw-steps`` steps, against
  MuJoCo C ``mj_step`` through ``mujoco.rollout`` on one thread and on ``--threads``:
  object-steps per second, nothing else in the loop (the ceiling of any press program);
* ``stages``: ``sims.acquire`` with held sensing on ``--objects`` pin beds of the three
  families, timed per stage (contact search, the press, the settled truth): wall seconds,
  object-steps needed (each object's own steps), slot-steps run (what the batch stepped,
  finished objects' slots included) and their ratio, objects/s and object-steps/s;
* ``c``: the MuJoCo C twin (``sims.cpress.c_acquire``) doing the same work on the same
  objects on one thread and on ``--threads``, its steps per object against MJX's, and the
  C floor: the objects/s that C's raw step rate and those steps per object imply.

Every figure of one run comes from one machine; compare ratios within a run.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

FAMILIES = ("foam", "layered", "viscoelastic")
SECTIONS = ("raw", "stages", "c")
SIZES = {
    "cpu": dict(raw_sizes="6,24", raw_steps=200, objects=6, threads=2, c_objects=6),
    "gpu": dict(
        raw_sizes="1024,4096,16384,65536", raw_steps=200, objects=4096, threads=16, c_objects=64
    ),
}


def build_parser():
    p = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--out", default=os.environ.get("OUT", "results/bench"))
    p.add_argument("--sections", default=",".join(SECTIONS), help=f"of {','.join(SECTIONS)}")
    p.add_argument("--size", choices=tuple(SIZES), default=None, help="default: the backend's")
    p.add_argument("--platforms", default="finger,gripper")
    p.add_argument("--raw-sizes", default=None, help="objects per vmapped mjx.step call")
    p.add_argument("--raw-steps", type=int, default=None, help="timed steps per call")
    p.add_argument("--objects", type=int, default=None, help="stages: pin beds acquired")
    p.add_argument("--batch", type=int, default=None, help="stages: objects per compiled call")
    p.add_argument("--threads", type=int, default=None, help="MuJoCo C threads (0: all)")
    p.add_argument("--c-objects", type=int, default=None, help="c: objects the C twin presses")
    p.add_argument("--sensing", default="held", choices=("held", "moving"))
    return p


def _sizes(args):
    size = args.size or ("cpu" if jax.default_backend() == "cpu" else "gpu")
    for k, v in SIZES[size].items():
        if getattr(args, k) is None:
            setattr(args, k, v)
    args.size = size
    return args


def device_name() -> str:
    d = jax.devices()[0]
    return f"{d.platform}:{getattr(d, 'device_kind', '?')}"


def press_ctrl(plat):
    """A constant actuator command that holds the pad pressed into the bed (≈ 5 N)."""
    if plat.name == "gripper":
        return np.array([5.0, 5.0], np.float32)
    tau = 5.0 * plat.lever  # hinge torque of 5 N at the pad
    return np.array([plat.co_contraction + tau / plat.moment_arm, plat.co_contraction], np.float32)


def mjx_raw(plat, n: int, steps: int, key) -> dict:
    """Object-steps/s of ``mjx.step`` vmapped over ``n`` pin beds pressed in contact."""
    import sims
    from sims.platforms import _import_mjx, initial_data
    from sims.scene import object_model

    _, mjx = _import_mjx()
    objs = sims.make_objects(key, n, families=FAMILIES, grid=plat.grid)
    ctrl = jnp.asarray(press_ctrl(plat))

    def one(o, d):
        m = object_model(plat, o)

        def body(d, _):
            return mjx.step(m, d.replace(ctrl=ctrl)), None

        return jax.lax.scan(body, d, None, length=steps)[0]

    roll = jax.jit(jax.vmap(one))
    d0 = jax.jit(jax.vmap(lambda _: initial_data(plat)))(jnp.arange(n))
    t = time.perf_counter()
    d1 = jax.block_until_ready(roll(objs, d0))  # compile + the steps into contact
    first = time.perf_counter() - t
    t = time.perf_counter()
    d2 = jax.block_until_ready(roll(objs, d1))
    run = time.perf_counter() - t
    ncon = float(np.mean(np.sum(np.asarray(d2._impl.contact.dist) < 0, axis=-1)))
    return dict(
        objects=n,
        steps=steps,
        run_s=run,
        first_call_s=first,
        object_steps_per_s=n * steps / run,
        step_ms=1e3 * run / steps,
        active_contacts_mean=ncon,
        finite=bool(np.all(np.isfinite(np.asarray(d2.qpos)))),
    )


def c_raw(plat, threads: int, steps: int) -> dict:
    """Object-steps/s of MuJoCo C ``mj_step`` on the pin bed in contact, ``threads`` threads."""
    import mujoco
    from mujoco import rollout

    m = plat.mj_model
    d = mujoco.MjData(m)
    d.qpos[list(plat.qpos_act)] = 1e-8 if plat.name == "gripper" else 1e-7
    d.ctrl[:] = press_ctrl(plat)
    mujoco.mj_step(m, d, 300)  # into contact
    full = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.zeros(mujoco.mj_stateSize(m, full))
    mujoco.mj_getState(m, d, state, full)
    nthread = threads or os.cpu_count()
    n = 8 * nthread
    init = np.repeat(state[None], n, 0)
    spec = int(mujoco.mjtState.mjSTATE_CTRL)
    control = np.broadcast_to(press_ctrl(plat).astype(np.float64), (n, steps, m.nu)).copy()
    datas = [mujoco.MjData(m) for _ in range(nthread)]
    with rollout.Rollout(nthread=nthread if nthread > 1 else 0) as r:
        r.rollout(m, datas, init, control, control_spec=spec)  # warm
        t = time.perf_counter()
        r.rollout(m, datas, init, control, control_spec=spec)
        run = time.perf_counter() - t
    return dict(threads=nthread, objects=n, steps=steps, object_steps_per_s=n * steps / run)


def section_raw(args, plat, out, log):
    res = {"mjx": [], "c": []}
    for k, n in enumerate(int(x) for x in args.raw_sizes.split(",")):
        try:
            r = mjx_raw(plat, n, args.raw_steps, jax.random.PRNGKey(100 + k))
        except Exception as e:  # noqa: BLE001 -- out of memory at the largest size: keep the rest
            log(f"[raw] {plat.name} MJX n={n}: FAILED {type(e).__name__}: {str(e)[:200]}")
            res["mjx"].append({"objects": n, "error": f"{type(e).__name__}: {str(e)[:500]}"})
            continue
        res["mjx"].append(r)
        log(f"[raw] {plat.name} MJX n={n}: {r['object_steps_per_s']:.3g} object-steps/s "
            f"({r['step_ms']:.2f} ms a step, first call {r['first_call_s']:.1f} s, "
            f"{r['active_contacts_mean']:.1f} contacts)")  # fmt: skip
    for threads in sorted({1, args.threads or os.cpu_count()}):
        r = c_raw(plat, threads, max(args.raw_steps, 500))
        res["c"].append(r)
        log(f"[raw] {plat.name} MuJoCo C {r['threads']} thread(s): "
            f"{r['object_steps_per_s']:.3g} object-steps/s")  # fmt: skip
    return res


def main(argv=None):
    args = _sizes(build_parser().parse_args(argv))
    sections = [s for s in args.sections.split(",") if s]
    bad = sorted(set(sections) - set(SECTIONS))
    if bad:
        raise SystemExit(f"error: --sections: unknown {bad}; choose from {', '.join(SECTIONS)}")
    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, "physics_speed.json")

    def log(*msg):
        print(*msg, flush=True)

    import sims
    from sweeps import common

    common.enable_compilation_cache()
    results = {"device": device_name(), "cpus": os.cpu_count(), "args": vars(args)}
    log(f"device {results['device']}, {os.cpu_count()} CPUs, sections {sections}")
    runners = {"raw": section_raw}
    for name in args.platforms.split(","):
        plat = sims.load(name, objects="physics")
        for s in sections:
            if s not in runners:
                continue
            t = time.time()
            results.setdefault(s, {})[name] = runners[s](args, plat, results, log)
            log(f"[{s}] {name}: {time.time() - t:.1f} s")
            common.atomic_json(path, results)
    common.atomic_json(path, results)
    return 0


if __name__ == "__main__":
    sys.exit(main())

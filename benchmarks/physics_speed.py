"""Where a physics acquisition's time goes: raw step rates, stages, steps run against steps needed.

    python -m benchmarks.physics_speed --out DIR                     # CPU sizes
    python -m benchmarks.physics_speed --out DIR --size gpu          # GPU sizes
    python -m benchmarks.physics_speed --out DIR --sections raw,c    # some sections
    python -m benchmarks.run physics-speed                           # as a suite

Sections (``--sections``, comma-separated; each writes ``physics_speed.json`` as it ends, so
a run stopped mid-way keeps what it measured):

* ``raw``: the pin bed in contact, ``mjx.step`` vmapped over ``--raw-sizes`` objects (each
  its own model fields, as the press program runs them) for ``--raw-steps`` steps, against
  MuJoCo C ``mj_step`` through ``mujoco.rollout`` on one thread and on ``--threads``:
  object-steps per second, nothing else in the loop (the ceiling of any press program);
* ``stages``: ``sims.acquire`` with held sensing on ``--objects`` pin beds of the three
  families, once per ``--configs`` entry ``schedule:slots:jobs-per-call[:impl]`` (the press
  program's ``schedule``, ``chunk``, ``batch`` and MJX ``impl``, :mod:`sims.impl`; slots
  ``4096/1024/128``: a pool that narrows, ``narrow=(1024, 128)``), timed
  per stage (contact search, the press, the settled truth; :func:`sims.program.recording`):
  wall seconds, object-steps needed (each object's own steps), slot-steps run (what the
  batch stepped, idle slots included) and their ratio, objects/s and object-steps/s;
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
# configs: schedule:slots:jobs-per-call of the press program (sims.load chunk, batch)
SIZES = {
    "cpu": dict(
        raw_sizes="6,24",
        raw_steps=200,
        objects=24,
        threads=2,
        c_objects=24,
        configs="chunks:6:6,pool:6:48",
    ),
    "gpu": dict(
        raw_sizes="1024,4096,16384,65536",
        raw_steps=200,
        objects=12288,  # a Fig. 6 sweep's three seeds of 4,096, one queue
        threads=16,
        c_objects=128,
        configs="pool:2048:16384,pool:2048:4096,chunks:4096:4096",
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
    p.add_argument(
        "--configs",
        default=None,
        help="stages: schedule:slots:jobs-per-call[:impl], comma-separated (impl jax or warp)",
    )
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


STAGES = ("contact", "press", "press+truth", "truth")


def _stage_rows(calls):
    """Per stage: the recorded program calls summed (contact search: the reaches before the
    press; truth: those after it; press+truth: presses each followed by its truth search in
    its slot, :data:`sims.search.JOB_FIRST`)."""
    from sims import program

    first = next((i for i, c in enumerate(calls) if c["mode"] == program.PRESS), len(calls))
    rows = {}
    for i, c in enumerate(calls):
        stage = "press" if c["mode"] == program.PRESS else ("contact" if i < first else "truth")
        if stage == "press" and c.get("chained"):  # each press then its truth, in its slot
            stage = "press+truth"
        r = rows.setdefault(stage, dict(calls=0, programs=0, wall_s=0.0, steps=0, slot_steps=0))
        r["calls"] += 1
        r["programs"] += c["calls"]
        r["wall_s"] += c["wall_s"]
        r["steps"] += c["steps"]
        r["slot_steps"] += c["slot_steps"]
    for r in rows.values():
        r["run_per_needed"] = r["slot_steps"] / max(r["steps"], 1)
        r["object_steps_per_s"] = r["steps"] / max(r["wall_s"], 1e-9)
    return rows


def _policy(plat, sensing):
    import sims
    import stiffjax as sj
    from sims import physical

    train = physical.training_objects(8, grid=plat.grid)
    cdF, cdt = sims.learning_curves(plat, train, 10.0, 32, sensing=sensing)
    return sj.fit_position_policy(cdF, cdt, n=3)


def section_stages(args, plat, out, log):
    """The acquisition per stage, for each ``--configs`` schedule of the press program."""
    import importlib

    import sims
    from sweeps import common

    acquisition = importlib.import_module("sims.acquire")
    policy = _policy(plat, args.sensing)
    objs = sims.make_objects(jax.random.PRNGKey(7), args.objects, FAMILIES, grid=plat.grid)
    res = {}
    for cfg in args.configs.split(","):
        try:
            res[cfg] = _stage_config(args, plat, cfg, policy, objs, acquisition, log)
        except Exception as e:  # noqa: BLE001 -- keep the other configs' figures
            log(f"[stages] {plat.name} {cfg}: FAILED {type(e).__name__}: {str(e)[:300]}")
            res[cfg] = {"error": f"{type(e).__name__}: {str(e)[:1000]}"}
        out.setdefault("stages", {})[plat.name] = res  # partial results, written as they come
        common.atomic_json(os.path.join(args.out, "physics_speed.json"), out)
    truths = [np.asarray(r["truth"]) for r in res.values() if "truth" in r]
    res["results_equal"] = bool(all(np.array_equal(truths[0], t, equal_nan=True) for t in truths))
    res["policy"] = jax.tree_util.tree_map(lambda x: np.asarray(x).tolist(), policy._asdict())
    return res


def _stage_config(args, plat, cfg, policy, objs, acquisition, log):
    import sims
    from sims import program

    sched, slots, batch, *impl = cfg.split(":")
    extra = {"impl": impl[0]} if impl and impl[0] != "jax" else {}
    widths = [int(w) for w in slots.split("/")]  # "4096/1024/128": a pool that narrows
    p = sims.load(
        plat.name, objects="physics", grid=plat.grid, schedule=sched, chunk=widths[0],
        batch=int(batch), narrow=tuple(widths[1:]), **extra,
    )  # fmt: skip
    t = time.perf_counter()
    program.precompile(p, int(batch)).result()
    compile_s = time.perf_counter() - t
    acquisition._CONTACTS.clear()
    t = time.perf_counter()
    with program.recording() as rec:
        acq = sims.acquire(
            p, objs, policy=policy, n=3, points=32, target_force=5.0, batch=int(batch),
            sensing=args.sensing,
        )  # fmt: skip
    wall = time.perf_counter() - t
    stages = _stage_rows(rec.calls)
    needed = sum(r["steps"] for r in stages.values())
    row = dict(
        config=cfg,
        compile_s=compile_s,
        wall_s=wall,
        objects=args.objects,
        objects_per_s=args.objects / wall,
        object_steps_per_s=needed / wall,
        steps_per_object=needed / args.objects,
        press_steps=np.asarray(acq.steps).tolist(),
        ok_fraction=float(np.mean(acq.reachable)),
        stages=stages,
        truth=np.asarray(acq.truth_dtheta).tolist(),
    )
    log(f"[stages] {plat.name} {cfg}: {row['objects_per_s']:.2f} objects/s, "
        f"{row['object_steps_per_s']:.3g} object-steps/s, {row['steps_per_object']:.0f} "
        f"steps/object, wall {wall:.1f} s (compile {compile_s:.1f} s), ok "
        f"{row['ok_fraction']:.3f}")  # fmt: skip
    for k in STAGES:
        r = stages.get(k)
        if r:
            log(
                f"    {k:8s} {r['wall_s']:7.2f} s  {r['calls']:3d} calls  steps run/needed "
                f"{r['run_per_needed']:.2f}  {r['object_steps_per_s']:.3g} object-steps/s"
            )
    return row


def section_c(args, plat, out, log):
    """The MuJoCo C twin on the first ``--c-objects`` of the stages' objects: objects/s on
    one and ``--threads`` threads, press steps per object against MJX's, and the C floor."""
    import sims
    from sims import cpress
    from stiffjax.types import PositionPolicy

    st = out.get("stages", {}).get(plat.name)
    policy = (
        PositionPolicy(**{k: np.asarray(v, np.float32) for k, v in st["policy"].items()})
        if st
        else jax.tree_util.tree_map(np.asarray, _policy(plat, args.sensing))
    )
    n = args.c_objects
    objs = sims.make_objects(jax.random.PRNGKey(7), args.objects, FAMILIES, grid=plat.grid)
    objs = jax.tree_util.tree_map(lambda x: np.asarray(x)[:n], objs)
    res = {"objects": n}
    for threads in sorted({1, args.threads or os.cpu_count()}):
        eng = cpress.Engine(plat, n, nthread=threads)
        t = time.perf_counter()
        c = cpress.c_acquire(
            eng, objs, policy=policy, n=3, points=32, target_force=5.0, sensing=args.sensing
        )
        wall = time.perf_counter() - t
        res[f"threads_{eng.nthread}"] = dict(
            threads=eng.nthread, wall_s=wall, objects_per_s=n / wall,
            press_steps=np.asarray(c[5]).tolist(), ok_fraction=float(np.mean(c[4])),
        )  # fmt: skip
        log(f"[c] {plat.name} C twin {eng.nthread} thread(s): {n / wall:.2f} objects/s "
            f"(press steps mean {np.mean(c[5]):.0f})")  # fmt: skip
    if st:
        mjx_steps = np.asarray(
            next(iter(v for v in st.values() if isinstance(v, dict)))["press_steps"]
        )[:n]
        c_steps = np.asarray(res[f"threads_{eng.nthread}"]["press_steps"])
        ok = (mjx_steps > 0) & (c_steps > 0)
        res["press_steps_mjx_over_c"] = float(np.sum(mjx_steps[ok]) / max(np.sum(c_steps[ok]), 1))
        raw = out.get("raw", {}).get(plat.name, {}).get("c", [])
        best = max((r["object_steps_per_s"] for r in raw), default=None)
        per_obj = next(iter(v for v in st.values() if isinstance(v, dict)))["steps_per_object"]
        if best:
            res["c_floor_objects_per_s"] = best / per_obj
        log(f"[c] {plat.name}: press steps MJX / C on the same objects "
            f"{res['press_steps_mjx_over_c']:.3f}; C floor "
            f"{res.get('c_floor_objects_per_s', float('nan')):.2f} objects/s")  # fmt: skip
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
    runners = {"raw": section_raw, "stages": section_stages, "c": section_c}
    for name in args.platforms.split(","):
        plat = sims.load(name, objects="physics")
        for s in sections:
            if s not in runners:
                continue
            t = time.time()
            try:
                results.setdefault(s, {})[name] = runners[s](args, plat, results, log)
            except Exception as e:  # noqa: BLE001 -- keep the other sections' figures
                import traceback

                log(f"[{s}] {name}: FAILED\n{traceback.format_exc()}")
                results.setdefault(s, {})[name] = {"error": f"{type(e).__name__}: {e}"}
            log(f"[{s}] {name}: {time.time() - t:.1f} s")
            common.atomic_json(path, results)
    common.atomic_json(path, results)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Probe: does MJX's Warp implementation run the pin-bed press step, equal to impl="jax"; how fast?

    pip install --target WARP_SITE warp-lang        # not a project dependency
    PYTHONPATH=WARP_SITE JAX_PLATFORMS=cpu \
        python -m benchmarks.warp_probe --impl warp --platform finger --objects 4 --steps 20

Builds the platform (``sims.load(name, objects="physics")``), draws N pin beds of the three
families, and steps them in contact as ``benchmarks.physics_speed.mjx_raw`` does: one jitted
``vmap`` over objects of a ``lax.scan`` of ``mjx.step`` under a constant pressing control,
each object its own model fields (``sims.scene.MODEL_FIELDS``).  Call 1 = compile + S steps
into contact, call 2 = S more steps, timed.  It reports object-steps/s of call 2 and, with
``--impl warp`` (unless ``--no-compare``), the max abs difference of qpos / qfrc_constraint
against impl="jax" run on the same objects from the same start, after call 1 and call 2.

How the per-object model fields reach Warp (``--fields``):

* ``vmap`` (default): exactly as the press program does: ``sims.scene.model_fields`` is
  called inside the vmapped per-object function, so the fields are batched tracers
  ``[N, ...]`` at the ``mjx.step`` call; MJX-Warp's custom_vmap rule passes them to the
  Warp kernels as per-world arrays (kernels read ``field[worldid % field.shape[0]]``).
* ``batch_sizes``: ``mjx.put_model(..., impl="warp", batch_sizes={f: N})``, the fields
  computed once outside (``vmap(model_fields)``) and put into the model as ``[N, ...]``;
  the model then goes into the vmap unbatched (``in_axes=None``).

Warp Data under vmap: ``DataWarp`` is a registered vmappable: its contact arrays and
counters (``DATA_NON_VMAP``; ``naconmax`` counts ALL worlds) stay shared, unbatched, and
``mjx.step``'s custom_vmap rule rejects them batched.  ``--loop`` (all give S steps):

* ``scan``: one ``lax.scan`` (mjx_raw);
* ``while``: ``lax.while_loop`` over 4 scan blocks with a per-object predicate, inside the
  vmap, carrying the whole Data (``sims.press.run_one``'s form): FAILS on Warp (the
  batched predicate batches every carry leaf, the shared contact arrays too);
* ``while_strip``: the same loop carrying only the per-world leaves (the shared ones are
  per-step scratch, re-attached from the loop's input each block): works;
* ``while_outer``: the while_loop outside the vmap (predicate ``any``), a finished object
  frozen with ``Data.where``: works.

``--chunks K``: ``lax.map`` over K vmapped chunks, each job starting from the unbatched
start Data (``sims.program``'s schedule around run_one).

Also batches ``geom_aabb`` for the pad on the Warp path (``--no-aabb`` to skip): Warp's
broadphase OBB filter reads it, and the pad radius differs per object (without it an object
whose pad is larger than the model file's loses contacts: gripper load 6.67 N vs 3.84 N).
Warp's in-kernel overflow printf is switched off unless ``--warn-overflow``.  ``--c-ref``
adds MuJoCo C (float64) on the same objects as the yardstick of float32 noise.

GPU (warp-lang installed into /tmp/site): e.g. ``--objects 4096 --steps 200 --repeats 3``,
``--graph-mode JAX|WARP|WARP_STAGED|NONE`` (default on CUDA: WARP), ``--no-compare`` to skip
the jax reference at large N.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
import traceback

sys.path.insert(0, os.getcwd())

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

FAMILIES = ("foam", "layered", "viscoelastic")


def log(*a):
    print(*a, flush=True)


def press_ctrl(plat):
    """Same as benchmarks.physics_speed.press_ctrl: holds the pad pressed in (≈ 5 N)."""
    if plat.name == "gripper":
        return np.array([5.0, 5.0], np.float32)
    tau = 5.0 * plat.lever
    return np.array([plat.co_contraction + tau / plat.moment_arm, plat.co_contraction], np.float32)


def start_qpos(plat, qpos):
    """sims.platforms.initial_data for physics objects: pads 10 / 100 nm in."""
    return qpos.at[jnp.asarray(plat.qpos_act)].set(1e-8 if plat.name == "gripper" else 1e-7)


# ----------------------------------------------------------------------------- JAX


def run_jax(plat, objs, ctrl, n, steps, loop, budgets, chunks=0):
    from mujoco import mjx

    from sims.platforms import initial_data
    from sims.scene import object_model

    def one(o, d, budget):
        m = object_model(plat, o)
        return _loop(lambda d: mjx.step(m, d.replace(ctrl=ctrl)), d, steps, loop, budget)

    if chunks:
        roll = _chunked(one, initial_data(plat), n, chunks)
    elif loop == "while_outer":

        def one_block(o, d):
            m = object_model(plat, o)
            return _loop(
                lambda d: mjx.step(m, d.replace(ctrl=ctrl)), d, max(1, steps // 4), "scan", None
            )

        roll = _outer_while(one_block, steps)
    else:
        roll = jax.jit(jax.vmap(one))
    d0 = jax.jit(jax.vmap(lambda _: initial_data(plat)))(jnp.arange(n))
    return _time_two_calls(roll, objs, d0, budgets, n, steps)


# ----------------------------------------------------------------------------- Warp


def run_warp(plat, objs, ctrl, n, steps, loop, budgets, args):
    from mujoco import mjx
    from mujoco.mjx.warp import types as mjxw_types

    from sims.impl import pad_aabb
    from sims.scene import MODEL_FIELDS, base_fields, model_fields

    mj = plat.mj_model
    gm = None
    if args.graph_mode:
        gm = getattr(mjxw_types.GraphMode, args.graph_mode)
    extra = () if args.no_aabb else ("geom_aabb",)
    t = time.perf_counter()
    if args.fields == "batch_sizes":
        bs = {f: n for f in MODEL_FIELDS + extra}
        mw = mjx.put_model(mj, impl="warp", graph_mode=gm, batch_sizes=bs)
    else:
        mw = mjx.put_model(mj, impl="warp", graph_mode=gm)
    if not args.warn_overflow:  # Warp's in-kernel printf of solver / contact overflows
        mw = mw.replace(opt=mw.opt.replace(_impl=mw.opt._impl.replace(warn_overflow=0)))
    if args.no_graph_conditional:  # the solver's fixed loop instead of a conditional node
        mw = mw.replace(opt=mw.opt.replace(_impl=mw.opt._impl.replace(graph_conditional=False)))
    log(f"[warp] put_model {time.perf_counter() - t:.2f} s; graph_mode "
        f"{mw.opt._impl.graph_mode}; graph_conditional {mw.opt._impl.graph_conditional}; "
        f"geom_aabb {tuple(mw.geom_aabb.shape)}")  # fmt: skip

    nacon_world = len(plat.layout.pin_qpos) + (1 if plat.name == "gripper" else 0)
    naconmax = args.naconmax or n * nacon_world
    njmax = args.njmax or 4 * nacon_world + 8  # elliptic condim 3: 3 rows a contact
    dw = mjx.make_data(mj, impl="warp", naconmax=naconmax, njmax=njmax)
    dw = dw.replace(qpos=start_qpos(plat, dw.qpos))
    # DataWarp is a registered vmappable (mujoco/mjx/warp/types.py): under vmap its
    # contact__* / counters (DATA_NON_VMAP) stay shared by all worlds, the rest batch.
    axes = 0
    d0 = jax.jit(jax.vmap(lambda _: dw))(jnp.arange(n))
    log(f"[warp] naconmax {naconmax} (all worlds), njmax {njmax} (a world)")

    def fields_of(base, o):
        f = model_fields(plat.layout, base, o, jnp)
        if not args.no_aabb:
            f["geom_aabb"] = pad_aabb(base_aabb, plat.layout.pad_geom, o.pad_radius)
        return f

    if args.fields == "batch_sizes":
        # shared-shape base values: the batched arrays' row 0
        base = {f: getattr(mw, f)[0] for f in MODEL_FIELDS}
        base_aabb = mw.geom_aabb[0] if not args.no_aabb else None
        fields = jax.jit(jax.vmap(lambda o: fields_of(base, o)))(objs)

        def run(fields, d, budgets):
            # the [N, ...] fields go in as an argument (not a jit constant), the model unbatched
            mb = mw.tree_replace(fields)
            step = lambda d: mjx.step(mb, d.replace(ctrl=ctrl))  # noqa: E731
            if loop == "while_outer":
                return _outer_while(lambda o, d: _loop(step, d, max(1, steps // 4), "scan", None),
                                    steps, jit=False)(None, d, budgets)  # fmt: skip
            return jax.vmap(lambda d, b: _loop(step, d, steps, loop, b))(d, budgets)

        jrun = jax.jit(run)
        roll = lambda o, d, b: jrun(fields, d, b)  # noqa: E731
    else:
        base = base_fields(mw)
        base_aabb = mw.geom_aabb

        def one(o, d, budget):
            m = mw.tree_replace(fields_of(base, o))
            return _loop(lambda d: mjx.step(m, d.replace(ctrl=ctrl)), d, steps, loop, budget)

        if args.chunks:
            roll = _chunked(one, dw, n, args.chunks)
        elif loop == "while_outer":

            def one_block(o, d):
                m = mw.tree_replace(fields_of(base, o))
                return _loop(
                    lambda d: mjx.step(m, d.replace(ctrl=ctrl)), d, max(1, steps // 4), "scan", None
                )

            roll = _outer_while(one_block, steps)
        else:
            roll = jax.jit(jax.vmap(one, in_axes=(0, axes, 0), out_axes=axes))
    return _time_two_calls(roll, objs, d0, budgets, n, steps)


# ----------------------------------------------------------------------------- common


def _loop(step, d, steps, loop, budget):
    """S steps: one lax.scan ("scan"), or a lax.while_loop over 4 scan blocks with a per-object
    stop (budget: this object's steps, a multiple of the block), as sims.press.run_one does:

    * "while": the loop carries the whole Data (fails on Warp: a per-object predicate batches
      every carry leaf, the shared contact arrays too);
    * "while_strip": the loop carries only the per-world leaves; the shared ones (scratch,
      rebuilt by every step's collision) come from the loop's input each block.
    ("while_outer" is built in _outer_while: the while outside the vmap.)
    """
    from sims.impl import shared_mask

    block = max(1, steps // 4)

    def run_block(d):
        return jax.lax.scan(lambda d, _: (step(d), None), d, None, length=block)[0]

    if loop == "scan":
        return jax.lax.scan(lambda d, _: (step(d), None), d, None, length=steps)[0]
    if loop == "while":

        def body(s):
            d, t = s
            return run_block(d), t + block

        return jax.lax.while_loop(lambda s: s[1] < budget, body, (d, jnp.zeros((), jnp.int32)))[0]
    assert loop == "while_strip", loop
    leaves, tdef = jax.tree_util.tree_flatten(d)
    shared = shared_mask(d)
    split = lambda d: [x for x, sh in zip(jax.tree_util.tree_leaves(d), shared) if not sh]  # noqa: E731

    def join(own):
        it = iter(own)
        return jax.tree_util.tree_unflatten(
            tdef, [x if sh else next(it) for x, sh in zip(leaves, shared)]
        )

    def body(s):
        own, t = s
        return split(run_block(join(own))), t + block

    own, _ = jax.lax.while_loop(lambda s: s[1] < budget, body, (split(d), jnp.zeros((), jnp.int32)))
    return join(own)


def _chunked(one, d_template, n, chunks):
    """sims.program's schedule: lax.map(one, jobs, batch_size=n // chunks), each job starting
    from the (unbatched) start Data as run_one does, returning only its state arrays (a
    map stacks outputs: the shared Warp leaves cannot come out of it as Data)."""

    def job(args):
        o, b, q0, v0 = args
        d = d_template.replace(qpos=q0, qvel=v0)
        d = one(o, d, b)
        return {k: getattr(d, k) for k in ("qpos", "qvel", "qfrc_constraint")}

    @jax.jit
    def jroll(objs, q0, v0, budgets):
        return jax.lax.map(job, (objs, budgets, q0, v0), batch_size=n // chunks)

    def roll(objs, d, budgets):  # one trace for a Data and for the dict it returns
        q0, v0 = (d["qpos"], d["qvel"]) if isinstance(d, dict) else (d.qpos, d.qvel)
        return jroll(objs, q0, v0, budgets)

    return roll


def _outer_while(one_block, steps, jit=True):
    """roll(objs, d, budgets) with the while_loop outside the vmap: its predicate (any object
    still running) is unbatched; a finished object's state is frozen with Data.where."""
    block = max(1, steps // 4)
    vblock = jax.vmap(one_block, in_axes=(0 if jit else None, 0))

    def roll(objs, d, budgets):
        def body(s):
            d, t = s
            new = vblock(objs, d)
            active = t < budgets
            d = jax.vmap(lambda a, nw, od: nw.where(~a, od))(active, new, d)
            return d, t + block

        def cond(s):
            return jnp.any(s[1] < budgets)

        return jax.lax.while_loop(cond, body, (d, jnp.zeros((), jnp.int32)))[0]

    return jax.jit(roll) if jit else roll


REPEATS = [1]


def _time_two_calls(roll, objs, d0, budgets, n, steps):
    """Call 1 (compile + S steps into contact), call 2 (S more steps, timed; the best of
    --repeats calls from the same state, the last one's result kept)."""
    t = time.perf_counter()
    d1 = jax.block_until_ready(roll(objs, d0, budgets))
    first = time.perf_counter() - t
    runs = []
    for _ in range(REPEATS[0]):
        t = time.perf_counter()
        d2 = jax.block_until_ready(roll(objs, d1, budgets))
        runs.append(time.perf_counter() - t)
    run = min(runs)
    return dict(first_call_s=first, run_s=run, run_s_all=runs, object_steps_per_s=n * steps / run,
                step_ms=1e3 * run / steps), d1, d2  # fmt: skip


def run_c(plat, objs, ctrl, n, steps):
    """MuJoCo C (float64) on the same objects: the float32-noise yardstick. States after S, 2S."""
    import copy

    import mujoco

    from sims.scene import base_fields, model_fields

    base = base_fields(plat.mj_model)
    out1, out2 = [], []
    for i in range(n):
        o = jax.tree.map(lambda x: np.asarray(x)[i], objs)
        m = copy.copy(plat.mj_model)
        for k, v in model_fields(plat.layout, base, o, np).items():
            getattr(m, k)[...] = v
        d = mujoco.MjData(m)
        d.qpos[list(plat.qpos_act)] = 1e-8 if plat.name == "gripper" else 1e-7
        d.ctrl[:] = np.asarray(ctrl)
        for out in (out1, out2):
            mujoco.mj_step(m, d, steps)
            out.append({k: np.array(getattr(d, k)) for k in ("qpos", "qvel", "qfrc_constraint")})
    stack = lambda lst: {k: np.stack([x[k] for x in lst]) for k in lst[0]}  # noqa: E731
    return stack(out1), stack(out2)


def state(d):
    get = (lambda k: d[k]) if isinstance(d, dict) else (lambda k: getattr(d, k))  # noqa: E731
    return {k: np.asarray(get(k)) for k in ("qpos", "qvel", "qfrc_constraint")}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--impl", choices=("jax", "warp"), default="warp")
    p.add_argument("--platform", choices=("finger", "gripper"), default="finger")
    p.add_argument("--objects", type=int, default=4)
    p.add_argument("--steps", type=int, default=20)
    p.add_argument("--fields", choices=("vmap", "batch_sizes"), default="vmap")
    p.add_argument(
        "--loop", choices=("scan", "while", "while_strip", "while_outer"), default="scan"
    )
    p.add_argument("--graph-mode", default=None, help="NONE|JAX|WARP|WARP_STAGED|... (warp)")
    p.add_argument(
        "--no-graph-conditional",
        action="store_true",
        help="warp: the solver's iterations as a fixed loop, no CUDA conditional node (the "
        "form a JAX-captured graph needs)",
    )
    p.add_argument(
        "--variants",
        default="",
        help="warp: comma-separated GRAPH_MODE[:nocond] run one after the other in this "
        "process (e.g. WARP,JAX:nocond,WARP:nocond), each compared with the first",
    )
    p.add_argument("--naconmax", type=int, default=0, help="default: objects x pad pairs")
    p.add_argument("--njmax", type=int, default=0)
    p.add_argument("--no-aabb", action="store_true", help="do not batch the pad's geom_aabb")
    p.add_argument("--no-compare", action="store_true", help="warp: skip the jax reference")
    p.add_argument("--c-ref", action="store_true", help="also compare against MuJoCo C (f64)")
    p.add_argument("--repeats", type=int, default=1, help="timed calls (best is reported)")
    p.add_argument(
        "--warn-overflow",
        action="store_true",
        help="keep Warp's overflow printf (linesearch iterations, naconmax, njmax)",
    )
    p.add_argument(
        "--chunks",
        type=int,
        default=0,
        help="vmap fields only: lax.map over this many vmapped chunks (sims.program)",
    )
    p.add_argument("--seed", type=int, default=100)
    p.add_argument("--out", default=None, help="write the result JSON here")
    args = p.parse_args(argv)

    import sims

    if args.impl == "warp":
        import warp as wp  # noqa: F401 -- fail early and say which

        log(f"warp {wp.__version__} from {os.path.dirname(wp.__file__)}")
    import mujoco

    n, steps = args.objects, args.steps
    REPEATS[0] = max(1, args.repeats)
    log(f"mujoco {mujoco.__version__}, jax {jax.__version__}, device {jax.devices()[0]}, "
        f"{os.cpu_count()} CPUs; {args}")  # fmt: skip
    plat = sims.load(args.platform, objects="physics")
    objs = sims.make_objects(jax.random.PRNGKey(args.seed), n, families=FAMILIES, grid=plat.grid)
    ctrl = jnp.asarray(press_ctrl(plat))
    # while loop: every object runs its S steps (budget S), but the predicate is per object
    budgets = jnp.full((n,), steps, jnp.int32)
    res = dict(impl=args.impl, platform=args.platform, objects=n, steps=steps,
               fields=args.fields, loop=args.loop, graph_mode=args.graph_mode,
               device=str(jax.devices()[0]), cpus=os.cpu_count())  # fmt: skip
    if args.impl == "warp" and args.variants:
        return _variants(plat, objs, ctrl, n, steps, budgets, args, res)
    try:
        if args.impl == "jax":
            r, d1, d2 = run_jax(plat, objs, ctrl, n, steps, args.loop, budgets, args.chunks)
        else:
            r, d1, d2 = run_warp(plat, objs, ctrl, n, steps, args.loop, budgets, args)
    except Exception as e:  # noqa: BLE001
        _failed(res, e)
        _write(args, res)
        return 1
    res.update(r)
    s1, s2 = state(d1), state(d2)
    res["finite"] = bool(all(np.all(np.isfinite(v)) for v in s2.values()))
    res["qfrc_constraint_absmax"] = float(np.max(np.abs(s2["qfrc_constraint"])))
    log(
        f"[{args.impl}] {plat.name} n={n} S={steps}: {r['object_steps_per_s']:.4g} object-steps/s "
        f"({r['step_ms']:.3f} ms a step; first call {r['first_call_s']:.1f} s); "
        f"finite {res['finite']}"
    )
    if args.impl == "warp" and not args.no_compare:
        rj, j1, j2 = run_jax(plat, objs, ctrl, n, steps, args.loop, budgets, args.chunks)
        res["jax"] = rj
        log(f"[jax ] {plat.name} n={n} S={steps}: {rj['object_steps_per_s']:.4g} object-steps/s "
            f"({rj['step_ms']:.3f} ms a step; first call {rj['first_call_s']:.1f} s)")  # fmt: skip
        t1, t2 = state(j1), state(j2)
        diff = {}
        for tag, a, b in (("after_S", s1, t1), ("after_2S", s2, t2)):
            for k in a:
                diff[f"{k}_{tag}"] = float(np.max(np.abs(a[k] - b[k])))
                diff[f"{k}_{tag}_scale"] = float(np.max(np.abs(b[k])))
        res["maxabs_diff_vs_jax"] = diff
        if args.c_ref:
            c1, c2 = run_c(plat, objs, ctrl, n, steps)
            for name, (a1, a2) in (("warp", (s1, s2)), ("jax", (t1, t2))):
                for tag, a, b in (("after_S", a1, c1), ("after_2S", a2, c2)):
                    for k in ("qpos", "qfrc_constraint"):
                        v = float(np.max(np.abs(a[k] - b[k])))
                        res.setdefault("maxabs_diff_vs_c", {})[f"{name}_{k}_{tag}"] = v
                        log(f"  max|{name} - C(f64)| {k}_{tag}: {v:.3g}")
        for k, v in diff.items():
            if not k.endswith("_scale"):
                log(f"  max|warp - jax| {k}: {v:.3g}  (max|jax| {diff[k + '_scale']:.3g})")
        # per-object worst qfrc_constraint difference, and the pin-load channel
        per = np.max(np.abs(s2["qfrc_constraint"] - t2["qfrc_constraint"]), axis=1)
        res["qfrc_constraint_diff_per_object"] = per.tolist()
        load_w = np.asarray(jax.vmap(plat.joint_load)(jnp.asarray(s2["qfrc_constraint"])))
        load_j = np.asarray(jax.vmap(plat.joint_load)(jnp.asarray(t2["qfrc_constraint"])))
        res["joint_load_warp"] = load_w.tolist()
        res["joint_load_jax"] = load_j.tolist()
        log(f"  joint_load warp {np.round(load_w, 5).tolist()}")
        log(f"  joint_load jax  {np.round(load_j, 5).tolist()}")
    _write(args, res)
    return 0


def _failed(res, e, tag=""):
    """A run that raised: its traceback printed, its error in ``res``."""
    traceback.print_exc()
    res["error"] = f"{type(e).__name__}: {str(e)[:2000]}"
    log(f"{tag}FAILED {res['error'][:600]}")


def _variants(plat, objs, ctrl, n, steps, budgets, args, res):
    """Warp only: each ``GRAPH_MODE[:nocond]`` of ``--variants`` on the same objects from the
    same start, one after the other in this process; each variant's states after S and 2S
    steps against the first variant's (Warp on a GPU is not run-to-run deterministic, so the
    first variant run twice gives the noise floor)."""
    import copy

    specs = [v.partition(":") for v in args.variants.split(",") if v]
    bad = [m + c + f for m, c, f in specs if f not in ("", "nocond")]
    if bad:
        raise SystemExit(f"--variants: {bad}: write GRAPH_MODE or GRAPH_MODE:nocond")
    out, ref = [], None
    for mode, _, flag in specs:
        spec = mode + (":" + flag if flag else "")
        a = copy.copy(args)
        a.graph_mode, a.no_graph_conditional = mode, flag == "nocond"
        row = dict(variant=spec)
        try:
            r, d1, d2 = run_warp(plat, objs, ctrl, n, steps, args.loop, budgets, a)
        except Exception as e:  # noqa: BLE001
            _failed(row, e, f"[{spec}] ")
        else:
            row.update(r)
            s1, s2 = state(d1), state(d2)
            row["finite"] = bool(all(np.all(np.isfinite(v)) for v in s2.values()))
            if ref is None:
                ref = (s1, s2)
            else:
                row["maxabs_diff_vs_first"] = {
                    f"{k}_{tag}": float(np.max(np.abs(x[k] - y[k])))
                    for tag, x, y in (("after_S", s1, ref[0]), ("after_2S", s2, ref[1]))
                    for k in x
                }
            log(f"[{spec}] n={n} S={steps}: {r['object_steps_per_s']:.4g} object-steps/s "
                f"({r['step_ms']:.3f} ms a step; first call {r['first_call_s']:.1f} s); "
                f"vs first {row.get('maxabs_diff_vs_first')}")  # fmt: skip
        out.append(row)
        res["variants"] = out
        _write(args, res)
    return 0


def _write(args, res):
    if args.out:
        os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
        with open(args.out, "w") as f:
            json.dump(res, f, indent=1)


if __name__ == "__main__":
    sys.exit(main())

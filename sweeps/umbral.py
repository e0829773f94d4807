"""Fig. 6: estimation error and map size as functions of the umbral U.

    python -m sweeps.umbral                       # analytic objects, CPU, ~1 min
    python -m sweeps.umbral --platform gripper --objects 4096 --seeds 3

The expensive part runs once: every object's initial samples, full learning
curve (needed if it turns out novel) and ground truth are simulated in
chunks, independent of U.  The cheap part then runs for all U values at once:
``jax.vmap(stiffjax.run_stream)`` over U, a ``lax.scan`` over the object
stream.  Each seed draws its own objects, noise and order (error bands).

Outputs in ``--out``: ``umbral.csv`` (one row per U and seed),
``config.json`` (options, versions, device), ``fig6.png`` (a: error % vs U
with the seed band and the sensor floor e_sensor; b: map size vs U),
``timing.json``, and in ``units/`` the ``.npz`` units a rerun resumes from.
"""

from __future__ import annotations

import argparse
import functools
import math
import os
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

import stiffjax as sj
from stiffjax.estimator import UMBRAL_NORMS
from stiffjax.sensor import sensor_floor

from . import common, rigs, sharding
from .stream_sweep import sweep_jit

DEFAULT_UMBRALS = "0,5,10,15,20,30,40,50,60,70,80,90,100,125,150,200,300,500"
CSV_COLUMNS = [
    "umbral_percent",
    "seed",
    "objects",
    "error_percent_median",
    "error_percent_mean",
    "error_percent_p95",
    "force_error_percent_median",
    "force_error_percent_p95",
    "force_unreached_fraction",
    "map_size",
    "novel_fraction",
    "dropped",
    "unpressed",
    "e_sensor_percent",
]
# Options that do not change the numbers (compared on resume without them).
TRAIN_KEY = 10_000  # the training presses' noise key: fold_in(PRNGKey(--seed), TRAIN_KEY)
NON_RESULT = {"out", "fresh", "no_progress", "devices", "plot", "u_batch"}


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m sweeps.umbral",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    common.add_options(
        p,
        "platform",
        "seed",
        "mode",
        "samples",
        "generator",
        "order",
        "noise",
        "resolution",
        "saturation",
        "max_force",
        "targets",
        "train",
        "families",
        "sensing",
        "impl",
        "train_engine",
        "rows",
        "points",
        "fresh",
        "no_progress",
        "plot",
        "strict",
    )
    p.add_argument(
        "--objects", type=int, default=512, help="unknown objects per seed (the stream length)"
    )
    p.add_argument(
        "--umbrals", default=DEFAULT_UMBRALS, help="U values in percent, comma-separated"
    )
    p.add_argument(
        "--seeds", type=int, default=3, help="independent object sets / orders (error band)"
    )
    p.add_argument("--out", default="results/fig6", help="output folder (resumes if it exists)")
    p.add_argument(
        "--norm",
        choices=UMBRAL_NORMS,
        default="training",
        help="what U = 100%% stands for (see stiffjax.umbral_unit)",
    )
    p.add_argument(
        "--chunk",
        type=int,
        default=0,
        help="objects per simulation chunk (0: chosen from the device and its free memory, "
        "recorded in config.json)",
    )
    p.add_argument(
        "--u-batch", type=int, default=6, help="U values per estimation call (0 = all at once)"
    )
    p.add_argument(
        "--devices",
        default="1",
        help="'1' (one device) or 'all' devices (sharded; several processes: see sweeps.sharding)",
    )
    return p


def _config(args) -> dict:
    return {k: v for k, v in sorted(vars(args).items()) if k not in NON_RESULT}


def _check_args(args):
    common.check_shared_options(args)
    if args.objects < 1 or args.seeds < 1:
        raise SystemExit("error: --objects and --seeds must be >= 1")
    if any(u < 0 for u in common.parse_floats(args.umbrals)):
        raise SystemExit("error: --umbrals must be >= 0")
    if args.u_batch < 0 or args.chunk < 0:
        raise SystemExit(
            "error: --u-batch and --chunk must be >= 0 (0 = all U at once / the platform's default)"
        )


def draw_objects(plat, args, seed_key):
    """One seed's unknown objects (in stream order) and their target ΔF_T (NumPy)."""
    k_obj, k_tgt = jax.random.split(seed_key)
    objs = plat.make_objects(k_obj, args.objects, tuple(args.families.split(",")))
    lo, hi = common.parse_floats(args.targets)
    targets = args.max_force * jax.random.uniform(k_tgt, (args.objects,), minval=lo, maxval=hi)
    # host copies: the sweep slices and indexes them per chunk (NumPy, no eager device ops)
    return jax.tree_util.tree_map(np.asarray, objs), np.asarray(targets)


def run(args) -> list[dict]:
    _check_args(args)
    sharding.init_distributed(args.devices)  # (JAX_COORDINATOR_ADDRESS set: before any JAX call)
    common.enable_compilation_cache()
    t_start = time.time()
    marks = [("start", t_start)]  # (phase, when it ended): timing.json's phases_s

    def mark(phase):
        marks.append((phase, time.time()))

    families = tuple(args.families.split(","))
    source = common.check_families(families, args.platform)
    engine = rigs.resolve_train_engine(args.train_engine, source, args.sensing, args.devices)
    args = argparse.Namespace(**{**vars(args), "train_engine": engine})
    # --train-engine c: the training presses start first, on MuJoCo C in a worker process,
    # and run while this one loads MJX, traces the press program and draws the objects
    pressing = _start_training(args, families) if engine == "c" else None
    try:
        return _run(args, t_start, marks, mark, families, pressing)
    finally:
        if pressing is not None:
            pressing.cancel()  # (a no-op once its curves are collected)


def _start_training(args, families, resumed=None):
    """The training presses on MuJoCo C (:func:`rigs.start_training_presses`), unless the run
    folder holds them already (``resumed``, default: its ``units/train.npz`` exists and not
    ``--fresh``; the training phase starts them itself if the folder's claim removed it)."""
    if resumed is None:
        resumed = not args.fresh and os.path.exists(os.path.join(args.out, "units", "train.npz"))
    if resumed:
        return None
    sensor = rigs.sensor_from(args.noise, args.resolution, args.saturation)
    key = jax.random.fold_in(jax.random.PRNGKey(args.seed), TRAIN_KEY)
    return rigs.start_training_presses(
        args.platform, families, args.train, args.max_force, args.points, sensor, key,
        args.sensing,
    )  # fmt: skip


def _run(args, t_start, marks, mark, families, pressing):
    # MJX: every press of the sweep (training objects, acquisition chunks,
    # reaches) runs as calls of one shape, so the press program is traced,
    # compiled (or loaded from the persistent cache) once.
    plat = rigs.load_rig(
        args.platform, tuple(args.families.split(",")), args.sensing, args.impl
    ).one_program()
    # the implementation --impl auto chose, in the run's config (a resume must use the same)
    args = argparse.Namespace(**{**vars(args), "impl": getattr(plat.sim, "impl", "jax")})
    mark("platform")
    umbrals = np.asarray(common.parse_floats(args.umbrals), np.float32)
    sensor = rigs.sensor_from(args.noise, args.resolution, args.saturation)
    show = not args.no_progress and sharding.is_writer()  # (one bar of a multi-process run)
    # (first: a folder of other options is refused before anything compiles)
    previous = None if args.fresh else common.recorded(args.out, _config(args), "chunk_chosen")
    folder = sharding.run_folder(  # (several processes: process 0's folder, see sharding)
        args.out,
        _config(args),
        extra={"versions": common.versions(), "argv": sys.argv},
        fresh=args.fresh,
    )
    if args.chunk:
        chunk, why = args.chunk, "--chunk"
    elif plat.sim is None:
        chunk, why = args.objects, "analytic: all objects"
    else:
        chunk, why = common.choose_chunk(plat.batch, args.objects, previous)
    # (a multi-process run's writer records it; the others hold no config.json)
    record = getattr(folder, "record", None) or getattr(
        getattr(folder, "folder", None), "record", None
    )
    if record:
        record(chunk_chosen=chunk, chunk_why=why)
    n_chunks = math.ceil(args.objects / chunk)
    if args.devices == "1":  # (a sharded sweep's programs take sharded arguments)
        # Cold, the press program's trace + compile is most of a GPU sweep's
        # wall time: trace it first (Python), then compile it and the later
        # programs in the background (XLA) while drawing the objects.  Not
        # when every press is already saved (a resumed sweep): a compile in
        # flight would only hold up the exit.
        presses = [
            "train",
            *(f"sim_s{s}_c{c}" for s in range(args.seeds) for c in range(n_chunks)),
            *(f"reach_s{s}" for s in range(args.seeds)),
        ]
        if not all(folder.has(u) for u in presses):
            plat.start_compile()
        for jitted, a, kw in ahead_specs(args, umbrals):
            common.compile_ahead(jitted, *a, **kw)
        if args.plot:
            common.in_background(common.import_pyplot)
    mark("program")
    base = jax.random.PRNGKey(args.seed)

    drawn = {}  # seed -> its objects and targets, drawn once

    def seed_objects(s):
        if s not in drawn:
            drawn[s] = draw_objects(plat, args, jax.random.fold_in(base, s))
        return drawn[s]

    for s in range(args.seeds):  # before the first press, which may still be compiling
        seed_objects(s)

    # Learning phase: training objects pressed on the same platform.  Physics objects on one
    # device: the contact points of every object the sweep has yet to press are searched in
    # the training presses' call (their slots' queue), so the few training presses run while
    # those searches fill the pool, and every later press finds its objects' points known.
    # Training presses on MuJoCo C (--train-engine c) need no such company: each acquisition
    # then searches its object's contact point in its own slot where sims.acquire chains (a
    # GPU's narrowing pool), else in a call of its own before the presses.
    together = plat.physics and args.devices == "1" and isinstance(folder, common.RunFolder)
    pending = _pending_objects(folder, args, n_chunks, chunk, seed_objects) if together else None

    def learn():
        tobj = plat.training_objects(args.train, families)
        on_c = pressing
        if args.train_engine == "c" and on_c is None:  # (started now: see _start_training)
            on_c = _start_training(args, families, resumed=False)
        cdF, cdt = plat.training_curves(
            tobj, args.max_force, args.points, sensor, jax.random.fold_in(base, TRAIN_KEY),
            strict=args.strict, contacts_for=None if on_c else pending, pressing=on_c,
        )  # fmt: skip
        return {"curves_dF": cdF, "curves_dtheta": cdt}

    mark("setup")
    if pending is not None and folder.has("train"):  # (a resumed sweep: the searches alone)
        plat.contact_points(pending)
        mark("contacts")
    tr = folder.unit("train", learn)
    # the checks learn_map makes on concrete curves (NumPy), without running it eagerly op by op
    sj.check_curves(tr["curves_dF"], tr["curves_dtheta"])
    tmap0 = rigs.learn_map(
        tr["curves_dF"], tr["curves_dtheta"], rows=args.rows, capacity=args.train + args.objects
    )
    policy = rigs.fit_position_policy(tr["curves_dF"], tr["curves_dtheta"], args.samples)
    # force-control levels (position control chooses its own displacements)
    levels = sj.force_levels(tmap0.row_dF[-1], args.samples) if args.mode == "force" else None

    mark("train")
    work = [(s, c) for s in range(args.seeds) for c in range(n_chunks)]
    t_sim = time.time()

    def sim_inputs(s, c):  # one chunk's objects, targets and sensor-noise key
        objs, targets = seed_objects(s)
        sl = slice(c * chunk, min((c + 1) * chunk, args.objects))
        k = jax.random.fold_in(jax.random.fold_in(jax.random.fold_in(base, s), 1), c)
        return jax.tree_util.tree_map(lambda x: x[sl], objs), targets[sl], k

    def sim_chunk_of(objs_c, targets_c, k):
        return plat.acquire(
            objs_c,
            targets_c,
            mode=args.mode,
            n=args.samples,
            policy=policy,
            levels=levels,
            max_force=args.max_force,
            points=args.points,
            sensor=sensor,
            key=k,
        )

    def sim_unit(s, c):  # (name, compute) of one chunk's simulation
        part, targets_c, k = sim_inputs(s, c)
        if args.devices != "1":  # split the chunk's objects over the (process's) devices
            return f"sim_s{s}_c{c}", lambda: sharding.sharded_map(
                lambda tree: sim_chunk_of(*tree, k), (part, targets_c), args.devices
            )
        return f"sim_s{s}_c{c}", lambda: sim_chunk_of(part, targets_c, k)

    if plat.physics and args.devices == "1" and isinstance(folder, common.RunFolder):
        _acquire_together(folder, work, sim_inputs, sim_chunk_of, plat.batch, show)

    # (several processes: each simulates its share of the chunks, see sharding.ProcessFolder)
    sims = sharding.units(
        folder,
        [sim_unit(s, c) for s, c in work],
        lambda it: common.progress(it, desc=f"simulate {args.platform}", enable=show),
    )
    sims_per_seed = [sims[s * n_chunks : (s + 1) * n_chunks] for s in range(args.seeds)]
    t_sim = time.time() - t_sim
    mark("simulate")

    # The cheap part: every seed's stream and a group of U values in one
    # call (vmap over U and seeds of the scan); groups give progress + resume.
    data = [
        {k: np.concatenate([u[k] for u in sims_per_seed[s]]) for k in sims_per_seed[s][0]}
        for s in range(args.seeds)
    ]
    # Objects the platform could not press through (MJX: unreachable, not
    # settled) never enter a stream; streams are cut to a common length so
    # the seeds stack.
    keep = min(int(np.sum(d["ok"])) for d in data)
    unpressed = [args.objects - int(np.sum(d["ok"])) for d in data]  # per seed, a CSV column
    if keep < args.objects:
        print(
            f"note: {args.objects - keep} object(s) per seed dropped (not pressed through)",
            file=sys.stderr,
        )
    for d in data:
        idx = np.flatnonzero(d["ok"])[:keep]
        d.update({k: v[idx] for k, v in d.items()})
        d["index"] = idx
    streams = sj.Stream(
        *(
            np.stack([d[k] for d in data])
            for k in ("samples_dF", "samples_dtheta", "curves_dF", "curves_dtheta", "target_dF")
        )
    )
    group = args.u_batch or len(umbrals)
    n_groups = math.ceil(len(umbrals) / group)
    t_est = time.time()
    parts = []
    for g in common.progress(
        range(n_groups), total=n_groups, desc=f"estimate ({len(umbrals)} U)", enable=show
    ):
        us = umbrals[g * group : (g + 1) * group]
        us_padded = np.concatenate(
            [us, np.repeat(us[-1:], group - len(us))]
        )  # one compile for all groups

        def est(us=us, us_padded=us_padded):
            out = _run_sweep(tmap0, streams, us_padded, args)
            return {
                "dtheta": out.dtheta,
                "novel": out.novel,
                "added": out.added,
                "map_size": out.map_size,
                "status": out.status,
                "dropped": out.tmap.dropped,
                "umbral": us_padded,
            }

        e = folder.unit(f"est_g{g}_of{n_groups}", est)
        parts.append({k: v[: len(us)] for k, v in e.items()})
    e_all = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}  # [U, S, ...]
    mark("estimate")

    def seed_out(s):  # seed s's objects in stream order, and their estimates
        objs, _ = seed_objects(s)
        objs = jax.tree_util.tree_map(lambda x: x[data[s]["index"]], objs)
        return objs, {k: v[:, s] for k, v in e_all.items() if k != "umbral"}

    def reach_unit(s):
        objs, e = seed_out(s)
        return f"reach_s{s}", lambda: {"force": plat.reach(objs, jnp.asarray(e["dtheta"]))}

    if plat.physics and args.devices == "1" and isinstance(folder, common.RunFolder):
        _reach_together(folder, plat, [s for s in range(args.seeds)], seed_out)

    # (several processes: each reaches its share of the seeds)
    reaches = sharding.units(folder, [reach_unit(s) for s in range(args.seeds)])
    mark("reach")
    if not sharding.is_writer():  # a multi-process run: process 0 writes and reports
        return []
    rows = []
    for s in range(args.seeds):
        e = seed_out(s)[1]
        rows += _stats(s, umbrals, e, reaches[s]["force"], data[s], tmap0, sensor, unpressed[s])
    t_est = time.time() - t_est
    common.atomic_csv(folder.path("umbral.csv"), rows, CSV_COLUMNS)
    if args.plot:
        plot_fig6(rows, folder.path("fig6.png"), args)
    wall = time.time() - t_start
    common.atomic_json(
        folder.path("timing.json"),
        {
            "wall_s": wall,
            "simulate_s": t_sim,
            "estimate_s": t_est,
            # seconds per phase: platform (its load: MuJoCo, MJX), program (the press
            # program traced, its compile started), setup (folder, small compiles, draws),
            # contacts (a resumed physics sweep's contact searches alone), train (the
            # training presses; physics, one device: with the acquisitions' contact
            # searches), simulate, estimate, reach
            "phases_s": {b[0]: b[1] - a[1] for a, b in zip(marks, marks[1:])},
            # --train-engine c: seconds from the worker's start to its imports, platform and
            # presses, and how long the training phase waited for it (sims.cworker)
            "train_worker_s": pressing.pending.timing if pressing is not None else None,
            "device": common.versions()["device_kind"],
        },
    )
    summary(rows, args, wall)
    return rows


def _pending_objects(folder, args, n_chunks, chunk, seed_objects):
    """The objects of every chunk not saved yet (physics, one device), or ``None``."""
    parts = []
    for s in range(args.seeds):
        for c in range(n_chunks):
            if not folder.has(f"sim_s{s}_c{c}"):
                sl = slice(c * chunk, min((c + 1) * chunk, args.objects))
                parts.append(
                    jax.tree_util.tree_map(lambda x: np.asarray(x)[sl], seed_objects(s)[0])
                )
    if not parts:
        return None
    return jax.tree_util.tree_map(lambda *xs: np.concatenate(xs), *parts)


def _acquire_together(folder, work, sim_inputs, sim_chunk_of, call_size, show):
    """Physics objects on one device: the chunks ``work`` not yet saved, acquired together
    while their objects fit one call of the press program (``call_size``), so its slot pool
    runs the seeds' objects as one queue instead of one tail per chunk.  Each object keeps
    its own chunk's sensor-noise key (:func:`sims.program.object_keys`), so every unit holds
    what acquiring it alone gives; each is saved as it would be alone."""
    from sims import program

    todo = [((s, c), sim_inputs(s, c)) for s, c in work if not folder.has(f"sim_s{s}_c{c}")]
    groups, size = [], 0
    for unit in todo:
        n = int(np.shape(unit[1][1])[0])
        if not groups or size + n > call_size:
            groups.append([])
            size = 0
        groups[-1].append(unit)
        size += n
    groups = [g for g in groups if len(g) > 1]
    for group in common.progress(groups, desc="simulate (chunks together)", enable=show):
        g, ins = [sc for sc, _ in group], [i for _, i in group]
        sizes = [int(np.shape(t)[0]) for _, t, _ in ins]
        objs = jax.tree_util.tree_map(lambda *xs: np.concatenate(xs), *[o for o, _, _ in ins])
        targets = np.concatenate([np.asarray(t) for _, t, _ in ins])
        keys = np.concatenate([program.object_keys(k, n) for (_, _, k), n in zip(ins, sizes)])
        out = sim_chunk_of(objs, targets, keys)
        edges = np.cumsum([0] + sizes)
        for (s, c), a, b in zip(g, edges[:-1], edges[1:]):
            part = {k: np.asarray(v)[a:b] for k, v in out.items()}
            folder.unit(f"sim_s{s}_c{c}", lambda part=part: part)


def _reach_together(folder, plat, seeds, seed_out):
    """Physics objects on one device: every seed's reaches not yet saved in one batched
    ``plat.reach`` (its distinct (object, Δθ) pairs in calls of the press program), each
    seed's forces saved as its own unit."""
    todo = [s for s in seeds if not folder.has(f"reach_s{s}")]
    if len(todo) < 2:
        return
    outs = [seed_out(s) for s in todo]
    sizes = [int(np.shape(e["dtheta"])[-1]) for _, e in outs]
    objs = jax.tree_util.tree_map(lambda *xs: np.concatenate(xs), *[o for o, _ in outs])
    dtheta = np.concatenate([np.asarray(e["dtheta"]) for _, e in outs], axis=-1)
    force = np.asarray(plat.reach(objs, dtheta))
    edges = np.cumsum([0] + sizes)
    for s, a, b in zip(todo, edges[:-1], edges[1:]):
        folder.unit(f"reach_s{s}", lambda part=force[..., a:b]: {"force": part})


def ahead_specs(args, umbrals):
    """``(jitted, args, kwargs)`` of the sweep's later programs, for the shapes
    they will have (``jax.ShapeDtypeStruct`` leaves), to compile ahead
    (:func:`sweeps.common.compile_ahead`).  The stream sweep's assume every
    object pressed through (the usual case; otherwise it compiles when called)."""

    def f32(*shape):
        return jax.ShapeDtypeStruct(shape, np.float32)

    curves = (f32(args.train, args.points),) * 2
    capacity = args.train + args.objects
    tmap = jax.eval_shape(
        functools.partial(sj.learn_map, rows=args.rows, capacity=capacity), *curves
    )
    s, k, n, p = args.seeds, args.objects, args.samples, args.points
    streams = sj.Stream(f32(s, k, n), f32(s, k, n), f32(s, k, p), f32(s, k, p), f32(s, k))
    one = sj.Stream(*(f32(*x.shape[1:]) for x in streams))
    group = args.u_batch or len(umbrals)
    return [
        (rigs.learn_map, curves, {"rows": args.rows, "capacity": capacity}),
        (rigs.fit_position_policy, (*curves, args.samples), {}),
        (sweep_jit, (tmap, streams, f32(group)), _estimator_kw(args)),
        (rigs.stream_columns, (tmap, one), {}),
    ]


def _run_sweep(tmap0, streams, umbrals, args):
    """StreamOut with leading axes [U, seeds] for stacked ``streams`` [seeds, ...]."""
    if args.devices != "1":
        return sharding.sharded_sweep(
            tmap0, streams, umbrals, devices=args.devices, **_estimator_kw(args)
        )
    return sweep_jit(tmap0, streams, jnp.asarray(umbrals), **_estimator_kw(args))


def _estimator_kw(args) -> dict:
    """The estimator's options of a sweep (order, norm, generator), as keywords."""
    return {"order": args.order, "norm": args.norm, "generator": args.generator}


def _stats(seed, umbrals, e, force, data, tmap0, sensor, unpressed=0):
    truth = data["truth"][None, :]
    err = np.abs(e["dtheta"] - truth) / truth * 100.0
    err = np.where(np.isfinite(err), err, np.inf)  # a flagged (NaN) estimate counts as a failure
    tgt = data["target_dF"][None, :]
    ferr = np.abs(np.asarray(force) - tgt) / tgt * 100.0
    # NaN: the platform could not hold that displacement (force limit): a
    # failure, counted as an infinite error so medians/percentiles include it
    unreached = ~np.isfinite(ferr)
    ferr = np.where(unreached, np.inf, ferr)
    # Predicted sensor floor: a force error of one sensor sigma moves Δθ_T by
    # sigma · dΔθ/dF (slope of the object's own curve at the target).
    cols = np.asarray(
        rigs.stream_columns(
            tmap0,
            sj.Stream(
                *(
                    data[k]
                    for k in (
                        "samples_dF",
                        "samples_dtheta",
                        "curves_dF",
                        "curves_dtheta",
                        "target_dF",
                    )
                )
            ),
        )
    )
    row_dF = np.asarray(
        tmap0.row_dF
    )  # host copy: float32 arithmetic as on the device, no eager ops
    step = float(row_dF[1] - row_dF[0])
    i = np.clip((data["target_dF"] / step).astype(int), 0, cols.shape[1] - 2)
    slope = (cols[np.arange(len(i)), i + 1] - cols[np.arange(len(i)), i]) / step
    e_sensor = float(np.median(float(sensor_floor(sensor)) * np.abs(slope) / data["truth"] * 100.0))
    rows = []
    for k, u in enumerate(umbrals):
        rows.append(
            {
                "umbral_percent": float(u),
                "seed": seed,
                "objects": int(truth.shape[1]),
                "error_percent_median": float(np.median(err[k])),
                "error_percent_mean": float(np.mean(err[k])),
                "error_percent_p95": common.error_percentile(err[k], 95),
                "force_error_percent_median": float(np.median(ferr[k])),
                "force_error_percent_p95": common.error_percentile(ferr[k], 95),
                "force_unreached_fraction": float(np.mean(unreached[k])),
                "map_size": int(e["map_size"][k, -1]),
                "novel_fraction": float(np.mean(e["novel"][k])),
                "dropped": int(np.asarray(e["dropped"]).reshape(-1)[k]),
                "unpressed": int(unpressed),
                "e_sensor_percent": e_sensor,
            }
        )
    return rows


def aggregate(rows, key):
    us = sorted({r["umbral_percent"] for r in rows})
    vals = [[r[key] for r in rows if r["umbral_percent"] == u] for u in us]
    return (
        np.array(us),
        np.array([np.mean(v) for v in vals]),
        np.array([np.min(v) for v in vals]),
        np.array([np.max(v) for v in vals]),
    )


def plot_fig6(rows, path, args):
    plt = common.import_pyplot()

    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.2))
    u, m, lo, hi = aggregate(rows, "error_percent_median")
    a.fill_between(u, lo, hi, alpha=0.25, color="C0", label=f"band over {args.seeds} seeds")
    a.plot(u, m, "o-", color="C0", label="median |Δθ error| (mean of seeds)")
    _, fm, _, _ = aggregate(rows, "force_error_percent_median")
    a.plot(u, fm, "s--", color="C2", ms=4, label="median force error at Δθ_T")
    es = np.mean([r["e_sensor_percent"] for r in rows])
    a.axhline(es, color="C3", ls=":", label=f"e_sensor (sensor σ={args.noise} N)")
    a.set_xlabel("umbral U (% of the gap between consecutive learned curves)")
    a.set_ylabel("estimation error (%)")
    a.set_title("(a) Error vs U")
    a.legend(fontsize=8)
    a.grid(alpha=0.3)
    u, m, lo, hi = aggregate(rows, "map_size")
    b.fill_between(u, lo, hi, alpha=0.25, color="C1")
    b.plot(u, m, "o-", color="C1", label="columns after the stream")
    b.axhline(args.train, color="k", ls=":", label=f"training objects ({args.train})")
    b.set_xlabel("umbral U (%)")
    b.set_ylabel("map size (learned curves)")
    b.set_title("(b) Topographic map dimension vs U")
    lost = max(int(r.get("unpressed", 0)) for r in rows)
    if lost:  # objects the platform could not press through never enter the stream
        b.plot([], [], " ", label=f"{lost} object(s) per seed not pressed through (left out)")
    b.legend(fontsize=8)
    b.grid(alpha=0.3)
    fig.suptitle(
        f"Fig. 6 — {args.platform}, {args.objects} objects × {args.seeds} seeds, "
        f"{args.mode} control, {args.samples} samples"
    )
    fig.tight_layout()
    common.save_png(fig, path)


def summary(rows, args, wall):
    cols = [
        "umbral_percent",
        "error_percent_median",
        "error_percent_p95",
        "force_error_percent_median",
        "map_size",
        "novel_fraction",
    ]
    u, em, _, _ = aggregate(rows, "error_percent_median")
    _, ep, _, _ = aggregate(rows, "error_percent_p95")
    _, fe, _, _ = aggregate(rows, "force_error_percent_median")
    _, ms, _, _ = aggregate(rows, "map_size")
    _, nf, _, _ = aggregate(rows, "novel_fraction")
    table = [dict(zip(cols, vals)) for vals in zip(u, em, ep, fe, ms, nf)]
    common.print_table(
        table,
        cols,
        title=f"Fig. 6 sweep ({args.platform}, {args.objects} objects, "
        f"mean of {args.seeds} seeds) in {wall:.1f} s -> {args.out}",
    )


def main(argv=None):
    args = build_parser().parse_args(argv)
    with sharding.fail_fast():  # (one process of several: an error ends it at once)
        common.run_cli(run, args)


if __name__ == "__main__":
    main()
    common.exit_now()  # (results written: no teardown of the accelerator runtime)

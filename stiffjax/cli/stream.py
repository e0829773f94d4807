"""``stiffjax stream MAP LOG --umbral U[,U...]``: the actuation phase on a log, in time order.

Each object is estimated from its samples with the map as it stands; a
novel one (DP > U) that the robot pressed through is learned, its press a
new column, before the next object (the paper's loop).  Objects with
samples only are estimated and never learned.  This is
:func:`stiffjax.run_stream` step by step (one object at a time inside one
``lax.scan``, so an object without a press can skip the learning), for all
U values at once (``vmap``): with a press for every object the results are
``run_stream``'s own.

Several U values give a small Fig. 6 of the log (``--fig6 DIR``): the
estimate's error against each object's own measured press at the target,
and the map's size, per U.
"""

from __future__ import annotations

import os

import numpy as np

from . import bags, inputs, mapfile, options, provenance, report, uncertainty
from .errors import CliError, library_errors, warn
from .estimate import check_targets, warn_below_floor
from .readings import dtheta_at, press_grid

USAGE = "stiffjax stream MAP.npz LOG.csv --umbral U"


def add_parser(sub) -> None:
    s = sub.add_parser(
        "stream",
        help="estimate a log's objects in order, learning the novel ones (LOG.csv or a bag)",
        description="The actuation phase on a log in time order: each object is estimated "
        "with the map as it stands; a novel one (DP > U) with a full press is added to the map "
        "before the next.",
    )
    s.add_argument("map", metavar="MAP", help="the map to start from (.npz)")
    s.add_argument(
        "log",
        metavar="INPUT",
        help="LOG.csv (object,kind,dF,dtheta[,force]; kind sample or press) or a bag",
    )
    s.add_argument(
        "--umbral",
        default="10",
        metavar="U[,U...]",
        help="U in percent, or several comma-separated for a Fig. 6 (default 10)",
    )
    options.add_estimator(s)
    options.add_noise(s)
    options.add_units(s)
    s.add_argument(
        "--points",
        type=int,
        default=0,
        help="readings per press after resampling (as `stiffjax learn`; default the longest "
        "press's)",
    )
    s.add_argument("--json", action="store_true", help="print JSON instead of CSV")
    s.add_argument(
        "--out", default=None, metavar="FILE", help="write the per-object results to FILE"
    )
    s.add_argument(
        "--out-map",
        default=None,
        metavar="FILE",
        help="write the grown map to FILE (one --umbral value)",
    )
    s.add_argument(
        "--fig6",
        default=None,
        metavar="DIR",
        help="write DIR/fig6.csv and DIR/fig6.png: error and map size per U",
    )
    options.add_bag(s, contact_force=False, samples=True)


def check_flags(args, pre: bool = False) -> tuple[float, list[float]]:
    """Flag values -> (noise std, U values); ``pre``: as given, before any file is read and
    the map's reading settings are applied (:func:`options.check_bag`)."""
    options.check_estimator(args)
    umbrals = []
    for text in args.umbral.split(","):
        try:
            u = float(text)
        except ValueError:
            raise CliError(
                f"--umbral {args.umbral}: {text.strip()!r} is not a number; give U in percent, "
                "or several separated by commas (0,10,100)."
            ) from None
        umbrals.append(options.check_umbral(u))
    if args.out_map and len(umbrals) > 1:
        raise CliError(
            f"--out-map writes one grown map: give one --umbral value, not {args.umbral}."
        )
    options.check_order(args)
    options.check_points(args)
    noise = options.check_noise(args)
    options.check_bag(args, args.log, bags.is_bag(args.log), noise, pre=pre)
    options.check_bag_target(args, args.log, bags.is_bag(args.log))
    return noise, umbrals


def run(args) -> int:
    import jax
    import jax.numpy as jnp

    check_flags(args, pre=True)
    prov = provenance.defaults(args, args.map, bags.is_bag(args.log))
    noise, umbrals = check_flags(args)
    # --out-map: the map is read, grown and written under the written map's lock
    lock = mapfile.locked(args.out_map, "--out-map") if args.out_map else _nolock()
    with lock:
        tmap, labels = mapfile.read(args.map, USAGE)
        for u in umbrals:
            warn_below_floor(args, prov, u)
        path = args.log
        refused = []
        objs = inputs.stream_objects(path, args, noise, tmap, args.map, refused)
        if not objs:
            raise CliError(f"{path}: no object to stream: every press was refused (above).")
        targets, objs = check_stream(args, tmap, labels, objs)
        stream, learnable = as_stream(objs, targets, args.points)
        with library_errors(f"{path}: "):
            final, steps = options.jitted(grow_over_umbrals, **options.estimator_options(args))(
                tmap, stream, jnp.asarray(learnable), jnp.asarray(umbrals, jnp.float32)
            )
        final, steps = jax.device_get((final, steps))
        stds = [
            stream_std(
                args,
                jax.tree_util.tree_map(lambda x: x[u_i], final),
                objs,
                targets,
                steps,
                u_i,
                noise,
            )
            for u_i in range(len(umbrals))
        ]
        rows, figure = tables(objs, targets, umbrals, steps, final, refused, stds)
        if args.out_map:
            added = [o.samples.label for o, a in zip(objs, steps.added[0]) if a]
            one = jax.tree_util.tree_map(lambda x: x[0], final)
            mapfile.write(args.out_map, one, labels + added, "--out-map", prov)
    if args.fig6:
        report.write(
            os.path.join(args.fig6, "fig6.csv"), report.fig6_csv(figure).encode(), "--fig6"
        )
        name = os.path.basename(os.path.normpath(path))
        report.fig6_png(
            figure,
            os.path.join(args.fig6, "fig6.png"),
            f"Fig. 6 of {name}: {len(objs)} objects, map of {int(tmap.size)} columns",
            int(tmap.size),
        )
    report.emit(args.out, report.stream(rows, args.json))
    if args.out is not None:  # stdout is free: say what happened per U
        print(report.fig6_summary(figure), end="")
    return 0


class _nolock:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


def check_stream(args, tmap, labels, objs):
    """Equal sample counts, the estimate's checks, and (with --out-map) no press learned of
    an object the map has already (skipped with a warning, ``--strict``: refused) -> the
    targets ΔF_T and the objects."""
    samples = [o.samples for o in objs]
    n = len(samples[0].dF)
    for s in samples:
        if len(s.dF) != n:
            raise CliError(
                f"{args.log}: {s.at[0]}: object {s.label!r} has {len(s.dF)} samples, the first "
                f"object {samples[0].label!r} {n}: a stream estimates every object from the same "
                "number of samples."
            )
    targets = check_targets(args, tmap, samples, args.log)
    if args.out_map:
        known = {label: j for j, label in enumerate(labels) if label}
        for k, o in enumerate(objs):
            if o.press is not None and o.samples.label in known:
                why = (
                    f"object {o.samples.label!r} is already column {known[o.samples.label]} of "
                    f"{args.map}: rename it, or drop its press (a column is learned once)"
                )
                if args.strict:
                    raise CliError(f"{args.log}: {o.press.at[0]}: {why}.")
                warn(f"{args.log}: {o.press.at[0]}: {why} (not learned; --strict stops instead).")
                objs[k] = o._replace(press=None, learn_refused=why, extended_dF=0.0)
    return targets, objs


def as_stream(objs, targets, points: int):
    """The objects as a :class:`stiffjax.Stream` (presses resampled as ``learn`` does) and
    the mask of those with a press.  An object without one gets a stand-in press, never
    learned (the stream's arrays have one shape)."""
    import stiffjax as sj

    learnable = np.array([o.press is not None for o in objs])
    full = [o.press for o in objs if o.press is not None]
    points = points or max([len(p.dF) for p in full], default=2)
    curves = np.zeros((len(objs), 2, points))
    curves[:, :] = np.linspace(0.0, 1.0, points)
    if full:
        curves[learnable] = np.stack(press_grid(full, points), axis=1)
    stream = sj.Stream(
        samples_dF=np.stack([o.samples.dF for o in objs]),
        samples_dtheta=np.stack([o.samples.dtheta for o in objs]),
        curves_dF=curves[:, 0],
        curves_dtheta=curves[:, 1],
        target_dF=np.asarray(targets),
    )
    return stream, learnable


def grow(tmap, stream, learnable, umbral, **opts):
    """The paper's loop over a stream for one U: ``(final map, per-object steps)``.

    Object k is estimated with the map as it stands; if ``learnable[k]`` it
    is a one-object :func:`stiffjax.run_stream` step (a novel object is
    added), else a :func:`stiffjax.estimate_batch` call (never added).
    ``learnable`` is the same for every U, so under the U ``vmap`` the
    ``lax.cond`` stays a branch.
    """
    import jax
    import jax.numpy as jnp

    import stiffjax as sj

    columns = sj.stream_columns(tmap, stream)

    def step(tm, x):
        s_dF, s_dt, c_dF, c_dt, t_dF, col, ok = x
        one = sj.Stream(s_dF[None], s_dt[None], c_dF[None], c_dt[None], t_dF[None])

        def learn(tm):
            out = sj.run_stream(tm, one, umbral, columns=col[None], **opts)
            return out.tmap, sj.StreamOut(*(a[0] for a in out[:-1]), tmap=None)

        def keep(tm):
            e = sj.estimate_batch(
                tm, one.samples_dF, one.samples_dtheta, one.target_dF, umbral, **opts
            )
            return tm, sj.StreamOut(
                dtheta=e.dtheta[0],
                dp=e.dp[0],
                column=e.column[0],
                novel=e.novel[0],
                added=jnp.zeros((), bool),
                map_size=tm.size,
                status=e.status[0],
                tmap=None,
            )

        return jax.lax.cond(ok, learn, keep, tm)

    return jax.lax.scan(step, tmap, (*stream, columns, learnable))


def grow_over_umbrals(tmap, stream, learnable, umbrals, **opts):
    """:func:`grow` for every U (``vmap``): maps and steps get a leading U axis."""
    import jax

    return jax.vmap(lambda u: grow(tmap, stream, learnable, u, **opts))(umbrals)


def stream_std(args, tmap, objs, targets, steps, u_i: int, noise: float) -> np.ndarray:
    """Each object's ``dtheta_std`` at U number ``u_i`` (:mod:`stiffjax.cli.uncertainty`):
    its column read in ``tmap``, the map the stream ends with (columns are only appended, so
    every column an object was estimated from is there as it was)."""
    return uncertainty.dtheta_std(
        tmap,
        [o.samples.dF for o in objs],
        [o.samples.dtheta for o in objs],
        targets,
        steps.column[u_i],
        noise,
        [uncertainty.contact_std(o.samples) for o in objs],
        order=args.order,
        generator=args.generator,
    )


def tables(objs, targets, umbrals, steps, final, refused=(), stds=None):
    """Per-object rows (object-major within each U, a refused press's row after the
    objects) and the Fig. 6 rows; ``stds[u][k]`` object k's ``dtheta_std`` at U number u."""
    rows, figure = [], []
    measured = [None if o.record is None else dtheta_at(o.record, t) for o, t in zip(objs, targets)]
    for u_i, u in enumerate(umbrals):
        errors = []
        for k, o in enumerate(objs):
            status = report.checked_status(
                steps.status[u_i, k], steps.dtheta[u_i, k], steps.dp[u_i, k]
            )
            d = report.finite(steps.dtheta[u_i, k])
            m = measured[k]
            err = None if m is None or m <= 0 or d is None else abs(d - m) / m * 100.0
            if err is not None:
                errors.append(err)
            novel, learned = bool(steps.novel[u_i, k]), bool(steps.added[u_i, k])
            rows.append(
                {
                    "object": o.samples.label,
                    "umbral": u,
                    "target_dF": float(targets[k]),
                    "dtheta": d,
                    "dp": report.finite(steps.dp[u_i, k]),
                    "column": int(steps.column[u_i, k]),
                    "novel": novel,
                    "pressed": o.record is not None or bool(o.learn_refused),
                    "learned": learned,
                    "learn_refused": learn_refused(o, novel, learned, status),
                    "extended_dF": o.extended_dF if o.press is not None else None,
                    "map_size": int(steps.map_size[u_i, k]),
                    "status": status,
                    "flags": report.flags(status),
                    "measured_dtheta": m,
                    "error_percent": err,
                    **report.contact(o.samples.press or o.record, d),
                    "dtheta_std": None
                    if stds is None or d is None
                    else report.finite(stds[u_i][k]),
                }
            )
        for r in refused:
            rows.append(
                {c: None for c in report.STREAM_COLUMNS}
                | {"object": r.label, "umbral": u, "pressed": True, "learned": False}
                | {"learn_refused": f"press refused: {r.reason}"}
            )
        e = np.asarray(errors)
        figure.append(
            {
                "umbral_percent": u,
                "objects": len(objs),
                "novel": int(np.sum(steps.novel[u_i])),
                "learned": int(np.sum(steps.added[u_i])),
                "map_size": int(final.size[u_i]),
                "dropped": int(final.dropped[u_i]),
                "measured": len(errors),
                "error_percent_median": float(np.median(e)) if len(e) else None,
                "error_percent_p95": float(np.percentile(e, 95)) if len(e) else None,
                "error_percent_max": float(np.max(e)) if len(e) else None,
            }
        )
    return rows, figure


def learn_refused(o, novel: bool, learned: bool, status: int) -> str:
    """Why a pressed object was not learned ("" when learned, or never pressed)."""
    from ..status import Status

    if learned or (o.record is None and not o.learn_refused):
        return ""
    if o.learn_refused:
        return o.learn_refused
    if status & Status.CAPACITY_FULL:
        return "map full"
    if not novel:
        return "not novel (DP <= U)"
    return "not learned"

"""``stiffjax estimate MAP INPUT``: the displacement for a target force, per object.

INPUT is a samples.csv (one object, or an ``object`` column for many) or a
bag (one object per press, sampled at ``--samples`` force levels).  One
object and many go through the same checks; many objects with equal sample
counts are estimated by one jitted :func:`stiffjax.estimate_batch` call.
"""

from __future__ import annotations

import numpy as np

from . import bags, inputs, mapfile, noise_dp, options, provenance, report, uncertainty
from .errors import CliError, library_errors, warn
from .tables import read_table

USAGE = "stiffjax estimate MAP.npz SAMPLES.csv"


def add_parser(sub) -> None:
    b = sub.add_parser(
        "estimate",
        help="estimate the displacement for a target force (samples.csv or a bag)",
        description="Estimate the joint displacement dtheta_T that gives the target force, "
        "from each object's initial samples and the map; say which objects are novel (DP > U).",
    )
    b.add_argument("map", metavar="MAP", help="the map (.npz from `stiffjax learn`)")
    b.add_argument(
        "samples",
        metavar="INPUT",
        help="samples.csv (dF,dtheta; or object,dF,dtheta[,force]) or a bag",
    )
    options.add_estimator(b)
    b.add_argument("--umbral", type=float, default=10.0, help="U in percent (default 10)")
    b.add_argument(
        "--dp",
        choices=noise_dp.CHOICES,
        default="eq3",
        help="how DP (novelty) is read: eq3 (default; Eqs. 3-4 as the paper writes them) or "
        "noise-aware (each sample's distance to the column less 3 sigma of the Δθ noise of the "
        "sample and the column, sigma = --noise through the column's slope and the contact "
        "point's error, then Eq. 3; see stiffjax.cli.noise_dp)",
    )
    options.add_noise(b)
    options.add_units(b)
    b.add_argument("--json", action="store_true", help="print JSON instead of text/CSV")
    b.add_argument(
        "--out",
        default=None,
        metavar="FILE",
        help="write the result to FILE (atomically) instead of stdout",
    )
    options.add_bag(b, contact_force=False, samples=True)


def check_flags(args, pre: bool = False) -> float:
    """Flag values, named as flags -> the noise std; ``pre``: as given, before any file is read
    and the map's reading settings are applied (:func:`options.check_bag`)."""
    options.check_estimator(args)
    options.check_umbral(args.umbral)
    options.check_order(args)
    noise = options.check_noise(args)
    options.check_bag(args, args.samples, bags.is_bag(args.samples), noise, pre=pre)
    options.check_bag_target(args, args.samples, bags.is_bag(args.samples))
    return noise


def run(args) -> int:
    import stiffjax as sj

    check_flags(args, pre=True)
    prov = provenance.defaults(args, args.map, bags.is_bag(args.samples))
    noise = check_flags(args)
    tmap, _ = mapfile.read(args.map, USAGE)
    warn_below_floor(args, prov, args.umbral)
    path = args.samples
    refused = []
    if bags.is_bag(path):
        objs = inputs.bag_samples(path, args, noise, tmap, refused)
        if not objs:
            raise CliError(f"{path}: no press to estimate: every press was refused (above).")
    else:
        rows = read_table(path, ["dF", "dtheta"])
        if "object" in rows[0]:
            inputs.check_force_source(path, rows, args.force)
        else:
            if args.force is None:
                also = " (a force column needs an object column too)" if "force" in rows[0] else ""
                raise CliError(
                    f"--force is required for {path}: the desired grasp force F_T [N]; or give "
                    f"the file object and force columns, a target per object{also}."
                )
            if "force" in rows[0]:  # one object: --force is its target; say the column is not read
                warn(
                    f"{path}: its force column is ignored without an object column; "
                    f"--force {args.force:g} is the target."
                )
        objs = inputs.csv_samples(path, rows, noise, args.force, options.contact_force(args))
    targets = check_targets(args, tmap, objs, path)
    if objs[0].label is None:
        one = objs[0]
        with library_errors(f"{path}: "):
            e = sj.estimate(
                tmap,
                one.dF,
                one.dtheta,
                targets[0],
                args.umbral,
                extrapolate=args.extrapolate,
                **options.estimator_options(args),
            )
        rec = report.record(e, args.umbral, targets[0])
        (rec,) = with_std([rec], objs, targets, tmap, noise, args)
        if args.dp == "noise-aware":
            rec = noise_dp.reread(rec, tmap, one, noise)
        report.emit(args.out, report.one_object(rec, args.json))
        return 0
    results = with_std(estimate_groups(args, tmap, objs, targets), objs, targets, tmap, noise, args)
    if args.dp == "noise-aware":
        results = [noise_dp.reread(r, tmap, s, noise) for r, s in zip(results, objs)]
    results += [{"refused": r.reason} for r in refused]  # after the estimated presses
    labels = [s.label for s in objs] + [r.label for r in refused]
    report.emit(args.out, report.objects(labels, results, args.json))
    return 0


def with_std(results, objs, targets, tmap, noise: float, args) -> list:
    """The records with ``dtheta_std`` (:mod:`stiffjax.cli.uncertainty`), one call per sample
    count; a record without a finite Δθ_T keeps None."""
    by_count = {}
    for i, (r, s) in enumerate(zip(results, objs)):
        if r.get("dtheta") is not None:
            by_count.setdefault(len(s.dF), []).append(i)
    out = list(results)
    for idx in by_count.values():
        std = uncertainty.dtheta_std(
            tmap,
            [objs[i].dF for i in idx],
            [objs[i].dtheta for i in idx],
            [targets[i] for i in idx],
            [results[i]["column"] for i in idx],
            noise,
            [uncertainty.contact_std(objs[i]) for i in idx],
            order=args.order,
            generator=args.generator,
        )
        for i, v in zip(idx, std):
            out[i] = {**results[i], "dtheta_std": report.finite(v)}
    return out


def warn_below_floor(args, prov, umbral: float) -> None:
    """Warn when U is below the DP noise floor ``stiffjax learn`` measured for the map (in
    the unit of the default norm): there, re-read training objects are novel."""
    if not prov or prov.get("dp_noise_floor_percent") is None or args.norm != "training":
        return
    floor_u = float(prov["dp_noise_floor_percent"])
    if 0 < umbral < floor_u:  # (U = 0: every object novel, as asked)
        warn(
            f"--umbral {umbral:g} is below {args.map}'s DP noise floor {floor_u:.3g} % (a "
            "re-read training object reaches that DP): objects will be novel on noise; "
            f"use --umbral >= {prov.get('suggested_umbral_percent'):g} (see stiffjax info)."
        )


def check_targets(args, tmap, objs, path: str) -> list[float]:
    """Each object's sample count against --order, target and samples against the learned
    range (unless --extrapolate); errors name the object's first row -> the targets ΔF_T."""
    top = float(tmap.row_dF[-1])
    targets = []
    for s in objs:
        one = s.label is None
        where = path if one else f"{path}: {s.at[0]}: object {s.label!r}"
        if args.order > len(s.dF):
            raise CliError(
                f"{where}: --order {args.order} needs >= {args.order} samples, "
                f"{'the file' if one else 'the object'} has {len(s.dF)}: lower --order "
                "(2 = a straight line) or take more samples."
            )
        force = args.force if s.force is None else s.force
        # the same target for all: the flag's message; else the object's row
        what = f"--force {args.force:g}" if s.force is None else f"{where}: force {force:g}"
        target = force - options.contact_force(args)
        check_target(args, what, target, tmap)
        if s.dF.max() > top and not args.extrapolate:
            k = int(np.argmax(s.dF))
            raise CliError(
                f"{path}: {s.at[k]}: " + ("" if one else f"object {s.label!r}: ") + f"a sample's "
                f"dF {s.dF.max():.4g} is above the learned range 0..{top:.4g} of {args.map}: "
                "learn curves over a wider force range or pass --extrapolate."
            )
        targets.append(target)
    return targets


def check_target(args, what: str, target: float, tmap) -> None:
    """Refuse a target ΔF above the map's learned range unless --extrapolate, naming ``what``
    set it (the library would name its keyword ``target_dF`` and the samples file)."""
    top = float(tmap.row_dF[-1])
    if target > top and not args.extrapolate:
        raise CliError(
            f"{what}: the target dF = F_T - F_0 = {target:.4g} is above the learned range "
            f"0..{top:.4g} of {args.map}: learn curves up to that force or pass --extrapolate."
        )


def batch_fn(**static):
    """:func:`stiffjax.estimate_batch` with the ``static`` keywords bound, jitted once per
    process (eager, its vmap compiles op by op: ~10x slower).

    Under jit the library checks shapes only: :func:`check_targets` has
    checked the values (finite, >= 0, in range unless ``--extrapolate``).
    """
    import stiffjax as sj

    return options.jitted(sj.estimate_batch, **static)  # keyed by the function: a test may wrap it


def estimate_groups(args, tmap, objs, targets) -> list:
    """Many objects -> their records in input order; one call per sample count."""
    import jax

    by_count = {}
    for i, s in enumerate(objs):
        by_count.setdefault(len(s.dF), []).append(i)
    results = [None] * len(objs)
    for n, idx in by_count.items():
        with library_errors(f"{args.samples}: the objects with {n} samples: "):
            e = batch_fn(extrapolate=args.extrapolate, **options.estimator_options(args))(
                tmap,
                np.stack([objs[i].dF for i in idx]),
                np.stack([objs[i].dtheta for i in idx]),
                np.array([targets[i] for i in idx]),
                args.umbral,
            )
        e = jax.device_get(e)
        for k, i in enumerate(idx):
            one = jax.tree_util.tree_map(lambda x: x[k], e)
            results[i] = report.record(one, args.umbral, targets[i], objs[i].press)
    return results

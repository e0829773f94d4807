"""``stiffjax learn INPUT --out MAP``: a map from training presses (curves.csv or a bag)."""

from __future__ import annotations

import json

import numpy as np

from . import bags, floor, mapfile, options, press, provenance
from .errors import CliError, library_errors, warn
from .readings import press_grid

# a press whose top force is below this fraction of the median top force cuts the map's range
SHORT_PRESS = 0.9


def add_parser(sub) -> None:
    a = sub.add_parser(
        "learn",
        help="learn a map from training presses (curves.csv or a ROS 2 bag)",
        description="Learn a topographic map from full presses of training objects, one "
        "column per object.",
    )
    a.add_argument("curves", metavar="INPUT", help="curves.csv (object,dF,dtheta) or a bag")
    a.add_argument("--out", required=True, help="map file to write (.npz)")
    a.add_argument(
        "--rows", type=int, default=64, help="dF rows of the map, 0..dF-max (default 64)"
    )
    a.add_argument(
        "--capacity",
        type=int,
        default=0,
        help="max columns, room for `stiffjax add`/`stream` to grow (default max(4 x objects, 64))",
    )
    a.add_argument(
        "--points",
        type=int,
        default=0,
        help="readings per press after resampling (uniform in dtheta; default the longest press's)",
    )
    a.add_argument(
        "--dF-max",
        dest="dF_max",
        type=float,
        default=None,
        help="top of the row grid (default the smallest top force of the presses)",
    )
    a.add_argument(
        "--dtheta-unit",
        default=None,
        metavar="UNIT",
        help="the joint's unit (mm, rad, ...), stored with the map (see `stiffjax info`)",
    )
    a.add_argument(
        "--force-unit",
        default=None,
        metavar="UNIT",
        help="the force's unit, stored with the map (default N; --noise and --contact-force are "
        "in it)",
    )
    options.add_noise(a)
    a.add_argument("--json", action="store_true", help="print the summary as JSON")
    options.add_bag(a, contact_force=True, samples=False)


def check_flags(args) -> float:
    """Flag values, before any file is read -> the noise std."""
    if args.rows < 2:
        raise CliError(f"--rows must be >= 2 (the map's dF rows), got {args.rows}.")
    if args.capacity < 0:
        raise CliError(f"--capacity must be >= 0 (0 = max(4 x objects, 64)), got {args.capacity}.")
    options.check_points(args)
    if args.dF_max is not None and not (np.isfinite(args.dF_max) and args.dF_max > 0):
        raise CliError(
            f"--dF-max must be a positive, finite force increment [N], got {args.dF_max}."
        )
    noise = options.check_noise(args)
    options.check_bag(args, args.curves, bags.is_bag(args.curves), noise, contact_bag_only=True)
    return noise


def run(args) -> int:
    import stiffjax as sj

    noise = check_flags(args)
    bag = bags.is_bag(args.curves)
    src = press.source(args, args.curves, noise, bag)
    pressed = press.presses(src)
    found, skipped = pressed.presses, pressed.refused
    if len(found) < 2:
        raise CliError(
            f"{args.curves}: found {len(found)} object(s); a map needs >= 2 training objects."
        )
    labels = [p.label for p in found]
    if args.capacity and args.capacity < len(found):
        raise CliError(
            f"--capacity {args.capacity} is below the {len(found)} objects in {args.curves}: "
            "raise it, or leave it out for max(4 x objects, 64)."
        )
    points = args.points or max(len(p.dF) for p in found)
    dF, dt = press_grid(found, points)
    capacity = args.capacity or max(4 * len(found), 64)
    with library_errors(f"{args.curves}: "):
        sj.check_curves(dF, dt)  # the value checks a jitted learn_map skips (flags: checked)
        learn = options.jitted(sj.learn_map, rows=args.rows, capacity=capacity)
        tmap = learn(dF, dt, dF_max=args.dF_max)
    dp_floor = floor.noise_floor(tmap, found, noise)
    prov = provenance.record(args, tmap, args.curves, bag, dp_floor)
    with mapfile.locked(args.out, "--out"):
        mapfile.write(args.out, tmap, labels, "--out", prov)
    tops = [float(p.dF[-1]) for p in found]
    if args.dF_max is None:  # the range is the smallest top force: say which press set it
        warn_short_presses(args.curves, labels, tops, float(tmap.row_dF[-1]))
    else:  # rows above a press's top are its curve extrapolated, not measured
        warn_extrapolated(args.curves, labels, tops, args.dF_max)
    info = {
        "map": args.out,
        "objects": labels,
        "rows": args.rows,
        "capacity": capacity,
        "dF_max": float(tmap.row_dF[-1]),
        "umbral_unit": float(tmap.gap),
        **dp_floor,
        "skipped": [r._asdict() for r in skipped],
    }
    if bag:
        info["contacts"] = [contact_record(p) for p in found]
    if args.json:
        print(json.dumps(info))
        return 0
    print(
        f"learned {len(labels)} objects over dF 0..{info['dF_max']:.4g} into {args.out} "
        f"({args.rows} rows, capacity {capacity})"
    )
    print(
        f"DP noise floor {dp_floor['dp_noise_floor_percent']:.3g} % of U's unit (re-read "
        f"training presses); suggested --umbral >= {dp_floor['suggested_umbral_percent']:g}"
    )
    for r in skipped:
        print(f"skipped {r.label}: {r.reason}")
    return 0


def contact_record(p) -> dict:
    """A bag press's contact point: the joint's position θ0, its standard error, direction."""
    return {
        "object": p.label,
        "theta0": p.theta0,
        "theta0_std": p.theta0_std,
        "direction": p.direction,
    }


def warn_short_presses(path, labels, tops, top):
    """Warn when presses stopping well short of the others cut the whole map's force range."""
    median = float(np.median(tops))
    short = [(label, t) for label, t in zip(labels, tops) if t < SHORT_PRESS * median]
    if not short:
        return
    names = ", ".join(f"{label!r} (top dF {t:.4g})" for label, t in short)
    warn(
        f"{path}: object{'s' if len(short) > 1 else ''} {names} stopped below "
        f"{SHORT_PRESS * 100:g} % of the median top force {median:.4g}: the map only covers dF "
        f"0..{top:.4g} (targets above are refused); press it through the full range or drop it "
        "from the file."
    )


def warn_extrapolated(path, labels, tops, dF_max):
    """Warn when --dF-max is above presses' top force: their columns are extrapolated there."""
    short = [(label, t) for label, t in zip(labels, tops) if t < dF_max]
    if not short:
        return
    names = ", ".join(f"{label!r} (top dF {t:.4g})" for label, t in short[:5]) + (
        ", ..." if len(short) > 5 else ""
    )
    warn(
        f"{path}: --dF-max {dF_max:g} is above the top force of {len(short)} "
        f"object{'s' if len(short) > 1 else ''}: {names}; their columns above it are "
        "extrapolated, not measured. Press them through the full range, or lower --dF-max."
    )

"""``stiffjax add MAP INPUT``: learn novel objects, their full presses becoming new columns.

All or nothing: every press is checked (a loading press covering the map's
force range, a label the map does not have yet, room in its capacity)
before the map is touched, and the grown map replaces the file in one
atomic write, so an interrupted ``add`` leaves the old map intact.
"""

from __future__ import annotations

import json

from . import bags, mapfile, options
from .errors import CliError, library_errors
from .inputs import presses
from .readings import covers, press_grid

USAGE = "stiffjax add MAP.npz PRESSES.csv"


def add_parser(sub) -> None:
    a = sub.add_parser(
        "add",
        help="add novel objects' full presses to a map (presses.csv or a bag)",
        description="Append full presses as new columns of a map, atomically: a press that "
        "does not cover the map's force range, or whose label the map already has, is refused "
        "and the map left unchanged.",
    )
    a.add_argument("map", metavar="MAP", help="the map to grow (.npz)")
    a.add_argument("presses", metavar="INPUT", help="presses.csv (object,dF,dtheta) or a bag")
    a.add_argument(
        "--out-map",
        default=None,
        metavar="FILE",
        help="write the grown map to FILE instead of replacing MAP",
    )
    a.add_argument(
        "--points",
        type=int,
        default=0,
        help="readings per press after resampling (as `stiffjax learn`; default the longest "
        "press's)",
    )
    options.add_noise(a)
    a.add_argument("--json", action="store_true", help="print the summary as JSON")
    options.add_bag(a, contact_force=True, samples=False)


def check_flags(args) -> float:
    options.check_points(args)
    noise = options.check_noise(args)
    options.check_bag(args, args.presses, bags.is_bag(args.presses), noise, contact_bag_only=True)
    return noise


def run(args) -> int:
    import stiffjax as sj

    noise = check_flags(args)
    tmap, labels = mapfile.read(args.map, USAGE)
    found = presses(args.presses, args, noise)
    path, top = args.presses, float(tmap.row_dF[-1])
    known = {label: j for j, label in enumerate(labels) if label}
    for p in found:
        if p.label in known:
            raise CliError(
                f"{path}: {p.at[0]}: object {p.label!r} is already column {known[p.label]} of "
                f"{args.map}: rename it, or leave it out (a column is learned once)."
            )
        if not covers(p, top):
            raise CliError(
                f"{path}: {p.at[-1]}: object {p.label!r}: its press stops at dF {p.dF[-1]:.4g}, "
                f"short of the learned range 0..{top:.4g} of {args.map}: press it through the "
                "whole range."
            )
    free = tmap.capacity - int(tmap.size)
    if len(found) > free:
        raise CliError(
            f"{path}: {len(found)} presses for {mapfile.room(tmap)} in {args.map}: add at most "
            f"{free}, or learn the map again with a larger --capacity."
        )
    dF, dt = press_grid(found, args.points or max(len(p.dF) for p in found))
    # jitted (one compile, not one per eager op): the checks it would skip are made above;
    # covers() allowed a float32 rounding short of the top, extended by that much
    add = options.jitted(sj.add_curve, extrapolate=True)
    for p, f, d in zip(found, dF, dt):
        with library_errors(f"{path}: object {p.label!r}: "):
            tmap = add(tmap, f, d)
    out = args.out_map or args.map
    mapfile.write(
        out, tmap, labels + [p.label for p in found], "--out-map" if args.out_map else "MAP"
    )
    info = {
        "map": out,
        "added": [p.label for p in found],
        "size": int(tmap.size),
        "capacity": tmap.capacity,
        "free": tmap.capacity - int(tmap.size),
    }
    print(
        json.dumps(info)
        if args.json
        else f"added {len(found)} objects to {out}: {info['size']} columns, {mapfile.room(tmap)}"
    )
    return 0

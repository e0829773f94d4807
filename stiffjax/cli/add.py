"""``stiffjax add MAP INPUT``: learn novel objects, their full presses becoming new columns.

All or nothing: every press is checked (a loading press covering the map's
force range, a label the map does not have yet, room in its capacity)
before the map is touched, and the grown map replaces the file in one
atomic write, so an interrupted ``add`` leaves the old map intact.  A
press refused for its readings is skipped with a warning (``--strict``:
refused).  A noisy press stopping within ``COVER_SIGMA`` σ of the map's top
force is learned, its last segment extended linearly to the top (as
:func:`stiffjax.add_curve` does), and listed.

The map is read, grown and written under its exclusive lock
(:func:`stiffjax.io.map_lock`), so concurrent ``add`` commands on one map each
see the other's columns: none is lost.
"""

from __future__ import annotations

import json

from . import bags, mapfile, options, press, provenance
from .errors import CliError, library_errors
from .readings import COVER_SIGMA, press_grid, shortfall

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
    options.add_units(a)
    a.add_argument("--json", action="store_true", help="print the summary as JSON")
    options.add_bag(a, contact_force=True, samples=False)


def check_flags(args, bag: bool, pre: bool = False) -> float:
    """Flag values (``bag``: the input is a bag) -> the noise std; ``pre``: as given, before
    any file is read and the map's reading settings are applied (:func:`options.check_bag`)."""
    options.check_points(args)
    noise = options.check_noise(args)
    options.check_bag(args, args.presses, bag, noise, contact_bag_only=True, pre=pre)
    return noise


def run(args) -> int:
    import stiffjax as sj

    bag = bags.is_bag(args.presses)
    check_flags(args, bag, pre=True)
    prov = provenance.defaults(args, args.map, bag)
    noise = check_flags(args, bag)
    mapfile.read(args.map, USAGE)  # a bad map is named before the input is read
    src = press.source(args, args.presses, noise, bag)
    pressed = press.presses(src)
    found, skipped = pressed.presses, pressed.refused
    if not found:
        raise CliError(f"{args.presses}: no press to add: every press was refused (above).")
    path = args.presses
    out = args.out_map or args.map
    with mapfile.locked(out, "--out-map" if args.out_map else "MAP"):
        tmap, labels = mapfile.read(args.map, USAGE)  # under the lock: another add's columns
        top = float(tmap.row_dF[-1])
        known = {label: j for j, label in enumerate(labels) if label}
        extended = []
        for p in found:
            if p.label in known:
                raise CliError(
                    f"{path}: {p.at[0]}: object {p.label!r} is already column {known[p.label]} "
                    f"of {args.map}: rename it, or leave it out (a column is learned once)."
                )
            short, ok = shortfall(p, top, noise)
            if not ok:
                raise CliError(
                    f"{path}: {p.at[-1]}: object {p.label!r}: its press stops at dF "
                    f"{p.dF[-1]:.4g}, short of the learned range 0..{top:.4g} of {args.map}"
                    + (f" by more than {COVER_SIGMA:g} sigma" if noise else "")
                    + ": press it through the whole range."
                )
            if short > top * 1e-5:
                extended.append({"object": p.label, "short_dF": short})
        free = tmap.capacity - int(tmap.size)
        if len(found) > free:
            raise CliError(
                f"{path}: {len(found)} presses for {mapfile.room(tmap)} in {args.map}: add at "
                f"most {free}, or learn the map again with a larger --capacity."
            )
        dF, dt = press_grid(found, args.points or max(len(p.dF) for p in found))
        # jitted (one compile, not one per eager op): the checks it would skip are made above;
        # a press short of the top by the tolerance: its last segment extended to it
        add = options.jitted(sj.add_curve, extrapolate=True)
        for p, f, d in zip(found, dF, dt):
            with library_errors(f"{path}: object {p.label!r}: "):
                tmap = add(tmap, f, d)
        mapfile.write(
            out,
            tmap,
            labels + [p.label for p in found],
            "--out-map" if args.out_map else "MAP",
            prov,
        )
    info = {
        "map": out,
        "added": [p.label for p in found],
        "size": int(tmap.size),
        "capacity": tmap.capacity,
        "free": tmap.capacity - int(tmap.size),
        "extended": extended,
        "skipped": [r._asdict() for r in skipped],
    }
    if args.json:
        print(json.dumps(info))
        return 0
    print(f"added {len(found)} objects to {out}: {info['size']} columns, {mapfile.room(tmap)}")
    for e in extended:
        print(
            f"extended {e['object']}: its press stops {e['short_dF']:.3g} below the map's top "
            f"(within {COVER_SIGMA:g} sigma), its last segment extended to it"
        )
    for r in skipped:
        print(f"skipped {r.label}: {r.reason}")
    return 0

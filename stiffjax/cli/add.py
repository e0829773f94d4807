"""``stiffjax add MAP INPUT``: learn novel objects, their full presses becoming new columns.

Per press: a press that cannot be learned as it stands (refused for its
readings, short of the map's force range, a label the map has already) is
skipped with a warning and listed, the others are added (``--strict``:
the first such press stops the command, nothing added).  A noisy press
stopping within ``EXTEND_SIGMA`` σ of the map's top force is learned
extended to the top by its own fit (:func:`stiffjax.cli.readings.learnable`,
the rule ``stream`` learns by too) and listed as extended.  Every press is
checked, and the presses kept must fit the map's capacity, before the map
is touched; the grown map replaces the file in one atomic write, so an
interrupted ``add`` leaves the old map intact.

The map is read, grown and written under its exclusive lock
(:func:`stiffjax.io.map_lock`), so concurrent ``add`` commands on one map each
see the other's columns: none is lost.
"""

from __future__ import annotations

import json

from . import bags, mapfile, options, press, provenance
from .errors import CliError, library_errors, warn
from .press import Refused
from .readings import EXTEND_SIGMA, learnable, press_grid

USAGE = "stiffjax add MAP.npz PRESSES.csv"


def add_parser(sub) -> None:
    a = sub.add_parser(
        "add",
        help="add novel objects' full presses to a map (presses.csv or a bag)",
        description="Append full presses as new columns of a map, atomically: a press that "
        "does not cover the map's force range (a noisy one within 10 sigma of it is extended by "
        "its own fit), or whose label the map already has, is skipped with a warning and the "
        "others added (--strict: refused, the map left unchanged).",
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
    found, skipped = pressed.presses, list(pressed.refused)
    if not found:
        raise CliError(f"{args.presses}: no press to add: every press was refused (above).")
    path = args.presses
    out = args.out_map or args.map
    with mapfile.locked(out, "--out-map" if args.out_map else "MAP"):
        tmap, labels = mapfile.read(args.map, USAGE)  # under the lock: another add's columns
        top = float(tmap.row_dF[-1])
        known = {label: j for j, label in enumerate(labels) if label}
        kept, extended = [], []
        for p in found:
            if p.label in known:
                why = (
                    f"already column {known[p.label]} of {args.map}: rename it, or leave it out "
                    "(a column is learned once)"
                )
                at = p.at[0]
            else:
                one = learnable(p, top, noise)
                why, at = one.why, p.at[-1]
            if why:  # this press is not learned; the others are
                where = f"{path}: {at}: object {p.label!r}: "
                if args.strict:
                    raise CliError(f"{where}{why}.")
                warn(f"{where}{why} (press skipped; --strict stops instead).")
                skipped.append(Refused(p.label, at, why))
                continue
            if one.extended_dF > 0:
                extended.append({"object": p.label, "short_dF": one.extended_dF})
            kept.append(one.press)
        if not kept:
            raise CliError(f"{path}: no press to add: every press was refused (above).")
        free = tmap.capacity - int(tmap.size)
        if len(kept) > free:
            raise CliError(
                f"{path}: {len(kept)} presses for {mapfile.room(tmap)} in {args.map}: add at "
                f"most {free}, or learn the map again with a larger --capacity."
            )
        dF, dt = press_grid(kept, args.points or max(len(p.dF) for p in kept))
        # jitted (one compile, not one per eager op): the checks it would skip are made above
        add = options.jitted(sj.add_curve, extrapolate=True)
        for p, f, d in zip(kept, dF, dt):
            with library_errors(f"{path}: object {p.label!r}: "):
                tmap = add(tmap, f, d)
        mapfile.write(
            out,
            tmap,
            labels + [p.label for p in kept],
            "--out-map" if args.out_map else "MAP",
            prov,
        )
    info = {
        "map": out,
        "added": [p.label for p in kept],
        "size": int(tmap.size),
        "capacity": tmap.capacity,
        "free": tmap.capacity - int(tmap.size),
        "extended": extended,
        "skipped": [r._asdict() for r in skipped],
    }
    if args.json:
        print(json.dumps(info))
        return 0
    print(f"added {len(kept)} objects to {out}: {info['size']} columns, {mapfile.room(tmap)}")
    for e in extended:
        print(
            f"extended {e['object']}: its press stops {e['short_dF']:.3g} below the map's top "
            f"(within {EXTEND_SIGMA:g} sigma), extended to it by its own fit"
        )
    for r in skipped:
        print(f"skipped {r.label}: {r.reason}")
    return 0

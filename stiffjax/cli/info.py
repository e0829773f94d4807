"""``stiffjax info MAP``: what a map holds and how it was learned (its stored provenance)."""

from __future__ import annotations

import json

from . import mapfile, provenance

USAGE = "stiffjax info MAP.npz"


def add_parser(sub) -> None:
    a = sub.add_parser(
        "info",
        help="print a map's size, range and how it was learned",
        description="Print a map's columns, rows and force range, its objects, and the "
        "provenance `stiffjax learn` stored: joint, topics, axis, F0, sensor noise, units, "
        "DP noise floor and suggested U, stiffjax version.",
    )
    a.add_argument("map", metavar="MAP", help="the map (.npz)")
    a.add_argument("--json", action="store_true", help="print JSON")


def run(args) -> int:
    tmap, labels = mapfile.read(args.map, USAGE)
    prov = mapfile.read_provenance(args.map)
    if args.json:
        info = {
            "map": args.map,
            "size": int(tmap.size),
            "capacity": tmap.capacity,
            "rows": tmap.rows,
            "dF_max": float(tmap.row_dF[-1]),
            "umbral_unit": float(tmap.gap),
            "objects": labels,
            "provenance": prov,
        }
        print(json.dumps(info))
    else:
        print(provenance.text(args.map, tmap, labels, prov), end="")
    return 0

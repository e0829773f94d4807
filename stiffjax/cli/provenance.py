"""How a map was learned, kept in its file: the reading flags later commands default to.

``stiffjax learn`` stores, with the map (:func:`stiffjax.io.save_map`'s
``provenance``): the bag's joint, topics and axis, the contact force F0, the
sensor noise σ, the units, the ΔF range, the stiffjax version, the input,
and the DP noise floor with the U it suggests (:mod:`stiffjax.cli.floor`).
``add``, ``estimate`` and ``stream`` take each reading flag the map holds
as its default (the units too: ``--force-unit``, ``--dtheta-unit``),
whatever other flags are given: the commands check each flag alone first,
then fill in the map's, then check them together (F0 against σ); a flag
given with another value than the map's is refused in one line naming
both (the map's columns were read that way: a different reading gives
wrong numbers).
``stiffjax info MAP`` prints it all.
"""

from __future__ import annotations

import numpy as np

from .errors import CliError

# the flags a map remembers: (attribute, flag, bag-only)
READING_FLAGS = (
    ("joint_topic", "--joint-topic", True),
    ("joint", "--joint", True),
    ("force_topic", "--force-topic", True),
    ("axis", "--axis", True),
    ("contact_force", "--contact-force", False),
    ("noise", "--noise", False),
    ("force_unit", "--force-unit", False),
    ("dtheta_unit", "--dtheta-unit", False),
)
# the units are stored as {"dF": ..., "dtheta": ...}; "joint unit": learn was given none
UNIT_KEYS = {"force_unit": "dF", "dtheta_unit": "dtheta"}
NO_DTHETA_UNIT = "joint unit"


def record(args, tmap, source: str, bag: bool, floor=None) -> dict:
    """The provenance ``stiffjax learn`` stores with the map it learned.

    A reading flag is stored as given (None where it was not: later commands
    then take their own default and are free to set it); a bag's contact
    force and axis as used.
    """
    from .. import __version__

    out = {
        "stiffjax_version": __version__,
        "source": source,
        "bag": bag,
        "noise": getattr(args, "noise", None),
        "contact_force": float(args.contact_force or 0.0) if bag else None,
        "units": {
            "dF": getattr(args, "force_unit", None) or "N",
            "dtheta": getattr(args, "dtheta_unit", None) or NO_DTHETA_UNIT,
        },
        "dF_range": [0.0, float(tmap.row_dF[-1])],
    }
    if bag:
        out.update(
            joint_topic=getattr(args, "joint_topic", None),
            joint=getattr(args, "joint", None),
            force_topic=getattr(args, "force_topic", None),
            axis=getattr(args, "axis", None) or "z",
        )
    if floor is not None:
        out.update(floor)
    return out


def defaults(args, map_path: str, bag: bool):
    """The map's provenance, its reading flags applied to ``args`` (see :func:`apply`;
    ``bag``: the command's input is a bag)."""
    from . import mapfile

    prov = mapfile.read_provenance(map_path)
    apply(args, prov, map_path, bag)
    return prov


def stored(prov: dict, name: str):
    """The map's value of the reading flag ``name`` (None: the map holds none)."""
    if name in UNIT_KEYS:
        value = (prov.get("units") or {}).get(UNIT_KEYS[name])
        return None if value == NO_DTHETA_UNIT else value
    return prov.get(name)


def apply(args, prov, map_path: str, bag: bool) -> None:
    """Fill the reading flags not given from the map's provenance; refuse a conflicting one.

    Every reading setting the map holds is the default, whatever other flags
    are given.  Bag-only flags are taken only for a bag input;
    ``--contact-force`` of ``learn``/``add`` reads bags only, so a CSV input
    of those takes none.
    """
    if not prov:
        return
    for name, flag, bag_only in READING_FLAGS:
        if not hasattr(args, name) or stored(prov, name) is None:
            continue
        if (bag_only or (name == "contact_force" and args.cmd == "add")) and not bag:
            continue
        given, stored_value = getattr(args, name), stored(prov, name)
        if given is None:
            setattr(args, name, stored_value)
        elif not same(given, stored_value):
            raise CliError(
                f"{flag} {show(given)} conflicts with {map_path}, learned with {flag} "
                f"{show(stored_value)}: the map's columns were read that way; drop {flag}, or "
                "learn a map with it."
            )


def show(v) -> str:
    """A flag's value as the user types it (``0.2``, not ``0.2000000001``)."""
    return f"{v:.12g}" if isinstance(v, (int, float)) and not isinstance(v, bool) else str(v)


def same(a, b) -> bool:
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        return bool(np.isclose(float(a), float(b), rtol=1e-9, atol=0.0))
    return a == b


def text(path: str, tmap, labels, prov) -> str:
    """``stiffjax info MAP``'s lines."""
    lines = [
        f"{path}: {int(tmap.size)} columns of {tmap.capacity} ({tmap.capacity - int(tmap.size)} "
        f"free), {tmap.rows} rows over dF 0..{float(tmap.row_dF[-1]):.6g}, U unit "
        f"{float(tmap.gap):.6g}"
    ]
    named = [label for label in labels if label]
    if named:
        shown = ", ".join(named[:8]) + (", ..." if len(named) > 8 else "")
        lines.append(f"objects: {shown}")
    if not prov:
        lines.append("provenance: none stored (a map saved from Python, or by an older stiffjax)")
    else:
        for key in sorted(prov):
            lines.append(f"{key}: {prov[key]}")
    return "".join(line + "\n" for line in lines)

"""One way through a press: an input -> its contacts -> each contact's checked press.

Every command that reads full presses (``learn``, ``add``, ``stream``) or
samples them off a bag (``estimate``, ``stream``) takes this one path, each
stage a function over a small NamedTuple:

1. :func:`source`: the flags a press is read with (:class:`Source`);
2. :func:`contacts`: the input's objects as raw readings, each a
   :class:`~stiffjax.cli.bags.Contact`: a bag's force series cut at contact
   (:func:`stiffjax.cli.bags.contacts`) or a CSV file's rows grouped by
   object (:func:`stiffjax.cli.tables.object_cells`);
3. :func:`pressed`: each contact's readings through the increment checks and
   the press checks (:mod:`stiffjax.cli.readings`) -> :class:`Pressed`, the
   presses and the ones refused for their readings (skipped with a warning
   and listed, unless ``--strict``).
"""

from __future__ import annotations

from typing import NamedTuple

from . import bags, readings, tables
from .errors import warn


class Source(NamedTuple):
    """Where presses are read from and the flags they are read with."""

    path: str
    bag: bool
    noise: float  # --noise, the force sensor's std σ [N]
    contact_force: float  # --contact-force F0 [N] (a bag's contact threshold)
    strict: bool  # --strict: a press refused for its readings stops the command
    joint_topic: str | None = None
    joint: str | None = None
    force_topic: str | None = None
    axis: str | None = None


class Refused(NamedTuple):
    """A press skipped for its readings: whose, where, and why (the error's text)."""

    label: str
    at: str | None
    reason: str


class Pressed(NamedTuple):
    """The checked presses of an input, in its order, and those refused for their readings."""

    presses: list
    refused: list


def source(args, path: str, noise: float, bag: bool) -> Source:
    """The press flags of a command's ``args`` (checked by :mod:`stiffjax.cli.options`);
    ``bag``: ``path`` is a bag (:func:`stiffjax.cli.bags.is_bag`)."""
    return Source(
        path,
        bag,
        noise,
        float(getattr(args, "contact_force", None) or 0.0),
        bool(getattr(args, "strict", False)),
        getattr(args, "joint_topic", None),
        getattr(args, "joint", None),
        getattr(args, "force_topic", None),
        getattr(args, "axis", None),
    )


def contacts(src: Source) -> list:
    """The input's objects as raw readings (not yet checked), one contact per object.

    A CSV press has no contact point (``theta0`` None): its rows are increments from it.
    """
    if src.bag:
        return bags.contacts(src.path, src, src.contact_force, src.noise)
    rows = tables.read_table(src.path, ["object", "dF", "dtheta"])
    order, groups = tables.group_by_object(src.path, rows)
    return [
        readings.Contact(label, tables.object_cells(src.path, groups[label]), None, None, 1.0)
        for label in order
    ]


def pressed(src: Source, found: list) -> Pressed:
    """Each contact's readings -> its checked press, with its contact point (a bag's)."""
    # a bag's ΔF below F0 ends a contact at 4 σ; a CSV increment may read 6 σ below 0
    floor = (4.0 if src.bag else readings.NEGATIVE_SIGMA) * src.noise
    out, refused = [], []
    for c in found:
        try:
            pts = readings.increments(c.readings, floor, column=not src.bag)
            p = readings.press(src.path, c.label, pts, src.noise)
        except readings.PressRefused as e:
            e.label = e.label or c.label
            if src.strict:  # --strict: stop at it; else warn, and list the press as skipped
                raise
            warn(f"{e} (press skipped; --strict stops instead)")
            refused.append(Refused(e.label, e.at, str(e)))
            continue
        out.append(p._replace(theta0=c.theta0, theta0_std=c.theta0_std, direction=c.direction))
    return Pressed(out, refused)


def presses(src: Source) -> Pressed:
    """:func:`contacts` then :func:`pressed`: an input's full presses, one per object."""
    found = contacts(src)
    return pressed(src, found)


def csv_readings(path: str, rows: list[dict], noise: float, label=None) -> list:
    """CSV rows with ``dF``, ``dtheta`` cells -> checked readings (a samples file's)."""
    cells = tables.object_cells(path, rows, label)
    return readings.increments(cells, readings.NEGATIVE_SIGMA * noise, column=True)

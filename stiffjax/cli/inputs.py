"""What the commands read besides full presses, from a CSV file or a ROS 2 bag: samples and
stream objects.

Both kinds of file become the same :class:`~stiffjax.cli.readings.Samples`
through the same checks.  A bag's samples are its presses
(:func:`stiffjax.cli.press.presses`) sampled at force levels
(:func:`sampled`).  A press refused for its readings is skipped with a
warning and listed (:class:`~stiffjax.cli.press.Refused`), unless ``--strict``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from . import bags, options, press, readings, tables
from .errors import CliError
from .press import csv_readings
from .tables import group_by_object, read_table


class StreamObject(NamedTuple):
    """One object of a stream: its samples and, if the robot pressed it through, its press.

    ``press`` is the full press the stream may learn (None: samples only, or
    a press it may not learn: ``learn_refused`` says why; extended to the
    map's top by ``extended_dF`` where it stops within the noise of it,
    :func:`~stiffjax.cli.readings.learnable`); ``record`` any press of it
    (the measured Δθ the estimate is compared with), None if there is none.
    """

    samples: readings.Samples
    press: readings.Press | None
    record: readings.Press | None
    learn_refused: str = ""
    extended_dF: float = 0.0


# ------------------------------------------------------------------ samples
def csv_samples(path: str, rows: list[dict], noise: float, force, contact_force: float):
    """A samples file's rows -> [Samples]: one object (no ``object`` column, label None) or
    one per object; ``force`` None reads each object's F_T from its ``force`` column."""
    if "object" not in rows[0]:
        return [readings.samples(path, None, csv_readings(path, rows, noise))]
    order, groups = group_by_object(path, rows, keep="each object's samples")
    out = []
    for label in order:
        g = groups[label]
        forces = None
        if force is None:
            forces = [readings.grasp_force(path, r, label, contact_force) for r in g]
        s = readings.samples(path, label, csv_readings(path, g, noise, label))
        out.append(
            s._replace(force=readings.same_force(path, label, g, forces) if forces else None)
        )
    return out


def sample_levels(args, tmap) -> np.ndarray:
    """The force levels a bag's presses are sampled at (``--samples``, ``--sample-span``)."""
    from ..sampling import force_levels

    n = args.n_samples or 3
    span = args.sample_span or 0.5
    return np.asarray(force_levels(float(tmap.row_dF[-1]), n, span), float)


def sampled(path: str, p: readings.Press, levels, noise: float) -> readings.Samples:
    """A bag press's samples at ``levels`` (read as :func:`~stiffjax.cli.readings.at_levels`
    reads them at the sensor's σ ``noise``): it must reach every one."""
    s = readings.at_levels(p, levels, noise)
    if len(s.dF) < len(levels):
        raise CliError(
            f"{path}: {p.at[0]}: object {p.label!r}: the press reaches dF {p.dF[-1]:.4g}, "
            f"{len(s.dF)} of the {len(levels)} sample levels "
            f"{', '.join(f'{v:.4g}' for v in levels)}: lower --sample-span or --samples, or "
            "leave the contact out of the bag."
        )
    return s


def bag_samples(path: str, args, noise: float, tmap, refused: list) -> list[readings.Samples]:
    """A bag's presses (:func:`stiffjax.cli.press.presses`) sampled at the force levels."""
    levels = sample_levels(args, tmap)
    src = press.source(args, path, noise, bags.is_bag(path))
    found = press.presses(src)
    refused += found.refused
    return [sampled(path, p, levels, noise) for p in found.presses]


# ------------------------------------------------------------------ streams
LOG_COLUMNS = ["object", "kind", "dF", "dtheta"]
KINDS = ("sample", "press")


def stream_objects(
    path: str, args, noise: float, tmap, map_path: str, refused: list
) -> list[StreamObject]:
    """A stream log in time order: CSV ``object,kind,dF,dtheta[,force]`` or a bag.

    A press is learned by ``add``'s rule (:func:`~stiffjax.cli.readings.learnable`:
    one stopping within the noise of the map's top is extended to it by its
    own fit); one short of the map's range or refused for its readings is
    kept as the object's ``record`` with ``press`` None and a reason in
    ``learn_refused``: the object is estimated, never learned.
    """
    top = float(tmap.row_dF[-1])

    def learn(p, s):
        one = readings.learnable(p, top, noise)
        return StreamObject(s, one.press, p, one.why, one.extended_dF)

    src = press.source(args, path, noise, bags.is_bag(path))
    if src.bag:
        levels = sample_levels(args, tmap)
        found = press.presses(src)
        refused += found.refused
        return [learn(p, sampled(path, p, levels, noise)) for p in found.presses]
    rows = read_table(path, LOG_COLUMNS)
    check_force_source(path, rows, args.force)
    order, groups = group_by_object(path, rows, keep="each object's samples and press")
    out = []
    for label in order:
        g = groups[label]
        for r in g:
            if r["kind"] not in KINDS:
                raise CliError(
                    f"{path}: row {r['_row']}: object {label!r}: column kind is {r['kind']!r}; "
                    "use sample (an initial sample) or press (a reading of its full press)."
                )
        srows = [r for r in g if r["kind"] == "sample"]
        prows = [r for r in g if r["kind"] == "press"]
        if not srows:
            raise CliError(
                f"{path}: row {g[0]['_row']}: object {label!r} has no sample rows; every object "
                "of a stream is estimated from its samples (kind sample) first."
            )
        forces = None
        if args.force is None:
            forces = [readings.grasp_force(path, r, label, options.contact_force(args)) for r in g]
        s = readings.samples(path, label, csv_readings(path, srows, noise, label))
        s = s._replace(force=readings.same_force(path, label, g, forces) if forces else None)
        obj = StreamObject(s, None, None)
        if prows:
            cells = tables.object_cells(path, prows, label)
            one = press.pressed(src, [readings.Contact(label, cells, None, None, 1.0)])
            refused += one.refused
            if one.presses:
                obj = learn(one.presses[0], s)
            else:
                obj = obj._replace(learn_refused=f"press refused: {one.refused[0].reason}")
        out.append(obj)
    return out


def check_force_source(path: str, rows: list[dict], force) -> None:
    """Every object's target from exactly one of --force and a ``force`` column."""
    if "force" in rows[0] and force is not None:
        raise CliError(
            f"{path}: both --force {force:g} and a force column (a target per object) are "
            "given: drop --force, or drop the column."
        )
    if "force" not in rows[0] and force is None:
        raise CliError(
            f"--force is required for {path}: the desired grasp force F_T [N] of every object; or "
            "add a force column, a target per object."
        )

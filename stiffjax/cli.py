"""``stiffjax`` command line: learn a map from real force/displacement logs, estimate with it.

    stiffjax learn curves.csv --out map.npz
    stiffjax estimate map.npz samples.csv --force 5.0 [--json] [--out FILE]

CSV files (a header row, comma-separated, ``#`` comment lines allowed):

* ``curves.csv``: the learning presses of the training objects, one row per
  reading, columns ``object,dF,dtheta``: an object label (any text; rows of
  one object together, in press order), the force increment from first
  contact ΔF = F - F_0 [N] and the joint displacement from first contact Δθ
  (mm, rad... the map keeps your unit).  Each object needs >= 2 readings with
  Δθ strictly increasing and ΔF not decreasing.
* ``samples.csv``: the unknown object's initial samples, columns
  ``dF,dtheta`` (same units), >= 2 rows.  A log of many grasps adds an
  ``object`` column (``object,dF,dtheta``, rows of one object together, in
  sampling order, >= 2 per object; counts may differ) and optionally a
  ``force`` column: that object's desired grasp force F_T [N], the same on
  all its rows, instead of ``--force``.  The output is then one row per
  object, in file order: CSV ``object,dtheta,dp,column,novel,status,flags``
  (status: the STATUS_* bitfield, 0 = ok; flags: its names joined by ``|``)
  or, with ``--json``, a list of the one-object JSON records plus ``object``.

Raw readings of a noisy force sensor: pass ``--noise SIGMA`` (its standard
deviation [N]) to either command.  A ΔF down to -4 SIGMA (a reading just
past contact, below F_0) then counts as 0, and a press's ΔF is its running
maximum: dips of up to 4 SIGMA below it are noise.  The simulated platforms
record curves the same way.  A repeated Δθ reading is merged into the one
before it.  A deeper dip is still an error: the press backed off (unloading).

Errors name the file, the row and the fix, exit with status 2 and write
nothing.  The map covers ΔF up to the smallest top force of the presses:
``learn`` warns when a press stops below 90 % of the median top force.
"""

from __future__ import annotations

import argparse
import csv
import functools
import io
import json
import os
import sys
import zipfile

import numpy as np

# importing stiffjax.cli runs stiffjax/__init__ anyway: no start-up saved by importing this lazily
from .estimator import UMBRAL_NORMS
from .io import atomic_write_bytes
from .types import STATUS_NAMES, describe_status

EXIT_BAD_INPUT = 2
# a press whose top force is below this fraction of the median top force cuts the map's range
SHORT_PRESS = 0.9


class CliError(Exception):
    pass


def _read_csv(path: str, required: list[str]) -> list[dict]:
    try:
        f = open(path, newline="")
    except OSError as e:
        raise CliError(f"{path}: cannot open ({e.strerror}).") from None
    with f:
        lines = [
            (i + 1, line)
            for i, line in enumerate(f)
            if line.strip() and not line.lstrip().startswith("#")
        ]
    if not lines:
        raise CliError(
            f"{path}: the file is empty; expected a header row with columns {','.join(required)}."
        )
    reader = csv.reader([line for _, line in lines])
    header = [h.strip() for h in next(reader)]
    missing = [c for c in required if c not in header]
    if missing:
        raise CliError(
            f"{path}: row {lines[0][0]}: missing column(s) {','.join(missing)} in header "
            f"{','.join(header)}; expected columns {','.join(required)}."
        )
    rows = []
    for (lineno, _), values in zip(lines[1:], reader):
        if len(values) != len(header):
            raise CliError(f"{path}: row {lineno}: {len(values)} cells for {len(header)} columns.")
        rows.append({"_row": lineno, **{h: v.strip() for h, v in zip(header, values)}})
    if not rows:
        raise CliError(f"{path}: no data rows after the header.")
    return rows


def _number(path, row, col, floor: float = 0.0, label=None) -> float:
    """A finite reading ``>= -floor`` (the noise allowance; callers clip to 0); errors name
    ``label``'s object."""
    text = row[col]
    where = f"{path}: row {row['_row']}: " + ("" if label is None else f"object {label!r}: ")
    try:
        v = float(text)
    except ValueError:
        raise CliError(f"{where}column {col} is {text!r}, not a number.") from None
    if not np.isfinite(v):
        raise CliError(f"{where}column {col} is {text!r}; use finite readings.")
    if v < -floor:
        if col != "dF":
            hint = "; measure it from the first contact"
        elif floor:
            hint = f", more than 4 sigma = {floor:g} below 0: check F_0 or SIGMA"
        else:
            hint = (
                "; a noisy sensor's readings just past contact may fall below F_0: "
                "pass --noise SIGMA"
            )
        raise CliError(
            f"{where}column {col} is {v}; increments are measured from first "
            f"contact and must be >= 0{hint}."
        )
    return v


def _group_by_object(path, rows, parse, keep: str = "each press"):
    """Rows with an ``object`` column -> (labels in file order, {label: [parse(row), ...]}).

    The rows of one object must be together (an object met again later is an error).
    """
    order, groups = [], {}
    for r in rows:
        label = r["object"]
        if label not in groups:
            order.append(label)
            groups[label] = []
        elif order[-1] != label:
            raise CliError(
                f"{path}: row {r['_row']}: rows of object {label!r} are not together; "
                f"sort the file by object, keeping {keep} in order."
            )
        groups[label].append(parse(r))
    return order, groups


def read_curves(path: str, noise: float = 0.0):
    """Parse ``curves.csv`` -> (labels, list of (dF, dtheta) arrays).

    ``noise`` > 0: the sensor's noise std [N]; readings are made a loading
    curve (see the module doc) instead of rejected for noise.
    """
    tol = 4.0 * noise
    rows = _read_csv(path, ["object", "dF", "dtheta"])
    order, curves = _group_by_object(
        path,
        rows,
        lambda r: (r["_row"], max(_number(path, r, "dF", tol), 0.0), _number(path, r, "dtheta")),
    )
    out = []
    for label in order:
        pts = curves[label]
        if len(pts) < 2:
            raise CliError(
                f"{path}: row {pts[0][0]}: object {label!r} has a single reading; a press needs >= "
                "2."
            )
        if noise > 0:
            pts = _loading_curve(path, label, pts, tol)
        for (r0, f0, d0), (r1, f1, d1) in zip(pts, pts[1:]):
            if d1 <= d0:
                fix = (
                    "keep readings in press order"
                    if noise > 0
                    else "keep readings in press order and drop repeats (--noise SIGMA merges "
                    "repeats)"
                )
                raise CliError(
                    f"{path}: row {r1}: object {label!r}: dtheta {d1} does not increase from {d0} "
                    f"(row {r0}); {fix}."
                )
            if f1 < f0:
                raise CliError(
                    f"{path}: row {r1}: object {label!r}: dF falls from {f0} to {f1} while "
                    "pressing "
                    "in; a learning curve must be a loading press (drop unloading readings, or "
                    "pass --noise SIGMA for a noisy sensor)."
                )
        if len(pts) < 2:
            raise CliError(
                f"{path}: row {pts[0][0]}: object {label!r} has a single distinct dtheta reading; "
                "a press needs >= 2."
            )
        dF = np.array([p[1] for p in pts])
        # with noise, a rise within 4 sigma may be noise alone (its running maximum always creeps
        # up)
        if dF[-1] - dF[0] <= tol:
            within = f", within 4 sigma = {tol:g}" if tol else ""
            raise CliError(
                f"{path}: row {pts[-1][0]}: object {label!r} shows no force increase "
                f"({dF[-1] - dF[0]:.4g}{within}); the press made no contact or stopped too early."
            )
        out.append((dF, np.array([p[2] for p in pts])))
    if len(out) < 2:
        raise CliError(f"{path}: found {len(out)} object(s); a map needs >= 2 training objects.")
    return order, out


def _loading_curve(path, label, pts, tol):
    """Noisy readings ``[(row, dF >= 0, dtheta)]`` of one press -> its loading curve.

    ΔF becomes its running maximum (a dip of up to ``tol`` is noise, a deeper
    one an unloading: an error) and a repeated Δθ is merged into the reading
    before it (keeping the larger ΔF).
    """
    out = [pts[0]]
    top = pts[0][1]
    for r1, f1, d1 in pts[1:]:
        if f1 < top - tol:
            raise CliError(
                f"{path}: row {r1}: object {label!r}: dF {f1} is {top - f1:.4g} below the press's "
                f"running maximum {top}, more than 4 sigma = {tol:g}: the press backed off "
                "(drop unloading readings)."
            )
        top = max(top, f1)
        if d1 == out[-1][2]:
            out[-1] = (out[-1][0], top, d1)
        else:
            out.append((r1, top, d1))
    return out


def read_samples(path: str, noise: float = 0.0):
    """Parse ``samples.csv`` -> (dF, dtheta); ``noise`` > 0 lets ΔF reach -4 noise, counted as 0."""
    return _one_object(path, _read_csv(path, ["dF", "dtheta"]), noise)


def _one_object(path, rows, noise):
    """The rows of a ``samples.csv`` without an ``object`` column -> (dF, dtheta)."""
    dF = np.array([max(_number(path, r, "dF", 4.0 * noise), 0.0) for r in rows])
    dt = np.array([_number(path, r, "dtheta") for r in rows])
    if len(rows) < 2:
        raise CliError(
            f"{path}: row {rows[0]['_row']}: one sample; the estimator needs >= 2 (the paper uses "
            "3)."
        )
    return dF, dt


def read_sample_groups(path: str, rows, noise: float = 0.0, force=None, contact_force: float = 0.0):
    """The rows of a ``samples.csv`` with an ``object`` column -> (labels, [(dF, dtheta, F_T,
    rows)]).

    ``force``: the ``--force`` F_T of every object, or None to read each
    object's from the file's ``force`` column (the same on all its rows).
    """
    tol = 4.0 * noise

    def parse(r):
        label = r["object"]
        f = force if force is not None else _grasp_force(path, r, label, contact_force)
        return (
            r["_row"],
            max(_number(path, r, "dF", tol, label), 0.0),
            _number(path, r, "dtheta", 0.0, label),
            f,
        )

    labels, groups = _group_by_object(path, rows, parse, keep="each object's samples")
    out = []
    for label in labels:
        pts = groups[label]
        first = pts[0][0]
        if len(pts) < 2:
            raise CliError(
                f"{path}: row {first}: object {label!r} has a single sample; the estimator needs "
                ">= 2 "
                "(the paper uses 3)."
            )
        for r, _, _, f in pts[1:]:
            if f != pts[0][3]:
                raise CliError(
                    f"{path}: row {r}: object {label!r}: force {f:g} differs from {pts[0][3]:g} "
                    f"(row {first}); an object has one target force: give it on all its rows."
                )
        out.append(
            (
                np.array([p[1] for p in pts]),
                np.array([p[2] for p in pts]),
                pts[0][3],
                [p[0] for p in pts],
            )
        )
    return labels, out


def _grasp_force(path, row, label, contact_force) -> float:
    """The ``force`` cell of a row: a finite F_T [N] above the contact force F_0."""
    text = row["force"]
    where = f"{path}: row {row['_row']}: object {label!r}: column force"
    try:
        v = float(text)
    except ValueError:
        raise CliError(f"{where} is {text!r}, not a number.") from None
    if not (np.isfinite(v) and v > 0):
        raise CliError(
            f"{where} is {text!r}; give the desired grasp force F_T, a positive, finite force [N]."
        )
    if v <= contact_force:
        raise CliError(
            f"{where} {v:g} must be above --contact-force {contact_force:g}: the target is the "
            "increment F_T - F_0 from first contact."
        )
    return v


def _common_grid(curves, points: int):
    """Resample presses of any lengths to ``points`` readings each (uniform in Δθ)."""
    dF = np.empty((len(curves), points))
    dt = np.empty((len(curves), points))
    for k, (f, d) in enumerate(curves):
        grid = np.linspace(d[0], d[-1], points)
        dt[k] = grid
        dF[k] = np.interp(grid, d, f)
    return dF, dt


def cmd_learn(args) -> int:
    import stiffjax as sj

    noise = _check_learn_flags(args)
    labels, curves = read_curves(args.curves, noise)
    if args.capacity and args.capacity < len(curves):
        raise CliError(
            f"--capacity {args.capacity} is below the {len(curves)} objects in {args.curves}: "
            "raise it, or leave it out for max(4 x objects, 64)."
        )
    points = args.points or max(len(c[0]) for c in curves)
    dF, dt = _common_grid(curves, points)
    capacity = args.capacity or max(4 * len(curves), 64)
    try:
        tmap = sj.learn_map(dF, dt, rows=args.rows, capacity=capacity, dF_max=args.dF_max)
    except sj.StiffjaxInputError as e:
        raise CliError(f"{args.curves}: {e}") from None
    sj.save_map(args.out, tmap)
    tops = [float(c[0][-1]) for c in curves]
    if args.dF_max is None:  # the range is the smallest top force: say which press set it
        _warn_short_presses(args.curves, labels, tops, float(tmap.row_dF[-1]))
    else:  # rows above a press's top are its curve extrapolated, not measured
        _warn_extrapolated(args.curves, labels, tops, args.dF_max)
    info = {
        "map": args.out,
        "objects": labels,
        "rows": args.rows,
        "capacity": capacity,
        "dF_max": float(tmap.row_dF[-1]),
        "umbral_unit": float(tmap.gap),
    }
    print(
        json.dumps(info)
        if args.json
        else f"learned {len(labels)} objects over dF 0..{info['dF_max']:.4g} into {args.out} "
        f"({args.rows} rows, capacity {capacity})"
    )
    return 0


def _warn_short_presses(path, labels, tops, top):
    """Warn (stderr) when presses stopping well short of the others cut the whole map's force
    range."""
    median = float(np.median(tops))
    short = [(label, t) for label, t in zip(labels, tops) if t < SHORT_PRESS * median]
    if not short:
        return
    names = ", ".join(f"{label!r} (top dF {t:.4g})" for label, t in short)
    print(
        f"stiffjax: warning: {path}: object{'s' if len(short) > 1 else ''} {names} stopped below "
        f"{SHORT_PRESS * 100:g} % of the median top force {median:.4g}: the map only covers dF "
        f"0..{top:.4g} "
        "(targets above are refused); press it through the full range or drop it from the file.",
        file=sys.stderr,
    )


def _warn_extrapolated(path, labels, tops, dF_max):
    """Warn (stderr) when --dF-max is above presses' top force: their columns are extrapolated
    there."""
    short = [(label, t) for label, t in zip(labels, tops) if t < dF_max]
    if not short:
        return
    names = ", ".join(f"{label!r} (top dF {t:.4g})" for label, t in short[:5]) + (
        ", ..." if len(short) > 5 else ""
    )
    print(
        f"stiffjax: warning: {path}: --dF-max {dF_max:g} is above the top force of {len(short)} "
        f"object{'s' if len(short) > 1 else ''}: {names}; their columns above it are extrapolated, "
        "not "
        "measured. Press them through the full range, or lower --dF-max.",
        file=sys.stderr,
    )


def _check_learn_flags(args) -> float:
    """Flag values, before any file is read -> the noise std."""
    if args.rows < 2:
        raise CliError(f"--rows must be >= 2 (the map's dF rows), got {args.rows}.")
    if args.capacity < 0:
        raise CliError(f"--capacity must be >= 0 (0 = max(4 x objects, 64)), got {args.capacity}.")
    if args.points != 0 and args.points < 2:
        raise CliError(
            "--points must be >= 2 (readings per press; 0 = the longest press's), got "
            f"{args.points}."
        )
    if args.dF_max is not None and not (np.isfinite(args.dF_max) and args.dF_max > 0):
        raise CliError(
            f"--dF-max must be a positive, finite force increment [N], got {args.dF_max}."
        )
    return _noise(args)


def cmd_estimate(args) -> int:
    import stiffjax as sj

    noise = _check_estimate_flags(args)
    tmap = _load_map(args.map)
    rows = _read_csv(args.samples, ["dF", "dtheta"])
    if "object" in rows[0]:
        return _estimate_objects(args, tmap, rows, noise)
    if args.force is None:
        also = " (a force column needs an object column too)" if "force" in rows[0] else ""
        raise CliError(
            f"--force is required for {args.samples}: the desired grasp force F_T [N]; or give "
            f"the file object and force columns, a target per object{also}."
        )
    if (
        "force" in rows[0]
    ):  # one object: --force is its target, as before; say the column is not read
        print(
            f"stiffjax: warning: {args.samples}: its force column is ignored without an object "
            "column; "
            f"--force {args.force:g} is the target.",
            file=sys.stderr,
        )
    dF, dt = _one_object(args.samples, rows, noise)
    if args.order > len(dF):
        raise CliError(
            f"{args.samples}: --order {args.order} needs >= {args.order} samples, the file has "
            f"{len(dF)}: lower --order (2 = a straight line) or take more samples."
        )
    target = args.force - args.contact_force
    _check_target(args, f"--force {args.force:g}", target, tmap)
    try:
        e = sj.estimate(
            tmap,
            dF,
            dt,
            target,
            args.umbral,
            order=args.order,
            norm=args.norm,
            extrapolate=args.extrapolate,
        )
    except sj.StiffjaxInputError as err:  # (the library names its keyword, the CLI its flag)
        raise CliError(
            f"{args.samples}: " + str(err).replace("pass extrapolate=True", "pass --extrapolate")
        ) from None
    res = _record(e, args.umbral, target)
    if args.json:
        lines = [json.dumps(res)]
    else:
        lines = [
            f"dtheta_T = {res['dtheta']:.6g}  (target dF {target:.4g}, nearest column "
            f"{res['column']}, "
            f"DP {res['dp']:.4g} vs U_abs {res['umbral_abs']:.4g})"
        ]
        if res["novel"]:
            lines.append(
                "novel object: DP > U; press it through the whole range and add it to the map"
            )
        if res["status"] != "ok":
            lines.append(f"note: {res['status']}")
    _emit(args, "".join(line + "\n" for line in lines))
    return 0


def _check_target(args, what: str, target: float, tmap):
    """Refuse a target ΔF above the map's learned range unless --extrapolate, naming ``what`` set it
    (the library would name its keyword ``target_dF`` and the samples file)."""
    top = float(tmap.row_dF[-1])
    if target > top and not args.extrapolate:
        raise CliError(
            f"{what}: the target dF = F_T - F_0 = {target:.4g} is above the learned range "
            f"0..{top:.4g} of {args.map}: learn curves up to that force or pass --extrapolate."
        )


def _record(e, umbral, target) -> dict:
    """One object's :class:`Estimate` -> the JSON record of ``stiffjax estimate``."""
    return {
        "dtheta": float(e.dtheta),
        "dp": float(e.dp),
        "column": int(e.column),
        "novel": bool(e.novel),
        "umbral_percent": umbral,
        "umbral_abs": float(e.umbral_abs),
        "target_dF": target,
        "status": describe_status(int(e.status)),
    }


def _emit(args, text: str):
    """The result to stdout, or atomically to ``--out``."""
    if args.out is None:
        sys.stdout.write(text)
        return
    try:
        atomic_write_bytes(args.out, text.encode("utf-8"))
    except OSError as e:
        raise CliError(f"--out {args.out}: cannot write ({e.strerror or e}).") from None


@functools.lru_cache(maxsize=4)
def _jitted_batch(fn):
    import jax

    return jax.jit(fn, static_argnames=("order", "norm", "extrapolate", "chunk"))


def _estimate_batch_jit():
    """:func:`stiffjax.estimate_batch`, jitted once per process (eager, its vmap compiles op by op:
    ~10x slower).

    Under jit the library checks shapes only: :func:`_estimate_objects` has
    checked the values (finite, >= 0, in range unless ``--extrapolate``) per object.
    """
    import stiffjax as sj

    return _jitted_batch(sj.estimate_batch)  # keyed by the function: a test may wrap it


def _estimate_objects(args, tmap, rows, noise) -> int:
    """``stiffjax estimate`` on a samples.csv with an ``object`` column: one result per object.

    The objects with the same number of samples are estimated by one
    (jitted) :func:`stiffjax.estimate_batch` call.
    """
    import jax

    import stiffjax as sj

    path = args.samples
    if "force" in rows[0] and args.force is not None:
        raise CliError(
            f"{path}: both --force {args.force:g} and a force column (a target per object) are "
            "given: drop --force, or drop the column."
        )
    if "force" not in rows[0] and args.force is None:
        raise CliError(
            f"--force is required for {path}: the desired grasp force F_T [N] of every object; or "
            "add a force column, a target per object."
        )
    labels, objs = read_sample_groups(path, rows, noise, args.force, args.contact_force)
    top = float(tmap.row_dF[-1])
    for label, (dF, _, force, lines) in zip(labels, objs):
        where = f"{path}: row {lines[0]}: object {label!r}"
        if args.order > len(dF):
            raise CliError(
                f"{where}: --order {args.order} needs >= {args.order} samples, the object has "
                f"{len(dF)}: lower --order (2 = a straight line) or take more samples."
            )
        # the same target for all: the flag's message; else the object's row
        _check_target(
            args,
            f"--force {args.force:g}" if args.force is not None else f"{where}: force {force:g}",
            force - args.contact_force,
            tmap,
        )
        if dF.max() > top and not args.extrapolate:
            raise CliError(
                f"{path}: row {lines[int(np.argmax(dF))]}: object {label!r}: a sample's dF "
                f"{dF.max():.4g} is above the learned range 0..{top:.4g} of {args.map}: learn "
                "curves "
                "over a wider force range or pass --extrapolate."
            )
    by_count = {}
    for i, (dF, _, _, _) in enumerate(objs):
        by_count.setdefault(len(dF), []).append(i)
    results = [None] * len(objs)
    for n, idx in by_count.items():
        targets = [objs[i][2] - args.contact_force for i in idx]
        try:
            e = _estimate_batch_jit()(
                tmap,
                np.stack([objs[i][0] for i in idx]),
                np.stack([objs[i][1] for i in idx]),
                np.array(targets),
                args.umbral,
                order=args.order,
                norm=args.norm,
                extrapolate=args.extrapolate,
            )
        except sj.StiffjaxInputError as err:
            raise CliError(
                f"{path}: the objects with {n} samples: "
                + str(err).replace("pass extrapolate=True", "pass --extrapolate")
            ) from None
        e = jax.device_get(e)
        for k, i in enumerate(idx):
            one = jax.tree_util.tree_map(lambda x: x[k], e)
            results[i] = (_record(one, args.umbral, targets[k]), int(one.status))
    if args.json:
        text = (
            json.dumps([{"object": label, **res} for label, (res, _) in zip(labels, results)])
            + "\n"
        )
    else:
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(["object", "dtheta", "dp", "column", "novel", "status", "flags"])
        for label, (res, status) in zip(labels, results):
            flags = "|".join(name for bit, name in STATUS_NAMES.items() if status & bit)
            w.writerow(
                [
                    label,
                    repr(res["dtheta"]),
                    repr(res["dp"]),
                    res["column"],
                    "true" if res["novel"] else "false",
                    status,
                    flags,
                ]
            )
        text = buf.getvalue()
    _emit(args, text)
    return 0


def _check_estimate_flags(args) -> float:
    """Flag values, before any file is read, named as flags (the library would name its
    keywords)."""
    if args.force is not None and not (np.isfinite(args.force) and args.force > 0):
        raise CliError(f"--force must be a positive, finite force [N], got {args.force}.")
    if not np.isfinite(args.contact_force):
        raise CliError(f"--contact-force must be a finite force [N], got {args.contact_force}.")
    if args.force is not None and args.force <= args.contact_force:
        raise CliError(
            f"--force {args.force:g} must be above --contact-force {args.contact_force:g}: "
            "the target is the increment F_T - F_0 from first contact."
        )
    if not (np.isfinite(args.umbral) and args.umbral >= 0):
        raise CliError(
            f"--umbral must be a finite percentage >= 0 (U; 0 = every object is novel), "
            f"got {args.umbral}."
        )
    if args.order < 1:
        raise CliError(
            "--order must be >= 1 (the number of polynomial coefficients of Eq. 5: 1 = a "
            "constant, "
            f"2 = a straight line), got {args.order}."
        )
    return _noise(args)


def _load_map(path):
    """``load_map``, with any file that is not a readable map reported as such (not numpy's
    reason)."""
    import stiffjax as sj

    not_map = (
        f"{path}: not a stiffjax map (expected the .npz written by `stiffjax learn` or "
        "stiffjax.save_map); the command is `stiffjax estimate MAP.npz SAMPLES.csv`."
    )
    if os.path.isfile(path) and not os.access(
        path, os.R_OK
    ):  # is_zipfile would call it "not a map"
        raise CliError(f"{path}: cannot read the map file (permission denied).")
    # an .npz is a zip: anything else (a CSV, a .npy, a truncated download) cannot be a map
    if os.path.isdir(path) or (os.path.exists(path) and not zipfile.is_zipfile(path)):
        raise CliError(not_map)
    try:
        return sj.load_map(path)
    except sj.StiffjaxInputError as e:
        if "cannot read map file" in str(e) or "not a stiffjax map" in str(e):
            raise CliError(not_map) from None
        raise CliError(str(e)) from None


def _noise(args) -> float:
    if not (np.isfinite(4.0 * args.noise) and args.noise >= 0):
        raise CliError(f"--noise must be a sensor noise std >= 0 [N], got {args.noise}.")
    return float(args.noise)


_NOISE_HELP = "force sensor noise std [N]: tolerate readings that noisy (see --help-csv)"


def build_parser():
    p = argparse.ArgumentParser(
        prog="stiffjax",
        description="Tactile stiffness estimation with a topographic map.",
        epilog="CSV formats: see `stiffjax --help-csv`.",
    )
    p.add_argument("--help-csv", action="store_true", help="describe the CSV columns and exit")
    sub = p.add_subparsers(dest="cmd")
    a = sub.add_parser("learn", help="learn a map from training presses (curves.csv)")
    a.add_argument("curves")
    a.add_argument("--out", required=True, help="map file to write (.npz)")
    a.add_argument(
        "--rows", type=int, default=64, help="dF rows of the map, 0..dF-max (default 64)"
    )
    a.add_argument(
        "--capacity", type=int, default=0, help="max columns (default max(4 x objects, 64))"
    )
    a.add_argument("--points", type=int, default=0, help="readings per press after resampling")
    a.add_argument("--dF-max", dest="dF_max", type=float, default=None, help="top of the row grid")
    a.add_argument("--noise", type=float, default=0.0, help=_NOISE_HELP)
    a.add_argument("--json", action="store_true")
    b = sub.add_parser("estimate", help="estimate the displacement for a target force")
    b.add_argument("map")
    b.add_argument("samples")
    b.add_argument(
        "--force",
        type=float,
        default=None,
        help="desired grasp force F_T [N] (of every object); required unless samples.csv has "
        "object and force columns",
    )
    b.add_argument(
        "--contact-force", type=float, default=0.0, help="F_0 the samples' dF is measured from"
    )
    b.add_argument("--umbral", type=float, default=10.0, help="U in percent (default 10)")
    b.add_argument(
        "--order",
        type=int,
        default=2,
        help="number of polynomial coefficients of Eq. 5 fitted through the samples' errors, "
        "not the degree: 1 = a constant, 2 = a straight line (default), 3 = a parabola; "
        "at most the number of samples",
    )
    b.add_argument(
        "--norm",
        choices=UMBRAL_NORMS,
        default="training",
        help="what U = 100%% stands for, one of %(choices)s (default %(default)s; "
        "see stiffjax.umbral_unit)",
    )
    b.add_argument(
        "--extrapolate",
        action="store_true",
        help="allow samples and target above the learned dF range (flagged in the status)",
    )
    b.add_argument("--noise", type=float, default=0.0, help=_NOISE_HELP)
    b.add_argument("--json", action="store_true")
    b.add_argument(
        "--out",
        default=None,
        metavar="FILE",
        help="write the result to FILE (atomically) instead of stdout",
    )
    return p


def main(argv=None) -> int:
    p = build_parser()
    args = p.parse_args(argv)
    if args.help_csv:
        print(__doc__)
        return 0
    if args.cmd is None:
        p.print_help()
        return EXIT_BAD_INPUT
    try:
        return {"learn": cmd_learn, "estimate": cmd_estimate}[args.cmd](args)
    except CliError as e:
        print(f"stiffjax: error: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())

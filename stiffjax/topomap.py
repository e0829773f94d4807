"""The topographic map (Section 3.1, Figs. 2-3): learning, reading, growth.

Rows are a uniform grid of force increments ΔF from first contact; columns
are learned objects; cell Z_ij is the Δθ that produced row i's ΔF on object
j.  The map has a fixed ``capacity`` of columns with an ``active`` mask, so
growth (:func:`add_curve`) keeps every shape static and jits.

Reading between rows is linear interpolation along ΔF.  Above the learned
range ``row_dF[-1]`` the last row segment is extended linearly; the public
functions refuse such reads eagerly unless ``extrapolate=True`` and flag
them with a status bit under ``jit``.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from . import validate
from .status import Status
from .types import TopoMap


# ---------------------------------------------------------------- helpers
def mean_over_rows(v):
    """Trapezoid mean of ``v`` over the uniform row grid (axis 0).

    With uniform rows the area ∫ v dΔF divided by the span is the trapezoid
    sum over ``rows - 1`` intervals; no grid spacing is needed.
    """
    r = v.shape[0]
    return (jnp.sum(v, axis=0) - 0.5 * (v[0] + v[-1])) / (r - 1)


def curve_distance(za, zb):
    """Pointwise distance of two columns in the metric of Eq. 3: ``sqrt|za² - zb²|``."""
    return jnp.sqrt(jnp.abs(za**2 - zb**2))


def row_coords(tmap: TopoMap, dF):
    """Row index ``i`` and fraction ``t`` for reading at ``dF`` (any shape).

    Rows are uniform, so the lookup is arithmetic (no search): this is the
    estimator's hot path.  ``t > 1`` above the learned range (linear
    extrapolation of the last segment).
    """
    step = tmap.row_dF[1] - tmap.row_dF[0]
    pos = jnp.asarray(dF, tmap.z.dtype) / step
    i = jnp.clip(jnp.floor(pos), 0, tmap.rows - 2).astype(jnp.int32)
    return i, pos - i


def read_rows(tmap: TopoMap, dF):
    """Every column of the map read at force increment(s) ``dF``.

    Args:
      tmap: the map.
      dF: array of force increments, any shape ``S``.

    Returns:
      ``S + [capacity]`` interpolated Z values (zeros in inactive columns).
    """
    i, t = row_coords(tmap, dF)
    t = t[..., None]
    return tmap.z[i] * (1.0 - t) + tmap.z[i + 1] * t


def read_cell(tmap: TopoMap, dF, column):
    """Z of one column at force increment(s) ``dF`` (broadcasts)."""
    i, t = row_coords(tmap, dF)
    return tmap.z[i, column] * (1.0 - t) + tmap.z[i + 1, column] * t


def resample_curve(curve_dF, curve_dtheta, row_dF):
    """Δθ of one pressed curve at the row grid's ΔF values.

    The curve passes through first contact (0, 0) by definition of the
    increments, so that point is prepended.  A running maximum on ΔF makes
    a noisy curve monotone before interpolation (a sensor dip must not fold
    the curve back); above the curve's last point the last segment is
    extended linearly.

    Args:
      curve_dF, curve_dtheta: ``[points]`` the press, Δθ increasing.
      row_dF: ``[rows]`` the map's row grid.

    Returns:
      ``([rows] column of Z values, bool: rows were extrapolated)``.
    """
    dtype = jnp.result_type(curve_dF, curve_dtheta, jnp.float32)
    xp = jnp.concatenate([jnp.zeros(1, dtype), jax.lax.cummax(jnp.asarray(curve_dF, dtype))])
    fp = jnp.concatenate([jnp.zeros(1, dtype), jnp.asarray(curve_dtheta, dtype)])
    z = jnp.interp(row_dF, xp, fp)
    dx = xp[-1] - xp[-2]
    slope = jnp.where(dx > 0, (fp[-1] - fp[-2]) / jnp.where(dx > 0, dx, 1.0), 0.0)
    above = row_dF > xp[-1]
    z = jnp.where(above, fp[-1] + slope * (row_dF - xp[-1]), z)
    return z, jnp.any(above)


def check_curves(curves_dF, curves_dtheta) -> None:
    """The checks :func:`learn_map` makes on its curves, without building a map.

    For callers that jit :func:`learn_map` (a traced argument skips the value
    checks) and want its clear errors first, on concrete curves, in NumPy.

    Args:
      curves_dF, curves_dtheta: ``[n_objects, points]`` learning curves.

    Raises:
      StiffjaxInputError: wrong shapes, fewer than 2 points, non-finite or
        negative values, a curve whose ΔF or Δθ does not increase.
    """
    _validate_curves(curves_dF, curves_dtheta)


def _validate_curves(curves_dF, curves_dtheta, two_d=True):
    names = ("curves_dF", "curves_dtheta") if two_d else ("curve_dF", "curve_dtheta")
    validate.check_ndim(
        names[0],
        curves_dF,
        2 if two_d else 1,
        "Pass one curve per row: [n_objects, points]." if two_d else "Pass one curve: [points].",
    )
    validate.check_same_shape(names[0], curves_dF, names[1], curves_dtheta)
    if np.shape(curves_dF)[-1] < 2:
        validate.fail(
            f"{names[0]}: a curve needs at least 2 points, got {np.shape(curves_dF)[-1]}."
        )
    if validate.is_concrete(curves_dF, curves_dtheta):
        validate.check_finite_nonneg(names[0], curves_dF)
        validate.check_finite_nonneg(names[1], curves_dtheta)
        validate.check_increasing_curves(names[0], curves_dF, names[1], curves_dtheta)


# ---------------------------------------------------------------- learning
def curves_status(curves_dF, curves_dtheta, dF_max=None):
    """The status bits :func:`learn_map` reports for its curves (jit-safe, int32 scalar).

    ``Status.NONFINITE``: a value that is not finite or is negative, or a
    ``dF_max`` that is not finite and > 0.  ``Status.SAMPLES_UNORDERED``: a
    curve that is not a press (Δθ not strictly increasing, ΔF falling, or no
    force increase at all); :func:`resample_curve` still makes a column of
    it (running maxima of ΔF), but it does not describe an object.  0 when
    the eager checks of :func:`check_curves` would pass.
    """
    cdF = jnp.asarray(curves_dF)
    cdt = jnp.asarray(curves_dtheta)
    finite = jnp.all(jnp.isfinite(cdF)) & jnp.all(jnp.isfinite(cdt))
    bad = ~finite | jnp.any(cdF < 0) | jnp.any(cdt < 0)
    if dF_max is not None:
        top = jnp.asarray(dF_max)
        bad = bad | ~jnp.isfinite(top) | (top <= 0)
    unordered = (
        jnp.any(jnp.diff(cdt, axis=-1) <= 0)
        | jnp.any(jnp.diff(cdF, axis=-1) < 0)
        | jnp.any(cdF[..., -1] <= cdF[..., 0])
    )
    return (
        jnp.where(bad, int(Status.NONFINITE), 0)
        | jnp.where(unordered & ~bad, int(Status.SAMPLES_UNORDERED), 0)
    ).astype(jnp.int32)


def learn_map(
    curves_dF,
    curves_dtheta,
    rows: int = 64,
    capacity: int = 256,
    dF_max=None,
    *,
    with_status: bool = False,
):
    """Learning phase: build a map from the pressed curves of training objects.

    Each training object was pressed with small joint increments from first
    contact (Fig. 2); its (ΔF, Δθ) points are resampled onto a uniform row
    grid ``0 .. dF_max``.

    Args:
      curves_dF, curves_dtheta: ``[n_objects, points]`` one press per row,
        both strictly increasing along the row.
      rows: R, number of ΔF rows (static).
      capacity: C, maximum number of columns the map may grow to (static).
      dF_max: top of the row grid.  Default: the smallest of the curves'
        maximum ΔF, so no training column is extrapolated.
      with_status: also return the status bits of the curves
        (:func:`curves_status`): the only report of bad curves under ``jit``,
        where the value checks cannot run.

    Returns:
      A :class:`TopoMap` whose first ``n_objects`` columns are active and
      whose ``gap`` (unit of U) is the mean displacement gap between
      consecutive training curves ordered by stiffness; with ``with_status``
      the pair ``(map, status)``, ``status`` an int32 scalar (0 = ok; a map
      whose ``z``, ``row_dF`` or ``gap`` is not finite also sets
      ``Status.NONFINITE``).  Estimates against a map holding NaN or inf carry
      ``Status.NONFINITE`` (:func:`stiffjax.estimator.flag_nonfinite`).

    Raises:
      StiffjaxInputError: wrong shapes, non-finite/negative or non-monotonic
        curves, fewer than 2 curves, ``capacity`` below the training set,
        ``rows`` or ``capacity`` that is not an integer count.
    """
    rows = validate.check_count("rows", rows, 2)
    capacity = validate.check_count("capacity", capacity, 1)
    _validate_curves(curves_dF, curves_dtheta)
    n = np.shape(curves_dF)[0]
    if n < 2:
        validate.fail(
            "learn_map needs at least 2 training curves (U is measured between consecutive "
            f"curves), got {n}."
        )
    if capacity < n:
        validate.fail(
            f"capacity={capacity} is smaller than the training set ({n} curves): raise capacity."
        )
    curves_dF = jnp.asarray(curves_dF, jnp.float32)
    curves_dtheta = jnp.asarray(curves_dtheta, jnp.float32)
    if dF_max is None:
        dF_max = jnp.min(curves_dF[:, -1])
    elif validate.is_concrete(dF_max):
        validate.check_scalar_range("dF_max", dF_max, lo=0.0, lo_open=True)
    row_dF = jnp.linspace(0.0, 1.0, rows, dtype=jnp.float32) * dF_max
    cols, _ = jax.vmap(resample_curve, in_axes=(0, 0, None))(curves_dF, curves_dtheta, row_dF)
    z = jnp.zeros((rows, capacity), jnp.float32).at[:, :n].set(cols.T)
    col_mean = jnp.zeros(capacity, jnp.float32).at[:n].set(mean_over_rows(cols.T))
    # Umbral unit (Fig. 5): mean over consecutive pairs (by stiffness) of the
    # area between the curves divided by the ΔF span.  DP is a max of Eq. 3
    # errors, sqrt|Δθ² - Z²|, which for close curves is ~sqrt(2 Z |ΔZ|), far
    # above |ΔZ|; measuring the area in that same metric is what makes
    # U = 100 % mean "as far as the next learned curve" (the paper's Fig. 6:
    # at 100 % an object between learned curves is not added).
    order = jnp.argsort(col_mean[:n])
    sorted_cols = cols[order]
    gap = jnp.mean(mean_over_rows(curve_distance(sorted_cols[1:], sorted_cols[:-1]).T))
    gap_dtheta = jnp.mean(mean_over_rows(jnp.abs(sorted_cols[1:] - sorted_cols[:-1]).T))
    tmap = TopoMap(
        z=z,
        row_dF=row_dF,
        active=jnp.arange(capacity) < n,
        size=jnp.asarray(n, jnp.int32),
        col_mean=col_mean,
        gap=gap,
        gap_dtheta=gap_dtheta,
        dropped=jnp.asarray(0, jnp.int32),
    )
    if not with_status:
        return tmap
    finite = jnp.all(jnp.isfinite(z)) & jnp.all(jnp.isfinite(row_dF)) & jnp.isfinite(gap)
    status = curves_status(curves_dF, curves_dtheta, dF_max) | jnp.where(
        finite, 0, int(Status.NONFINITE)
    )
    return tmap, status.astype(jnp.int32)


def empty_like(tmap: TopoMap, keep: int) -> TopoMap:
    """The map with only its first ``keep`` columns (e.g. the training set)."""
    mask = jnp.arange(tmap.capacity) < keep
    return tmap._replace(
        z=jnp.where(mask[None, :], tmap.z, 0.0),
        active=mask,
        size=jnp.asarray(keep, jnp.int32),
        col_mean=jnp.where(mask, tmap.col_mean, 0.0),
        dropped=jnp.asarray(0, jnp.int32),
    )


def compact_map(tmap: TopoMap, spare: int = 0) -> TopoMap:
    """The map with its capacity cut to the active columns (+ ``spare`` free ones).

    Estimation scans every column of the capacity (inactive ones masked), so
    a batch of estimates against a map that is 64 of 256 full does 4x the
    work it needs; compacting first removes it.  Eager only (the new
    capacity is a shape).
    """
    if not validate.is_concrete(tmap.size):
        validate.fail("compact_map needs a concrete map (call it outside jit).")
    spare = validate.check_count("spare", spare, 0)
    n = int(tmap.size)
    pad = lambda x, fill: jnp.concatenate(
        [x[..., :n], jnp.full(x.shape[:-1] + (spare,), fill, x.dtype)], axis=-1
    )
    return tmap._replace(
        z=pad(tmap.z, 0), active=pad(tmap.active, False), col_mean=pad(tmap.col_mean, 0)
    )


# ---------------------------------------------------------------- growth
def add_column(tmap: TopoMap, column, do_add=True, slot=None):
    """Write a resampled column when ``do_add`` (jit-safe), only that column.

    Args:
      tmap: the map.
      column: ``[rows]`` the new column (from :func:`resample_curve`).
      do_add: bool scalar, whether to add it.
      slot: column index to write; default ``tmap.size`` (columns stay
        contiguous).  A caller that reserves a fresh slot per object (the
        stream's ``slots="per_object"``) passes an index that is the same
        for every vmapped map, so the write stays one dynamic-update-slice
        in place instead of a batched scatter that XLA copies the whole map
        around.

    Returns:
      ``(new map, added: bool, status)``; when there is no room the column is
      dropped, ``tmap.dropped`` counts it and ``Status.CAPACITY_FULL`` is set.
    """

    do_add = jnp.asarray(do_add)
    j = tmap.size if slot is None else jnp.asarray(slot, jnp.int32)
    room = (j < tmap.capacity) & (tmap.size < tmap.capacity)
    added = do_add & room
    j = jnp.minimum(j, tmap.capacity - 1)
    old = jax.lax.dynamic_slice_in_dim(tmap.z, j, 1, axis=1)[:, 0]
    new = jnp.where(added, column.astype(tmap.z.dtype), old)
    z = jax.lax.dynamic_update_slice_in_dim(tmap.z, new[:, None], j, axis=1)
    set1 = lambda a, v: jax.lax.dynamic_update_slice_in_dim(
        a, jnp.reshape(v, (1,)).astype(a.dtype), j, 0
    )
    out = tmap._replace(
        z=z,
        active=set1(tmap.active, tmap.active[j] | added),
        size=tmap.size + added.astype(jnp.int32),
        col_mean=set1(tmap.col_mean, jnp.where(added, mean_over_rows(new), tmap.col_mean[j])),
        dropped=tmap.dropped + (do_add & ~room).astype(jnp.int32),
    )
    status = jnp.where(do_add & ~room, Status.CAPACITY_FULL, Status.OK).astype(jnp.int32)
    return out, added, status


def add_curve(tmap: TopoMap, curve_dF, curve_dtheta, extrapolate: bool = False) -> TopoMap:
    """Learn a novel object: its full press becomes a new column (map grows).

    Section 3.1: when DP > U "the system generates a sequence of position
    increments, in order to add in the cell of the neural net the new
    obtained values".

    Args:
      tmap: the map.
      curve_dF, curve_dtheta: ``[points]`` the object's press from contact.
      extrapolate: allow a press that stops short of the learned ΔF range
        (its last segment is extended); otherwise that raises eagerly.

    Returns:
      The new map; ``size`` is one larger.  Under ``jit`` a full map is left
      unchanged and ``dropped`` grows by one.

    Raises:
      StiffjaxInputError: bad curve, curve short of the range, map full.
    """
    _validate_curves(curve_dF, curve_dtheta, two_d=False)
    column, _ = resample_curve(curve_dF, curve_dtheta, tmap.row_dF)
    if validate.is_concrete(tmap.size, tmap.row_dF, curve_dF):
        # (in NumPy: under an outer jit, jnp results of concrete arrays are still traced)
        if int(np.asarray(tmap.size)) >= tmap.capacity:
            validate.fail(
                f"the map is full (capacity {tmap.capacity}): learn it again with a larger "
                "capacity "
                "or raise the umbral U so fewer objects are added."
            )
        top = float(np.asarray(tmap.row_dF)[-1])
        reach = float(np.max(np.asarray(curve_dF, np.float32)))
        if reach < top and not extrapolate:  # (resample_curve's rows above the press)
            validate.fail(
                f"curve_dF stops at {reach:.4g}, short of the learned range {top:.4g}: press the "
                "object through the whole range, or pass extrapolate=True."
            )
    new, _, _ = add_column(tmap, column)
    return new


def validate_map(tmap: TopoMap):
    """Shape checks of a map passed in by a user (e.g. after :func:`load_map`)."""
    if not isinstance(tmap, TopoMap):
        validate.fail(
            f"expected a TopoMap (from stiffjax.learn_map or load_map), got {type(tmap).__name__}."
        )
    if np.ndim(tmap.z) != 2 or np.shape(tmap.row_dF) != (np.shape(tmap.z)[0],):
        validate.fail(
            f"malformed TopoMap: z {np.shape(tmap.z)} and row_dF {np.shape(tmap.row_dF)} disagree."
        )


def check_map_values(tmap: TopoMap, name: str = "tmap") -> None:
    """Eager value checks of a map (concrete arrays): refuse one no estimate can use.

    Raises:
      StiffjaxInputError: ``row_dF`` not finite, not starting at 0 or not
        increasing; a non-finite or negative cell in an active column;
        ``gap`` or ``gap_dtheta`` not finite and >= 0; ``size`` not the
        number of active columns.
    """
    validate_map(tmap)
    fix = "relearn it (stiffjax.learn_map) or load an undamaged file"
    row_dF = np.asarray(tmap.row_dF, np.float64)
    if not (np.all(np.isfinite(row_dF)) and row_dF[0] == 0 and np.all(np.diff(row_dF) > 0)):
        validate.fail(f"{name}.row_dF must rise from 0 in finite steps: {fix}.")
    active = np.asarray(tmap.active, bool)
    if active.shape != (tmap.capacity,) or int(tmap.size) != int(active.sum()):
        validate.fail(
            f"{name}: size {int(tmap.size)} disagrees with its active mask "
            f"({int(active.sum())} of {active.size} columns): {fix}."
        )
    z = np.asarray(tmap.z)[:, active]
    if not np.all(np.isfinite(z) & (z >= 0)):
        row, k = np.argwhere(~(np.isfinite(z) & (z >= 0)))[0]
        col = int(np.flatnonzero(active)[k])
        validate.fail(
            f"{name}.z[{int(row)}, {col}] (an active column) is {float(z[row, k])!r}: {fix}."
        )
    for field in ("gap", "gap_dtheta"):
        v = float(getattr(tmap, field))
        if not (np.isfinite(v) and v >= 0):
            validate.fail(f"{name}.{field} is {v!r}, not a finite gap >= 0: {fix}.")


__all__ = [
    "check_map_values",
    "learn_map",
    "curves_status",
    "compact_map",
    "add_curve",
    "add_column",
    "read_rows",
    "read_cell",
    "resample_curve",
    "mean_over_rows",
    "empty_like",
    "validate_map",
]

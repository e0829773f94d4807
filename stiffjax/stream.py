"""The actuation phase over a stream of unknown objects (``lax.scan``).

Each object is estimated from its initial samples; a novel one (DP > U) is
pressed through the whole range and added as a new column, so the map seen
by the next object depends on every earlier decision: the stream is
sequential per U, which is why :func:`run_stream` is a scan and the U sweep
is a ``vmap`` over it.

Capacity policy: once the map is full, novel objects are no longer added;
they keep their interpolated estimate, ``added`` is False, their status
carries ``Status.CAPACITY_FULL`` and ``tmap.dropped`` counts them.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from . import validate
from .estimator import check_options, estimate_unchecked
from .status import Status
from .topomap import (
    add_column,
    mean_over_rows,
    read_rows,
    resample_curve,
    row_coords,
    validate_map,
)
from .types import Stream, StreamOut, TopoMap

# Objects per iteration of the per_object scan's loop (lax.scan's unroll): a step is a few
# small kernels, so on an accelerator the loop's own cost per iteration is a large part of it;
# unrolling multiplies the compile time.  benchmarks/stream_scan.py --unroll measures both.
SCAN_UNROLL = 1


class _Step(NamedTuple):
    dtheta: jax.Array
    dp: jax.Array
    column: jax.Array
    novel: jax.Array
    added: jax.Array
    map_size: jax.Array
    status: jax.Array


def _check_stream(tmap: TopoMap, stream: Stream, umbral, order: int, norm: str, generator: str):
    validate_map(tmap)
    if not isinstance(stream, Stream):
        validate.fail(f"expected a stiffjax.Stream, got {type(stream).__name__}.")
    validate.check_ndim("stream.samples_dF", stream.samples_dF, 2, "Shape [objects, n_samples].")
    validate.check_same_shape(
        "stream.samples_dF", stream.samples_dF, "stream.samples_dtheta", stream.samples_dtheta
    )
    validate.check_ndim("stream.curves_dF", stream.curves_dF, 2, "Shape [objects, points].")
    validate.check_same_shape(
        "stream.curves_dF", stream.curves_dF, "stream.curves_dtheta", stream.curves_dtheta
    )
    n_obj, n = np.shape(stream.samples_dF)
    if np.shape(stream.curves_dF)[0] != n_obj or np.shape(stream.target_dF) != (n_obj,):
        validate.fail(
            f"stream fields disagree on the number of objects: samples {n_obj}, curves "
            f"{np.shape(stream.curves_dF)[0]}, target_dF {np.shape(stream.target_dF)}."
        )
    check_options(n, order, norm, generator)
    if validate.is_concrete(stream):
        for name in ("samples_dF", "samples_dtheta", "target_dF"):
            validate.check_finite_nonneg(f"stream.{name}", getattr(stream, name))
        c_dF, c_dt = np.asarray(stream.curves_dF), np.asarray(stream.curves_dtheta)
        missing = np.all(np.isnan(c_dF), axis=1) & np.all(np.isnan(c_dt), axis=1)
        for name, c in (("curves_dF", c_dF), ("curves_dtheta", c_dt)):
            validate.check_finite_nonneg(f"stream.{name} (objects with a press)", c[~missing])
        if np.any(np.asarray(stream.target_dF) <= 0):
            validate.fail(
                "stream.target_dF must be > 0 for every object (F_T above the contact force F_0)."
            )
    validate.check_umbral(umbral, "For several U, jax.vmap run_stream over U.")


def stream_columns(tmap: TopoMap, stream: Stream):
    """Every stream object's curve resampled onto the map's rows: ``[objects, rows]``.

    An object with no press through the range (its curve rows all NaN) gets
    a NaN column: :func:`run_stream` never adds it.

    Independent of U, so it is computed once outside the scan (and once for
    all U values under ``vmap``).
    """
    cols, _ = jax.vmap(resample_curve, in_axes=(0, 0, None))(
        stream.curves_dF, stream.curves_dtheta, tmap.row_dF
    )
    return cols.astype(tmap.z.dtype)


def run_stream(
    tmap: TopoMap,
    stream: Stream,
    umbral,
    *,
    order: int = 2,
    norm: str = "training",
    generator: str = "monotone",
    columns=None,
    slots: str = "compact",
) -> StreamOut:
    """Estimate a stream of objects in order, growing the map with novel ones.

    Args:
      tmap: the learned map (its free capacity is where novel objects go).
      stream: the objects, see :class:`Stream`.  An object that was not
        pressed through the range has its curve rows all NaN: it is
        estimated like any other, but never added (``added`` False, also
        when novel; not counted in ``dropped``).
      umbral: U in percent (scalar; ``vmap`` over it for a sweep).
      order: Eq. 5 polynomial's number of coefficients (``generator="paper"``).
      norm: umbral normalisation (:func:`stiffjax.estimator.umbral_unit`).
      generator: the joint displacement generator (:func:`stiffjax.estimate`).
      columns: optional precomputed :func:`stream_columns` (a sweep passes it
        so the resampling is shared across U and seeds).
      slots: where novel objects go.  ``"compact"``: the next free column
        (``tmap.size``), so the map fills up densely.  ``"per_object"``:
        object k of the stream owns column ``size0 + k`` (``size0`` = the
        map's size on entry), active only if k was novel; the map needs
        ``capacity >= size0 + objects`` and keeps gaps.  Every candidate
        column is then known before the scan, which carries only the active
        mask: under ``vmap`` over U no step copies or writes a map (the
        fast path of a sweep).  Estimates, novelty and map sizes are
        identical; only ``column`` numbering differs.

    Returns:
      :class:`StreamOut` with per-object results and the final map.
    """
    _check_stream(tmap, stream, umbral, order, norm, generator)
    n_obj = np.shape(stream.target_dF)[0]
    if slots not in ("compact", "per_object"):
        validate.fail(f"slots must be 'compact' or 'per_object', got {slots!r}.")
    if (
        slots == "per_object"
        and validate.is_concrete(tmap.size)
        and int(tmap.size) + n_obj > tmap.capacity
    ):
        validate.fail(
            f"slots='per_object' needs capacity >= size + objects = {int(tmap.size) + n_obj}, "
            f"got {tmap.capacity}: learn the map with a larger capacity or use slots='compact'."
        )
    if columns is None:
        columns = stream_columns(tmap, stream)
    dtype = tmap.z.dtype
    pressed = jnp.all(jnp.isfinite(columns), axis=1)  # objects with a press through the range
    columns = jnp.where(pressed[:, None], columns, 0.0).astype(dtype)
    umbral = jnp.asarray(umbral, dtype)

    size0 = tmap.size
    xs = (
        jnp.asarray(stream.samples_dF, dtype),
        jnp.asarray(stream.samples_dtheta, dtype),
        jnp.asarray(stream.target_dF, dtype),
        columns,
        jnp.arange(n_obj, dtype=jnp.int32),
        pressed,
    )

    def finish(est, tm_before, tm_after, added, cap_status, col, t_dF, slot):
        # A learned object is estimated from its own new column.
        i, t = row_coords(tm_before, t_dF)
        own = col[i] * (1.0 - t) + col[i + 1] * t
        dtheta = jnp.where(added, own, est.dtheta)
        nonfinite = ~(jnp.isfinite(dtheta) & jnp.isfinite(est.dp))
        return _Step(
            dtheta=dtheta,
            dp=est.dp,
            column=jnp.where(added, slot, est.column),
            novel=est.novel,
            added=added,
            map_size=tm_after.size,
            status=est.status | cap_status | jnp.where(nonfinite, int(Status.NONFINITE), 0),
        )

    if slots == "compact":

        def step(tm: TopoMap, x):
            s_dF, s_dt, t_dF, col, _, ok = x
            est = estimate_unchecked(
                tm, s_dF, s_dt, t_dF, umbral, order=order, norm=norm, generator=generator
            )
            new, added, cap_status = add_column(tm, col, est.novel & ok)
            return new, finish(est, tm, new, added, cap_status, col, t_dF, tm.size)

        final, out = jax.lax.scan(step, tmap, xs)
        return StreamOut(*out, tmap=final)

    # per_object: every candidate column (the map's + one per stream object)
    # is written once, before the scan; the scan carries the active mask,
    # counters and the next object's column errors.  The columns do not
    # depend on U, so under vmap over U they stay one shared array and no
    # step copies or rewrites a map.
    z_all = jax.lax.dynamic_update_slice_in_dim(tmap.z, columns.T, size0, axis=1)
    mean_all = jax.lax.dynamic_update_slice_in_dim(
        tmap.col_mean, mean_over_rows(columns.T), size0, 0
    )
    base = tmap._replace(z=z_all, col_mean=mean_all)

    # Each step also computes the next object's squared errors over every column (they do not
    # depend on the mask) and carries them: its masked argmin then reads a finished [C] vector,
    # which no compiler can fuse back into (and recompute in) every U's reduction.
    nxt = lambda a: jnp.concatenate([a[1:], a[-1:]])
    xs = (*xs, nxt(xs[0]), nxt(xs[1]))

    def step_masked(carry, x):
        active, size, dropped, sse = carry
        s_dF, s_dt, t_dF, col, k, ok, next_dF, next_dt = x
        est, tm = _estimate_over(
            base, active, sse, s_dF, s_dt, t_dF, umbral, order, norm, generator
        )
        slot = size0 + k
        room = slot < tmap.capacity
        want = est.novel & ok
        added = want & room
        j = jnp.minimum(slot, tmap.capacity - 1)
        active = jax.lax.dynamic_update_slice_in_dim(active, (active[j] | added)[None], j, 0)
        new = tm._replace(
            active=active,
            size=size + added.astype(jnp.int32),
            dropped=dropped + (want & ~room).astype(jnp.int32),
        )
        cap_status = jnp.where(want & ~room, Status.CAPACITY_FULL, 0).astype(jnp.int32)
        carry = (new.active, new.size, new.dropped, column_errors(base, next_dF, next_dt))
        return carry, finish(est, tm, new, added, cap_status, col, t_dF, slot)

    sse0 = column_errors(base, xs[0][0], xs[1][0])
    (active, size, dropped, _), out = jax.lax.scan(
        step_masked, (tmap.active, tmap.size, tmap.dropped, sse0), xs, unroll=SCAN_UNROLL
    )
    final = tmap._replace(
        z=jnp.where(active[None, :], z_all, tmap.z),
        active=active,
        size=size,
        col_mean=jnp.where(active, mean_all, tmap.col_mean),
        dropped=dropped,
    )
    return StreamOut(*out, tmap=final)


def column_errors(tmap: TopoMap, samples_dF, samples_dtheta):
    """``[capacity]`` Σ_n (Δθ_n - Z_j(ΔF_n))²: what
    :func:`stiffjax.estimator.select_column` minimises over the active columns,
    computed as it computes it (inactive columns included)."""
    dtype = tmap.z.dtype
    f, d = jnp.asarray(samples_dF, dtype), jnp.asarray(samples_dtheta, dtype)
    zs = read_rows(tmap, f)  # [n, C]: the rows around each sample, interpolated
    return jnp.sum((d[:, None] - zs) ** 2, axis=0)


def _estimate_over(base: TopoMap, active, sse, s_dF, s_dt, t_dF, umbral, order, norm, generator):
    """:func:`stiffjax.estimate_unchecked` against ``base`` with the mask ``active``, moving
    only what the decision reads.

    The nearest column is the first active one of least ``sse``
    (:func:`column_errors` of these samples), as
    :func:`stiffjax.estimator.select_column` chooses it; everything after the
    choice runs on a view of the map holding only the chosen column (and, for
    the ``"bracket"`` norm, its two neighbours in stiffness order), through
    :func:`estimate_unchecked` itself, so Eqs. 3-6, the umbral unit and the
    status bits are the estimator's own.

    Under ``vmap`` over U (the sweep) the mask is the only per-U input:
    ``sse`` is computed once per stream, and each U's share of a step is a
    masked argmin over its mask.

    Returns:
      ``(Estimate, the map with mask active)``; ``Estimate.column`` indexes ``base``.
    """
    tm = base._replace(active=active)
    j = jnp.argmin(jnp.where(active, sse, jnp.inf)).astype(jnp.int32)
    cols = j[None]
    keep = jnp.ones(1, bool)
    if norm == "bracket":  # the neighbours umbral_unit reads, chosen as it chooses them
        m = base.col_mean
        below = jnp.where(active & (m < m[j]), m, -jnp.inf)
        above = jnp.where(active & (m > m[j]), m, jnp.inf)
        jb, ja = jnp.argmax(below), jnp.argmin(above)
        cols = jnp.stack([j, jb.astype(jnp.int32), ja.astype(jnp.int32)])
        keep = jnp.stack([True, jnp.isfinite(below[jb]), jnp.isfinite(above[ja])])
    view = base._replace(
        z=jnp.take(base.z, cols, axis=1),
        active=keep,
        col_mean=jnp.take(base.col_mean, cols),
    )
    est = estimate_unchecked(
        view, s_dF, s_dt, t_dF, umbral, order=order, norm=norm, generator=generator
    )
    return est._replace(column=jnp.take(cols, est.column)), tm

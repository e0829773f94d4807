"""The actuation phase over a stream of unknown objects (``lax.scan``).

Each object is estimated from its initial samples; a novel one (DP > U) is
pressed through the whole range and added as a new column, so the map seen
by the next object depends on every earlier decision: the stream is
sequential per U, which is why :func:`run_stream` is a scan and the U sweep
is a ``vmap`` over it.

Capacity policy: once the map is full, novel objects are no longer added;
they keep their interpolated estimate, ``added`` is False, their status
carries ``STATUS_CAPACITY_FULL`` and ``tmap.dropped`` counts them.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from . import validate as V
from .estimator import UMBRAL_NORMS, estimate_unchecked
from .topomap import add_column, resample_curve, row_coords, validate_map
from .types import Stream, StreamOut, TopoMap


class _Step(NamedTuple):
    dtheta: jax.Array
    dp: jax.Array
    column: jax.Array
    novel: jax.Array
    added: jax.Array
    map_size: jax.Array
    status: jax.Array


def _check_stream(tmap: TopoMap, stream: Stream, umbral, order: int, norm: str):
    validate_map(tmap)
    if not isinstance(stream, Stream):
        V.fail(f"expected a stiffjax.Stream, got {type(stream).__name__}.")
    V.check_ndim("stream.samples_dF", stream.samples_dF, 2, "Shape [objects, n_samples].")
    V.check_same_shape("stream.samples_dF", stream.samples_dF, "stream.samples_dtheta", stream.samples_dtheta)
    V.check_ndim("stream.curves_dF", stream.curves_dF, 2, "Shape [objects, points].")
    V.check_same_shape("stream.curves_dF", stream.curves_dF, "stream.curves_dtheta", stream.curves_dtheta)
    n_obj, n = np.shape(stream.samples_dF)
    if np.shape(stream.curves_dF)[0] != n_obj or np.shape(stream.target_dF) != (n_obj,):
        V.fail(f"stream fields disagree on the number of objects: samples {n_obj}, curves "
               f"{np.shape(stream.curves_dF)[0]}, target_dF {np.shape(stream.target_dF)}.")
    if n < 2:
        V.fail(f"the stream needs at least 2 samples per object, got {n}.")
    if not 1 <= order <= n:
        V.fail(f"polynomial order {order} must be between 1 and the number of samples ({n}).")
    if norm not in UMBRAL_NORMS:
        V.fail(f"unknown umbral norm {norm!r}: use one of {UMBRAL_NORMS}.")
    if V.is_concrete(stream):
        for name in ("samples_dF", "samples_dtheta", "curves_dF", "curves_dtheta", "target_dF"):
            V.check_finite_nonneg(f"stream.{name}", getattr(stream, name))
        if np.any(np.asarray(stream.target_dF) <= 0):
            V.fail("stream.target_dF must be > 0 for every object (F_T above the contact force F_0).")
    if V.is_concrete(umbral):
        V.check_scalar_range("umbral (percent)", umbral, lo=0.0)


def stream_columns(tmap: TopoMap, stream: Stream):
    """Every stream object's curve resampled onto the map's rows: ``[objects, rows]``.

    Independent of U, so it is computed once outside the scan (and once for
    all U values under ``vmap``).
    """
    cols, _ = jax.vmap(resample_curve, in_axes=(0, 0, None))(
        stream.curves_dF, stream.curves_dtheta, tmap.row_dF)
    return cols.astype(tmap.z.dtype)


def run_stream(tmap: TopoMap, stream: Stream, umbral, *, order: int = 2,
               norm: str = "training", columns=None) -> StreamOut:
    """Estimate a stream of objects in order, growing the map with novel ones.

    Args:
      tmap: the learned map (its free capacity is where novel objects go).
      stream: the objects, see :class:`Stream`.
      umbral: U in percent (scalar; ``vmap`` over it for a sweep).
      order: Eq. 5 polynomial's number of coefficients.
      norm: umbral normalisation (:func:`stiffjax.estimator.umbral_unit`).
      columns: optional precomputed :func:`stream_columns` (a sweep passes it
        so the resampling is shared across U and seeds).

    Returns:
      :class:`StreamOut` with per-object results and the final map.
    """
    _check_stream(tmap, stream, umbral, order, norm)
    if columns is None:
        columns = stream_columns(tmap, stream)
    dtype = tmap.z.dtype
    umbral = jnp.asarray(umbral, dtype)

    def step(tm: TopoMap, x):
        s_dF, s_dt, t_dF, col = x
        est = estimate_unchecked(tm, s_dF, s_dt, t_dF, umbral, order=order, norm=norm)
        new, added, cap_status = add_column(tm, col, est.novel)
        # A learned object is estimated from its own new column.
        i, t = row_coords(tm, t_dF)
        own = col[i] * (1.0 - t) + col[i + 1] * t
        out = _Step(
            dtheta=jnp.where(added, own, est.dtheta),
            dp=est.dp,
            column=jnp.where(added, tm.size, est.column),
            novel=est.novel,
            added=added,
            map_size=new.size,
            status=est.status | cap_status,
        )
        return new, out

    xs = (jnp.asarray(stream.samples_dF, dtype), jnp.asarray(stream.samples_dtheta, dtype),
          jnp.asarray(stream.target_dF, dtype), columns)
    final, out = jax.lax.scan(step, tmap, xs)
    return StreamOut(*out, tmap=final)

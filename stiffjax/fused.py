"""One fused GPU kernel for :func:`stiffjax.estimate` over a large batch (Pallas).

``jax.vmap(estimate)`` is correct everywhere but, for millions of objects,
XLA materialises the map read at every sample, ``[objects, n, capacity]``
floats, between the row gather and the column argmin (Eq. 3's nearest
column): 7.7 GB at 10^7 objects, which bounds it at ~2.5·10^9 estimates/s on
an H100.  :func:`estimate_fused` computes the same :class:`Estimate` in one
kernel: each program takes ``block`` objects, scans the active columns
``col_tile`` at a time keeping a running (min, argmin) in registers, and
finishes Eqs. 3-6 before writing the result.  Memory traffic is then the
inputs and outputs only (~80 B per object); the map (a few kB to a few MB)
stays in the L1/L2 caches.

Force control samples every object at the same ΔF_n: pass ``samples_dF`` as
``[n]`` and the map is interpolated at those levels once per column tile, not
once per object and cell (position control gives every object its own ΔF_n,
``[objects, n]``, and each lane gathers its own rows, from a transposed map
with rows i and i + 1 side by side, so that one column's rows share cache
lines and one load brings both).

On GPU the kernel is compiled by Pallas' Triton backend; elsewhere it runs in
Pallas' interpreter (slow; for tests), so results are checkable on a CPU
against :func:`stiffjax.estimate_batch`.  Restrictions: Eq. 5 is the default
straight line (``order=2``) and ``norm`` is ``"training"`` or
``"training_dtheta"`` (a per-map umbral unit); use :func:`estimate_batch`
otherwise.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from . import validate
from .displacement import monotone_displacement, paper_displacement
from .estimator import check_batch, flag_nonfinite, signed_error
from .status import Status
from .types import Estimate, TopoMap

FUSED_NORMS = ("training", "training_dtheta")
# Default (block, col_tile, num_warps, layout) per input kind, measured on an
# H100 at 3e7 objects (benchmarks/ESTIMATOR.md).  Shared levels: the
# fastest; the scan is pure arithmetic, narrow tiles keep more programs
# resident.  Per-object rows, where each cell is a gather: the best worst case
# over position-control samples and force samples passed per object.  Over
# the transposed, paired map a warp's lanes read one column (a few cache
# lines) instead of one line per lane, and one 8-byte load brings rows i and
# i + 1: 9.1e9/s and 8.5e9/s, against 5.9e9 and 6.0e9 for the row-major map
# (32, 16, 2) in the same call.  (Force rows that coincide exactly run faster
# over the row-major map, 64, 4, 1: 1.05e10/s; better still, pass them as [n].)
DEFAULT_CONFIG = {"shared": (64, 4, 1, "rows"), "per_object": (128, 8, 4, "pairs")}
LAYOUTS = ("rows", "pairs")


def line_at(xs, ys, t):
    """Eq. 5 with ``order=2``: least-squares line through ``(xs[k], ys[k])`` at ``t``.

    ``xs``/``ys`` are tuples of equal-shape arrays (one per sample): the kernel
    works on ``[block]`` vectors and cannot stack a non-power-of-two sample
    axis.  Same centring, scaling and degenerate-abscissa fallback as
    :func:`stiffjax.polyfit`, so the two agree to float rounding.
    """
    n = len(xs)
    xm = sum(xs) / n
    xsd = jnp.sqrt(sum((x - xm) ** 2 for x in xs) / n)
    degenerate = xsd <= 1e-6 * (jnp.abs(xm) + 1.0)
    xsd = jnp.where(degenerate, 1.0, xsd)
    us = [(x - xm) / xsd for x in xs]
    ym = sum(ys) / n
    suu = jnp.maximum(sum(u * u for u in us), np.finfo(np.float32).tiny)
    slope_u = jnp.where(degenerate, 0.0, sum(u * (y - ym) for u, y in zip(us, ys)) / suu)
    b1 = slope_u / xsd
    return b1 * t + (ym - b1 * xm)


def _kernel(
    meta_ref,
    ntiles_ref,
    sdf_ref,
    sdt_ref,
    tdf_ref,
    z_ref,
    pen_ref,
    dmg_ref,
    ndmg_ref,
    dtheta_ref,
    dp_ref,
    col_ref,
    novel_ref,
    err_ref,
    errt_ref,
    zt_ref,
    status_ref,
    *,
    block,
    col_tile,
    n,
    rows,
    batch,
    static_tiles,
    static_dmg,
    shared,
    layout,
    generator,
):
    from jax.experimental import pallas as pl

    # Tiles are [block, col_tile] (objects x columns) over the row-major map,
    # or [col_tile, block] over the paired map z[j, i] = (Z[i, j], Z[i+1, j])
    # (``pairs``): one column's rows are contiguous there, so lanes gathering
    # different rows of one column share cache lines instead of one line
    # each, and one 8-byte load brings both rows of a cell.
    pairs = layout == "pairs"
    ax = 0 if pairs else 1  # the tile's column axis
    lane = (lambda v: v[None, :]) if pairs else (lambda v: v[:, None])
    colv = (lambda v: v[:, None]) if pairs else (lambda v: v[None, :])
    if pairs:
        interp = lambda i, w, j: z_ref[j, i, 0] * (1.0 - w) + z_ref[j, i, 1] * w
    else:
        interp = lambda i, w, j: z_ref[i, j] * (1.0 - w) + z_ref[i + 1, j] * w

    step, top, u_abs = meta_ref[0], meta_ref[1], meta_ref[2]
    # Clamp the tail block's indices instead of masking: duplicate lanes
    # recompute and rewrite the last object's (identical) result.
    obj = jnp.minimum(pl.program_id(0) * block + jnp.arange(block), batch - 1)
    # shared: one ΔF_n per sample for every object (force control), scalars
    dF = [sdf_ref[k] if shared else sdf_ref[obj, k] for k in range(n)]
    dt = [sdt_ref[obj, k] for k in range(n)]
    t_dF = tdf_ref[obj]

    def coords(x):  # row index and fraction, as topomap.row_coords
        pos = x / step
        i = jnp.clip(jnp.floor(pos), 0, rows - 2).astype(jnp.int32)
        return i, pos - i

    ij = [coords(x) for x in dF]

    # Running minimum per (object, lane): each lane keeps the best of the
    # columns it has seen, so the cross-lane (min, argmin) reduction, which
    # costs warp shuffles, runs once at the end instead of once per tile.
    def scan_tile(tile, carry):
        best, best_t = carry
        cols = pl.ds(tile * col_tile, col_tile)
        if pairs:
            # Triton's lowering puts array-index dims before slice dims (the
            # interpreter does not): index every dim by an array
            c = (tile * col_tile + jnp.arange(col_tile))[:, None, None]
            two = jnp.arange(2)[None, None, :]

            def ztile(i, w):
                zz = z_ref[c, i[None, :, None], two]  # [col_tile, block, 2]
                # a sum of two products, as (1 - w) z_i + w z_i+1 is elsewhere
                return jnp.sum(
                    zz * jnp.where(two == 0, 1.0 - w[None, :, None], w[None, :, None]), axis=2
                )
        else:
            ztile = lambda i, w: (
                z_ref[i, cols] * (1.0 - w[:, None]) + z_ref[i + 1, cols] * w[:, None]
            )
        # The sum starts from the column's penalty (0 active, +inf inactive):
        # 0 + x is exact, so this is the masked SSE without a select per cell.
        sse = colv(pen_ref[cols])
        for (i, w), d in zip(ij, dt):
            # shared: the map at ΔF_n is the same for every object: once per tile
            zk = colv(interp(i, w, cols)) if shared else ztile(i, w)
            sse = sse + (lane(d) - zk) ** 2
        better = sse < best  # strict: a lane keeps its earliest minimum
        # the tile index, not the column: a scalar select, the lane is implied
        return jnp.where(better, sse, best), jnp.where(better, tile, best_t)

    shape = (col_tile, block) if pairs else (block, col_tile)
    init = (jnp.full(shape, jnp.inf, jnp.float32), jnp.zeros(shape, jnp.int32))
    if static_tiles is None:
        best, best_t = jax.lax.fori_loop(0, ntiles_ref[0], scan_tile, init)
    else:  # unrolled: the tile count is known when the map is
        best, best_t = init
        for tile in range(static_tiles):
            best, best_t = scan_tile(tile, (best, best_t))
    best_j = best_t * col_tile + jax.lax.broadcasted_iota(jnp.int32, shape, ax)
    # the first column among the minima, as jnp.argmin (all-inactive: column
    # 0; a non-finite sample, flagged NONFINITE, also gives 0 where argmin
    # would give the first active column: its column is not meaningful)
    m = jnp.min(best, axis=ax)
    j = jnp.min(jnp.where(best == lane(m), best_j, jnp.int32(2**30)), axis=ax)
    j = jnp.where(jnp.isfinite(m), j, 0)

    # The scan passes over a NaN distance (NaN < best is false); jnp.argmin takes the first
    # NaN.  A distance is NaN only where the object reads a non-finite cell of an active
    # column (or a sample is non-finite, flagged whatever the column): those damaged columns,
    # in increasing order, are read again here, and the first that gives NaN is the column.
    # A clean map has none: no work (none traced at all when the map is concrete).
    def damaged(k, first):
        c = jnp.full((block,), dmg_ref[k], jnp.int32)
        sse = functools.reduce(
            lambda a, b: a + b, [(d - interp(i, w, c)) ** 2 for (i, w), d in zip(ij, dt)]
        )
        return jnp.where((first < 0) & (sse != sse), c, first)

    if static_dmg != 0:
        first = jax.lax.fori_loop(0, ndmg_ref[0], damaged, jnp.full((block,), -1, jnp.int32))
        j = jnp.where(first >= 0, first, j)

    z_n = [interp(i, w, j) for i, w in ij]
    err = [signed_error(d, z) for d, z in zip(dt, z_n)]
    dp = functools.reduce(jnp.maximum, [jnp.abs(e) for e in err])
    novel = (dp > u_abs) | (u_abs <= 0)
    it, wt = coords(t_dF)
    z_t = interp(it, wt, j)
    if generator == "paper":
        err_t = line_at(dF, err, t_dF)
        dtheta, gen_status = paper_displacement(err_t, z_t)
    else:
        dtheta, gen_status = monotone_displacement(dF, dt, z_n, t_dF, z_t)
        err_t = signed_error(dtheta, z_t)

    finite = jnp.isfinite(t_dF) & (t_dF > 0)
    any_above = jnp.zeros((block,), jnp.bool_)
    for x, d in zip(dF, dt):
        finite = finite & jnp.isfinite(x) & jnp.isfinite(d) & (x >= 0) & (d >= 0)
        any_above = any_above | (x > top)
    bad = ~finite
    ok = jnp.int32(0)
    status = (
        jnp.where(t_dF > top, jnp.int32(Status.TARGET_EXTRAPOLATED), ok)
        | jnp.where(any_above, jnp.int32(Status.SAMPLE_EXTRAPOLATED), ok)
        | jnp.where(bad, jnp.int32(Status.NONFINITE), gen_status.astype(jnp.int32))
    )

    nan = jnp.float32(jnp.nan)
    dtheta_ref[obj] = jnp.where(bad, nan, dtheta)
    dp_ref[obj] = jnp.where(bad, nan, dp)
    col_ref[obj] = j
    novel_ref[obj] = novel & ~bad
    for k in range(n):
        err_ref[obj, k] = err[k]
    errt_ref[obj] = err_t
    zt_ref[obj] = z_t
    status_ref[obj] = status


def estimate_fused(
    tmap: TopoMap,
    samples_dF,
    samples_dtheta,
    target_dF,
    umbral=10.0,
    *,
    norm: str = "training",
    generator: str = "monotone",
    extrapolate: bool = False,
    block: int | None = None,
    col_tile: int | None = None,
    num_warps: int | None = None,
    num_stages: int | None = None,
    layout: str | None = None,
    interpret: bool | None = None,
) -> Estimate:
    """:func:`stiffjax.estimate_batch` (``order=2``) as one fused kernel.

    Pure and jittable; the map may be traced.  Only the columns up to the
    last active one are scanned, so a large capacity with few active columns
    costs what the active ones cost: an unrolled loop when the map is
    concrete at trace time (closed over, or called eagerly), a run-time
    bound when it is a traced argument.

    Args:
      tmap: the learned map (float32).
      samples_dF, samples_dtheta: ``[objects, n]`` initial samples.
        ``samples_dF`` may instead be ``[n]``: the same ΔF_n for every
        object, as force control samples them (Section 3.1).  The map is
        then interpolated at each ΔF_n once per column tile instead of once
        per object and cell, about half the kernel's work.
      target_dF: ``[objects]`` ΔF_T > 0.
      umbral: U in percent (a scalar shared by the batch).
      norm: ``"training"`` or ``"training_dtheta"`` (see
        :func:`stiffjax.umbral_unit`).
      generator: as in :func:`stiffjax.estimate` (``"paper"`` with Eq. 5's
        straight line, ``order=2``).
      extrapolate: as in :func:`stiffjax.estimate`.
      block: objects per kernel program (a power of two).
      col_tile: columns scanned per step (a power of two; the map is padded).
      num_warps: Triton warps per program.
      layout: ``"rows"`` (the map as stored, a tile's columns contiguous) or
        ``"pairs"`` (transposed, rows i and i + 1 side by side: lanes that
        gather different rows of one column share cache lines, one 8-byte
        load per cell; twice the map's bytes).
        ``None`` for any of these four: :data:`DEFAULT_CONFIG` for the input
        kind (shared or per-object ΔF).
      num_stages: Triton software-pipelining depth of the column loop
        (``None``: Triton's default).
      interpret: run Pallas' interpreter instead of compiling (default: on
        any backend but GPU).

    Returns:
      An :class:`Estimate` with a leading ``[objects]`` axis, equal to
      :func:`stiffjax.estimate_batch`'s to float32 rounding.

    Raises:
      StiffjaxInputError: the checks of :func:`estimate_batch`, an
        unsupported ``norm`` or ``layout``, a non-float32 map, or a
        ``block``/``col_tile`` that is not a power of two.
    """
    if np.ndim(samples_dtheta) != 2:
        validate.fail(
            f"samples_dtheta must have shape [objects, n], got {np.shape(samples_dtheta)}; "
            "for one object use stiffjax.estimate (or add a leading axis of 1)."
        )
    shared = np.ndim(samples_dF) == 1
    if shared and np.shape(samples_dF) != np.shape(samples_dtheta)[1:]:
        validate.fail(
            f"shared samples_dF must have shape [n] = {np.shape(samples_dtheta)[1:]} (one ΔF per "
            "sample), "
            f"got {np.shape(samples_dF)}."
        )
    check_batch(
        tmap,
        jnp.broadcast_to(samples_dF, np.shape(samples_dtheta)) if shared else samples_dF,
        samples_dtheta,
        target_dF,
        umbral,
        order=2,
        norm="training",
        generator=generator,
        extrapolate=extrapolate,
    )
    if norm not in FUSED_NORMS:
        validate.fail(
            f"estimate_fused supports norm in {FUSED_NORMS}, got {norm!r}: use estimate_batch for "
            "the per-object 'bracket' unit."
        )
    block, col_tile, num_warps, layout = resolve_config(shared, block, col_tile, num_warps, layout)
    if layout not in LAYOUTS:
        validate.fail(f"layout must be one of {LAYOUTS}, got {layout!r}.")
    for name, v in (("block", block), ("col_tile", col_tile)):
        if v < 1 or v & (v - 1):
            validate.fail(f"{name} must be a power of two (a Triton block shape), got {v}.")
    if tmap.z.dtype != jnp.float32:
        validate.fail(f"estimate_fused needs a float32 map, got {tmap.z.dtype}.")
    if interpret is None:
        interpret = jax.default_backend() != "gpu"
    f32 = jnp.float32
    s_dt = jnp.asarray(samples_dtheta, f32)
    ops = map_operands(tmap, umbral, norm=norm, col_tile=col_tile, layout=layout)
    outs = launch(
        ops,
        jnp.asarray(samples_dF, f32),
        s_dt,
        jnp.asarray(target_dF, f32),
        block=block,
        col_tile=col_tile,
        num_warps=num_warps,
        num_stages=num_stages,
        layout=layout,
        generator=generator,
        interpret=interpret,
    )
    batch = s_dt.shape[0]
    dtheta, dp, col, novel, err, err_t, z_t, status = outs
    est = Estimate(
        dtheta=dtheta,
        dp=dp,
        column=col,
        novel=novel,
        err=err,
        err_target=err_t,
        z_target=z_t,
        umbral_abs=jnp.broadcast_to(ops.meta[2], (batch,)),
        status=status,
    )
    return flag_nonfinite(est, umbral)


def resolve_config(shared: bool, block=None, col_tile=None, num_warps=None, layout=None):
    """(block, col_tile, num_warps, layout) with each ``None`` taken from :data:`DEFAULT_CONFIG`
    for the input kind (``shared``: ``[n]`` ΔF levels)."""
    given = (block, col_tile, num_warps, layout)
    default = DEFAULT_CONFIG["shared" if shared else "per_object"]
    return tuple(d if g is None else g for g, d in zip(given, default))


class MapOperands(NamedTuple):
    """The map as the kernel reads it (:func:`map_operands`).

    Attributes:
      meta: ``[4]`` float32: row step of ΔF, top row's ΔF, U_abs, 0.
      ntiles: ``[1]`` int32: column tiles up to the last active column.
      z: the map padded to whole column tiles, in the kernel's layout.
      pen: ``[columns]`` 0 for an active column, +inf otherwise.
      static_tiles: the tile count when the mask was concrete (the loop is
        then unrolled), else ``None`` (static: not a pytree leaf).
      dmg: ``[columns]`` int32: the active columns holding a non-finite
        value, in increasing order, then zeros (``None``: none looked for).
      ndmg: ``[1]`` int32: how many there are.
      static_dmg: that count when the map was concrete, else ``None``.
    """

    meta: jax.Array
    ntiles: jax.Array
    z: jax.Array
    pen: jax.Array
    static_tiles: int | None
    dmg: jax.Array | None = None
    ndmg: jax.Array | None = None
    static_dmg: int | None = None


def map_operands(tmap: TopoMap, umbral, *, norm: str, col_tile: int, layout: str) -> MapOperands:
    """The map's part of the kernel's inputs: once per map, not per batch.

    Internal (no input checks: :func:`estimate_fused` makes them); a
    benchmark uses it to time :func:`launch` alone.
    """
    f32 = jnp.float32
    rows, cap = tmap.z.shape
    ncols = -(-cap // col_tile) * col_tile
    z = jnp.pad(tmap.z, ((0, 0), (0, ncols - cap)))
    if layout == "pairs":  # [columns, rows, 2]: rows i and i + 1 side by side
        z = jnp.stack([z.T, jnp.concatenate([z.T[:, 1:], z.T[:, -1:]], axis=1)], axis=2)
    pen = jnp.pad(
        jnp.where(tmap.active, f32(0), f32(jnp.inf)), (0, ncols - cap), constant_values=jnp.inf
    )
    # Scan columns [0, last active + 1) only: a static, unrolled tile count
    # when the mask is known at trace time, a run-time loop bound otherwise.
    static_tiles = None
    if validate.is_concrete(tmap.active):
        on = np.flatnonzero(np.asarray(tmap.active))
        static_tiles = max(1, -(-(int(on[-1]) + 1 if on.size else 0) // col_tile))
    last = jnp.max(jnp.where(tmap.active, jnp.arange(cap) + 1, 0))
    ntiles = ((last + col_tile - 1) // col_tile).astype(jnp.int32)[None]
    unit = tmap.gap if norm == "training" else tmap.gap_dtheta
    u_abs = jnp.asarray(umbral, f32) / 100.0 * unit
    meta = jnp.stack([tmap.row_dF[1] - tmap.row_dF[0], tmap.row_dF[-1], u_abs, f32(0)]).astype(f32)
    bad = jnp.pad(
        tmap.active & ~jnp.all(jnp.isfinite(tmap.z), axis=0), (0, ncols - cap)
    )  # damaged active columns (kernel: Eq. 3's argmin takes the first NaN distance)
    dmg = jnp.nonzero(bad, size=ncols, fill_value=0)[0].astype(jnp.int32)
    ndmg = jnp.sum(bad).astype(jnp.int32)[None]
    static_dmg = None
    if validate.is_concrete(tmap.z, tmap.active):
        finite = np.all(np.isfinite(np.asarray(tmap.z)), axis=0)
        static_dmg = int(np.sum(np.asarray(tmap.active) & ~finite))
    return MapOperands(meta, ntiles, z, pen, static_tiles, dmg, ndmg, static_dmg)


def launch(
    ops: MapOperands,
    s_dF,
    s_dt,
    t_dF,
    *,
    block: int,
    col_tile: int,
    num_warps: int,
    num_stages: int | None,
    layout: str,
    interpret: bool,
    generator: str = "monotone",
):
    """The kernel itself: float32 inputs in, its eight raw outputs back.

    Internal, as :func:`map_operands`.  ``s_dF`` is ``[n]`` (shared levels)
    or ``[objects, n]``.
    """
    from jax.experimental import pallas as pl

    f32 = jnp.float32
    batch, n = s_dt.shape
    rows = ops.z.shape[1] if layout == "pairs" else ops.z.shape[0]
    kernel = functools.partial(
        _kernel,
        block=block,
        col_tile=col_tile,
        n=n,
        rows=rows,
        batch=batch,
        static_tiles=ops.static_tiles,
        static_dmg=0 if ops.dmg is None else ops.static_dmg,
        shared=s_dF.ndim == 1,
        layout=layout,
        generator=generator,
    )
    # (no damaged-column list: an empty one; the kernel then reads none)
    dmg = (jnp.zeros(1, jnp.int32),) * 2 if ops.dmg is None else (ops.dmg, ops.ndmg)
    vec = lambda dt: jax.ShapeDtypeStruct((batch,), dt)
    out_shape = (
        vec(f32),
        vec(f32),
        vec(jnp.int32),
        vec(jnp.bool_),
        jax.ShapeDtypeStruct((batch, n), f32),
        vec(f32),
        vec(f32),
        vec(jnp.int32),
    )
    params = {}
    if not interpret:
        from jax.experimental.pallas import triton as plgpu

        params["compiler_params"] = plgpu.CompilerParams(num_warps=num_warps, num_stages=num_stages)
    return pl.pallas_call(
        kernel,
        out_shape=out_shape,
        grid=(pl.cdiv(batch, block),),
        interpret=interpret,
        name="stiffjax_estimate_fused",
        **params,
    )(ops.meta, ops.ntiles, s_dF, s_dt, t_dF, ops.z, ops.pen, *dmg)

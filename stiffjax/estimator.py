"""Stiffness estimator and joint displacement generator (Eqs. 3-6).

From n initial samples (ΔF_n, Δθ_n) of an unknown object:

1. column selection: j* minimises the quadratic error Σ_n (Δθ_n - Z_j(ΔF_n))²
   over the active columns (the rows are "activated" directly by ΔF_n);
2. err_n, Eq. 3, in the signed form ``sign(Δθ² - Z²) sqrt(|Δθ² - Z²|)``
   (the paper's square root of a difference that can be negative);
3. DP = max_n |err_n|, Eq. 4, compared with the umbral U;
4. a polynomial through (ΔF_n, err_n) evaluated at ΔF_T gives err_T, Eq. 5;
5. Δθ_T = sqrt(max(0, sign(err_T) err_T² + Z_T²)), Eq. 6, the exact inverse
   of step 2 at the target row.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from . import validate as V
from .polynomial import polyfit, polyval
from .topomap import curve_distance, mean_over_rows, read_cell, read_rows, validate_map
from .types import (
    STATUS_EQ6_CLIPPED,
    STATUS_NONFINITE,
    STATUS_OK,
    STATUS_SAMPLE_EXTRAPOLATED,
    STATUS_TARGET_EXTRAPOLATED,
    Estimate,
    TopoMap,
)

UMBRAL_NORMS = ("training", "training_dtheta", "bracket")


def signed_error(dtheta, z):
    """Eq. 3 in signed form: ``sign(Δθ² - Z²) · sqrt(|Δθ² - Z²|)``.

    Positive when the object is softer than the column (more displacement
    for the same force), negative when stiffer.
    """
    d = (dtheta - z) * (dtheta + z)  # = Δθ² - Z², without float32 cancellation
    return jnp.sign(d) * jnp.sqrt(jnp.abs(d))


def invert_error(err, z):
    """Eq. 6: ``Δθ = sqrt(max(0, sign(err) err² + Z²))``, inverse of Eq. 3."""
    return jnp.sqrt(jnp.maximum(0.0, jnp.sign(err) * err**2 + z**2))


def umbral_unit(tmap: TopoMap, column, norm: str = "training"):
    """The displacement that U = 100 % stands for (Fig. 5).

    Args:
      tmap: the map.
      column: j*, the selected column.
      norm: ``"training"`` (default): ``tmap.gap``, the mean area between
        consecutive training curves in the Eq. 3 metric, fixed at learning
        time, so U means the same for every object.  ``"training_dtheta"``:
        ``tmap.gap_dtheta``, the same area as a plain mean Δθ gap (smaller:
        U = 100 % then still adds many objects between learned curves).
        ``"bracket"``: the mean Eq. 3 gap between j* and its active
        neighbours in stiffness order (the two curves that bracket the
        object); falls back to ``tmap.gap`` when j* has none.

    Returns:
      Scalar displacement gap; ``U_abs = U / 100 * unit``.
    """
    if norm == "training":
        return tmap.gap
    if norm == "training_dtheta":
        return tmap.gap_dtheta
    if norm != "bracket":
        V.fail(f"unknown umbral norm {norm!r}: use one of {UMBRAL_NORMS}.")
    m = tmap.col_mean
    mj = m[column]
    below = jnp.where(tmap.active & (m < mj), m, -jnp.inf)
    above = jnp.where(tmap.active & (m > mj), m, jnp.inf)
    jb, ja = jnp.argmax(below), jnp.argmin(above)
    has_b, has_a = jnp.isfinite(below[jb]), jnp.isfinite(above[ja])
    zj = tmap.z[:, column]
    gb = mean_over_rows(curve_distance(zj, tmap.z[:, jb]))
    ga = mean_over_rows(curve_distance(zj, tmap.z[:, ja]))
    count = has_b.astype(zj.dtype) + has_a.astype(zj.dtype)
    total = jnp.where(has_b, gb, 0.0) + jnp.where(has_a, ga, 0.0)
    return jnp.where(count > 0, total / jnp.maximum(count, 1.0), tmap.gap)


def select_column(tmap: TopoMap, samples_dF, samples_dtheta):
    """Nearest learned column j* and the map read at the samples.

    Returns:
      ``(j*, [n] Z_{j*}(ΔF_n))``.
    """
    zs = read_rows(tmap, samples_dF)  # [n, C]
    sse = jnp.sum((samples_dtheta[:, None] - zs) ** 2, axis=0)
    sse = jnp.where(tmap.active, sse, jnp.inf)
    j = jnp.argmin(sse).astype(jnp.int32)
    return j, jnp.take(zs, j, axis=1)


def _check_inputs(tmap, samples_dF, samples_dtheta, target_dF, umbral, order, extrapolate):
    validate_map(tmap)
    V.check_ndim(
        "samples_dF", samples_dF, 1, "Pass one object's samples [n]; use jax.vmap for batches."
    )
    V.check_same_shape("samples_dF", samples_dF, "samples_dtheta", samples_dtheta)
    n = np.shape(samples_dF)[0]
    if n < 2:
        V.fail(f"estimate needs at least 2 samples, got {n}.")
    if not 1 <= order <= n:
        V.fail(
            f"polynomial order {order} (number of coefficients, Eq. 5) must be between 1 and the "
            f"number of samples ({n})."
        )
    if np.ndim(target_dF) != 0:
        V.fail(f"target_dF must be a scalar per object, got shape {np.shape(target_dF)}.")
    top = float(tmap.row_dF[-1]) if V.is_concrete(tmap.row_dF) else None
    if V.is_concrete(samples_dF, samples_dtheta):
        V.check_finite_nonneg("samples_dF", samples_dF)
        V.check_finite_nonneg("samples_dtheta", samples_dtheta)
        if top is not None and not extrapolate and np.max(samples_dF) > top:
            V.fail(
                f"a sample's dF {float(np.max(samples_dF)):.4g} is above the learned range "
                f"{top:.4g}: "
                "learn curves over a wider force range or pass extrapolate=True."
            )
    if V.is_concrete(target_dF):
        t = float(np.asarray(target_dF))
        if not np.isfinite(t) or t <= 0:
            V.fail(f"target_dF must be a positive, finite force increment F_T - F_0, got {t!r}.")
        if top is not None and not extrapolate and t > top:
            V.fail(
                f"target_dF {t:.4g} is above the learned range {top:.4g}: learn curves up to that "
                "force or pass extrapolate=True."
            )
    if V.is_concrete(umbral):
        V.check_scalar_range("umbral (percent)", umbral, lo=0.0)


def estimate(
    tmap: TopoMap,
    samples_dF,
    samples_dtheta,
    target_dF,
    umbral=10.0,
    *,
    order: int = 2,
    norm: str = "training",
    extrapolate: bool = False,
) -> Estimate:
    """Estimate Δθ_T for one unknown object from its initial samples.

    Pure and un-jitted; ``jax.vmap(estimate, in_axes=(None, 0, 0, 0, None))``
    batches objects and ``in_axes=(None, None, None, None, 0)`` batches U.

    Args:
      tmap: the learned map.
      samples_dF, samples_dtheta: ``[n]`` initial samples from contact.
      target_dF: ΔF_T = F_T - F_0 (> 0).
      umbral: U in percent of the umbral unit (see :func:`umbral_unit`).
      order: Eq. 5 polynomial's number of coefficients ("orden"); 2 = line.
      norm: umbral normalisation, ``"training"`` or ``"bracket"``.
      extrapolate: allow samples/target above the learned ΔF range (the
        last row segment is extended and a status bit set).

    Returns:
      An :class:`Estimate`.  When Eq. 6 has no real root the nearest
      column's Z_T is returned with ``STATUS_EQ6_CLIPPED``.  Under ``jit``,
      problems set ``status`` bits;
      non-finite or negative input gives ``dtheta = NaN`` *with*
      ``STATUS_NONFINITE`` set, never a silent NaN.

    Raises:
      StiffjaxInputError: (eager calls) bad shapes or values, see module doc.
    """
    _check_inputs(tmap, samples_dF, samples_dtheta, target_dF, umbral, order, extrapolate)
    if norm not in UMBRAL_NORMS:
        V.fail(f"unknown umbral norm {norm!r}: use one of {UMBRAL_NORMS}.")
    return estimate_unchecked(
        tmap, samples_dF, samples_dtheta, target_dF, umbral, order=order, norm=norm
    )


def estimate_unchecked(
    tmap: TopoMap,
    samples_dF,
    samples_dtheta,
    target_dF,
    umbral,
    *,
    order: int = 2,
    norm: str = "training",
) -> Estimate:
    """:func:`estimate` without the boundary checks (inner loops, scans)."""
    dtype = tmap.z.dtype
    s_dF = jnp.asarray(samples_dF, dtype)
    s_dt = jnp.asarray(samples_dtheta, dtype)
    t_dF = jnp.asarray(target_dF, dtype)
    j, z_n = select_column(tmap, s_dF, s_dt)
    err = signed_error(s_dt, z_n)
    dp = jnp.max(jnp.abs(err))
    u_abs = jnp.asarray(umbral, dtype) / 100.0 * umbral_unit(tmap, j, norm)
    # U = 0 learns every object, even one that matches a column exactly.
    novel = (dp > u_abs) | (u_abs <= 0)
    err_t = polyval(polyfit(s_dF, err, order), t_dF)
    z_t = read_cell(tmap, t_dF, j)
    # Eq. 6 has no real root when err_T < -Z_T (an extrapolated error more
    # negative than the column allows): it would command zero motion.  Fall
    # back to the nearest column's Z_T and flag it.
    radicand = jnp.sign(err_t) * err_t**2 + z_t**2
    clipped = radicand <= 0
    dtheta = jnp.where(clipped, z_t, invert_error(err_t, z_t))

    top = tmap.row_dF[-1]
    bad = ~(jnp.all(jnp.isfinite(s_dF)) & jnp.all(jnp.isfinite(s_dt)) & jnp.isfinite(t_dF))
    bad = bad | jnp.any(s_dF < 0) | jnp.any(s_dt < 0) | (t_dF <= 0)
    status = (
        jnp.where(t_dF > top, STATUS_TARGET_EXTRAPOLATED, STATUS_OK)
        | jnp.where(jnp.any(s_dF > top), STATUS_SAMPLE_EXTRAPOLATED, STATUS_OK)
        | jnp.where(bad, STATUS_NONFINITE, STATUS_OK)
        | jnp.where(clipped & ~bad, STATUS_EQ6_CLIPPED, STATUS_OK)
    ).astype(jnp.int32)
    nan = jnp.asarray(jnp.nan, dtype)
    return Estimate(
        dtheta=jnp.where(bad, nan, dtheta),
        dp=jnp.where(bad, nan, dp),
        column=j,
        novel=novel & ~bad,
        err=err,
        err_target=err_t,
        z_target=z_t,
        umbral_abs=u_abs,
        status=status,
    )


def check_batch(
    tmap: TopoMap,
    samples_dF,
    samples_dtheta,
    target_dF,
    umbral,
    *,
    order: int = 2,
    norm: str = "training",
    extrapolate: bool = False,
):
    """Boundary checks for a batch ``[objects, n]`` (shared by the batched entry points)."""
    validate_map(tmap)
    V.check_ndim("samples_dF", samples_dF, 2, "Shape [objects, n]; use estimate() for one object.")
    V.check_same_shape("samples_dF", samples_dF, "samples_dtheta", samples_dtheta)
    if np.shape(target_dF) != np.shape(samples_dF)[:1]:
        V.fail(
            f"target_dF must have shape [objects] = {np.shape(samples_dF)[:1]}, got "
            f"{np.shape(target_dF)}."
        )
    n = np.shape(samples_dF)[1]
    if n < 2 or not 1 <= order <= n:
        V.fail(f"need >= 2 samples and 1 <= order <= samples, got {n} samples and order {order}.")
    if norm not in UMBRAL_NORMS:
        V.fail(f"unknown umbral norm {norm!r}: use one of {UMBRAL_NORMS}.")
    if V.is_concrete(samples_dF, samples_dtheta, target_dF):
        V.check_finite_nonneg("samples_dF", samples_dF)
        V.check_finite_nonneg("samples_dtheta", samples_dtheta)
        t = np.asarray(target_dF)
        if not np.all(np.isfinite(t)) or np.any(t <= 0):
            V.fail("target_dF must be positive and finite for every object.")
        if V.is_concrete(tmap.row_dF) and not extrapolate:
            top = float(tmap.row_dF[-1])
            if np.max(samples_dF) > top or np.max(t) > top:
                V.fail(
                    f"samples or targets above the learned range {top:.4g}: pass extrapolate=True "
                    "to allow."
                )
    if V.is_concrete(umbral):
        V.check_scalar_range("umbral (percent)", umbral, lo=0.0)


def estimate_batch(
    tmap: TopoMap,
    samples_dF,
    samples_dtheta,
    target_dF,
    umbral=10.0,
    *,
    order: int = 2,
    norm: str = "training",
    extrapolate: bool = False,
    chunk: int | None = None,
) -> Estimate:
    """:func:`estimate` for a batch ``[objects, n]``, checked once, optionally chunked.

    ``chunk`` bounds the working set: objects are processed ``chunk`` at a
    time with ``lax.map(..., batch_size=chunk)`` (one vmapped body), so the
    per-object column scan of a huge batch never materialises
    ``[objects, n, capacity]`` at once.  Jit the call for speed.
    """
    check_batch(
        tmap,
        samples_dF,
        samples_dtheta,
        target_dF,
        umbral,
        order=order,
        norm=norm,
        extrapolate=extrapolate,
    )

    def one(x):
        return estimate_unchecked(tmap, x[0], x[1], x[2], umbral, order=order, norm=norm)

    xs = (
        jnp.asarray(samples_dF, tmap.z.dtype),
        jnp.asarray(samples_dtheta, tmap.z.dtype),
        jnp.asarray(target_dF, tmap.z.dtype),
    )
    if chunk is None:
        return jax.vmap(one)(xs)
    return jax.lax.map(one, xs, batch_size=chunk)

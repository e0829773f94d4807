"""Stiffness estimator (Eqs. 3-4) and the entry points of the displacement estimate.

From n initial samples (ΔF_n, Δθ_n) of an unknown object:

1. column selection: j* minimises the quadratic error Σ_n (Δθ_n - Z_j(ΔF_n))²
   over the active columns (the rows are "activated" directly by ΔF_n);
2. err_n, Eq. 3, in the signed form ``sign(Δθ² - Z²) sqrt(|Δθ² - Z²|)``
   (the paper's square root of a difference that can be negative);
3. DP = max_n |err_n|, Eq. 4, compared with the umbral U: DP > U is novel;
4. the joint displacement generator turns the samples, the column read at
   them and at ΔF_T into Δθ_T (:mod:`stiffjax.displacement`): by default a
   monotone interpolant of the samples shaped by the column
   (``generator="monotone"``), or Eqs. 5-6 as written (``"paper"``: a
   least-squares polynomial of err_n at ΔF_T, inverted through Z_T).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from . import validate
from .displacement import GENERATORS, invert_error, monotone_displacement, paper_displacement
from .polynomial import polyfit, polyval
from .status import Status
from .topomap import curve_distance, mean_over_rows, read_cell, read_rows, validate_map
from .types import Estimate, TopoMap

__all__ = [
    "GENERATORS",
    "UMBRAL_NORMS",
    "check_batch",
    "check_inputs",
    "check_options",
    "estimate",
    "estimate_batch",
    "estimate_unchecked",
    "flag_nonfinite",
    "invert_error",
    "select_column",
    "signed_error",
    "umbral_unit",
]

UMBRAL_NORMS = ("training", "training_dtheta", "bracket")


def signed_error(dtheta, z, eps=None):
    """Eq. 3 in signed form: ``sign(Δθ² - Z²) · sqrt(|Δθ² - Z²|)``.

    Positive when the object is softer than the column (more displacement
    for the same force), negative when stiffer.  With ``eps`` the signed
    square root is smoothed near 0, ``d / (d² + eps²)^{1/4}`` (``d = Δθ² - Z²``,
    a finite slope at 0; :mod:`stiffjax.tune`'s relaxation).
    """
    d = (dtheta - z) * (dtheta + z)  # = Δθ² - Z², without float32 cancellation
    if eps is None:
        return jnp.sign(d) * jnp.sqrt(jnp.abs(d))
    return d * jax.lax.rsqrt(jnp.sqrt(d * d + eps * eps))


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
        validate.fail(f"unknown umbral norm {norm!r}: use one of {UMBRAL_NORMS}.")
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


def check_options(n: int, order: int, norm: str, generator: str) -> None:
    """Refuse a sample count, Eq. 5 order, umbral norm or generator the estimator cannot use.

    Raises:
      StiffjaxInputError: ``n < 2``; ``order`` outside ``1..n``; an unknown
        ``norm`` or ``generator``; ``order != 2`` with the monotone generator
        (``order`` is the paper path's Eq. 5 polynomial).
    """
    if n < 2:
        validate.fail(f"the estimator needs at least 2 samples per object, got {n}.")
    if not 1 <= order <= n:
        validate.fail(
            f"polynomial order {order} (number of coefficients, Eq. 5) must be between 1 and the "
            f"number of samples ({n})."
        )
    if norm not in UMBRAL_NORMS:
        validate.fail(f"unknown umbral norm {norm!r}: use one of {UMBRAL_NORMS}.")
    if generator not in GENERATORS:
        validate.fail(f"unknown displacement generator {generator!r}: use one of {GENERATORS}.")
    if generator == "monotone" and order != 2:
        validate.fail(
            f"order={order} sets Eq. 5's least-squares polynomial, which only generator='paper' "
            "uses; the monotone generator interpolates the samples piecewise. Pass "
            "generator='paper' with this order, or leave order at 2."
        )


def check_inputs(
    tmap,
    samples_dF,
    samples_dtheta,
    target_dF,
    umbral,
    *,
    order=2,
    norm="training",
    generator="monotone",
    extrapolate=False,
) -> None:
    """The boundary checks of :func:`estimate` for one object (shapes always, values when concrete).

    Raises:
      StiffjaxInputError: what :func:`estimate` refuses, with what to fix.
    """
    validate_map(tmap)
    validate.check_ndim(
        "samples_dF", samples_dF, 1, "Pass one object's samples [n]; use jax.vmap for batches."
    )
    validate.check_same_shape("samples_dF", samples_dF, "samples_dtheta", samples_dtheta)
    check_options(np.shape(samples_dF)[0], order, norm, generator)
    if np.ndim(target_dF) != 0:
        validate.fail(f"target_dF must be a scalar per object, got shape {np.shape(target_dF)}.")
    top = float(np.asarray(tmap.row_dF)[-1]) if validate.is_concrete(tmap.row_dF) else None
    if validate.is_concrete(samples_dF, samples_dtheta):
        validate.check_finite_nonneg("samples_dF", samples_dF)
        validate.check_finite_nonneg("samples_dtheta", samples_dtheta)
        if top is not None and not extrapolate and np.max(samples_dF) > top:
            validate.fail(
                f"a sample's dF {float(np.max(samples_dF)):.4g} is above the learned range "
                f"{top:.4g}: "
                "learn curves over a wider force range or pass extrapolate=True."
            )
    if validate.is_concrete(target_dF):
        t = float(np.asarray(target_dF))
        if not np.isfinite(t) or t <= 0:
            validate.fail(
                f"target_dF must be a positive, finite force increment F_T - F_0, got {t!r}."
            )
        if top is not None and not extrapolate and t > top:
            validate.fail(
                f"target_dF {t:.4g} is above the learned range {top:.4g}: learn curves up to that "
                "force or pass extrapolate=True."
            )
    validate.check_umbral(
        umbral, "For several U, vmap estimate over it: in_axes=(None, None, None, None, 0)."
    )


def estimate(
    tmap: TopoMap,
    samples_dF,
    samples_dtheta,
    target_dF,
    umbral=10.0,
    *,
    order: int = 2,
    norm: str = "training",
    generator: str = "monotone",
    extrapolate: bool = False,
) -> Estimate:
    """Estimate Δθ_T for one unknown object from its initial samples.

    Pure and un-jitted; ``jax.vmap(estimate, in_axes=(None, 0, 0, 0, None))``
    batches objects and ``in_axes=(None, None, None, None, 0)`` batches U.

    Args:
      tmap: the learned map.
      samples_dF, samples_dtheta: ``[n]`` initial samples from contact, in
        press order.
      target_dF: ΔF_T = F_T - F_0 (> 0).
      umbral: U in percent of the umbral unit (see :func:`umbral_unit`).
      order: Eq. 5 polynomial's number of coefficients ("orden"; 2 = line),
        for ``generator="paper"``.
      norm: umbral normalisation (:data:`UMBRAL_NORMS`).
      generator: the joint displacement generator,
        ``"monotone"`` (default: Δθ_T never falls as ΔF_T rises, lies between
        the samples around ΔF_T and is continuous in it) or ``"paper"``
        (Eqs. 5-6 as written); see :mod:`stiffjax.displacement`.
      extrapolate: allow samples/target above the learned ΔF range (the
        last row segment is extended and a status bit set).

    Returns:
      An :class:`Estimate`.  Under ``jit``, problems set ``status`` bits
      (:class:`stiffjax.Status`); non-finite or negative input (U included)
      gives ``dtheta = NaN`` *with* ``Status.NONFINITE`` set, and every
      estimate with a non-finite field carries that bit and ``novel = False``
      (:func:`flag_nonfinite`): never a silent NaN.

    Raises:
      StiffjaxInputError: (eager calls) bad shapes or values, see module doc.
    """
    check_inputs(
        tmap,
        samples_dF,
        samples_dtheta,
        target_dF,
        umbral,
        order=order,
        norm=norm,
        generator=generator,
        extrapolate=extrapolate,
    )
    return estimate_unchecked(
        tmap,
        samples_dF,
        samples_dtheta,
        target_dF,
        umbral,
        order=order,
        norm=norm,
        generator=generator,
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
    generator: str = "monotone",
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
    z_t = read_cell(tmap, t_dF, j)
    if generator == "paper":
        err_t = polyval(polyfit(s_dF, err, order), t_dF)
        dtheta, gen_status = paper_displacement(err_t, z_t)
    else:
        n = s_dF.shape[0]
        dtheta, gen_status = monotone_displacement(
            [s_dF[k] for k in range(n)],
            [s_dt[k] for k in range(n)],
            [z_n[k] for k in range(n)],
            t_dF,
            z_t,
        )
        err_t = signed_error(dtheta, z_t)  # Eq. 3 of the result: Eq. 6 inverts it to dtheta

    top = tmap.row_dF[-1]
    bad = ~(jnp.all(jnp.isfinite(s_dF)) & jnp.all(jnp.isfinite(s_dt)) & jnp.isfinite(t_dF))
    bad = bad | jnp.any(s_dF < 0) | jnp.any(s_dt < 0) | (t_dF <= 0)
    status = (
        jnp.where(t_dF > top, int(Status.TARGET_EXTRAPOLATED), 0)
        | jnp.where(jnp.any(s_dF > top), int(Status.SAMPLE_EXTRAPOLATED), 0)
        | jnp.where(bad, int(Status.NONFINITE), gen_status)
    ).astype(jnp.int32)
    nan = jnp.asarray(jnp.nan, dtype)
    est = Estimate(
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
    return flag_nonfinite(est, umbral)


def flag_nonfinite(est: Estimate, umbral) -> Estimate:
    """Every estimate with a non-finite field gets ``Status.NONFINITE`` and ``novel = False``.

    A U that is negative or not finite is bad input (``dtheta`` and ``dp``
    NaN); a map holding NaN or inf (learned from bad curves under ``jit``,
    or damaged) and values so large that Eq. 3 overflows give non-finite
    fields from finite input.  Either way the estimate carries the flag, so
    a NaN or inf never passes as a plain result, and no decision is made on
    it.  Works on one estimate or a batch (``err`` with a trailing ``[n]``).
    """
    u = jnp.asarray(umbral)
    bad_u = ~jnp.isfinite(u) | (u < 0)
    nan = jnp.asarray(jnp.nan, est.dtheta.dtype)
    dtheta = jnp.where(bad_u, nan, est.dtheta)
    dp = jnp.where(bad_u, nan, est.dp)
    finite = (
        jnp.isfinite(dtheta)
        & jnp.isfinite(dp)
        & jnp.all(jnp.isfinite(est.err), axis=-1)
        & jnp.isfinite(est.err_target)
        & jnp.isfinite(est.z_target)
        & jnp.isfinite(est.umbral_abs)
    )
    return est._replace(
        dtheta=dtheta,
        dp=dp,
        novel=est.novel & finite,
        status=(est.status | jnp.where(finite, 0, int(Status.NONFINITE))).astype(jnp.int32),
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
    generator: str = "monotone",
    extrapolate: bool = False,
):
    """Boundary checks for a batch ``[objects, n]`` (shared by the batched entry points)."""
    validate_map(tmap)
    validate.check_ndim(
        "samples_dF", samples_dF, 2, "Shape [objects, n]; use estimate() for one object."
    )
    validate.check_same_shape("samples_dF", samples_dF, "samples_dtheta", samples_dtheta)
    if np.shape(target_dF) != np.shape(samples_dF)[:1]:
        validate.fail(
            f"target_dF must have shape [objects] = {np.shape(samples_dF)[:1]}, got "
            f"{np.shape(target_dF)}."
        )
    if np.shape(samples_dF)[0] == 0:
        validate.fail(
            f"the batch has no objects (samples_dF of shape {np.shape(samples_dF)}): pass at "
            "least one object's samples."
        )
    check_options(np.shape(samples_dF)[1], order, norm, generator)
    if validate.is_concrete(samples_dF, samples_dtheta, target_dF):
        validate.check_finite_nonneg("samples_dF", samples_dF)
        validate.check_finite_nonneg("samples_dtheta", samples_dtheta)
        t = np.asarray(target_dF)
        if not np.all(np.isfinite(t)) or np.any(t <= 0):
            validate.fail("target_dF must be positive and finite for every object.")
        if validate.is_concrete(tmap.row_dF) and not extrapolate:
            top = float(np.asarray(tmap.row_dF)[-1])
            if np.max(samples_dF) > top or np.max(t) > top:
                validate.fail(
                    f"samples or targets above the learned range {top:.4g}: pass extrapolate=True "
                    "to allow."
                )
    validate.check_umbral(
        umbral,
        "One U for the whole batch (a vector would add an axis to every result); for several U, "
        "jax.vmap the call over U.",
    )


def estimate_batch(
    tmap: TopoMap,
    samples_dF,
    samples_dtheta,
    target_dF,
    umbral=10.0,
    *,
    order: int = 2,
    norm: str = "training",
    generator: str = "monotone",
    extrapolate: bool = False,
    chunk: int | None = None,
) -> Estimate:
    """:func:`estimate` for a batch ``[objects, n]``, checked once, optionally chunked.

    ``chunk`` bounds the working set: objects are processed ``chunk`` at a
    time with ``lax.map(..., batch_size=chunk)`` (one vmapped body), so the
    per-object column scan of a huge batch never materialises
    ``[objects, n, capacity]`` at once.  Jit the call for speed.

    Raises:
      StiffjaxInputError: what :func:`estimate` refuses, a batch of no
        objects, a non-scalar ``umbral``, a ``chunk`` that is not a count >= 1.
    """
    if chunk is not None:
        chunk = validate.check_count("chunk (objects per lax.map step)", chunk)
    check_batch(
        tmap,
        samples_dF,
        samples_dtheta,
        target_dF,
        umbral,
        order=order,
        norm=norm,
        generator=generator,
        extrapolate=extrapolate,
    )

    def one(x):
        return estimate_unchecked(
            tmap, x[0], x[1], x[2], umbral, order=order, norm=norm, generator=generator
        )

    xs = (
        jnp.asarray(samples_dF, tmap.z.dtype),
        jnp.asarray(samples_dtheta, tmap.z.dtype),
        jnp.asarray(target_dF, tmap.z.dtype),
    )
    if chunk is None:
        return jax.vmap(one)(xs)
    return jax.lax.map(one, xs, batch_size=chunk)

"""Baselines: what an engineer would otherwise fit to the same n samples.

The paper's estimator (Eqs. 3-6) reads the nearest learned curve and
interpolates the error to it.  The alternatives it is compared with here fit
a contact law to the initial samples alone and invert it at the target:

* :func:`linear_fit`        F = k δ, the static part of a Kelvin-Voigt
  spring: the usual naive choice;
* :func:`power_law_fit`     F = k δ^n by linear least squares in log-log;
* :func:`hunt_crossley_fit` the static Hunt-Crossley term F = k δ^n, fitted
  by nonlinear least squares in force space;
* :func:`exponential_fit`   F = a (e^{bδ} - 1), least squares in force space;
* :func:`rls_fit`           recursive least squares over the samples as they
  arrive (the usual online identifier), linear or log-linearised power;
* :func:`nearest_curve`     the map's nearest column alone, without the
  Eq. 5-6 error interpolation.

Every model passes through first contact (0, 0), as the increments do.  All
functions take one object's ``(samples_dF [n], samples_dtheta [n],
target_dF)`` and return Δθ_T; they are pure, shape-static and un-jitted, so
``jax.vmap(fit, in_axes=(0, 0, 0))`` batches objects (``in_axes=(None, 0,
0, 0)`` for :func:`nearest_curve`) and ``jax.jit`` compiles them.

Degenerate samples never give NaN: with no usable sample (nothing moved, or
no force felt) the estimate is the largest sampled Δθ (0 when nothing moved:
an infinitely stiff object); with a single distinct sample a two-parameter
law falls back to the secant through it (F = (ΔF/Δθ) δ).  Both set
:attr:`Status.DEGENERATE` in the status returned with ``with_status=True``.
Non-finite or negative input gives NaN *with* ``Status.NONFINITE`` (as
:func:`stiffjax.estimate` does); eager calls with concrete arrays raise
:class:`~stiffjax.validate.StiffjaxInputError` instead.
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from . import validate
from .estimator import select_column
from .status import Status
from .topomap import read_cell, validate_map
from .types import TopoMap

# Status.DEGENERATE: the samples could not determine the model and a
# fallback (secant, or largest Δθ) was returned.

RLS_MODELS = ("linear", "power")
_SPREAD = 1e-4  # relative Δθ spread below which samples count as one point
_GOLDEN = 0.6180339887498949


# ---------------------------------------------------------------- helpers
def _check(name, samples_dF, samples_dtheta, target_dF, min_n):
    """Eager boundary checks (shapes always; values when concrete)."""
    validate.check_ndim(
        "samples_dF",
        samples_dF,
        1,
        f"Pass one object's samples [n] to {name}; use jax.vmap for batches.",
    )
    validate.check_same_shape("samples_dF", samples_dF, "samples_dtheta", samples_dtheta)
    n = np.shape(samples_dF)[0]
    if n < min_n:
        validate.fail(
            f"{name} fits a {min_n}-parameter law and needs at least {min_n} samples, got {n}"
            + (": use linear_fit for a single sample." if min_n > 1 else ".")
        )
    if np.ndim(target_dF) != 0:
        validate.fail(
            f"target_dF must be a scalar per object, got shape {np.shape(target_dF)}; "
            "use jax.vmap for batches."
        )
    if validate.is_concrete(samples_dF, samples_dtheta):
        validate.check_finite_nonneg("samples_dF", samples_dF)
        validate.check_finite_nonneg("samples_dtheta", samples_dtheta)
    if validate.is_concrete(target_dF):
        t = float(np.asarray(target_dF))
        if not np.isfinite(t) or t <= 0:
            validate.fail(
                f"target_dF must be a positive, finite force increment F_T - F_0, got {t!r}."
            )


def _prepare(samples_dF, samples_dtheta, target_dF):
    """Common dtype, and the bad-input mask (non-finite or negative)."""
    dtype = jnp.result_type(samples_dF, samples_dtheta, target_dF, jnp.float32)
    f = jnp.asarray(samples_dF, dtype)
    d = jnp.asarray(samples_dtheta, dtype)
    t = jnp.asarray(target_dF, dtype)
    bad = ~(jnp.all(jnp.isfinite(f)) & jnp.all(jnp.isfinite(d)) & jnp.isfinite(t))
    bad = bad | jnp.any(f < 0) | jnp.any(d < 0) | (t < 0)
    return f, d, t, bad


def _finish(dtheta, d, bad, no_info, flag, with_status):
    """Fallback and status convention shared by every fit.

    ``no_info``: no usable sample, return the largest sampled Δθ.  ``flag``:
    the model was not determined (fallback or clipped parameter).  Both set
    :attr:`Status.DEGENERATE`; bad input gives NaN with ``Status.NONFINITE``.
    """
    dtheta = jnp.where(no_info, jnp.max(d), dtheta)
    dtheta = jnp.where(bad, jnp.nan, dtheta)
    if not with_status:
        return dtheta
    status = (
        jnp.where(bad, Status.NONFINITE, Status.OK)
        | jnp.where((no_info | flag) & ~bad, Status.DEGENERATE, Status.OK)
    ).astype(jnp.int32)
    return dtheta, status


def _one_point(d, valid):
    """True when the valid displacements are (numerically) a single value."""
    hi = jnp.max(jnp.where(valid, d, -jnp.inf))
    lo = jnp.min(jnp.where(valid, d, jnp.inf))
    return (hi - lo) <= _SPREAD * jnp.abs(hi)


def _safe_div(a, b):
    """``a / b`` where ``b > 0``, else ``a`` (callers mask those cases; no NaN, no NaN gradient)."""
    return a / jnp.where(b > 0, b, 1.0)


def _minimise_1d(loss, grid, iters):
    """Fixed-iteration minimiser of a 1-D loss: grid, golden section, Newton.

    The grid locates the basin (robust to a multimodal or flat loss); golden
    section refines inside the two grid cells around the best node; three
    safeguarded Newton steps on the derivative polish the flat bottom that
    float32 value comparisons cannot resolve.  Shapes are static
    (``len(grid)``, ``iters``), so it vmaps and jits.
    """
    vals = jax.vmap(loss)(grid)
    vals = jnp.where(jnp.isnan(vals), jnp.inf, vals)
    k = jnp.argmin(vals)
    g = grid.shape[0]
    a, b = grid[jnp.maximum(k - 1, 0)], grid[jnp.minimum(k + 1, g - 1)]

    def body(_, s):
        a, b, x1, x2, f1, f2 = s
        left = f1 <= f2  # minimum in [a, x2]
        a, b = jnp.where(left, a, x1), jnp.where(left, x2, b)
        nx1 = jnp.where(left, b - _GOLDEN * (b - a), x2)
        nx2 = jnp.where(left, x1, a + _GOLDEN * (b - a))
        nf = loss(jnp.where(left, nx1, nx2))
        f1, f2 = jnp.where(left, nf, f2), jnp.where(left, f1, nf)
        return a, b, nx1, nx2, f1, f2

    x1, x2 = b - _GOLDEN * (b - a), a + _GOLDEN * (b - a)
    state = (a, b, x1, x2, loss(x1), loss(x2))
    _, _, x1, x2, f1, f2 = jax.lax.fori_loop(0, iters, body, state)
    x, fx = jnp.where(f1 <= f2, x1, x2), jnp.minimum(f1, f2)
    x = jnp.where(fx <= vals[k], x, grid[k])
    # Comparing float32 values resolves a flat minimum only to ~sqrt(eps);
    # Newton steps on the derivative (zero at the minimum, exact to ~eps)
    # finish the job, kept inside the grid cells and only where convex.
    d1 = jax.grad(loss)
    d2 = jax.grad(d1)

    def newton(_, x):
        g, h = d1(x), d2(x)
        step = jnp.where(
            (h > 0) & jnp.isfinite(g) & jnp.isfinite(h), g / jnp.where(h > 0, h, 1.0), 0.0
        )
        new = jnp.clip(x - step, a, b)
        # Refuse a step that visibly raises the loss (non-quadratic basin).
        return jnp.where(loss(new) <= loss(x) * (1.0 + 1e-5), new, x)

    return jax.lax.fori_loop(0, 3, newton, x)


def _log1p_over_x(x):
    """``log1p(x) / x``, continuous at 0 (the exponential fit's linear limit)."""
    small = jnp.abs(x) < 1e-4
    xs = jnp.where(small, 1.0, x)
    return jnp.where(small, 1.0 - x / 2.0 + x * x / 3.0, jnp.log1p(xs) / xs)


def _expm1_over_c(c, u):
    """``expm1(c u) / c``, continuous at c = 0 (where it is ``u``)."""
    small = jnp.abs(c) < 1e-6
    cs = jnp.where(small, 1.0, c)
    return jnp.where(small, u * (1.0 + c * u / 2.0), jnp.expm1(cs * u) / cs)


# ---------------------------------------------------------------- linear
def linear_fit(samples_dF, samples_dtheta, target_dF, *, with_status: bool = False):
    """Linear spring through first contact, F = k δ (static Kelvin-Voigt part).

    ``k = Σ ΔF Δθ / Σ Δθ²``, least squares in force (the sensor's noise is in
    force), so ``Δθ_T = ΔF_T / k``.

    Args:
      samples_dF, samples_dtheta: ``[n]`` initial samples from contact (n >= 1).
      target_dF: ΔF_T, the target force increment (> 0).
      with_status: also return the int32 status bits.

    Returns:
      Δθ_T (and the status when ``with_status``).
    """
    _check("linear_fit", samples_dF, samples_dtheta, target_dF, 1)
    f, d, t, bad = _prepare(samples_dF, samples_dtheta, target_dF)
    k = _safe_div(jnp.sum(f * d), jnp.sum(d * d))
    return _finish(_safe_div(t, k), d, bad, ~(k > 0), False, with_status)


# ---------------------------------------------------------------- power law
def power_law_fit(
    samples_dF, samples_dtheta, target_dF, *, exponent_range=(0.2, 8.0), with_status: bool = False
):
    """Power law F = k δ^n by linear least squares in log-log.

    ``log ΔF = log k + n log Δθ`` over the samples with ΔF > 0 and Δθ > 0;
    the inverse ``Δθ_T = (ΔF_T / k)^(1/n)`` is evaluated in centred form
    ``exp(mean log Δθ + (log ΔF_T - mean log ΔF) / n)``.  Log space weighs
    every sample by its *relative* error, so the small first samples count
    as much as the large ones (see :func:`hunt_crossley_fit`).

    Args:
      samples_dF, samples_dtheta: ``[n]`` initial samples (n >= 2).
      target_dF: ΔF_T (> 0).
      exponent_range: the fitted n is clipped to this range (a noisy fit can
        give a falling or vertical law, whose inverse is meaningless); a
        clipped exponent sets :attr:`Status.DEGENERATE`.
      with_status: also return the int32 status bits.

    Returns:
      Δθ_T (and the status when ``with_status``).
    """
    _check("power_law_fit", samples_dF, samples_dtheta, target_dF, 2)
    f, d, t, bad = _prepare(samples_dF, samples_dtheta, target_dF)
    valid = (f > 0) & (d > 0)
    w = valid.astype(f.dtype)
    cnt = jnp.sum(w)
    x = jnp.log(jnp.where(valid, d, 1.0))
    y = jnp.log(jnp.where(valid, f, 1.0))
    xm = _safe_div(jnp.sum(w * x), cnt)
    ym = _safe_div(jnp.sum(w * y), cnt)
    sxx = jnp.sum(w * (x - xm) ** 2)
    sxy = jnp.sum(w * (x - xm) * (y - ym))
    one = _one_point(d, valid)
    raw = jnp.where(one, 1.0, _safe_div(sxy, sxx))
    n_exp = jnp.clip(raw, *exponent_range)
    log_t = jnp.log(jnp.where(t > 0, t, 1.0))
    dtheta = jnp.where(t > 0, jnp.exp(xm + (log_t - ym) / n_exp), 0.0)
    return _finish(dtheta, d, bad, cnt < 1, one | (raw != n_exp), with_status)


# ---------------------------------------------------------------- force-space fits
def hunt_crossley_fit(
    samples_dF,
    samples_dtheta,
    target_dF,
    *,
    exponent_range=(0.2, 8.0),
    grid: int = 33,
    iters: int = 24,
    with_status: bool = False,
):
    """Static Hunt-Crossley term F = k δ^n, fitted in force space.

    Hunt-Crossley contact is ``F = k δ^n + λ δ^n δ̇``; at the quasi-static
    samples (δ̇ = 0) only ``k δ^n`` is left, the *same model* as
    :func:`power_law_fit`.  The estimator differs: here ``Σ (ΔF - k Δθ^n)²``
    is minimised in force space (k in closed form for each n, n by a 1-D
    grid + golden-section search), the maximum-likelihood fit for additive
    force-sensor noise.  It weighs the large samples, nearest the target,
    most; log-log weighs relative errors and so trusts the noisy first
    sample as much.  Without noise both recover a power law exactly.

    Args:
      samples_dF, samples_dtheta: ``[n]`` initial samples (n >= 2).
      target_dF: ΔF_T (> 0).
      exponent_range: search range of n (static).
      grid, iters: grid nodes (geometric in n) and golden-section steps.
      with_status: also return the int32 status bits.

    Returns:
      Δθ_T (and the status when ``with_status``).
    """
    _check("hunt_crossley_fit", samples_dF, samples_dtheta, target_dF, 2)
    f, d, t, bad = _prepare(samples_dF, samples_dtheta, target_dF)
    s = jnp.max(d)
    u = _safe_div(d, s)  # in [0, 1]: u^n never overflows
    valid = d > 0

    def k_of(m):
        # u = 0 samples give u^m = 0; the inner where keeps d/dm finite there.
        um = jnp.where(valid, jnp.where(valid, u, 1.0) ** m, 0.0)
        return _safe_div(jnp.sum(f * um), jnp.sum(um * um)), um

    def loss(m):
        k, um = k_of(m)
        return jnp.sum((f - k * um) ** 2)

    nodes = jnp.asarray(np.geomspace(exponent_range[0], exponent_range[1], grid), f.dtype)
    one = _one_point(d, valid)
    m = jnp.where(one, 1.0, _minimise_1d(loss, nodes, iters))
    k, _ = k_of(m)
    dtheta = s * _safe_div(t, k) ** (1.0 / m)
    no_info = ~(k > 0)
    return _finish(dtheta, d, bad, no_info, one, with_status)


def exponential_fit(
    samples_dF,
    samples_dtheta,
    target_dF,
    *,
    max_curvature: float = 20.0,
    grid: int = 41,
    iters: int = 24,
    with_status: bool = False,
):
    """Exponential law F = a (e^{bδ} - 1), least squares in force space.

    Written ``F = K h_c(δ / s)`` with ``s = max Δθ``, curvature ``c = b s``
    and ``h_c(u) = expm1(c u) / c`` (which is ``u`` at c = 0, the linear
    limit; ``a = K / c``, ``b = c / s``), so neither a nor b is formed and
    u in [0, 1] keeps the exponential from overflowing.  For each c, K is
    closed-form; c is found by a grid (dense near 0) + golden-section search
    of the force residual on ``[0, max_curvature]`` with fixed iteration
    counts.  Inverse:
    ``Δθ_T = s (ΔF_T / K) log1p(x) / x`` with ``x = c ΔF_T / K``.

    Args:
      samples_dF, samples_dtheta: ``[n]`` initial samples (n >= 2).
      target_dF: ΔF_T (> 0).
      max_curvature: largest b · max Δθ searched (static); softening laws
        (b < 0) are outside the family and fit as linear.
      grid, iters: grid nodes and golden-section steps.
      with_status: also return the int32 status bits.

    Returns:
      Δθ_T (and the status when ``with_status``).
    """
    _check("exponential_fit", samples_dF, samples_dtheta, target_dF, 2)
    f, d, t, bad = _prepare(samples_dF, samples_dtheta, target_dF)
    s = jnp.max(d)
    u = _safe_div(d, s)

    def k_of(c):
        h = _expm1_over_c(c, u)
        return _safe_div(jnp.sum(f * h), jnp.sum(h * h)), h

    def loss(c):
        k, h = k_of(c)
        return jnp.sum((f - k * h) ** 2)

    nodes = jnp.asarray(max_curvature * np.linspace(0.0, 1.0, grid) ** 2, f.dtype)
    valid = d > 0
    one = _one_point(d, valid)
    c = jnp.where(one, 0.0, _minimise_1d(loss, nodes, iters))
    k, _ = k_of(c)
    ratio = _safe_div(t, k)
    dtheta = s * ratio * _log1p_over_x(c * ratio)
    no_info = ~(k > 0)
    return _finish(dtheta, d, bad, no_info, one, with_status)


# ---------------------------------------------------------------- recursive least squares
def rls_fit(
    samples_dF,
    samples_dtheta,
    target_dF,
    model: str = "linear",
    *,
    forgetting: float = 1.0,
    prior_weight: float = 1e-6,
    exponent_range=(0.2, 8.0),
    return_history: bool = False,
    with_status: bool = False,
):
    """Recursive least squares over the samples in the order they arrive.

    A fixed-shape ``lax.scan``: each sample updates the parameters from its
    innovation, ``θ ← θ + R⁻¹ φ (y - φᵀθ)`` with the information matrix
    ``R ← λ R + φ φᵀ`` (information form: the gain ``R⁻¹ φ`` from a closed-
    form 1x1 / 2x2 inverse, which is the covariance recursion of textbook RLS
    without its float32 cancellation for a large initial covariance).

    * ``model="linear"``: F = k δ, φ = Δθ, y = ΔF, R starts at 0 (the first
      sample initialises k exactly); with λ = 1 this equals :func:`linear_fit`.
    * ``model="power"``: log-linearised F = k δ^n, regressors centred on the
      first usable sample: φ = (1, log Δθ - log Δθ_1), y = log ΔF - log ΔF_1,
      prior θ = (0, 1) (a secant through the first sample) with weight
      ``prior_weight``; with λ = 1 this approaches :func:`power_law_fit`.

    Samples with Δθ = 0 (and, for ``power``, ΔF = 0) carry no information
    and are skipped.

    Args:
      samples_dF, samples_dtheta: ``[n]`` samples in acquisition order.
      target_dF: ΔF_T (> 0).
      model: ``"linear"`` or ``"power"`` (static).
      forgetting: λ in (0, 1]; older samples are weighted λ^age.
      prior_weight: information of the power model's prior (tiny).
      exponent_range: the power model's exponent is clipped to it.
      return_history: return ``[n]`` estimates, one after each sample
        (the last is the final estimate).
      with_status: also return the int32 status bits (of the final one).

    Returns:
      Δθ_T, or its ``[n]`` history (and the status when ``with_status``).
    """
    if model not in RLS_MODELS:
        validate.fail(f"unknown rls_fit model {model!r}: use one of {RLS_MODELS}.")
    _check("rls_fit", samples_dF, samples_dtheta, target_dF, 1)
    if validate.is_concrete(forgetting):
        validate.check_scalar_range("forgetting", forgetting, lo=0.0, hi=1.0, lo_open=True)
    f, d, t, bad = _prepare(samples_dF, samples_dtheta, target_dF)
    lam = jnp.asarray(forgetting, f.dtype)
    log_t = jnp.log(jnp.where(t > 0, t, 1.0))

    if model == "linear":

        def step(state, x):
            k, r = state
            fi, di = x
            ok = di > 0
            r_new = jnp.where(ok, lam * r + di * di, r)
            k_new = jnp.where(ok, k + _safe_div(di * (fi - di * k), r_new), k)
            est = jnp.where(k_new > 0, _safe_div(t, k_new), jnp.nan)
            return (k_new, r_new), (est, ~(k_new > 0))

        init = (jnp.zeros((), f.dtype), jnp.zeros((), f.dtype))
        _, (hist, no_info) = jax.lax.scan(step, init, (f, d))
        flag = no_info
    else:
        lo, hi = exponent_range

        def step(state, x):
            th, r, rx, ry, have = state
            fi, di = x
            ok = (fi > 0) & (di > 0)
            lx = jnp.log(jnp.where(ok, di, 1.0))
            ly = jnp.log(jnp.where(ok, fi, 1.0))
            rx = jnp.where(have, rx, lx)
            ry = jnp.where(have, ry, ly)
            phi = jnp.stack([jnp.ones_like(lx), lx - rx])
            r_new = lam * r + jnp.outer(phi, phi)
            det = r_new[0, 0] * r_new[1, 1] - r_new[0, 1] * r_new[1, 0]
            gain = jnp.stack(
                [
                    r_new[1, 1] * phi[0] - r_new[0, 1] * phi[1],
                    r_new[0, 0] * phi[1] - r_new[1, 0] * phi[0],
                ]
            ) / jnp.where(det > 0, det, 1.0)
            th_new = th + gain * (ly - ry - phi @ th)
            th = jnp.where(ok & (det > 0), th_new, th)
            r = jnp.where(ok, r_new, r)
            have = have | ok
            n_exp = jnp.clip(th[1], lo, hi)
            est = jnp.where(have, jnp.exp(rx + (log_t - ry - th[0]) / n_exp), jnp.nan)
            return (th, r, rx, ry, have), (est, ~have)

        zero = jnp.zeros((), f.dtype)
        init = (
            jnp.asarray([0.0, 1.0], f.dtype),
            prior_weight * jnp.eye(2, dtype=f.dtype),
            zero,
            zero,
            jnp.asarray(False),
        )
        (th, _, _, _, _), (hist, no_info) = jax.lax.scan(step, init, (f, d))
        valid = (f > 0) & (d > 0)
        flag = no_info.at[-1].set(no_info[-1] | _one_point(d, valid) | (th[1] < lo) | (th[1] > hi))

    # No usable sample yet: fall back to the largest Δθ seen so far.
    seen = jax.lax.cummax(d)
    hist = jnp.where(no_info, seen, hist)
    hist = jnp.where(t > 0, hist, 0.0)
    hist = jnp.where(bad, jnp.nan, hist)
    out = hist if return_history else hist[-1]
    if not with_status:
        return out
    status = (
        jnp.where(bad, Status.NONFINITE, Status.OK)
        | jnp.where(flag[-1] & ~bad, Status.DEGENERATE, Status.OK)
    ).astype(jnp.int32)
    return out, status


# ---------------------------------------------------------------- nearest curve
def nearest_curve(
    tmap: TopoMap,
    samples_dF,
    samples_dtheta,
    target_dF,
    *,
    extrapolate: bool = False,
    with_status: bool = False,
):
    """The nearest learned column read at the target, without Eqs. 5-6.

    Column selection is the estimator's (:func:`stiffjax.estimator.
    select_column`: least squared Δθ error over the samples, the rows
    activated by ΔF_n); the estimate is that column's Z at ΔF_T
    (:func:`stiffjax.read_cell`), i.e. the estimator with err_T = 0.

    Args:
      tmap: the learned map.
      samples_dF, samples_dtheta: ``[n]`` initial samples (n >= 1).
      target_dF: ΔF_T (> 0).
      extrapolate: allow samples/target above the learned ΔF range (the
        last row segment is extended; status bits say so).
      with_status: also return the int32 status bits.

    Returns:
      Δθ_T (and the status when ``with_status``).
    """
    validate_map(tmap)
    _check("nearest_curve", samples_dF, samples_dtheta, target_dF, 1)
    if not extrapolate and validate.is_concrete(tmap.row_dF, samples_dF, target_dF):
        top = float(np.asarray(tmap.row_dF)[-1])
        worst = max(float(np.max(samples_dF)), float(np.asarray(target_dF)))
        if worst > top:
            validate.fail(
                f"a sample or the target ({worst:.4g}) is above the learned range {top:.4g}: "
                "learn curves over a wider force range or pass extrapolate=True."
            )
    dtype = tmap.z.dtype
    f, d, t, bad = _prepare(
        jnp.asarray(samples_dF, dtype),
        jnp.asarray(samples_dtheta, dtype),
        jnp.asarray(target_dF, dtype),
    )
    j, _ = select_column(tmap, f, d)
    dtheta = jnp.where(bad, jnp.nan, read_cell(tmap, t, j))
    if not with_status:
        return dtheta
    top = tmap.row_dF[-1]
    status = (
        jnp.where(bad, Status.NONFINITE, Status.OK)
        | jnp.where(t > top, Status.TARGET_EXTRAPOLATED, Status.OK)
        | jnp.where(jnp.any(f > top), Status.SAMPLE_EXTRAPOLATED, Status.OK)
    ).astype(jnp.int32)
    return dtheta, status


# ---------------------------------------------------------------- registry
#: The model fits by name, each ``fit(samples_dF, samples_dtheta, target_dF)``.
MODEL_FITS = {
    "linear": linear_fit,
    "power_law": power_law_fit,
    "hunt_crossley": hunt_crossley_fit,
    "exponential": exponential_fit,
    "rls_linear": partial(rls_fit, model="linear"),
    "rls_power": partial(rls_fit, model="power"),
}

__all__ = [
    "MODEL_FITS",
    "RLS_MODELS",
    "exponential_fit",
    "hunt_crossley_fit",
    "linear_fit",
    "nearest_curve",
    "power_law_fit",
    "rls_fit",
]

"""The estimator for one object on the host: scalar loops, compiled by numba when installed.

:func:`stiffjax.estimate` is written for XLA (fixed shapes, every branch
computed and masked), which suits a batch on an accelerator; for one object
in a control loop its arithmetic is a few hundred multiply-adds, and the cost
of reaching it through XLA (argument flattening, dispatch, a dozen fusions)
is a hundred times that.  :func:`estimate_one` is the same computation as
plain scalar loops: the column scan over the map's active columns only, Eq. 3
errors, DP, the umbral unit of every norm, and both displacement
generators, with the same status bits.  :func:`compiled` compiles it with
numba (``pip install stiffjax[realtime]``), which calls it from Python in
about a microsecond; without numba the same function runs as Python (slow,
but it is also the reference the tests hold against :func:`stiffjax.estimate`,
so a change of the JAX estimator that this twin misses fails a test).

Arithmetic is float64 on the float32 map and on float32-rounded inputs (what
the JAX path computes with), and ``dtheta``/``dp`` are rounded to float32 at
the end: results equal :func:`stiffjax.estimate`'s to float32 rounding, and a
discrete decision (column, novelty, a status bit) can differ only where its
two sides are within that rounding.

Layout of the arguments (built by :class:`stiffjax.RealtimeEstimator`):

* ``z``: ``[rows, capacity]`` float32, the learned columns in ``0..size-1``;
* ``col_mean``: ``[capacity]`` float32, each column's mean over the rows;
* ``meta``: float64 ``[META_LEN]``, see the ``M_*`` indices: the row step,
  the learned range, the two training gaps, U, the bound the accepted
  forces must not pass, the number of learned columns, Eq. 5's order and
  the codes of the umbral norm and of the generator (few arguments: each
  costs the call ~0.1 µs).
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import numpy as np

from .displacement import EXPONENT_MAX, GENERATORS
from .status import Status

NORM_CODES = {"training": 0, "training_dtheta": 1, "bracket": 2}
GENERATOR_CODES = {g: k for k, g in enumerate(GENERATORS)}
# meta indices
M_STEP, M_TOP, M_GAP, M_GAP_DTHETA, M_UMBRAL, M_F_HI, M_SIZE, M_ORDER, M_NORM, M_GENERATOR = range(
    10
)
META_LEN = 10
# stiffjax.displacement's threshold on ln(Z_b / Z_a) below which a segment is linear
# (tests/test_host_estimator.py holds the two equal).
LOG_RATIO_MIN = 1e-4

F32_MAX = float(np.finfo(np.float32).max)
F32_TINY = float(np.nextafter(np.float32(0), np.float32(1)))  # smallest float32 > 0
_TINY = float(np.finfo(np.float32).tiny)  # polyfit's guard (jnp.finfo(float32).tiny)
_MONO = GENERATOR_CODES["monotone"]
_TE = int(Status.TARGET_EXTRAPOLATED)
_SE = int(Status.SAMPLE_EXTRAPOLATED)
_NONFINITE = int(Status.NONFINITE)
_EQ6 = int(Status.EQ6_CLIPPED)
_UNORDERED = int(Status.SAMPLES_UNORDERED)
_EXP_CLIPPED = int(Status.EXPONENT_CLIPPED)


def f32(x):
    """``x`` rounded to float32, as a float64 (the JAX path casts its inputs to float32)."""
    return np.float64(np.float32(x))


def row_index(x, step, rows):
    """:func:`stiffjax.topomap.row_coords` for one ΔF: ``(i, t)``, ``i`` clipped to the rows."""
    pos = x / step
    if not pos >= 0.0:  # negative or NaN
        i = 0
    elif pos >= rows - 2:
        i = rows - 2
    else:
        i = int(pos)
    return i, pos - i


def read(z, i, t, j):
    """Column ``j`` of ``z`` at row ``i`` and fraction ``t`` (linear between rows)."""
    return np.float64(z[i, j]) * (1.0 - t) + np.float64(z[i + 1, j]) * t


def signed_error(dtheta, z):
    """Eq. 3 in signed form, :func:`stiffjax.signed_error`."""
    d = (dtheta - z) * (dtheta + z)
    if d > 0:
        return math.sqrt(d)
    if d < 0:
        return -math.sqrt(-d)
    return d


def bracket_unit(z, size, col_mean, j, gap):
    """:func:`stiffjax.umbral_unit` with ``norm="bracket"``: the mean Eq. 3 gap to the
    columns just below and above ``j`` in ``col_mean`` order (``gap`` if there are none)."""
    mj = col_mean[j]
    jb, ja = -1, -1
    for k in range(size):
        m = col_mean[k]
        if m < mj and (jb < 0 or m > col_mean[jb]):
            jb = k
        if m > mj and (ja < 0 or m < col_mean[ja]):
            ja = k
    rows = z.shape[0]
    total, count = 0.0, 0
    for other in (jb, ja):
        if other >= 0:
            s = 0.0
            for r in range(rows):
                a, b = np.float64(z[r, j]), np.float64(z[r, other])
                s += math.sqrt(abs(a * a - b * b)) * (0.5 if r == 0 or r == rows - 1 else 1.0)
            total += s / (rows - 1)
            count += 1
    return total / count if count > 0 else gap


def line_or_poly_at(xs, ys, order, target):
    """Eq. 5: :func:`stiffjax.polyfit` of ``(xs, ys)`` with ``order`` coefficients at ``target``
    (same centring, scaling, ridge and degenerate-abscissa fallback)."""
    n = xs.shape[0]
    ym = 0.0
    for k in range(n):
        ym += ys[k]
    ym /= n
    if order == 1:
        return ym
    xm = 0.0
    for k in range(n):
        xm += xs[k]
    xm /= n
    var = 0.0
    for k in range(n):
        var += (xs[k] - xm) * (xs[k] - xm)
    xsd = math.sqrt(var / n)
    degenerate = xsd <= 1e-6 * (abs(xm) + 1.0)
    if degenerate:
        return ym
    u = (target - xm) / xsd  # the fit in the scaled variable, evaluated there
    if order == 2:
        suu, suy = 0.0, 0.0
        for k in range(n):
            uk = (xs[k] - xm) / xsd
            suu += uk * uk
            suy += uk * (ys[k] - ym)
        return ym + suy / max(suu, _TINY) * u
    # normal equations [order, order] with polyfit's ridge, solved with partial pivoting
    a = np.zeros((order, order + 1))
    for k in range(n):
        uk = (xs[k] - xm) / xsd
        pw = np.ones(order)
        for p in range(1, order):
            pw[p] = pw[p - 1] * uk
        for r in range(order):
            for c in range(order):
                a[r, c] += pw[r] * pw[c]
            a[r, order] += pw[r] * ys[k]
    tr = 0.0
    for r in range(order):
        tr += a[r, r]
    for r in range(order):
        a[r, r] += 1e-7 * tr / order
    for c in range(order):
        piv = c
        for r in range(c + 1, order):
            if abs(a[r, c]) > abs(a[piv, c]):
                piv = r
        if piv != c:
            for q in range(order + 1):
                a[c, q], a[piv, q] = a[piv, q], a[c, q]
        for r in range(c + 1, order):
            f = a[r, c] / a[c, c]
            for q in range(c, order + 1):
                a[r, q] -= f * a[c, q]
    coef = np.zeros(order)
    for r in range(order - 1, -1, -1):
        s = a[r, order]
        for q in range(r + 1, order):
            s -= a[r, q] * coef[q]
        coef[r] = s / a[r, r]
    acc = 0.0
    for p in range(order - 1, -1, -1):
        acc = acc * u + coef[p]
    return acc


def paper_displacement(err_t, z_t):
    """Eq. 6 with its fallback, :func:`stiffjax.displacement.paper_displacement`."""
    sgn = 1.0 if err_t > 0 else (-1.0 if err_t < 0 else 0.0)
    radicand = sgn * err_t * err_t + z_t * z_t
    if radicand <= 0:
        return z_t, _EQ6
    return math.sqrt(radicand), 0


def _pos(x):
    return x if x > 0 else 1.0


def monotone_displacement(s_dF, s_dt, z_n, target, z_t):
    """:func:`stiffjax.displacement.monotone_displacement` for one object: ``(Δθ_T, status)``."""
    n = s_dF.shape[0]
    knots = np.zeros((3, n + 1))
    kF, kT, kZ = knots[0], knots[1], knots[2]
    unordered = False
    for k in range(n):
        f, t, zz = s_dF[k], s_dt[k], z_n[k]
        if k > 0:
            if f < kF[k] or t < kT[k]:
                unordered = True
            f, t, zz = max(f, kF[k]), max(t, kT[k]), max(zz, kZ[k])
        kF[k + 1], kT[k + 1], kZ[k + 1] = f, t, zz
    above = 0
    for k in range(1, n + 1):
        if kF[k] <= target:
            above += 1
    s = min(above, n - 1)
    beyond = above >= n
    Fa, Ta, Za = kF[s], kT[s], kZ[s]
    Fb, Tb, Zb = kF[s + 1], kT[s + 1], kZ[s + 1]
    log_z = math.log(_pos(Zb) / _pos(Za))
    power_ok = s > 0 and Za > 0 and Ta > 0 and log_z > LOG_RATIO_MIN
    capped = False
    if power_ok:
        p = math.log(_pos(Tb) / _pos(Ta)) / log_z
        if beyond:
            capped = p > EXPONENT_MAX
            p = min(p, EXPONENT_MAX)
        Tr, Zr = (Tb, Zb) if beyond else (Ta, Za)
        if z_t > 0:
            # (exp's argument capped: Python's math.exp raises on overflow; float32 is inf there)
            dtheta = Tr * math.exp(min(p * math.log(_pos(z_t) / _pos(Zr)), 700.0))
        else:
            dtheta = 0.0
    else:
        dz, df = Zb - Za, Fb - Fa
        if dz > 0:
            dtheta = Ta + (Tb - Ta) * (z_t - Za) / dz
        elif df > 0:
            dtheta = Ta + (Tb - Ta) * (target - Fa) / df
        else:
            dtheta = Tb
    dtheta = max(dtheta, Tb) if beyond else min(max(dtheta, Ta), Tb)
    status = (_UNORDERED if unordered else 0) | (_EXP_CLIPPED if capped else 0)
    return dtheta, status


def estimate_one(z, col_mean, meta, samples_dF, samples_dtheta, target_dF):
    """:func:`stiffjax.estimate` for one object against ``z[:, :size]`` (module docstring).

    Returns:
      ``(accepted, dtheta, dp, column, novel, status)``: ``accepted`` is the
      boundary test :class:`stiffjax.RealtimeEstimator` documents, on the
      float32-rounded inputs (every value finite and >= 0, the target > 0,
      sample forces and target <= ``meta[M_F_HI]``); the rest is the estimate
      (computed either way, NaN with ``Status.NONFINITE`` for non-finite or
      negative inputs, as under ``jit``).
    """
    n = samples_dF.shape[0]
    rows = z.shape[0]
    step, top, f_hi = meta[M_STEP], meta[M_TOP], meta[M_F_HI]
    size, order = int(meta[M_SIZE]), int(meta[M_ORDER])
    norm, generator = int(meta[M_NORM]), int(meta[M_GENERATOR])
    work = np.empty((6, n))  # one allocation: samples, row fractions and indices, Z_n, err
    s_dF, s_dt, tt, ii, z_n, err = work[0], work[1], work[2], work[3], work[4], work[5]
    accepted = True
    bad = False
    sample_above = False
    for k in range(n):
        f, d = f32(samples_dF[k]), f32(samples_dtheta[k])
        s_dF[k], s_dt[k] = f, d
        if not (0.0 <= f <= f_hi and 0.0 <= d <= F32_MAX):
            accepted = False
        if not (math.isfinite(f) and math.isfinite(d) and f >= 0.0 and d >= 0.0):
            bad = True
        if f > top:
            sample_above = True
        i, tt[k] = row_index(f, step, rows)
        ii[k] = i
    t_dF = f32(target_dF)
    if not F32_TINY <= t_dF <= f_hi:
        accepted = False
    if not (math.isfinite(t_dF) and t_dF > 0.0):
        bad = True

    # Nearest active column (first of equals), Eq. 3 errors, DP (Eq. 4)
    best, j = math.inf, 0
    for c in range(size):
        sse = 0.0
        for k in range(n):
            v = s_dt[k] - read(z, int(ii[k]), tt[k], c)
            sse += v * v
        if sse < best:
            best, j = sse, c
    dp = 0.0
    for k in range(n):
        z_n[k] = read(z, int(ii[k]), tt[k], j)
        err[k] = signed_error(s_dt[k], z_n[k])
        dp = max(dp, abs(err[k]))

    if norm == 0:
        unit = meta[M_GAP]
    elif norm == 1:
        unit = meta[M_GAP_DTHETA]
    else:
        unit = bracket_unit(z, size, col_mean, j, meta[M_GAP])
    u_abs = meta[M_UMBRAL] / 100.0 * unit
    novel = dp > u_abs or u_abs <= 0.0

    it, wt = row_index(t_dF, step, rows)
    z_t = read(z, it, wt, j)
    if generator == _MONO:
        dtheta, gen_status = monotone_displacement(s_dF, s_dt, z_n, t_dF, z_t)
    else:
        dtheta, gen_status = paper_displacement(line_or_poly_at(s_dF, err, order, t_dF), z_t)

    status = (_TE if t_dF > top else 0) | (_SE if sample_above else 0)
    if bad:
        return accepted, math.nan, math.nan, j, False, status | _NONFINITE
    dtheta, dp = f32(dtheta), f32(dp)
    finite = math.isfinite(dtheta) and math.isfinite(dp) and math.isfinite(u_abs)
    finite = finite and math.isfinite(z_t)
    for k in range(n):
        finite = finite and math.isfinite(err[k])
    if not finite:  # a map holding NaN/inf, or Eq. 3 overflowing float32: flagged, no decision
        return accepted, dtheta, dp, j, False, status | gen_status | _NONFINITE
    return accepted, dtheta, dp, j, novel, status | gen_status


LEARNED, BAD_CURVE, SHORT, FULL = range(4)


def learn_column(z, col_mean, meta, row_dF, curve_dF, curve_dtheta, extrapolate):
    """:func:`stiffjax.add_curve` in place: the press resampled into column ``meta[M_SIZE]``.

    Checks the values :func:`stiffjax.add_curve` checks (finite, >= 0, Δθ
    strictly increasing, ΔF non-decreasing and rising), resamples as
    :func:`stiffjax.topomap.resample_curve` (first contact prepended, running
    maximum of ΔF, linear between points and along the last segment above
    them; on the float32-rounded press, like the JAX path), and writes the
    column, its row mean and the new size, unless it returns a refusal.

    Returns:
      ``LEARNED``, or what refused it: ``BAD_CURVE``, ``SHORT`` (the press
      stops below the learned range and ``extrapolate`` is False) or ``FULL``.
    """
    n = curve_dF.shape[0]
    size = int(meta[M_SIZE])
    for k in range(n):
        f, d = curve_dF[k], curve_dtheta[k]
        if not (math.isfinite(f) and math.isfinite(d) and f >= 0.0 and d >= 0.0):
            return BAD_CURVE
        if k > 0 and (d <= curve_dtheta[k - 1] or f < curve_dF[k - 1]):
            return BAD_CURVE
    if n < 2 or curve_dF[n - 1] <= curve_dF[0]:
        return BAD_CURVE
    if size >= z.shape[1]:
        return FULL
    xs = np.empty(n + 1)
    ys = np.empty(n + 1)
    xs[0], ys[0] = 0.0, 0.0
    for k in range(n):
        xs[k + 1] = max(f32(curve_dF[k]), xs[k])
        ys[k + 1] = f32(curve_dtheta[k])
    rows = z.shape[0]
    if row_dF[rows - 1] > xs[n] and not extrapolate:
        return SHORT
    dx = xs[n] - xs[n - 1]
    slope = (ys[n] - ys[n - 1]) / dx if dx > 0 else 0.0
    seg = 0
    total = 0.0
    for r in range(rows):
        x = np.float64(row_dF[r])
        if x > xs[n]:
            v = ys[n] + slope * (x - xs[n])
        else:
            while seg < n - 1 and xs[seg + 1] <= x:  # xs[seg] <= x < xs[seg + 1] (or the last)
                seg += 1
            w = xs[seg + 1] - xs[seg]  # (jnp.interp: a zero-width segment reads its start)
            v = ys[seg] + (ys[seg + 1] - ys[seg]) * (x - xs[seg]) / w if w > 0 else ys[seg]
        z[r, size] = v
        total += np.float64(z[r, size]) * (0.5 if r == 0 or r == rows - 1 else 1.0)
    col_mean[size] = total / (rows - 1)
    meta[M_SIZE] = size + 1
    return LEARNED


def numba_available() -> bool:
    """Whether numba can be imported (the ``realtime`` extra)."""
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


_HELPERS = (
    "f32",
    "row_index",
    "read",
    "signed_error",
    "bracket_unit",
    "line_or_poly_at",
    "paper_displacement",
    "_pos",
    "monotone_displacement",
)


class Compiled(NamedTuple):
    estimate_one: object
    learn_column: object


@functools.cache
def compiled() -> Compiled:
    """:func:`estimate_one` and :func:`learn_column` compiled by numba (cached on disk; the
    first build takes seconds).

    The helpers it calls are compiled with it (numba resolves them as module
    globals, so they are rebound here to their compiled versions in a private
    namespace; the Python functions of this module are left as they are).

    Raises:
      ImportError: numba is not installed.
    """
    import types

    import numba
    from numba import types as nt

    jit = functools.partial(numba.njit, cache=True, nogil=True, error_model="numpy")
    ns = types.ModuleType(__name__ + "_compiled").__dict__
    ns.update(globals())
    for name in _HELPERS:
        fn = ns[name]
        ns[name] = jit(types.FunctionType(fn.__code__, ns, fn.__name__, fn.__defaults__))
    # one signature: the map's buffers as RealtimeEstimator keeps them (C order), samples as
    # any float64 vectors (a strided view needs no copy), the target a float
    sig = (
        nt.float32[:, ::1],
        nt.float32[::1],
        nt.float64[::1],
        nt.float64[:],
        nt.float64[:],
        nt.float64,
    )
    learn_sig = (
        nt.float32[:, ::1],
        nt.float32[::1],
        nt.float64[::1],
        nt.float32[::1],
        nt.float64[:],
        nt.float64[:],
        nt.boolean,
    )
    fns = [
        jit(signature)(types.FunctionType(fn.__code__, ns, fn.__name__, fn.__defaults__))
        for fn, signature in ((estimate_one, sig), (learn_column, learn_sig))
    ]
    return Compiled(*fns)

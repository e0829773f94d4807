"""Joint displacement generator (Section 3.1, Eqs. 5-6): Δθ_T from the samples and the column.

The stiffness estimator has chosen the nearest learned column j* and read it
at the samples' forces (Z_n) and at the target (Z_T).  This module turns
that into the displacement Δθ_T, in one of two ways (``generator=``):

``"paper"`` (Eqs. 5-6 as written)
    A least-squares polynomial through (ΔF_n, err_n), the signed Eq. 3
    errors, is evaluated at ΔF_T (Eq. 5) and inverted through Z_T (Eq. 6):
    ``Δθ_T = sqrt(sign(err_T) err_T² + Z_T²)``.  When the radicand is negative
    the column's Z_T is returned with ``Status.EQ6_CLIPPED``.  This path can
    command *less* displacement for a larger target: with a falling err_T
    the square root falls faster than Z_T rises, and a least-squares line
    does not pass through the samples, so a target between two samples can
    get a Δθ outside them.

``"monotone"`` (default)
    The samples pin the object's curve and the chosen column gives its
    shape between and beyond them.  Knots are first contact (0, 0) and the
    samples (ΔF_k, Δθ_k, Z_k).  On the segment between the two knots that
    bracket ΔF_T the object is taken as a power of the column,

        Δθ_T = Δθ_a (Z_T / Z_a)^p,   p = ln(Δθ_b / Δθ_a) / ln(Z_b / Z_a),

    which passes through both knots; beyond the last sample the last
    segment's exponent is kept (anchored at the last sample); below the
    first sample the object is the column scaled through the first sample
    (p = 1, the segment from first contact).  This is Eqs. 5-6 with the
    error measured as a log-ratio, ``err = ln(Δθ / Z)``, interpolated by a
    first-order polynomial (orden 2) in ``ln Z`` between the bracketing
    samples instead of a least-squares polynomial in ΔF, and inverted by
    ``Δθ = Z exp(err)`` in place of Eq. 6.  It is exact when object and
    column are power laws of the same force (Hertz-like contacts), and:

    * monotone: ``p >= 0`` for increasing samples (and Z grows with ΔF), so
      Δθ_T never falls as ΔF_T rises;
    * bracketed: inside the samples' range Δθ_T lies between the two
      samples around ΔF_T; above them it is at least the last sample;
    * continuous: each segment meets the next at its knot.

    Interpolating the samples is forced by the last two properties:
    a target at a sample's force must give that sample's Δθ.  Guards, each
    with a status bit: samples whose ΔF or Δθ falls along the press are
    replaced by their running maxima (``Status.SAMPLES_UNORDERED``); the
    exponent beyond the last sample is capped at :data:`EXPONENT_MAX`
    (``Status.EXPONENT_CLIPPED``).  A segment that a power cannot describe
    (a sample at zero force or zero displacement, a column flat between two
    samples) is interpolated linearly in Z, or in ΔF when Z does not change.

Both functions take the samples as sequences of equal-shape arrays, one per
sample (scalars for one object, ``[block]`` vectors inside the fused GPU
kernel), so the same code serves :func:`stiffjax.estimate` and
:func:`stiffjax.estimate_fused`.
"""

from __future__ import annotations

import jax.numpy as jnp

from .status import Status

GENERATORS = ("monotone", "paper")
# Largest shape exponent p used beyond the last sample.  The exponent is the
# ratio of the object's and the column's log-log slopes over the last two
# samples; on the default object ranges it stays in 0.3-2.0 (force and
# position control), so 4 only catches columns that do not resemble the
# object at all, where a power extrapolates explosively.
EXPONENT_MAX = 4.0
# ln(Z_b / Z_a) below this: the column barely changes between two samples and
# a power exponent is ill-conditioned; interpolate linearly instead.
_LOG_RATIO_MIN = 1e-4


def invert_error(err, z):
    """Eq. 6: ``Δθ = sqrt(max(0, sign(err) err² + Z²))``, inverse of Eq. 3."""
    return jnp.sqrt(jnp.maximum(0.0, jnp.sign(err) * err**2 + z**2))


def paper_displacement(err_target, z_target):
    """Eq. 6 at the target, with the no-real-root fallback.

    Returns:
      ``(Δθ_T, status)``: when ``sign(err_T) err_T² + Z_T² <= 0`` (an error
      more negative than the column allows) Δθ_T is Z_T and ``status`` has
      ``Status.EQ6_CLIPPED``.
    """
    radicand = jnp.sign(err_target) * err_target**2 + z_target**2
    clipped = radicand <= 0
    dtheta = jnp.where(clipped, z_target, invert_error(err_target, z_target))
    return dtheta, jnp.where(clipped, int(Status.EQ6_CLIPPED), 0).astype(jnp.int32)


def _select(index, values):
    """``values[index]`` for a traced integer ``index`` and a static list of arrays."""
    out = values[0]
    for k in range(1, len(values)):
        out = jnp.where(index == k, values[k], out)
    return out


def monotone_displacement(samples_dF, samples_dtheta, samples_z, target_dF, z_target):
    """Δθ_T by the monotone generator (module docstring).

    Args:
      samples_dF, samples_dtheta: sequences of ``n >= 2`` equal-shape arrays,
        the samples in press order.
      samples_z: the chosen column read at each sample's ΔF.
      target_dF, z_target: ΔF_T and the column read there.

    Returns:
      ``(Δθ_T, status)`` shaped like ``target_dF``; ``status`` may carry
      ``Status.SAMPLES_UNORDERED`` and ``Status.EXPONENT_CLIPPED``.
    """
    n = len(samples_dF)
    zero = jnp.zeros_like(target_dF)
    # Knot 0 is first contact; knots 1..n the samples as running maxima.
    kF, kT, kZ = [zero], [zero], [zero]
    unordered = jnp.zeros(jnp.shape(target_dF), bool)
    for k in range(n):
        f, t, z = samples_dF[k], samples_dtheta[k], samples_z[k]
        if k:
            unordered = unordered | (f < kF[-1]) | (t < kT[-1])
            f, t, z = jnp.maximum(f, kF[-1]), jnp.maximum(t, kT[-1]), jnp.maximum(z, kZ[-1])
        kF.append(f)
        kT.append(t)
        kZ.append(z)
    # Segment (a, b) = knots (s, s + 1): s = number of samples at or below
    # the target, held at n - 1 beyond the last sample (extrapolation).
    above = sum((kF[k] <= target_dF).astype(jnp.int32) for k in range(1, n + 1))
    s = jnp.minimum(above, n - 1)
    beyond = above >= n
    Fa, Ta, Za = _select(s, kF[:-1]), _select(s, kT[:-1]), _select(s, kZ[:-1])
    Fb, Tb, Zb = _select(s, kF[1:]), _select(s, kT[1:]), _select(s, kZ[1:])

    # Power of the column between the knots (not on the first-contact segment,
    # where the object is the column scaled through the first sample).
    pos = lambda x: jnp.where(x > 0, x, 1.0)
    log_z = jnp.log(pos(Zb) / pos(Za))
    power_ok = (s > 0) & (Za > 0) & (Ta > 0) & (log_z > _LOG_RATIO_MIN)
    p = jnp.log(pos(Tb) / pos(Ta)) / jnp.where(power_ok, log_z, 1.0)
    capped = power_ok & beyond & (p > EXPONENT_MAX) & (target_dF > Fb)  # (at Fb: no change)
    p = jnp.where(beyond, jnp.minimum(p, EXPONENT_MAX), p)
    # anchored at b beyond the samples (so a capped exponent keeps Δθ_n), at a inside
    Tr, Zr = jnp.where(beyond, Tb, Ta), jnp.where(beyond, Zb, Za)
    power = Tr * jnp.exp(p * jnp.log(pos(z_target) / pos(Zr)))
    power = jnp.where(z_target > 0, power, 0.0)
    # Linear in Z (a segment from zero force or zero displacement), else in ΔF.
    dz, df = Zb - Za, Fb - Fa
    lin_z = Ta + (Tb - Ta) * (z_target - Za) / jnp.where(dz > 0, dz, 1.0)
    lin_f = jnp.where(df > 0, Ta + (Tb - Ta) * (target_dF - Fa) / jnp.where(df > 0, df, 1.0), Tb)
    linear = jnp.where(dz > 0, lin_z, lin_f)
    dtheta = jnp.where(power_ok, power, linear)
    # Bracket (also against float rounding at the knots).
    dtheta = jnp.where(beyond, jnp.maximum(dtheta, Tb), jnp.clip(dtheta, Ta, Tb))
    status = jnp.where(unordered, int(Status.SAMPLES_UNORDERED), 0) | jnp.where(
        capped, int(Status.EXPONENT_CLIPPED), 0
    )
    return dtheta, status.astype(jnp.int32)

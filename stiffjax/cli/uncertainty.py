"""The standard deviation of an estimate's Δθ_T (``dtheta_std`` of every estimate row).

Δθ_T is a function of the samples' Δθ_n and of the chosen column's cells Z_r
(:mod:`stiffjax.displacement`: the column read at the samples' and the
target's ΔF, linearly between rows).  Its variance, to first order in the
errors it propagates:

    var = Σ_n (∂Δθ_T/∂Δθ_n · σ Z'(ΔF_n))²        the samples' force noise
        + (Σ_n ∂Δθ_T/∂Δθ_n · θ0_std)²             the contact point's error
        + Σ_r (∂Δθ_T/∂Z_r · σ Z'(ΔF_r))²          the column's own error

with σ the sensor's force noise (``--noise``), Z' the column's slope dZ/dΔF
(a force error δ moves a reading's Δθ by δ·Z'), θ0_std the press's contact
point standard error (a bag's; it moves every sample of the press by the
same amount) and the derivatives of the generator's Δθ_T by automatic
differentiation (``jax.grad``) at the chosen column.  One reading's σ is
taken for each sample and each cell (a sample fitted over several readings,
a cell learned from many, has less).  Not covered: the object's shape
differing from the column's between and beyond the samples, and the column
choice itself.  Without noise and contact error it is 0.
"""

from __future__ import annotations

import functools

import numpy as np


def _dtheta(z, s_dt, tmap, s_dF, t_dF, j, order: int, generator: str):
    """The generator's Δθ_T at column ``j`` of the cells ``z`` (as
    :func:`stiffjax.estimator.estimate_unchecked` computes it)."""
    from ..displacement import monotone_displacement, paper_displacement
    from ..estimator import signed_error
    from ..polynomial import polyfit, polyval
    from ..topomap import read_cell

    tm = tmap._replace(z=z)
    z_n = read_cell(tm, s_dF, j)
    z_t = read_cell(tm, t_dF, j)
    if generator == "paper":
        err_t = polyval(polyfit(s_dF, signed_error(s_dt, z_n), order), t_dF)
        return paper_displacement(err_t, z_t)[0]
    n = s_dF.shape[0]
    return monotone_displacement(
        [s_dF[k] for k in range(n)],
        [s_dt[k] for k in range(n)],
        [z_n[k] for k in range(n)],
        t_dF,
        z_t,
    )[0]


def _std(tmap, s_dF, s_dt, t_dF, j, noise, theta0_std, *, order: int, generator: str):
    import jax
    import jax.numpy as jnp

    gz, gs = jax.grad(_dtheta, argnums=(0, 1))(tmap.z, s_dt, tmap, s_dF, t_dF, j, order, generator)
    rows = tmap.row_dF
    col = tmap.z[:, j]
    slope = jnp.gradient(col, rows)
    slope_n = jnp.interp(s_dF, rows, slope)
    var = (
        jnp.sum((gs * noise * slope_n) ** 2)
        + (jnp.sum(gs) * theta0_std) ** 2
        + jnp.sum((gz[:, j] * noise * slope) ** 2)
    )
    return jnp.sqrt(var)


@functools.lru_cache(maxsize=8)
def _batched(order: int, generator: str):
    import jax

    fn = functools.partial(_std, order=order, generator=generator)
    return jax.jit(jax.vmap(fn, in_axes=(None, 0, 0, 0, 0, None, 0)))


def dtheta_std(
    tmap,
    samples_dF,
    samples_dtheta,
    targets,
    columns,
    noise,
    theta0_std,
    *,
    order: int = 2,
    generator: str = "monotone",
) -> np.ndarray:
    """``[objects]`` the standard deviation of each Δθ_T (module doc): objects of one sample
    count, ``columns`` the chosen column of each, ``theta0_std`` each press's contact point
    error (0 for a CSV file's samples)."""
    import jax.numpy as jnp

    dtype = tmap.z.dtype
    out = _batched(order, generator)(
        tmap,
        jnp.asarray(np.asarray(samples_dF, float), dtype),
        jnp.asarray(np.asarray(samples_dtheta, float), dtype),
        jnp.asarray(np.asarray(targets, float), dtype),
        jnp.asarray(np.asarray(columns), jnp.int32),
        jnp.asarray(float(noise), dtype),
        jnp.asarray(np.asarray(theta0_std, float), dtype),
    )
    return np.asarray(out, float)


def contact_std(samples) -> float:
    """A samples' press's contact point standard error (0 without a bag press)."""
    p = samples.press
    return float(p.theta0_std or 0.0) if p is not None else 0.0

"""DP's noise floor: how far a training object's own re-reading lands from its column.

Eq. 3's square root turns a small reading error δ into an err of about
√(2 Z δ), so a re-pressed training object is never at DP = 0: below some U
every object is novel and the map grows on noise.  ``stiffjax learn``
measures that floor on the map it built: each training press is re-read
``COPIES`` times in all (round robin over the presses) through the sampling
path (its readings with fresh noise, cleaned as a press is, sampled at the
``--samples`` force levels) and estimated against the map.  A copy differs
from its column by the noise of two readings (the column's and its own),
so each gets √2 σ of force noise and √2 × the press's contact-point error
(its θ0 standard error) as a shift of Δθ.  The floor is the largest DP of
a copy in percent of U's unit; the suggested U is ``MARGIN`` times it,
rounded up to a whole percent.  ``estimate`` and ``stream`` warn when their
U is below the map's floor.
"""

from __future__ import annotations

import math

import numpy as np

from . import readings

COPIES = 128  # re-readings in one batch (one shape: one compiled program per map shape)
MARGIN = 1.5
SEED = 0  # the re-readings' noise (numpy.random.default_rng)


def noise_floor(tmap, presses, noise: float, n_samples: int = 3, span: float = 0.5) -> dict:
    """``{"dp_noise_floor_percent", "dp_noise_p95_percent", "suggested_umbral_percent"}``."""
    import jax

    import stiffjax as sj

    from .options import jitted

    top = float(tmap.row_dF[-1])
    levels = np.asarray(sj.force_levels(top, n_samples, span), float)
    rng = np.random.default_rng(SEED)
    s_dF, s_dt = [], []
    for c in range(COPIES):
        p = presses[c % len(presses)]
        dF = p.dF + math.sqrt(2.0) * noise * rng.standard_normal(len(p.dF))
        shift = math.sqrt(2.0) * (p.theta0_std or 0.0) * rng.standard_normal()
        dt = p.dtheta - shift
        keep = dt > 0
        pts = [readings.Reading("", 0.0, 0.0)] + [
            readings.Reading("", float(f), float(d)) for f, d in zip(dF[keep], dt[keep])
        ]
        if noise > 0:
            pts = readings.loading_curve("", p.label, pts, noise)
        copy = readings.Press(
            p.label,
            [r.at for r in pts],
            np.array([r.dF for r in pts]),
            np.array([r.dtheta for r in pts]),
        )
        s = readings.at_levels(copy, levels, noise)
        if len(s.dF) == n_samples:
            s_dF.append(s.dF)
            s_dt.append(s.dtheta)
    while len(s_dF) < COPIES:  # a copy short of the levels: the batch keeps its one shape
        s_dF.append(s_dF[len(s_dF) % max(len(s_dF), 1)] if s_dF else levels)
        s_dt.append(s_dt[len(s_dt) % max(len(s_dt), 1)] if s_dt else levels)
    est = jitted(sj.estimate_batch, extrapolate=True)
    e = jax.device_get(
        est(tmap, np.stack(s_dF), np.stack(s_dt), np.full(COPIES, levels[-1]), 100.0)
    )
    dp = 100.0 * np.asarray(e.dp, float) / np.asarray(e.umbral_abs, float)
    dp = dp[np.isfinite(dp)]
    worst = float(np.max(dp)) if len(dp) else float("nan")
    return {
        "dp_noise_floor_percent": round(worst, 3),
        "dp_noise_p95_percent": round(float(np.percentile(dp, 95)), 3) if len(dp) else None,
        "suggested_umbral_percent": float(math.ceil(MARGIN * worst)) if len(dp) else None,
    }

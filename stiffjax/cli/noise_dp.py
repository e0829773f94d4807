"""A noise-aware DP (``stiffjax estimate --dp noise-aware``); Eq. 3 and 4 as the paper writes
them stay the default (``--dp eq3``).

Eq. 3, ``err_n = sign(Δθ_n² − Z_n²) · sqrt(|Δθ_n² − Z_n²|)``, turns a reading error δ of
Δθ_n into ``|err_n| ≈ sqrt(2 Z_n δ)``: a re-pressed training object is never at DP = 0, and
below a noise floor every object is novel.  The noise-aware DP first takes off each sample's
distance to the column ``|Δθ_n − Z_n|`` ``K`` times the Δθ noise of the two readings it
compares (the sample's and the column's):

    σ_θ,n = sqrt(2) · sqrt((σ · dZ/dΔF(ΔF_n))² + θ0_std²)

(the force noise σ through the column's slope at the sample, and the press's contact-point
standard error, which moves all its samples together), then applies Eq. 3 to the
remainder: ``err'_n = sign · sqrt(|(Z_n + δ'_n)² − Z_n²|)`` with
``δ'_n = sign(Δθ_n − Z_n) · max(|Δθ_n − Z_n| − K σ_θ,n, 0)``, and ``DP' = max_n |err'_n|``
in Eq. 3's unit, so U means what it means for Eq. 3.  Without noise (σ = 0 and no contact
error) it is Eq. 3's DP.  This is the command line's own reading of the estimate: the column
``j*`` and Δθ_T are the library's; only DP and novelty are read again.
"""

from __future__ import annotations

import numpy as np

CHOICES = ("eq3", "noise-aware")
K = 3.0  # the σ_θ band a sample's distance to the column must leave to count


def reading_noise(tmap, column: int, dF, noise: float, theta0_std: float) -> np.ndarray:
    """``σ_θ,n`` (module doc) of samples at ``dF`` against column ``column``."""
    rows = np.asarray(tmap.row_dF, float)
    z = np.asarray(tmap.z, float)[:, column]
    slope = np.interp(np.asarray(dF, float), rows, np.gradient(z, rows))
    return np.sqrt(2.0) * np.sqrt((noise * slope) ** 2 + theta0_std**2)


def dp(tmap, column: int, dF, dtheta, noise: float, theta0_std: float = 0.0) -> float:
    """The noise-aware DP (module doc) of samples ``(dF, dtheta)`` against ``column``."""
    rows = np.asarray(tmap.row_dF, float)
    zn = np.interp(np.asarray(dF, float), rows, np.asarray(tmap.z, float)[:, column])
    diff = np.asarray(dtheta, float) - zn
    band = K * reading_noise(tmap, column, dF, noise, theta0_std)
    shrunk = np.sign(diff) * np.maximum(np.abs(diff) - band, 0.0)
    d = shrunk * (2.0 * zn + shrunk)  # (Z + δ)² − Z²
    return float(np.max(np.sqrt(np.abs(d))))


def reread(record: dict, tmap, samples, noise: float) -> dict:
    """An estimate's record with DP and novelty read by the noise-aware DP."""
    if record.get("dp") is None:
        return record
    press = samples.press
    std = float(press.theta0_std or 0.0) if press is not None else 0.0
    value = dp(tmap, record["column"], samples.dF, samples.dtheta, noise, std)
    u_abs = record["umbral_abs"]
    novel = bool(u_abs is not None and (value > u_abs or u_abs <= 0))
    return {**record, "dp": value, "novel": novel}

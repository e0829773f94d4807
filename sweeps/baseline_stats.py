"""The baselines study's statistics: object groups, and the CSV rows of errors per method, noise
level, n and group."""

from __future__ import annotations

import numpy as np

from stiffjax import laws

from . import common
from .baseline_methods import FIT_NAMES, method_names

GROUPS = (
    "all",
    "power",
    "exponential",
    "linear",
    "in_envelope",
    "out_envelope",
    "interpolate",
    "extrapolate",
    "familiar",
    "unfamiliar",
    *common.PHYSICS_FAMILIES,
)
# Family codes across object sources (stiffjax.laws' 0-2, sims.physical's 3-5).
FAMILY_CODES = {
    **{name: i for i, name in enumerate(laws.FAMILIES)},
    **{name: len(laws.FAMILIES) + i for i, name in enumerate(common.PHYSICS_FAMILIES)},
}
CSV_COLUMNS = [
    "platform",
    "mode",
    "method",
    "umbral_percent",
    "noise_N",
    "n_samples",
    "group",
    "objects",
    "disp_err_median_percent",
    "disp_err_p95_percent",
    "force_err_median_percent",
    "force_err_p95_percent",
    "extra_presses_per_object",
    "map_size",
    "nonfinite",
    "estimates_per_s",
    "stream_objects_per_s",
]


def group_masks(family, delta_ref, samples_dF, target_dF, truth, args) -> dict:
    """Boolean ``[..., N]`` masks of the object groups of :data:`GROUPS`.

    Objects of unknown family (-1) or envelope (NaN δ) fall in "all",
    "interpolate"/"extrapolate" and "unfamiliar" only; objects without a
    finite positive ground truth in none.
    """
    lo, hi = args.delta
    with np.errstate(invalid="ignore"):
        known = np.isfinite(delta_ref)
        inside = known & (delta_ref >= lo * (1 - 1e-4)) & (delta_ref <= hi * (1 + 1e-4))
        ok = np.isfinite(truth) & (truth > 0)
    trained = np.isin(family, [FAMILY_CODES[f] for f in args.train_fams])
    interp = target_dF <= samples_dF.max(axis=-1)
    m = {
        "all": ok,
        "in_envelope": inside,
        "out_envelope": known & ~inside,
        "interpolate": interp,
        "extrapolate": ~interp,
        "familiar": inside & trained,
        "unfamiliar": ~(inside & trained),
    }
    for name, code in FAMILY_CODES.items():
        m[name] = family == code
    return {k: v & ok for k, v in m.items()}


def statistics(args, n, conds, data, est, force, added, size, rates) -> list[dict]:
    """CSV rows for one n: per method, noise level and group, pooled over seeds."""
    names = method_names(args.umbral_values)
    truth = np.asarray(data["truth"])[:, None, :]
    target = np.asarray(data["target_dF"])[:, None, :]
    with np.errstate(invalid="ignore", divide="ignore"):
        derr = np.abs(est - truth) / truth * 100.0
        ferr = np.abs(force - target) / target * 100.0
    masks = group_masks(
        np.asarray(data["family"]),
        np.asarray(data["delta_ref"]),
        np.asarray(data["samples_dF"]),
        np.asarray(data["target_dF"]),
        np.asarray(data["truth"]),
        args,
    )
    noise_of = np.asarray([x for _, x in conds])
    n_fit = len(FIT_NAMES) + 1
    rows = []
    for lvl in args.noise_levels:
        c = noise_of == lvl
        for g in GROUPS:
            mask = masks[g][c]
            count = int(mask.sum())
            if count == 0:
                continue
            for m, name in enumerate(names):
                d = derr[c, m][mask]
                f = ferr[c, m][mask]
                fin = np.isfinite(d) & np.isfinite(f)
                paper = m >= n_fit
                u = args.umbral_values[m - n_fit] if paper else None
                extra = float(added[c, m - n_fit][mask].mean()) if paper else 0.0
                rate = rates.get(name) if n == args.ref_samples else None
                rows.append(
                    {
                        "platform": args.platform,
                        "mode": args.mode,
                        "method": name,
                        "umbral_percent": u,
                        "noise_N": lvl,
                        "n_samples": n,
                        "group": g,
                        "objects": count,
                        "disp_err_median_percent": _pct(d, 50),
                        "disp_err_p95_percent": _pct(d, 95),
                        "force_err_median_percent": _pct(f, 50),
                        "force_err_p95_percent": _pct(f, 95),
                        "extra_presses_per_object": extra,
                        "map_size": float(size[c, m - n_fit].mean()) if paper else None,
                        "nonfinite": int((~fin).sum()),
                        "estimates_per_s": None if rate is None else rate[0],
                        "stream_objects_per_s": None if rate is None else rate[1],
                    }
                )
    return rows


def _pct(x, q):
    # A non-finite estimate (or force: a fit that drives an exponential
    # object to overflow) counts as an infinite error, never silently dropped;
    # the "nonfinite" column counts them.
    return common.error_percentile(x, q)

"""Baselines study: the topographic-map estimator against model fits on the same samples.

    python -m sweeps.baseline_study                        # analytic laws, CPU, ~1 min
    python -m sweeps.baseline_study --noise 0,0.1 --samples 3 --objects 128
    python -m sweeps.baseline_study --platform gripper --objects 256 --seeds 1

Every method sees the same n initial samples of the same unknown objects and
estimates the displacement Δθ_T that gives a target ΔF_T:

* model fits (:mod:`stiffjax.baselines`): linear spring, power law
  (log-log), static Hunt-Crossley (force space), exponential, RLS (linear
  and log-power);
* the map's nearest column alone (no Eqs. 5-6);
* the paper's estimator (:func:`stiffjax.run_stream`, Eqs. 3-6 with map
  growth) at several umbrals U; a novel object (DP > U) costs a full
  learning press and is then read from its own new column.

The map is learned on training objects of ``--train-families``; the unknown
objects come from ``--test-families`` (by default including the linear
family the map never saw), half of them from the training envelope
``--delta-range`` and half from the wider ``--wide-range`` (δ at full-scale
force, mm).  Sensor noise is swept over ``--noise`` (std in N, as every sweep),
the number of samples over ``--samples``; targets are uniform over
``--targets`` (fractions of full scale), mostly beyond the samples.

Outputs in ``--out``: ``baselines.csv`` (one row per method, noise, n and
object group), ``config.json`` (options, versions, device, timings) and
``baselines.png``, all written atomically.
"""

from __future__ import annotations

import argparse
import io
import math
import os
import sys
import time
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

import stiffjax as sj
from stiffjax import baselines, laws

from . import common, rigs

DEFAULT_MODE = {"analytic": "position", "gripper": "position", "finger": "force"}
FIT_NAMES = tuple(baselines.MODEL_FITS)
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


def map_label(u: float) -> str:
    """A row of the topographic-map estimator (the paper's architecture) at umbral ``u``."""
    return f"map U={u:g}%"


def method_names(umbrals) -> list[str]:
    return list(FIT_NAMES) + ["nearest_curve"] + [map_label(u) for u in umbrals]


# ---------------------------------------------------------------- options
def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m sweeps.baseline_study",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    common.add_options(
        p,
        "platform",
        "seed",
        "generator",
        "order",
        "resolution",
        "saturation",
        "max_force",
        "targets",
        "train",
        "sensing",
        "rows",
        "points",
        "plot",
        resolution=0.0,
    )
    p.add_argument(
        "--objects", type=int, default=256, help="unknown objects per seed (the stream length)"
    )
    p.add_argument(
        "--seeds", type=int, default=2, help="independent object sets (pooled in the statistics)"
    )
    p.add_argument("--out", default="results/baselines", help="output folder")
    p.add_argument(
        "--noise",
        default="0,0.05,0.1,0.3",
        help="sensor noise std levels [N], comma-separated (0.1 N: 1 %% of a 10 N range)",
    )
    p.add_argument(
        "--samples", default="2,3,5", help="numbers of initial samples n, comma-separated"
    )
    p.add_argument("--umbrals", default="0,20,100,1e6", help="U values (%%) of the map's estimator")
    p.add_argument(
        "--mode",
        choices=("position", "force"),
        default=None,
        help="sampling mode (default: position for analytic/gripper, force for finger)",
    )
    p.add_argument(
        "--span", type=float, default=0.5, help="fraction of full scale the initial samples cover"
    )
    p.add_argument(
        "--train-families", default="power,exponential", help="families the map is learned on"
    )
    p.add_argument(
        "--test-families",
        default="power,exponential,linear",
        help="families of the unknown objects",
    )
    p.add_argument(
        "--delta-range", default="2,12", help="training envelope: δ at full-scale force [mm]"
    )
    p.add_argument("--wide-range", default="1,24", help="δ range [mm] of the out-of-envelope draw")
    p.add_argument(
        "--wide-fraction",
        type=float,
        default=0.5,
        help="fraction of objects drawn from --wide-range",
    )
    p.add_argument(
        "--ref-noise", type=float, default=0.1, help="noise std [N] of the summary table"
    )
    p.add_argument(
        "--ref-samples", type=int, default=3, help="n of the summary table and of the timings"
    )
    p.add_argument(
        "--time-batch", type=int, default=8192, help="objects per timed call (estimates/s)"
    )
    p.add_argument("--time-reps", type=int, default=5, help="timed calls per method (median)")
    p.add_argument(
        "--no-timing",
        dest="timing",
        action="store_false",
        help="skip the estimates/s measurement (its columns are left empty)",
    )
    return p


def _ints(text: str) -> list[int]:
    try:
        return [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise SystemExit(f"error: expected comma-separated integers, got {text!r}") from None


def _families(text: str, platform=None, flag="--families") -> tuple[str, ...]:
    fam = tuple(f.strip() for f in text.split(",") if f.strip())
    common.check_families(fam, platform, flag)  # laws, or physics pin beds on an MJX platform
    return fam


def _pair(text: str, name: str, lo_ok=lambda a, b: 0 < a < b):
    v = common.parse_floats(text)
    if len(v) != 2 or not lo_ok(*v):
        raise SystemExit(f"error: {name} must be lo,hi with 0 < lo < hi, got {text!r}")
    return tuple(v)


def check_args(args):
    """Parse list options into fields and refuse inconsistent ones (SystemExit)."""
    args.mode = args.mode or DEFAULT_MODE[args.platform]
    args.noise_levels = common.parse_floats(args.noise)
    args.sample_counts = _ints(args.samples)
    args.umbral_values = common.parse_floats(args.umbrals)
    args.train_fams = _families(args.train_families, args.platform, "--train-families")
    args.test_fams = _families(args.test_families, args.platform, "--test-families")
    args.source = common.check_families(
        args.train_fams + args.test_fams, args.platform, "--train-families/--test-families"
    )
    args.delta = _pair(args.delta_range, "--delta-range")
    args.wide = _pair(args.wide_range, "--wide-range")
    args.target_range = _pair(args.targets, "--targets", lambda a, b: 0 < a < b <= 1)
    if args.objects < 1 or args.seeds < 1 or args.train < 2:
        raise SystemExit("error: --objects and --seeds must be >= 1 and --train >= 2")
    if not args.noise_levels or any(x < 0 for x in args.noise_levels):
        raise SystemExit("error: --noise levels must be sensor noise stds >= 0 [N]")
    if not args.sample_counts or min(args.sample_counts) < 2:
        raise SystemExit(
            "error: --samples must be integers >= 2 (two-parameter laws need two samples)"
        )
    if any(args.order > n or args.order < 1 for n in args.sample_counts):
        raise SystemExit(f"error: --order {args.order} must be between 1 and every n in --samples")
    if not args.umbral_values or any(u < 0 for u in args.umbral_values):
        raise SystemExit("error: --umbrals must be >= 0")
    if not 0 <= args.wide_fraction <= 1 or not 0 < args.span <= 1:
        raise SystemExit("error: --wide-fraction must be in [0, 1] and --span in (0, 1]")
    if args.time_batch < 1 or args.time_reps < 1:
        raise SystemExit("error: --time-batch and --time-reps must be >= 1")
    common.check_shared_options(args)  # --max-force, --rows, --points
    # The summary falls back to the nearest swept values.
    args.ref_noise = min(args.noise_levels, key=lambda x: abs(x - args.ref_noise))
    args.ref_samples = min(args.sample_counts, key=lambda x: abs(x - args.ref_samples))
    return args


def _options(args) -> dict:
    keep = {k: v for k, v in vars(args).items() if not k.startswith("_")}
    return dict(sorted(keep.items()))


# ---------------------------------------------------------------- estimation (all methods)
def estimate_all(
    tmap,
    samples_dF,
    samples_dtheta,
    curves_dF,
    curves_dtheta,
    target_dF,
    umbrals,
    order,
    generator="monotone",
):
    """Δθ_T of every method on one stream of objects.

    Returns:
      ``(dtheta [methods, N], added [U, N], map_size [U])``, methods in the
      order of :func:`method_names`.
    """
    ests = [
        jax.vmap(fn)(samples_dF, samples_dtheta, target_dF) for fn in baselines.MODEL_FITS.values()
    ]
    ests.append(
        jax.vmap(baselines.nearest_curve, in_axes=(None, 0, 0, 0))(
            tmap, samples_dF, samples_dtheta, target_dF
        )
    )
    stream = sj.Stream(samples_dF, samples_dtheta, curves_dF, curves_dtheta, target_dF)
    cols = sj.stream_columns(tmap, stream)
    out = jax.vmap(
        lambda u: sj.run_stream(tmap, stream, u, order=order, generator=generator, columns=cols)
    )(umbrals)
    return jnp.concatenate([jnp.stack(ests), out.dtheta]), out.added, out.map_size[:, -1]


# ---------------------------------------------------------------- unknown objects
def draw_objects(key, args):
    """Objects in stream order: ``1 - wide_fraction`` from the training envelope, the rest wider."""
    n_out = int(round(args.objects * args.wide_fraction))
    k_in, k_out, k_perm = jax.random.split(key, 3)
    common_kw = dict(f_ref=args.max_force)
    parts = []
    if args.objects - n_out:
        parts.append(
            laws.sample_objects(
                k_in, args.objects - n_out, args.test_fams, delta_range=args.delta, **common_kw
            )
        )
    if n_out:
        parts.append(
            laws.sample_objects(k_out, n_out, args.test_fams, delta_range=args.wide, **common_kw)
        )
    objs = jax.tree_util.tree_map(lambda *xs: jnp.concatenate(xs), *parts)
    perm = jax.random.permutation(k_perm, args.objects)
    return jax.tree_util.tree_map(lambda x: x[perm], objs)


def draw_physics_objects(key, args):
    """Pin beds in stream order, split like :func:`draw_objects`: ``1 - wide_fraction`` with a
    design indentation in the training envelope, the rest in ``--wide-range`` (its lower end
    raised to 2 mm, the stiffest bed the 1 ms step presses)."""
    import sims

    n_out = int(round(args.objects * args.wide_fraction))
    k_in, k_out, k_perm = jax.random.split(key, 3)
    parts = []
    if args.objects - n_out:
        parts.append(
            sims.make_objects(
                k_in,
                args.objects - n_out,
                args.test_fams,
                delta_range=args.delta,
                f_ref=args.max_force,
            )
        )
    if n_out:
        # below 2 mm at full scale a pin bed's springs exceed what the 1 ms step keeps stable
        wide = (max(args.wide[0], sims.physical.DEFAULT_RANGES["delta_range"][0]), args.wide[1])
        parts.append(
            sims.make_objects(k_out, n_out, args.test_fams, delta_range=wide, f_ref=args.max_force)
        )
    objs = jax.tree_util.tree_map(lambda *xs: np.concatenate(xs), *parts)
    perm = np.asarray(jax.random.permutation(k_perm, args.objects))
    return jax.tree_util.tree_map(lambda x: x[perm], objs)


def _keys(key):
    names = ("train_curves", "objects", "targets", "samples", "curves")
    return dict(zip(names, jax.random.split(key, len(names))))


def analytic_condition(key, noise_std, *, n, args):
    """One (seed, noise level) condition on the analytic laws: every method's inputs and the
    truth."""
    sensor = sj.SensorModel(
        noise_std=noise_std, resolution=args.resolution, saturation=args.saturation
    )
    k = _keys(key)
    train = laws.training_objects(
        args.train, args.train_fams, f_ref=args.max_force, delta_range=args.delta
    )
    tr_dF, tr_dt = laws.learning_curves(
        train, args.max_force, args.points, sensor=sensor, key=k["train_curves"]
    )
    tmap = sj.learn_map(
        tr_dF, tr_dt, rows=args.rows, capacity=args.train + args.objects, dF_max=args.max_force
    )
    objs = draw_objects(k["objects"], args)
    lo, hi = args.target_range
    targets = args.max_force * jax.random.uniform(
        k["targets"], (args.objects,), minval=lo, maxval=hi
    )
    if args.mode == "force":
        levels = sj.force_levels(args.max_force, n, args.span)
        sdF, sdt = laws.force_samples(objs, levels, sensor=sensor, key=k["samples"])
    else:
        policy = sj.fit_position_policy(tr_dF, tr_dt, n, span=args.span)
        sdF, sdt = laws.position_samples(objs, policy, n, sensor=sensor, key=k["samples"])
    cdF, cdt = laws.learning_curves(
        objs, args.max_force, args.points, sensor=sensor, key=k["curves"]
    )
    return dict(
        tmap=tmap,
        samples_dF=sdF,
        samples_dtheta=sdt,
        curves_dF=cdF,
        curves_dtheta=cdt,
        target_dF=targets,
        truth=laws.ground_truth(objs, targets),
        objs=objs,
        family=objs.family,
        delta_ref=laws.displacement(objs, args.max_force),
    )


def estimate_conditions(data, args):
    """:func:`estimate_all` vmapped over a stack of conditions (one compile per shape)."""
    umbrals = jnp.asarray(args.umbral_values, jnp.float32)
    f = jax.jit(
        jax.vmap(estimate_all, in_axes=(0, 0, 0, 0, 0, 0, None, None, None)),
        static_argnums=(7, 8),
    )
    return f(
        data["tmap"],
        data["samples_dF"],
        data["samples_dtheta"],
        data["curves_dF"],
        data["curves_dtheta"],
        data["target_dF"],
        umbrals,
        args.order,
        args.generator,
    )


def run_analytic(args, base_key, n):
    """All (seed, noise) conditions at once for one n: one compile per n."""
    conds = [(s, x) for s in range(args.seeds) for x in args.noise_levels]
    keys = jnp.stack([jax.random.fold_in(base_key, s) for s, _ in conds])
    noise = jnp.asarray([x for _, x in conds], jnp.float32)
    data = jax.jit(jax.vmap(partial(analytic_condition, n=n, args=args)))(keys, noise)
    est, added, size = estimate_conditions(data, args)
    objs = jax.tree_util.tree_map(lambda x: x[:, None, :], data["objs"])
    force = jax.jit(laws.force)(objs, est)
    return conds, data, np.asarray(est), np.asarray(force), np.asarray(added), np.asarray(size)


# ---------------------------------------------------------------- MJX platforms
def run_mjx(args, base_key, n, plat):
    """The same study on an MJX platform (:class:`sweeps.rigs.Rig`), one condition at a
    time.

    Training objects are the analytic grid (as the U sweep uses); unknown
    objects are :func:`draw_objects` (the envelope split).  Target and
    reached forces are force increments from contact; an object whose
    ground truth is not finite (a platform that cannot reach it) is left out
    of the statistics.
    """
    conds, rows = [(s, x) for s in range(args.seeds) for x in args.noise_levels], []
    train = plat.training_objects(
        args.train, args.train_fams, f_ref=args.max_force, delta_range=args.delta
    )

    @jax.jit
    def learn(tr_dF, tr_dt):
        # The learning phase and the sampling rule, compiled once per n.
        tmap = sj.learn_map(
            tr_dF, tr_dt, rows=args.rows, capacity=args.train + args.objects, dF_max=args.max_force
        )
        policy = (
            sj.fit_position_policy(tr_dF, tr_dt, n, span=args.span)
            if args.mode == "position"
            else None
        )
        return tmap, policy, sj.force_levels(args.max_force, n, args.span)

    def targets_of(k_tgt):
        lo, hi = args.target_range
        return args.max_force * jax.random.uniform(k_tgt, (args.objects,), minval=lo, maxval=hi)

    if plat.physics:  # pin beds: drawn by sims (NumPy parameters, no law)

        def draw(k_obj, k_tgt):
            return draw_physics_objects(k_obj, args), targets_of(k_tgt)

    else:
        draw = jax.jit(lambda k_obj, k_tgt: (draw_objects(k_obj, args), targets_of(k_tgt)))

    f32 = lambda v: jnp.asarray(v, jnp.float32)
    for s, x in conds:
        key = jax.random.fold_in(base_key, s)
        k = _keys(key)
        sensor = sj.SensorModel(
            noise_std=x,
            resolution=args.resolution,
            saturation=args.saturation,
        )
        tr_dF, tr_dt = plat.learning_curves(
            train, args.max_force, args.points, sensor, k["train_curves"]
        )
        tmap, policy, levels = learn(f32(tr_dF), f32(tr_dt))
        objs, targets = draw(k["objects"], k["targets"])
        # Objects the platform cannot press through come back as NaN rows
        # (flagged by the estimator, left out of the statistics).
        sdF, sdt = plat.samples(
            objs, args.mode, n, policy, levels, sensor, k["samples"], on_unreachable="nan"
        )
        cdF, cdt = plat.learning_curves(
            objs, args.max_force, args.points, sensor, k["curves"], on_unreachable="nan"
        )
        truth = np.asarray(plat.ground_truth(objs, targets), np.float32)
        truth = np.where(np.isfinite(sdt).all(1) & np.isfinite(cdt).all(1), truth, np.nan)
        rows.append(
            dict(
                tmap=tmap,
                samples_dF=f32(sdF),
                samples_dtheta=f32(sdt),
                curves_dF=f32(cdF),
                curves_dtheta=f32(cdt),
                target_dF=targets,
                truth=f32(truth),
                family=objs.family,
                # pin beds have no law: their envelope label is the design indentation
                delta_ref=f32(objs.delta_nominal)
                if plat.physics
                else laws.displacement(objs, args.max_force),
                objs=objs,
            )
        )
    data = {
        k: jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *[r[k] for r in rows])
        for k in rows[0]
        if k != "objs"
    }
    est, added, size = estimate_conditions(data, args)
    # Drive the platform to every method's estimate: one batched reach per
    # condition (commands past the stroke saturate there).
    force = np.stack([plat.reach(r["objs"], e) for r, e in zip(rows, est)])
    return conds, data, np.asarray(est), force, np.asarray(added), np.asarray(size)


# ---------------------------------------------------------------- statistics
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
    # object to overflow) counts as hugely wrong, never silently dropped;
    # the "nonfinite" column counts them.
    x = np.where(np.isfinite(x), x, 1e30)
    return float(np.percentile(x, q)) if x.size else float("nan")


# ---------------------------------------------------------------- throughput
def _rate(fn, args_, batch, reps):
    jax.block_until_ready(fn(*args_))  # compile and warm up
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args_))
        times.append(time.perf_counter() - t0)
    return batch / float(np.median(times))


def measure_rates(args, data) -> dict:
    """Estimates/s of every method: a jitted, vmapped call on ``--time-batch`` objects, after
    warm-up.

    Inputs are condition 0 (seed 0, first noise level) of the reference n,
    tiled to the batch.  The paper's rows get the rate of ``vmap(estimate)``
    (the same for every U) and, second, the objects/s of one ``run_stream``
    over the stream (sequential: decision and map growth included).
    """
    take = lambda x: jnp.asarray(x)[0]
    tmap = jax.tree_util.tree_map(take, data["tmap"])
    sdF, sdt, tdF = take(data["samples_dF"]), take(data["samples_dtheta"]), take(data["target_dF"])
    reps = math.ceil(args.time_batch / sdF.shape[0])
    tile = lambda x: jnp.tile(x, (reps,) + (1,) * (x.ndim - 1))[: args.time_batch]
    bdF, bdt, btd = tile(sdF), tile(sdt), tile(tdF)
    rates = {}
    for name, fn in baselines.MODEL_FITS.items():
        rates[name] = (
            _rate(jax.jit(jax.vmap(fn)), (bdF, bdt, btd), args.time_batch, args.time_reps),
            None,
        )
    near = jax.jit(jax.vmap(baselines.nearest_curve, in_axes=(None, 0, 0, 0)))
    rates["nearest_curve"] = (
        _rate(near, (tmap, bdF, bdt, btd), args.time_batch, args.time_reps),
        None,
    )
    est = jax.jit(
        jax.vmap(
            lambda t, a, b, c: (
                sj.estimate_unchecked(
                    t, a, b, c, 100.0, order=args.order, generator=args.generator
                ).dtheta
            ),
            in_axes=(None, 0, 0, 0),
        )
    )
    r_est = _rate(est, (tmap, bdF, bdt, btd), args.time_batch, args.time_reps)
    stream = sj.Stream(sdF, sdt, take(data["curves_dF"]), take(data["curves_dtheta"]), tdF)
    run = jax.jit(
        lambda t, s, u: sj.run_stream(t, s, u, order=args.order, generator=args.generator).dtheta
    )
    r_stream = _rate(
        run, (tmap, stream, jnp.float32(args.umbral_values[0])), sdF.shape[0], args.time_reps
    )
    for u in args.umbral_values:
        rates[map_label(u)] = (r_est, r_stream)
    return rates


# ---------------------------------------------------------------- outputs
def _family_groups(args) -> tuple:
    """The family groups of the tables and plots: the object source's families."""
    if getattr(args, "source", "law") == "physics":
        return common.PHYSICS_FAMILIES
    return laws.FAMILIES


def _pick(rows, **kw):
    return [r for r in rows if all(r[k] == v for k, v in kw.items())]


def summary(rows, args, wall) -> str:
    """The one-screen summary (also returned as text)."""
    names = method_names(args.umbral_values)
    ref = dict(noise_N=args.ref_noise, n_samples=args.ref_samples)
    out = io.StringIO()

    def table(title, cols, body):
        widths = [max(len(c), *(len(b[i]) for b in body)) for i, c in enumerate(cols)]
        print(title, file=out)
        print(
            "  ".join(
                c.rjust(w) if i else c.ljust(w) for i, (c, w) in enumerate(zip(cols, widths))
            ),
            file=out,
        )
        for b in body:
            print(
                "  ".join(
                    v.rjust(w) if i else v.ljust(w) for i, (v, w) in enumerate(zip(b, widths))
                ),
                file=out,
            )
        print(file=out)

    f = lambda v, p=1: "-" if v is None else (f"{v:.{p}f}" if abs(v) < 1e4 else f"{v:.2e}")
    body = []
    for name in names:
        r = _pick(rows, method=name, group="all", **ref)[0]
        body.append(
            [
                name,
                f(r["disp_err_median_percent"], 2),
                f(r["disp_err_p95_percent"]),
                f(r["force_err_median_percent"], 2),
                f(r["force_err_p95_percent"]),
                f(r["extra_presses_per_object"], 2),
                "-" if r["estimates_per_s"] is None else f"{r['estimates_per_s']:.2e}",
            ]
        )
    stream = _pick(rows, method=map_label(args.umbral_values[0]), group="all", **ref)[0][
        "stream_objects_per_s"
    ]
    body.append(["(map stream)", "", "", "", "", "", "-" if stream is None else f"{stream:.2e}"])
    table(
        f"Baselines on {args.platform} ({args.mode} control), {args.objects} objects x "
        f"{args.seeds} seeds, "
        f"noise {args.ref_noise:g} N, n={args.ref_samples}; errors in %, wall {wall:.0f} s -> "
        f"{args.out}",
        ["method", "dθ med", "dθ p95", "F med", "F p95", "extra press", "est/s"],
        body,
    )

    groups = (
        *_family_groups(args),
        "in_envelope",
        "out_envelope",
        "interpolate",
        "extrapolate",
        "familiar",
    )
    short = {
        "in_envelope": "in-env",
        "out_envelope": "out-env",
        "interpolate": "interp",
        "extrapolate": "extrap",
        "exponential": "expo",
        "familiar": "famil.",
    }
    body = []
    for name in names:
        vals = []
        for g in groups:
            r = _pick(rows, method=name, group=g, **ref)
            vals.append(f(r[0]["disp_err_median_percent"], 2) if r else "-")
        body.append([name] + vals)
    table(
        "Median dθ error % by object group (same condition; famil. = trained family inside the "
        "envelope)",
        ["method"] + [short.get(g, g) for g in groups],
        body,
    )

    body = []
    for name in names:
        vals = [
            f(
                _pick(rows, method=name, group="all", noise_N=x, n_samples=args.ref_samples)[0][
                    "disp_err_median_percent"
                ],
                2,
            )
            for x in args.noise_levels
        ]
        vals += [
            f(
                _pick(rows, method=name, group="all", noise_N=args.ref_noise, n_samples=k)[0][
                    "disp_err_median_percent"
                ],
                2,
            )
            for k in args.sample_counts
        ]
        body.append([name] + vals)
    table(
        f"Median dθ error %: vs noise (n={args.ref_samples}) | vs n (noise {args.ref_noise:g} N)",
        ["method"]
        + [f"σ={x:g}N" for x in args.noise_levels]
        + [f"n={k}" for k in args.sample_counts],
        body,
    )
    return out.getvalue()


def plot(rows, path, args):
    plt = common.import_pyplot()

    names = method_names(args.umbral_values)
    style = {
        name: ("o-" if name in FIT_NAMES else ("s--" if name == "nearest_curve" else "^:"))
        for name in names
    }
    fig, ax = plt.subplots(2, 2, figsize=(12, 8.5))
    a, b, c, d = ax.ravel()
    colour = {name: plt.cm.tab20(i % 20) for i, name in enumerate(names)}
    for name in names:
        ys = [
            _pick(rows, method=name, group="all", noise_N=x, n_samples=args.ref_samples)[0][
                "disp_err_median_percent"
            ]
            for x in args.noise_levels
        ]
        a.plot(
            args.noise_levels,
            np.maximum(ys, 1e-4),
            style[name],
            color=colour[name],
            label=name,
            ms=4,
        )
        ys = [
            _pick(rows, method=name, group="all", noise_N=args.ref_noise, n_samples=k)[0][
                "disp_err_median_percent"
            ]
            for k in args.sample_counts
        ]
        b.plot(args.sample_counts, np.maximum(ys, 1e-4), style[name], color=colour[name], ms=4)
    a.set(
        xlabel="sensor noise std [N]",
        ylabel="median |Δθ_T error| (%), 0 drawn at 1e-4",
        yscale="log",
        title=f"(a) error vs noise, n = {args.ref_samples}",
    )
    b.set(
        xlabel="initial samples n",
        ylabel="median |Δθ_T error| (%)",
        yscale="log",
        title=f"(b) error vs n, noise {args.ref_noise:g} N",
    )
    a.legend(fontsize=7, ncol=2, title="rls_* overlap their batch fits (λ = 1)", title_fontsize=7)
    groups = (*_family_groups(args), "in_envelope", "out_envelope", "extrapolate")
    width = 0.8 / len(names)
    for i, name in enumerate(names):
        ys = []
        for g in groups:
            r = _pick(
                rows, method=name, group=g, noise_N=args.ref_noise, n_samples=args.ref_samples
            )
            ys.append(r[0]["disp_err_median_percent"] if r else np.nan)
        c.bar(
            np.arange(len(groups)) + (i - len(names) / 2) * width,
            np.maximum(ys, 1e-4),
            width,
            color=colour[name],
        )
    c.set_xticks(np.arange(len(groups)), groups, fontsize=8)
    c.set(yscale="log", ylabel="median |Δθ_T error| (%)", title="(c) by object group")
    for name in names:
        r = _pick(
            rows, method=name, group="all", noise_N=args.ref_noise, n_samples=args.ref_samples
        )[0]
        d.scatter(
            r["extra_presses_per_object"], r["disp_err_p95_percent"], color=colour[name], s=30
        )
        d.annotate(
            name,
            (r["extra_presses_per_object"], r["disp_err_p95_percent"]),
            fontsize=7,
            xytext=(3, 3),
            textcoords="offset points",
        )
    d.set(
        yscale="log",
        xlabel="extra full learning presses per object",
        ylabel="p95 |Δθ_T error| (%)",
        title="(d) accuracy vs cost",
    )
    for x in ax.ravel():
        x.grid(alpha=0.3)
    fig.suptitle(
        f"Baselines vs topographic map — {args.platform}, {args.mode} control, "
        f"{args.objects} objects × {args.seeds} seeds"
    )
    fig.tight_layout()
    common.save_png(fig, path, dpi=110)


# ---------------------------------------------------------------- main
def run(args) -> list[dict]:
    check_args(args)
    # MJX: every press of the study runs as calls of one program shape.
    plat = rigs.load(args.platform, args.train_fams + args.test_fams, args.sensing).one_program()
    common.enable_compilation_cache()
    t0 = time.time()
    os.makedirs(args.out, exist_ok=True)
    info = {
        "options": _options(args),
        "versions": common.versions(),
        "argv": sys.argv,
        "methods": method_names(args.umbral_values),
        "groups": list(GROUPS),
    }
    common.atomic_json(os.path.join(args.out, "config.json"), info)
    base = jax.random.PRNGKey(args.seed)
    rows, timing = [], {}
    for n in args.sample_counts:
        t = time.time()
        res = run_analytic(args, base, n) if plat.sim is None else run_mjx(args, base, n, plat)
        timing[f"simulate_estimate_n{n}_s"] = time.time() - t
        rates = {}
        if n == args.ref_samples and args.timing:
            t = time.time()
            rates = measure_rates(args, res[1])
            timing["rates_s"] = time.time() - t
        rows += statistics(args, n, *res, rates)
    wall = time.time() - t0
    common.atomic_csv(os.path.join(args.out, "baselines.csv"), rows, CSV_COLUMNS)
    if args.plot:
        plot(rows, os.path.join(args.out, "baselines.png"), args)
    text = summary(rows, args, wall)
    info["timing"] = {**timing, "wall_s": time.time() - t0}
    info["summary"] = text
    common.atomic_json(os.path.join(args.out, "config.json"), info)
    print(text, end="")
    return rows


def main(argv=None):
    common.run_cli(run, build_parser().parse_args(argv))


if __name__ == "__main__":
    main()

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

The study's modules: :mod:`sweeps.baseline_methods` (the methods, on one stream),
:mod:`sweeps.baseline_objects` (each condition's map, objects, samples and truth),
:mod:`sweeps.baseline_stats` (groups and CSV rows), :mod:`sweeps.baseline_rates` (estimates/s),
:mod:`sweeps.baseline_report` (tables and figure); this one holds the options and the run.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import jax

from . import common, rigs
from .baseline_methods import method_names
from .baseline_objects import run_analytic, run_mjx
from .baseline_rates import measure_rates
from .baseline_report import plot, summary
from .baseline_stats import CSV_COLUMNS, GROUPS, statistics

DEFAULT_MODE = {"analytic": "position", "gripper": "position", "finger": "force"}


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
        "impl",
        "rows",
        "points",
        "plot",
        "strict",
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


def run(args) -> list[dict]:
    check_args(args)
    # MJX: every press of the study runs as calls of one program shape.
    plat = rigs.load_rig(
        args.platform, args.train_fams + args.test_fams, args.sensing, args.impl
    ).one_program()
    common.enable_compilation_cache()
    t0 = time.time()
    os.makedirs(args.out, exist_ok=True)
    info = {
        "options": {**_options(args), "impl": getattr(plat.sim, "impl", "jax")},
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

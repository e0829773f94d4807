"""Physical consistency of the estimate: does a larger target ever command less displacement?

    python -m sweeps.consistency                  # 200 objects, both generators, both samplings

For each object (``stiffjax.laws.sample_objects``, map of ``laws.training_objects(8)``, 64 rows)
the initial samples are taken by force control (``force_levels(10, 3)``) or by position control
(``fit_position_policy``, n = 3), and Δθ_T is estimated on a grid of targets over 0.5-9.5 N with
U = 10⁹ % (no object learned: every estimate is the interpolation).  Per generator and sampling
mode the table counts the objects whose Δθ_T falls somewhere as the target rises (at all, by more
than 1 % and by more than 10 % between neighbouring targets), the largest rise between two
neighbouring targets (a jump), the objects with a target inside their samples' range whose Δθ_T
lies outside the two samples around it, flagged estimates, and the median / p95 error against the
laws' exact inverse.  Writes ``consistency.csv`` and ``config.json`` into ``--out``.
"""

from __future__ import annotations

import argparse

import jax
import jax.numpy as jnp
import numpy as np

import stiffjax as sj
from stiffjax import laws

from . import common

COLUMNS = [
    "generator",
    "sampling",
    "objects",
    "non_monotone",
    "drop_over_1pct",
    "drop_over_10pct",
    "largest_jump_ratio",
    "bracket_violations",
    "flagged",
    "error_percent_median",
    "error_percent_p95",
]


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m sweeps.consistency", description=__doc__.split("\n\n")[0]
    )
    p.add_argument("--objects", type=int, default=200, help="objects (laws.sample_objects)")
    p.add_argument("--seed", type=int, default=5, help="key of the objects")
    p.add_argument("--targets", type=int, default=40, help="target grid points over 0.5-9.5 N")
    p.add_argument("--out", default="results/consistency", help="output folder")
    return p


def check(tmap, s_dF, s_dt, grid, truth, generator):
    """The table's numbers for one generator on one set of samples (NumPy)."""
    one = lambda a, b, t: sj.estimate_unchecked(tmap, a, b, t, 1e9, generator=generator)
    est = jax.jit(jax.vmap(jax.vmap(one, in_axes=(None, None, 0)), in_axes=(0, 0, None)))(
        s_dF, s_dt, grid
    )
    d = np.asarray(est.dtheta, np.float64)
    drop = -np.diff(d, axis=1) / d[:, 1:]
    s_dF, s_dt, g = np.asarray(s_dF), np.asarray(s_dt), np.asarray(grid)
    outside = 0
    for i in range(len(d)):
        bad = False
        for k in range(s_dF.shape[1] - 1):
            m = (g >= s_dF[i, k]) & (g <= s_dF[i, k + 1])
            tol = 1e-6 * s_dt[i, -1]
            bad |= bool(np.any((d[i, m] < s_dt[i, k] - tol) | (d[i, m] > s_dt[i, k + 1] + tol)))
        bad |= bool(np.any(d[i, g > s_dF[i, -1]] < s_dt[i, -1] * (1 - 1e-6)))
        outside += bad
    err = np.abs(d - truth) / truth * 100.0
    return {
        "non_monotone": int(np.sum(np.any(drop > 1e-6, axis=1))),
        "drop_over_1pct": int(np.sum(np.any(drop > 0.01, axis=1))),
        "drop_over_10pct": int(np.sum(np.any(drop > 0.1, axis=1))),
        "largest_jump_ratio": float(np.max(d[:, 1:] / d[:, :-1])),
        "bracket_violations": outside,
        "flagged": int(np.sum(np.any(np.asarray(est.status) != 0, axis=1))),
        "error_percent_median": float(np.median(err)),
        "error_percent_p95": float(np.percentile(err, 95)),
    }


def run(args) -> list[dict]:
    if args.objects < 1 or args.targets < 2:
        raise SystemExit("error: --objects must be >= 1 and --targets >= 2")
    cdF, cdt = laws.learning_curves(laws.training_objects(8), 10.0, 32)
    tmap = sj.learn_map(cdF, cdt, rows=64, capacity=256)
    objs = laws.sample_objects(jax.random.PRNGKey(args.seed), args.objects)
    grid = jnp.linspace(0.5, 9.5, args.targets)
    truth = np.asarray(laws.ground_truth(jax.tree_util.tree_map(lambda x: x[:, None], objs), grid))
    samples = {
        "force": laws.force_samples(objs, sj.force_levels(10.0, 3)),
        "position": laws.position_samples(objs, sj.fit_position_policy(cdF, cdt, 3), 3),
    }
    rows = []
    for generator in sj.GENERATORS:
        for mode, (s_dF, s_dt) in samples.items():
            r = check(tmap, s_dF, s_dt, grid, truth, generator)
            rows.append({"generator": generator, "sampling": mode, "objects": args.objects, **r})
    folder = common.RunFolder(
        args.out, vars(args), extra={"versions": common.versions()}, fresh=True
    )
    common.atomic_csv(folder.path("consistency.csv"), rows, COLUMNS)
    common.print_table(rows, COLUMNS, title=f"consistency of Δθ_T over {args.targets} targets")
    return rows


def main(argv=None):
    common.run_cli(run, build_parser().parse_args(argv))


if __name__ == "__main__":
    main()

"""Tune the estimator end to end (Eq. 1 coefficients, first step, R_0, clip range, U) and compare
with the paper's.

    python -m sweeps.tuning_study --out results/tune           # analytic laws, CPU, a few minutes
    python -m sweeps.tuning_study --out /tmp/tune --quick      # small CPU version, < 1 min
    python -m sweeps.tuning_study --out results/tune_gripper --platform gripper   # MJX (sims)

The hand-fitted ("paper") parameters are :func:`stiffjax.fit_position_policy`
on the learning set and a fixed U (``--umbral``).  The tuned ones start there
and are learned by :func:`stiffjax.tune.tune` (adam on the relaxed
objective) on ``--objects`` training objects.  Training always runs on a
differentiable measurement: the analytic laws, or, for an MJX platform, each
training object's press simulated once on the platform and interpolated
(reverse mode does not pass ``mjx.step``'s solver loop).

Every number reported is the *hard* estimator on the platform itself: each
split's objects are met as a stream (:func:`stiffjax.run_stream`, the map
grows with novel objects), sampled with each method's Eq. 1 policy from the
same sensor noise.  Splits: ``train`` (the tuning objects), ``heldout`` (new
objects of the training families), ``heldout_family`` (other families and a
wider stiffness range: ``--heldout-families``, ``--heldout-delta-range``).

Methods (rows of ``tune.csv``):

* ``paper``            hand-fitted policy, U = ``--umbral``;
* ``tuned``            tuned policy at *equal map size*: the smallest U whose
                       stream adds no more objects than ``paper`` did;
* ``tuned_same_u``     tuned policy at the paper's U;
* ``tuned_learned_u``  tuned policy at its own learned U.

Outputs in ``--out``: ``tune.csv``, ``config.json`` (options, versions,
seed), ``fig_tune_policy.png`` (the learned vs hand-fitted Eq. 1 step over
the learning curves' ideal increments, and the training objective), and in
``units/`` the ``.npz`` units a rerun resumes from.
"""

from __future__ import annotations

import argparse
import functools
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

import stiffjax as sj
from stiffjax import laws, tune
from stiffjax.sampling import policy_training_pairs

from . import common, rigs

SPLITS = ("train", "heldout", "heldout_family")
METHODS = ("paper", "tuned", "tuned_same_u", "tuned_learned_u")
CSV_COLUMNS = [
    "platform",
    "method",
    "split",
    "objects",
    "umbral_percent",
    "error_percent_median",
    "error_percent_mean",
    "error_percent_p95",
    "error_percent_median_interpolated",
    "error_percent_p95_interpolated",
    "map_size",
    "extra_presses",
    "extra_presses_per_object",
    "novel_fraction",
    "sample_force_top_percent_median",
    "sample_extrapolated_fraction",
    "negative_sample_fraction",
    "nonfinite_estimates",
]
NON_RESULT = {"out", "fresh", "plot"}
_R = tune.Relax()
QUICK = {"objects": 48, "heldout": 48, "steps": 60, "rows": 32}


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m sweeps.tuning_study",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--out", required=True, help="output folder (resumes if it exists)")
    p.add_argument(
        "--quick",
        action="store_true",
        help="small CPU version (< 1 min): " + ", ".join(f"--{k} {v}" for k, v in QUICK.items()),
    )
    common.add_options(
        p,
        "platform",
        "seed",
        "train",
        "families",
        "samples",
        "generator",
        "order",
        "noise",
        "resolution",
        "saturation",
        "max_force",
        "targets",
        "rows",
        "points",
        "fresh",
        "plot",
    )
    p.add_argument("--objects", type=int, default=256, help="tuning (train split) objects")
    p.add_argument("--heldout", type=int, default=256, help="objects of each held-out split")
    p.add_argument(
        "--heldout-families", default="linear", help="families of the heldout_family split"
    )
    p.add_argument(
        "--heldout-delta-range",
        default="1.5,16",
        help="δ_ref range [mm at --max-force] of the heldout_family split (training: 2,12)",
    )
    p.add_argument(
        "--umbral", type=float, default=50.0, help="the paper's U [%%] (tuning starts from it)"
    )
    p.add_argument(
        "--penalty",
        type=float,
        default=0.05,
        help="cost of one novel object (extra press + column) in relative-error units",
    )
    p.add_argument(
        "--range-penalty", type=float, default=1.0, help="weight of the samples-over-range hinge"
    )
    p.add_argument("--steps", type=int, default=300, help="adam steps")
    p.add_argument("--lr", type=float, default=0.02, help="adam learning rate")
    p.add_argument("--anneal", type=float, default=0.25, help="final / initial temperature ratio")
    p.add_argument(
        "--column-temp", type=float, default=_R.column_temp, help="softmin temperature (columns)"
    )
    p.add_argument(
        "--novelty-temp", type=float, default=_R.novelty_temp, help="sigmoid width of DP > U"
    )
    p.add_argument(
        "--branch-temp", type=float, default=_R.branch_temp, help="sigmoid width of R <= R_max/2"
    )
    p.add_argument("--clip-temp", type=float, default=_R.clip_temp, help="soft clip width")
    p.add_argument("--sqrt-eps", type=float, default=_R.sqrt_eps, help="smoothing of Eq. 3's sqrt")
    p.add_argument(
        "--fixed-umbral", action="store_true", help="do not learn U (only the sampling policy)"
    )
    return p


def _apply_quick(args, argv):
    """--quick lowers the sizes the user did not set explicitly."""
    if not args.quick:
        return args
    given = {a.split("=")[0] for a in (argv or []) if a.startswith("--")}
    for k, v in QUICK.items():
        if f"--{k}" not in given:
            setattr(args, k, v)
    return args


def _check_args(args):
    common.check_shared_options(args)  # the sensor, --families, --train, --samples, --order ...
    if args.objects < 2 or args.heldout < 2:
        raise SystemExit("error: --objects and --heldout must be >= 2")
    if args.steps <= 0 or args.lr <= 0 or not 0 < args.anneal <= 1:
        raise SystemExit("error: --steps and --lr must be > 0 and --anneal in (0, 1]")
    if args.umbral <= 0 or args.penalty < 0 or args.range_penalty < 0:
        raise SystemExit("error: --umbral must be > 0, --penalty and --range-penalty >= 0")
    temps = (args.column_temp, args.novelty_temp, args.branch_temp, args.clip_temp, args.sqrt_eps)
    if min(temps) <= 0:
        raise SystemExit(
            "error: every temperature (--column-temp, --novelty-temp, --branch-temp, --clip-temp, "
            "--sqrt-eps) must be > 0"
        )
    dlo, dhi = common.parse_floats(args.heldout_delta_range)
    if not 0 < dlo < dhi:
        raise SystemExit("error: --heldout-delta-range must be lo,hi with 0 < lo < hi")
    bad = [f for f in args.heldout_families.split(",") if f not in laws.FAMILIES]
    if bad:
        raise SystemExit(
            f"error: --heldout-families: unknown families {bad}; choose from "
            f"{', '.join(laws.FAMILIES)}"
        )


# ------------------------------------------------------------ evaluation
def umbral_grid(u_paper, u_learned):
    """U values every stream is run at: the two named ones, a log grid and a fine grid around the
    paper's U (for the equal-map-size match)."""
    grid = np.geomspace(0.25, 5000.0, 161)
    fine = np.linspace(u_paper / 4, u_paper * 4, 301)
    return np.concatenate([[u_paper, u_learned], grid, fine]).astype(np.float32)


@functools.cache
def _streams_jit(order, generator):
    def run(tmap, stream, us):
        out = jax.vmap(lambda u: sj.run_stream(tmap, stream, u, order=order, generator=generator))(
            us
        )
        return out.dtheta, out.novel, out.map_size[:, -1], out.status

    return jax.jit(run)


def matched_index(sizes, target_size, us):
    """Index of the smallest U whose final map size is <= ``target_size`` (equal map size)."""
    ok = np.flatnonzero(np.asarray(sizes) <= target_size)
    if ok.size == 0:
        return int(np.argmax(us))
    return int(ok[np.argmin(np.asarray(us)[ok])])


def _row(args, method, split, u, dtheta, novel, size, status, truth, s_dF, negative):
    err = np.abs(np.asarray(dtheta) - truth) / truth * 100.0
    n_obj = truth.shape[0]
    finite = np.isfinite(err)  # an MJX object whose truth was unreachable, or a flagged estimate
    nonfinite = int(np.sum(~finite))
    novel = np.asarray(novel, bool)[finite]
    err = err[finite]
    extra = int(size) - args.train
    known = err[~novel]  # objects estimated by Eq. 6 (not pressed and learned)
    pct = lambda v, q: float(np.percentile(v, q)) if v.size else float("nan")
    return {
        "platform": args.platform,
        "method": method,
        "split": split,
        "objects": n_obj,
        "umbral_percent": float(u),
        "error_percent_median": float(np.median(err)),
        "error_percent_mean": float(np.mean(err)),
        "error_percent_p95": float(np.percentile(err, 95)),
        "error_percent_median_interpolated": pct(known, 50),
        "error_percent_p95_interpolated": pct(known, 95),
        "map_size": int(size),
        "extra_presses": extra,
        "extra_presses_per_object": extra / n_obj,
        "novel_fraction": float(np.mean(novel)),
        "sample_force_top_percent_median": float(
            np.median(np.max(s_dF, axis=1)) / args.max_force * 100.0
        ),
        "sample_extrapolated_fraction": float(
            np.mean((np.asarray(status) & sj.Status.SAMPLE_EXTRAPOLATED) > 0)
        ),
        "negative_sample_fraction": float(np.mean(negative)),
        "nonfinite_estimates": nonfinite,
    }


def split_objects(plat, args, split, key):
    families = tuple(
        (args.heldout_families if split == "heldout_family" else args.families).split(",")
    )
    n = args.objects if split == "train" else args.heldout
    delta = common.parse_floats(args.heldout_delta_range) if split == "heldout_family" else None
    k_obj, k_tgt = jax.random.split(key)
    objs = plat.make_objects(k_obj, n, families, delta_range=delta)
    lo, hi = common.parse_floats(args.targets)
    return objs, _targets(k_tgt, n, args.max_force * lo, args.max_force * hi)


@functools.partial(jax.jit, static_argnums=(1,))
def _targets(key, n, lo, hi):
    return jax.random.uniform(key, (n,), minval=lo, maxval=hi)


# Jitted once per shape (eagerly they dispatch op by op).
_learn_map = jax.jit(sj.learn_map, static_argnames=("rows", "capacity"))
_fit_policy = jax.jit(sj.fit_position_policy, static_argnums=(2,))
tune_jit = jax.jit(
    tune.tune,
    static_argnames=(
        "steps",
        "n",
        "order",
        "generator",
        "sensor",
        "optimizer",
        "tune_umbral",
        "resample_noise",
    ),
)
hard_jit = jax.jit(tune.hard_objective, static_argnames=("n", "order", "generator", "sensor"))


# ------------------------------------------------------------ the run
def _config(args) -> dict:
    return {k: v for k, v in sorted(vars(args).items()) if k not in NON_RESULT}


def run(args) -> list[dict]:
    _check_args(args)
    common.enable_compilation_cache()
    t0 = time.time()
    # MJX: every press (learning set, split presses and truths, samples) runs
    # as calls of one program shape, compiled once.
    plat = rigs.load_rig(args.platform).one_program()
    sensor = sj.SensorModel(
        noise_std=args.noise, resolution=args.resolution, saturation=args.saturation
    )
    folder = common.RunFolder(
        args.out,
        _config(args),
        fresh=args.fresh,
        extra={"versions": common.versions(), "argv": sys.argv, "seed": args.seed},
    )
    base = jax.random.PRNGKey(args.seed)
    families = tuple(args.families.split(","))

    # Learning phase (both methods share it): the map and the paper's Eq. 1 fit.
    def learn():
        tobj = plat.training_objects(args.train, families)
        cdF, cdt = plat.learning_curves(
            tobj, args.max_force, args.points, sensor, jax.random.fold_in(base, 10_000)
        )
        return {"curves_dF": cdF, "curves_dtheta": cdt}

    tr = folder.unit("learn", learn)
    sj.learn_map(
        tr["curves_dF"][:2, :2], tr["curves_dtheta"][:2, :2], rows=2, capacity=2
    )  # eager input checks
    tmap_small = _learn_map(
        tr["curves_dF"], tr["curves_dtheta"], rows=args.rows, capacity=args.train
    )
    paper_policy = _fit_policy(tr["curves_dF"], tr["curves_dtheta"], args.samples)
    p_paper = tune.params_from_policy(paper_policy, args.umbral)

    # Split data independent of the method: objects, targets, full presses, truth.
    data = {}
    for i, split in enumerate(SPLITS):
        k = jax.random.fold_in(base, i + 1)
        objs, targets = split_objects(plat, args, split, k)

        def sim(objs=objs, targets=targets, k=k):
            cdF, cdt = plat.learning_curves(
                objs, args.max_force, args.points, sensor, jax.random.fold_in(k, 3)
            )
            return {
                "curves_dF": cdF,
                "curves_dtheta": cdt,
                "target_dF": targets,
                "truth": plat.ground_truth(objs, targets),
            }

        data[split] = {**folder.unit(f"data_{split}", sim), "objs": objs}

    # Tuning (always on a differentiable measurement, see the module doc).
    relax = tune.Relax(
        args.column_temp, args.novelty_temp, args.branch_temp, args.clip_temp, args.sqrt_eps
    )
    d = data["train"]
    ok = np.isfinite(
        np.asarray(d["truth"])
    )  # MJX: an object whose target was not reachable has no truth
    if not ok.all():
        print(
            f"note: {int((~ok).sum())} training objects without a finite ground truth are left out "
            "of tuning"
        )
        d = {
            k: (jax.tree_util.tree_map(lambda x: x[ok], v) if k == "objs" else np.asarray(v)[ok])
            for k, v in d.items()
        }
    presses = None if args.platform == "analytic" else (d["curves_dF"], d["curves_dtheta"])
    problem = tune.make_problem(
        tmap_small,
        d["objs"],
        d["target_dF"],
        paper_policy.r_max,
        sensor=sensor,
        points=args.points,
        key=jax.random.fold_in(jax.random.fold_in(base, 1), 3),
        presses=presses,
        truth=d["truth"],
    )
    t_tune = time.time()

    def do_tune():
        res = tune_jit(
            p_paper,
            problem,
            jax.random.fold_in(base, 20_000),
            steps=args.steps,
            learning_rate=args.lr,
            relax=relax,
            anneal=args.anneal,
            n=args.samples,
            order=args.order,
            generator=args.generator,
            penalty=args.penalty,
            range_penalty=args.range_penalty,
            sensor=sensor,
            tune_umbral=not args.fixed_umbral,
        )
        kw = dict(n=args.samples, order=args.order, generator=args.generator, sensor=sensor)
        k_hard = jax.random.fold_in(base, 30_000)
        hard = lambda p: hard_jit(
            p, problem, k_hard, penalty=args.penalty, range_penalty=args.range_penalty, **kw
        )[0]
        return {
            **{f"p_{k}": v for k, v in res.params._asdict().items()},
            "loss": res.loss,
            "grad_norm": res.grad_norm,
            "hard_paper": hard(p_paper),
            "hard_tuned": hard(res.params),
        }

    tu = folder.unit("tuned", do_tune)
    t_tune = time.time() - t_tune
    p_tuned = tune.TuneParams(*(jnp.asarray(tu[f"p_{k}"]) for k in tune.TuneParams._fields))
    policies = {
        "paper": paper_policy,
        "tuned": tune.policy_from_params(p_tuned, paper_policy.r_max),
    }
    u_learned = float(tune.umbral_of(p_tuned))
    us = umbral_grid(args.umbral, u_learned)

    # Hard evaluation: each split as a stream, both policies from the same noise.
    streams = _streams_jit(args.order, args.generator)
    rows = []
    for i, split in enumerate(SPLITS):
        d = data[split]
        tmap = _learn_map(
            tr["curves_dF"],
            tr["curves_dtheta"],
            rows=args.rows,
            capacity=args.train + d["truth"].shape[0],
        )
        k_s = jax.random.fold_in(jax.random.fold_in(base, i + 1), 2)
        res = {}
        for method, pol in policies.items():

            def ev(pol=pol):
                s_dF, s_dt = plat.samples(
                    d["objs"], "position", args.samples, pol, None, sensor, k_s
                )
                # A reading below the contact force F_0 (sensor noise on a barely loaded soft
                # object, MJX)
                # is "no load yet": ΔF = 0, not a negative increment the estimator rejects as bad
                # input.
                negative = jnp.asarray(s_dF) < 0
                s_dF = jnp.maximum(jnp.asarray(s_dF), 0.0)
                st = sj.Stream(
                    s_dF,
                    jnp.asarray(s_dt),
                    jnp.asarray(d["curves_dF"]),
                    jnp.asarray(d["curves_dtheta"]),
                    jnp.asarray(d["target_dF"]),
                )
                # Paper too on the whole grid: one compiled program for both methods.
                dth, nov, size, status = streams(tmap, st, jnp.asarray(us))
                return {
                    "samples_dF": s_dF,
                    "dtheta": dth,
                    "novel": nov,
                    "size": size,
                    "status": status,
                    "negative": negative,
                }

            res[method] = folder.unit(f"eval_{split}_{method}", ev)
        truth = np.asarray(d["truth"])
        pa, tu_ = res["paper"], res["tuned"]
        j = matched_index(tu_["size"], int(pa["size"][0]), us)
        for method, r, k in (
            ("paper", pa, 0),
            ("tuned", tu_, j),
            ("tuned_same_u", tu_, 0),
            ("tuned_learned_u", tu_, 1),
        ):
            rows.append(
                _row(
                    args,
                    method,
                    split,
                    us[k],
                    r["dtheta"][k],
                    r["novel"][k],
                    r["size"][k],
                    r["status"][k],
                    truth,
                    r["samples_dF"],
                    r["negative"],
                )
            )

    common.atomic_csv(folder.path("tune.csv"), rows, CSV_COLUMNS)
    if args.plot:
        plot_policy(
            folder.path("fig_tune_policy.png"),
            args,
            tr,
            paper_policy,
            policies["tuned"],
            tu,
            plat.units,
        )
    wall = time.time() - t0
    common.atomic_json(
        folder.path("summary.json"),
        {
            "wall_s": wall,
            "tune_s": t_tune,
            "umbral_learned": u_learned,
            "hard_objective_train": {
                "paper": float(tu["hard_paper"]),
                "tuned": float(tu["hard_tuned"]),
            },
            "params": {
                "paper": _policy_dict(paper_policy, args.umbral),
                "tuned": _policy_dict(policies["tuned"], u_learned),
            },
        },
    )
    common.print_table(
        rows,
        [
            "method",
            "split",
            "umbral_percent",
            "error_percent_median",
            "error_percent_p95",
            "error_percent_median_interpolated",
            "map_size",
            "extra_presses",
        ],
        title=f"tune ({args.platform}; hard objective on train: paper {float(tu['hard_paper']):.4f}"
        f" -> tuned {float(tu['hard_tuned']):.4f}) in {wall:.1f} s -> {args.out}",
    )
    return rows


def _policy_dict(pol, u):
    return {
        "coeffs": np.asarray(pol.coeffs).tolist(),
        "r_max": float(pol.r_max),
        "r0": float(pol.r0),
        "first_step": float(pol.first_step),
        "min_step": float(pol.min_step),
        "max_step": float(pol.max_step),
        "umbral_percent": float(u),
    }


def plot_policy(path, args, tr, paper, tuned, tu, units):
    """Learned vs hand-fitted Eq. 1 step over the learning curves' ideal increments."""
    plt = common.import_pyplot()

    r, step, _, valid = policy_training_pairs(tr["curves_dF"], tr["curves_dtheta"], args.samples)
    r, step, valid = np.asarray(r), np.asarray(step), np.asarray(valid)
    r_hi = float(max(np.max(r[valid]), float(paper.r_max)) * 1.15)
    grid = jnp.linspace(1e-3, r_hi, 400)
    hard = lambda pol: np.asarray(sj.next_step(pol, grid, jnp.ones_like(grid)))  # R = ΔF / 1
    low = (
        np.asarray(grid) <= float(paper.r_max) / 2
    )  # the raw polynomial only acts below the R_0 switch
    raw = lambda pol: np.where(low, np.asarray(sj.polyval(pol.coeffs, grid / pol.r_max)), np.nan)
    fig, (a, b) = plt.subplots(1, 2, figsize=(11.5, 4.3))
    a.scatter(
        r[valid],
        step[valid],
        s=18,
        c="0.4",
        label="ideal increments of the learning curves (Fig. 4 data)",
    )
    for pol, name, c in (
        (paper, "hand-fitted (paper)", "C0"),
        (tuned, "tuned (gradient, optax)", "C3"),
    ):
        a.plot(grid, hard(pol), color=c, lw=2, label=f"{name}: Eq. 1 step (clipped, R_0 branch)")
        a.plot(grid, raw(pol), color=c, lw=1, ls="--", alpha=0.6, label=f"{name}: raw polynomial")
        a.axhline(float(pol.first_step), color=c, ls=":", lw=1, label=f"{name}: first step Δθ_1")
    a.axvline(float(paper.r_max) / 2, color="k", ls="-.", lw=0.8, label="R_max / 2 (switch to R_0)")
    top = float(max(np.max(step[valid]), float(paper.max_step), float(tuned.max_step))) * 1.3
    a.set_ylim(0, top)
    a.set_xlim(0, r_hi)
    a.set_xlabel(f"slope R = ΔF_i / Δθ_i  [N/{units}]")
    a.set_ylabel(f"next increment Δθ_(i+1) - Δθ_i  [{units}]")
    a.set_title("(a) Eq. 1 position-control policy")
    a.legend(fontsize=6.5, loc="upper right")
    a.grid(alpha=0.3)
    loss = np.asarray(tu["loss"])
    b.plot(
        np.arange(loss.size), loss, color="C3", label="relaxed objective (annealed temperatures)"
    )
    b.axhline(float(tu["hard_paper"]), color="C0", ls="--", label="hard objective, paper")
    b.axhline(float(tu["hard_tuned"]), color="C3", ls="--", label="hard objective, tuned")
    b.set_xlabel("adam step")
    b.set_ylabel(f"objective (relative error + {args.penalty} per novel object)")
    b.set_title("(b) training objective")
    b.legend(fontsize=8)
    b.grid(alpha=0.3)
    fig.suptitle(
        f"End-to-end tuning ({args.platform}, {args.objects} training objects, {args.samples} "
        "samples)"
    )
    fig.tight_layout()
    common.save_png(fig, path)


def main(argv=None):
    argv = sys.argv[1:] if argv is None else list(argv)
    args = _apply_quick(build_parser().parse_args(argv), argv)
    return common.run_cli(run, args)


if __name__ == "__main__":
    main()

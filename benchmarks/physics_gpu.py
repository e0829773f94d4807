"""The physics-object suite for a GPU machine: Fig. 6, baselines, throughput, timestep check,
press-speed study, figures and filmstrip, in one command.

    python benchmarks/physics_gpu.py --out "$OUT"                       # everything
    python benchmarks/physics_gpu.py --out "$OUT" --suite fig6,throughput
    JAX_PLATFORMS=cpu python benchmarks/physics_gpu.py --out /tmp/p --tiny   # CPU smoke run

Parts (``--suite``, comma-separated; default all):

* ``fig6``: ``python -m sweeps.umbral --platform P --families foam,layered,viscoelastic``
  at ``--objects`` x ``--seeds`` per platform (map trained on physics objects), once per
  ``--sensing`` mode (``held``: every learning-press row and sample read settled);
* ``baselines``: ``python -m sweeps.baseline_study`` on physics objects (train and test
  families foam,layered,viscoelastic), ``--baseline-objects`` per condition, with
  ``--baseline-sensing``;
* ``throughput``: objects/s of ``sims.acquire`` (contact point, 32-point curve + 3 position
  samples, settled ground truth) in MJX at each ``--bench-sizes``, against MuJoCo C doing
  the same work on ``--threads`` threads (``sims.cpress``, ``mujoco.batch``) on
  ``--c-objects``, per ``--sensing`` mode;
* ``timestep``: curves and truth at dt = 1 ms against dt / 4 on ``--dt-objects`` objects;
* ``speed``: the estimator's error by family, and simulated and wall seconds per object,
  when the sensing presses run at ``--speed-factors`` x the platform's speed, per
  ``--sensing`` mode (truth at 1x: the grasp is the same);
* ``figures``, ``filmstrip``: :mod:`sweeps.physics_figures` (MuJoCo C; ``MUJOCO_GL=egl``).

Everything goes to ``--work`` (CSVs, JSON, PNGs, logs; default a fresh /tmp folder),
packed at the end into ``--out``/physics_gpu.tar.gz, with ``summary.txt`` and
``summary.json`` beside it (three files: what a lent machine's ``$OUT`` returns); the
summary table is printed last.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import sys
import tarfile
import tempfile
import time
import traceback

os.environ.setdefault("MUJOCO_GL", "egl")  # before MuJoCo is imported: the filmstrip's renderer

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from sims.physical import FAMILIES as PHYSICS_FAMILIES  # noqa: E402

PARTS = ("fig6", "baselines", "throughput", "timestep", "speed", "figures", "filmstrip")
FAMILIES = ",".join(PHYSICS_FAMILIES)


def build_parser():
    p = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--out", default=os.environ.get("OUT", "results/physics_gpu"))
    p.add_argument(
        "--work",
        default=None,
        help="folder of the detailed outputs (default: a fresh one under /tmp, so --out holds "
        "only the three files the lent machine's $OUT sends back)",
    )
    p.add_argument("--suite", default=",".join(PARTS), help=f"parts: {','.join(PARTS)}")
    p.add_argument("--platforms", default="gripper,finger")
    p.add_argument("--objects", type=int, default=4096, help="Fig. 6 objects per seed")
    p.add_argument("--seeds", type=int, default=3, help="Fig. 6 seeds")
    p.add_argument("--baseline-objects", type=int, default=1024)
    p.add_argument("--baseline-noise", default="0,0.1", help="sensor noise stds [N]")
    p.add_argument("--baseline-samples", default="3")
    p.add_argument("--bench-sizes", default="4096", help="MJX objects per timed acquisition")
    p.add_argument("--bench-batch", type=int, default=4096, help="MJX objects per compiled call")
    p.add_argument(
        "--c-objects", type=int, default=512, help="MuJoCo C objects (its rate is flat in n)"
    )
    p.add_argument("--threads", type=int, default=16, help="MuJoCo C threads")
    p.add_argument("--dt-objects", type=int, default=512)
    p.add_argument("--speed-objects", type=int, default=1024)
    p.add_argument("--speed-factors", default="0.5,1,2")
    p.add_argument(
        "--sensing", default="held,moving", help="sensing modes of fig6, throughput and speed"
    )
    p.add_argument("--baseline-sensing", default="held", choices=("held", "moving"))
    p.add_argument(
        "--impl",
        default="auto",
        choices=("auto", "jax", "warp"),
        help="fig6: the MJX implementation (auto: Warp on a GPU where it is installed)",
    )
    p.add_argument("--tiny", action="store_true", help="CPU smoke sizes for every part")
    p.add_argument(
        "--by-family", default=None, metavar="FOLDER",
        help="only print a physics Fig. 6 folder's median error %% by family (U = 0, 1e6)",
    )  # fmt: skip
    return p


def tiny(args):
    """CPU smoke sizes: every part runs; fig6 on every platform, the other parts on the first."""
    args.objects, args.seeds, args.baseline_objects = 8, 1, 8
    args.baseline_noise = "0.1"
    # bench batch 6: the CPU physics chunk, so the sweeps' program serves the benchmark too
    args.bench_sizes, args.bench_batch, args.c_objects, args.threads = "6", 6, 6, 2
    args.dt_objects, args.speed_objects, args.speed_factors = 6, 6, "1"
    return args


class Log:
    """Everything printed goes to the terminal and to work/log.txt."""

    def __init__(self, path):
        self.f = open(path, "a")

    def __call__(self, *msg):
        text = " ".join(str(m) for m in msg)
        print(text, flush=True)
        self.f.write(text + "\n")
        self.f.flush()


def device_name():
    d = jax.devices()[0]
    return f"{d.platform}:{getattr(d, 'device_kind', '?')}"


def physics_platform(name, **kw):
    import sims

    return sims.load(name, objects="physics", **kw)


# ---------------------------------------------------------------- parts
def part_fig6(args, work, log):
    from sweeps import umbral

    out = {}
    for sensing in args.sensing.split(","):
        for p in args.platforms.split(","):
            folder = os.path.join(work, f"fig6_{p}_{sensing}")
            argv = ["--platform", p, "--families", FAMILIES, "--objects", str(args.objects)]
            argv += ["--seeds", str(args.seeds), "--u-batch", "0", "--chunk", str(args.objects)]
            argv += ["--sensing", sensing, "--impl", args.impl]
            argv += ["--out", folder, "--no-progress", "--fresh"]
            log(f"[fig6] python -m sweeps.umbral {' '.join(argv)}")
            t = time.time()
            rows = umbral.run(umbral.build_parser().parse_args(argv))
            wall = time.time() - t
            pick = {
                u: [r for r in rows if r["umbral_percent"] == u] for u in (0.0, 20.0, 100.0, 500.0)
            }
            out[f"{p}/{sensing}"] = {
                "wall_s": wall,
                "wall_s_per_object": wall / (args.objects * args.seeds),
                "device": device_name(),
                "objects_kept": int(rows[0]["objects"]),
                "error_median_by_U": {
                    str(u): float(np.mean([r["error_percent_median"] for r in rs]))
                    for u, rs in pick.items()
                    if rs
                },
                "map_size_by_U": {
                    str(u): float(np.mean([r["map_size"] for r in rs]))
                    for u, rs in pick.items()
                    if rs
                },
                "e_sensor_percent": float(rows[0]["e_sensor_percent"]),
            }
            fam = family_errors(folder, (0.0, 1e6))
            out[f"{p}/{sensing}"]["error_median_by_family"] = {
                str(u): {f: v[0] for f, v in d.items()} for u, d in fam.items()
            }
            log(f"[fig6] {p} {sensing}: {wall:.1f} s on {device_name()}; U=0 median error by "
                f"family {fam[0.0]}")  # fmt: skip
    return out


def family_errors(folder, umbrals=(0.0,)):
    """Median Δθ error % by family of a physics Fig. 6 run folder (``sweeps.umbral``'s units),
    pooled over its seeds: ``{U: {family: (median, objects)}}``.

        python benchmarks/physics_gpu.py --by-family FOLDER
    """
    import glob

    from sims import physical
    from sweeps import rigs, umbral

    with open(os.path.join(folder, "config.json")) as f:
        opts = json.load(f)["options"]
    args = argparse.Namespace(**opts)
    plat = rigs.load_rig(args.platform, tuple(args.families.split(",")))
    units = os.path.join(folder, "units")
    parts = [dict(np.load(p)) for p in sorted(glob.glob(os.path.join(units, "est_g*_of*.npz")))]
    est = {k: np.concatenate([p[k] for p in parts]) for k in ("dtheta", "umbral")}
    sims_ = [
        [dict(np.load(p)) for p in sorted(glob.glob(os.path.join(units, f"sim_s{s}_c*.npz")))]
        for s in range(args.seeds)
    ]
    data = [{k: np.concatenate([u[k] for u in d]) for k in d[0]} for d in sims_]
    keep = min(int(np.sum(d["ok"])) for d in data)
    names = {v: k for k, v in physical.CODES.items()}
    out = {}
    for u in umbrals:
        k = int(np.argmin(np.abs(est["umbral"] - u)))
        errs, fams = [], []
        for s, d in enumerate(data):
            idx = np.flatnonzero(d["ok"])[:keep]
            objs, _ = umbral.draw_objects(
                plat, args, jax.random.fold_in(jax.random.PRNGKey(args.seed), s)
            )
            truth = d["truth"][idx]
            errs.append(np.abs(est["dtheta"][k, s] - truth) / truth * 100)
            fams.append(np.asarray(objs.family)[idx])
        err, fam = np.concatenate(errs), np.concatenate(fams)
        fin = np.isfinite(err)
        out[float(u)] = {
            names[int(c)]: (float(np.median(err[fin & (fam == c)])), int(np.sum(fin & (fam == c))))
            for c in np.unique(fam)
        }
    return out


def _platforms(args, part):
    """The platforms a part runs on (``--tiny``: fig6 on all, the others on the first)."""
    names = args.platforms.split(",")
    return names if part == "fig6" or not args.tiny else names[:1]


def part_baselines(args, work, log):
    from sweeps import baseline_study

    out = {}
    for p in _platforms(args, "baselines"):
        folder = os.path.join(work, f"baselines_{p}")
        argv = ["--platform", p, "--train-families", FAMILIES, "--test-families", FAMILIES]
        argv += ["--objects", str(args.baseline_objects), "--seeds", "1"]
        argv += ["--noise", args.baseline_noise, "--samples", args.baseline_samples]
        argv += ["--ref-noise", args.baseline_noise.split(",")[-1], "--out", folder, "--no-plot"]
        argv += ["--time-batch", "4096", "--time-reps", "3", "--sensing", args.baseline_sensing]
        log(f"[baselines] python -m sweeps.baseline_study {' '.join(argv)}")
        t = time.time()
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf):
            rows = baseline_study.run(baseline_study.build_parser().parse_args(argv))
        log(buf.getvalue())
        wall = time.time() - t
        ref = [r for r in rows if r["group"] == "all"]
        ref = [r for r in ref if r["noise_N"] == float(args.baseline_noise.split(",")[-1])]
        out[p] = {
            "wall_s": wall,
            "device": device_name(),
            "sensing": args.baseline_sensing,
            "median_disp_err_percent": {r["method"]: r["disp_err_median_percent"] for r in ref},
            "p95_disp_err_percent": {r["method"]: r["disp_err_p95_percent"] for r in ref},
        }
        log(f"[baselines] {p}: {wall:.1f} s")
    return out


def _training_policy(plat, batch, sensing="moving"):
    import sims
    import stiffjax as sj
    from sims import physical

    train = physical.training_objects(8)
    cdF, cdt = sims.learning_curves(plat, train, 10.0, 32, batch=batch, sensing=sensing)
    return sj.fit_position_policy(cdF, cdt, n=3), (cdF, cdt)


def part_throughput(args, work, log):
    """Objects/s of the same work (contact point, curve + samples, settled truth) in MJX
    and in MuJoCo C, per sensing mode.  MJX's contact points are searched in each timed
    call (its cache is cleared), as MuJoCo C's are."""
    import importlib

    import sims
    from sims import cpress

    acquisition = importlib.import_module("sims.acquire")
    out = {}
    sizes = [int(x) for x in args.bench_sizes.split(",")]
    for sensing in args.sensing.split(","):
        for p in _platforms(args, "throughput"):
            plat = physics_platform(p)
            policy, _ = _training_policy(plat, args.bench_batch, sensing)
            res = {"device": device_name(), "sensing": sensing, "mjx": {}, "c": {}}
            for n in sizes:
                objs = sims.make_objects(jax.random.PRNGKey(n), n, FAMILIES.split(","))

                def call(objs=objs):
                    acquisition._CONTACTS.clear()
                    return sims.acquire(
                        plat, objs, policy=policy, n=3, points=32, target_force=5.0,
                        batch=args.bench_batch, sensing=sensing,
                    )  # fmt: skip

                t = time.time()
                acq = call()
                first = time.time() - t
                t = time.time()
                acq = call()
                run = time.time() - t
                res["mjx"][n] = {
                    "objects_per_s": n / run,
                    "run_s": run,
                    "first_call_s": first,
                    "ok_fraction": float(np.mean(acq.reachable)),
                    "press_steps_mean": float(np.mean(acq.steps)),
                    "press_sim_s_per_object": float(np.mean(acq.steps)) * plat.dt,
                }
                log(f"[throughput] {p} {sensing} MJX n={n}: {n / run:.0f} objects/s ({run:.2f} s "
                    f"warm, {first:.1f} s first call), ok {np.mean(acq.reachable):.3f}, press "
                    f"{np.mean(acq.steps) * plat.dt:.2f} s simulated")  # fmt: skip
            nc = args.c_objects
            objs = sims.make_objects(jax.random.PRNGKey(nc + 1), nc, FAMILIES.split(","))
            pol = jax.tree_util.tree_map(np.asarray, policy)
            eng = cpress.Engine(plat, nc, nthread=args.threads)
            t = time.time()
            c = cpress.c_acquire(
                eng, objs, policy=pol, n=3, points=32, target_force=5.0, sensing=sensing
            )
            run = time.time() - t
            res["c"] = {
                "objects": nc,
                "threads": eng.nthread,
                "objects_per_s": nc / run,
                "run_s": run,
                "ok_fraction": float(np.mean(c[4])),
                "press_steps_mean": float(np.mean(c[5])),
            }
            log(f"[throughput] {p} {sensing} MuJoCo C {eng.nthread} threads n={nc}: "
                f"{nc / run:.1f} objects/s")  # fmt: skip
            for n in sizes:
                res["mjx"][n]["ratio_to_c"] = (
                    res["mjx"][n]["objects_per_s"] / res["c"]["objects_per_s"]
                )
            out[f"{p}/{sensing}"] = res
    return out


def part_timestep(args, work, log):
    import sims
    from stiffjax.sensor import IDEAL

    out = {}
    n = args.dt_objects
    for p in _platforms(args, "timestep"):
        coarse, fine = physics_platform(p), physics_platform(p, timestep=0.00025)
        objs = sims.make_objects(jax.random.PRNGKey(7), n, FAMILIES.split(","))
        batch = min(args.bench_batch, n)
        res = {}
        for name, plat in (("dt", coarse), ("dt/4", fine)):
            t = time.time()
            _, cdt = sims.learning_curves(
                plat, objs, 10.0, 32, sensor=IDEAL, on_unreachable="nan", batch=batch
            )
            truth, ok = sims.ground_truth(plat, objs, 5.0, batch=batch)
            res[name] = (cdt, truth, ok, time.time() - t)
        (c1, t1, ok1, s1), (c4, t4, ok4, s4) = res["dt"], res["dt/4"]
        both = ok1 & ok4 & np.all(np.isfinite(c1) & np.isfinite(c4), axis=1)
        curve = np.abs(c1[both] - c4[both]) / c4[both] * 100
        truth = np.abs(t1[both] - t4[both]) / t4[both] * 100
        fam = np.asarray(objs.family)[both]
        out[p] = {
            "objects": int(both.sum()),
            "curve_rel_diff_percent": {
                "median": float(np.median(curve)),
                "p95": float(np.percentile(curve, 95)),
                "max": float(curve.max()),
            },
            "truth_rel_diff_percent": {
                "median": float(np.median(truth)),
                "p95": float(np.percentile(truth, 95)),
                "max": float(truth.max()),
            },
            "truth_median_by_family_percent": {
                str(int(f)): float(np.median(truth[fam == f])) for f in np.unique(fam)
            },
            "wall_s": {"dt": s1, "dt/4": s4},
        }
        log(f"[timestep] {p}: curve diff median {np.median(curve):.3f} % max {curve.max():.2f} %,"
            f" truth diff median {np.median(truth):.3f} % max {truth.max():.2f} %")  # fmt: skip
    return out


def part_speed(args, work, log):
    """Estimator error when the sensing presses (training curves, samples) run at other speeds,
    per sensing mode, with the simulated and wall seconds per object of the sensing press;
    the truth (a grasp at the platform's speed, 0.2 s hold for viscoelastic) stays.  Every
    press measures Δθ from the object's one contact point (settled, found once)."""
    import sims
    import stiffjax as sj
    from sims import physical
    from sweeps import common

    p = args.platforms.split(",")[0]
    n = args.speed_objects
    base = physics_platform(p)
    objs = sims.make_objects(jax.random.PRNGKey(11), n, FAMILIES.split(","))
    targets = np.asarray(10.0 * jax.random.uniform(jax.random.PRNGKey(12), (n,), minval=0.1,
                                                    maxval=0.95))  # fmt: skip
    batch = min(args.bench_batch, n)
    truth, ok = sims.ground_truth(base, objs, targets, batch=batch)
    umbrals = jnp.asarray([0.0, 20.0, 100.0, 1e6], jnp.float32)
    rows = []
    for sensing in args.sensing.split(","):
        for factor in (float(x) for x in args.speed_factors.split(",")):
            plat = physics_platform(p, press_speed=factor * base.press_speed)
            train = physical.training_objects(8)
            cdF, cdt = sims.learning_curves(plat, train, 10.0, 32, batch=batch, sensing=sensing)
            tmap = sj.learn_map(cdF, cdt, rows=64, capacity=8 + n)
            policy = sj.fit_position_policy(cdF, cdt, n=3)
            t = time.time()
            acq = sims.acquire(plat, objs, policy=policy, n=3, points=32, target_force=targets,
                               batch=batch, sensing=sensing)  # fmt: skip
            wall = (time.time() - t) / n
            keep = np.flatnonzero(ok & acq.reachable)
            stream = sj.Stream(
                jnp.asarray(acq.samples_dF[keep]), jnp.asarray(acq.samples_dtheta[keep]),
                jnp.asarray(acq.curves_dF[keep]), jnp.asarray(acq.curves_dtheta[keep]),
                jnp.asarray(targets[keep], jnp.float32),
            )  # fmt: skip
            est = jax.jit(jax.vmap(lambda u: sj.run_stream(tmap, stream, u).dtheta))(umbrals)
            err = np.abs(np.asarray(est) - truth[keep]) / truth[keep] * 100
            fam = np.asarray(objs.family)[keep]
            sim_s = np.asarray(acq.steps)[keep] * plat.dt
            for k, u in enumerate(np.asarray(umbrals)):
                for code, name in ((None, "all"), *((v, f) for f, v in physical.CODES.items())):
                    sel = np.ones(len(keep), bool) if code is None else fam == code
                    if not sel.any():  # (a small draw may lack a family)
                        continue
                    rows.append({
                        "platform": p, "sensing": sensing, "speed_factor": factor,
                        "umbral_percent": float(u), "family": name, "objects": int(sel.sum()),
                        "error_percent_median": float(np.median(err[k, sel])),
                        "error_percent_p95": float(np.percentile(err[k, sel], 95)),
                        "press_sim_s_per_object": float(np.mean(sim_s[sel])),
                        "acquire_wall_s_per_object": wall,
                    })  # fmt: skip
            mine = [r for r in rows if r["sensing"] == sensing and r["speed_factor"] == factor]
            log(
                f"[speed] {p} {sensing} x{factor:g}: median error % by family: "
                + ", ".join(
                    f"U={r['umbral_percent']:g} {r['family']} {r['error_percent_median']:.2f}"
                    for r in mine
                    if r["umbral_percent"] in (0.0, 1e6)
                )
            )
    common.atomic_csv(os.path.join(work, "speed_study.csv"), rows, list(rows[0]))
    return {"rows": rows}


def part_figures(args, work, log, filmstrip_only=False):
    from sweeps import physics_figures

    argv = ["--out", os.path.join(work, "figures")]
    if args.tiny:
        argv += ["--per-family", "3", "--points", "16"]
    argv += ["--filmstrip-only"] if filmstrip_only else ["--no-filmstrip"]
    log(f"[{'filmstrip' if filmstrip_only else 'figures'}] python -m sweeps.physics_figures "
        + " ".join(argv))  # fmt: skip
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        written = physics_figures.run(physics_figures.build_parser().parse_args(argv))
    if err.getvalue():
        log(err.getvalue().strip())
    return {"written": [os.path.relpath(w, work) for w in written], "notes": err.getvalue()}


# ---------------------------------------------------------------- summary
def summary_text(results) -> str:
    lines = ["physics-object suite", "=" * 20]
    for p, r in results.get("fig6", {}).items():
        errs = ", ".join(f"U={u}: {e:.2f} %" for u, e in r["error_median_by_U"].items())
        lines.append(
            f"fig6 {p}: {r['wall_s']:.1f} s ({r['wall_s_per_object'] * 1e3:.2f} ms/object) on "
            f"{r['device']}; median Δθ error {errs}"
        )
    for p, r in results.get("baselines", {}).items():
        med = r["median_disp_err_percent"]
        top = ", ".join(f"{m} {v:.2f}" for m, v in med.items())
        lines.append(
            f"baselines {p} {r['sensing']} ({r['wall_s']:.0f} s): median Δθ error %: {top}"
        )
    for p, r in results.get("throughput", {}).items():
        for n, m in r["mjx"].items():
            lines.append(
                f"throughput {p} MJX n={n}: {m['objects_per_s']:.0f} objects/s "
                f"({m['ratio_to_c']:.1f}x MuJoCo C {r['c']['threads']} threads "
                f"{r['c']['objects_per_s']:.1f} objects/s) on {r['device']}"
            )
    for p, r in results.get("timestep", {}).items():
        c, t = r["curve_rel_diff_percent"], r["truth_rel_diff_percent"]
        lines.append(
            f"dt vs dt/4 {p} ({r['objects']} objects): curves median {c['median']:.3f} % "
            f"p95 {c['p95']:.3f} % max {c['max']:.2f} %; truth median {t['median']:.3f} % "
            f"p95 {t['p95']:.3f} % max {t['max']:.2f} %"
        )
    for row in results.get("speed", {}).get("rows", []):
        if row["umbral_percent"] in (0.0, 1e6):
            lines.append(
                f"speed {row['sensing']} x{row['speed_factor']:g} U={row['umbral_percent']:g} "
                f"{row['family']}: median {row['error_percent_median']:.2f} % p95 "
                f"{row['error_percent_p95']:.1f} %, press {row['press_sim_s_per_object']:.2f} s "
                f"simulated, {row['acquire_wall_s_per_object'] * 1e3:.2f} ms wall per object"
            )
    for part in ("figures", "filmstrip"):
        if part in results:
            lines.append(f"{part}: {', '.join(results[part]['written']) or '(none)'}")
    for part, msg in results.get("errors", {}).items():
        lines.append(f"{part}: FAILED ({msg.splitlines()[-1] if msg else ''})")
    return "\n".join(lines)


def main(argv=None):
    args = build_parser().parse_args(argv)
    if args.by_family:
        for u, d in family_errors(args.by_family, (0.0, 20.0, 100.0, 1e6)).items():
            text = ", ".join(f"{f} {m:.3f} % ({k} objects)" for f, (m, k) in d.items())
            print(f"U = {u:g} %: median Δθ error by family: {text}")
        return 0
    if args.tiny:
        tiny(args)
    parts = [p for p in args.suite.split(",") if p]
    bad = [p for p in parts if p not in PARTS]
    if bad:
        raise SystemExit(f"error: --suite: unknown parts {bad}; choose from {', '.join(PARTS)}")
    work = args.work or tempfile.mkdtemp(prefix="physics_gpu_")
    os.makedirs(work, exist_ok=True)
    os.makedirs(args.out, exist_ok=True)
    log = Log(os.path.join(work, "log.txt"))
    from sweeps import common

    common.enable_compilation_cache()
    log(f"device {device_name()}, {os.cpu_count()} CPUs, parts {parts}, args {vars(args)}")
    results, t0 = {"args": vars(args), "device": device_name()}, time.time()
    runners = {
        "fig6": part_fig6,
        "baselines": part_baselines,
        "throughput": part_throughput,
        "timestep": part_timestep,
        "speed": part_speed,
        "figures": part_figures,
        "filmstrip": lambda a, w, lg: part_figures(a, w, lg, filmstrip_only=True),
    }
    for part in parts:
        t = time.time()
        try:
            results[part] = runners[part](args, work, log)
        except Exception:  # noqa: BLE001 -- one part's failure must not lose the others
            results.setdefault("errors", {})[part] = traceback.format_exc()
            log(f"[{part}] FAILED\n{traceback.format_exc()}")
        log(f"[{part}] {time.time() - t:.1f} s")
        common.atomic_json(os.path.join(work, "results.json"), results)
    results["wall_s"] = time.time() - t0
    text = summary_text(results) + f"\ntotal {results['wall_s']:.1f} s on {device_name()}"
    common.atomic_json(os.path.join(args.out, "summary.json"), results)
    common.atomic_json(os.path.join(work, "results.json"), results)
    with open(os.path.join(args.out, "summary.txt"), "w") as f:
        f.write(text + "\n")
    with tarfile.open(os.path.join(args.out, "physics_gpu.tar.gz"), "w:gz") as tar:
        tar.add(work, arcname="physics_gpu")
    print(json.dumps({"out": args.out}), flush=True)
    print(text, flush=True)
    return 1 if results.get("errors") else 0


if __name__ == "__main__":
    sys.exit(main())

"""Closed loop on the MJX finger: force error, overshoot and settling per K, with and without a
load.

``python -m sweeps.grasp_study --objects 32 --out runs/closed_loop`` writes, atomically:

* ``closed_loop.csv``: one row per (K, load, adaptation round): median /
  p95 force error [%], worst overshoot of θ and F [%], median / p95
  settling time [s], flagged, and what the paper's novelty rule learned
  (novel and learned fractions, presses per object, final map size).
  Round 0 grasps with the VAM learned by ERG; round r > 0 with that VAM
  adapted online (Eq. 7, :func:`sims.closed_loop.adapt_vam_mjx`) on round
  r - 1's grasps;
* ``config.json``: options, versions, the VAM fit residual and the
  identified force lever;
* ``closed_loop_traj.png``: A1, A2, θ, F trajectories on MJX of one object
  at each K (solid: no load, dashed: with the load);
* ``units/``: one ``.npz`` per (K, load, round) (resumable).

The map is learned on ``--train`` objects; the grasps use other, unknown
objects (``--seed``: a different key; the sweep checks that none is a
training object).  A grasped object the map finds novel (DP > U) is pressed
through the range, added and grasped from its own column
(``--no-learn``: grasped from the map as learned).  The default target,
6.5 N, lies between force-control sample levels (1.67, 3.33, 5 N with
three samples): at ``--target-force 5`` the last sample is the target
itself.  The VAM is learned by ERG on MJX
(:func:`sims.closed_loop.learn_vam_mjx`).
"""

from __future__ import annotations

import argparse

import numpy as np

from . import common

COLUMNS = [
    "K",
    "load_Nmm",
    "adapt_round",
    "n",
    "median_err_pct",
    "p95_err_pct",
    "max_overshoot_theta_pct",
    "max_overshoot_F_pct",
    "median_settle_s",
    "p95_settle_s",
    "flagged",
    "novel_fraction",
    "learned_fraction",
    "presses_per_object",
    "map_size",
]


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="python -m sweeps.grasp_study", description=__doc__.splitlines()[0]
    )
    ap.add_argument(
        "--platform",
        choices=("finger", "analytic"),
        default="finger",
        help="finger: the MJX finger (VAM learned by ERG on MJX); analytic: the opponent-muscle "
        "joint of stiffjax.joint against the reference laws (stiffjax.grasp)",
    )
    ap.add_argument("--objects", type=int, default=32)
    ap.add_argument(
        "--out", default="results/closed_loop", help="output folder (resumes if it exists)"
    )
    ap.add_argument("--Ks", default="0.2,0.5", help="comma-separated co-contractions")
    ap.add_argument(
        "--target-force",
        type=float,
        default=6.5,
        help="ΔF_T [N] (6.5: between the force-control sample levels 1.67, 3.33, 5 N)",
    )
    ap.add_argument("--umbral", type=float, default=10.0, help="U [%%] of the novelty decision")
    ap.add_argument(
        "--no-learn",
        dest="learn",
        action="store_false",
        help="grasp novel objects from the map as learned instead of pressing them through and "
        "adding them (the paper's rule)",
    )
    ap.add_argument(
        "--load", type=float, default=100.0, help="external torque opposing flexion [N·mm]"
    )
    ap.add_argument("--erg", type=int, default=32, help="ERG movements of the VAM learning phase")
    ap.add_argument("--go-A", type=float, default=0.05)
    common.add_options(
        ap, "mode", "samples", "generator", "train", "seed", "fresh", mode="force", seed=1
    )
    ap.add_argument(
        "--adapt-rounds",
        type=int,
        default=None,
        help="rounds of grasps after the first, each with the VAM adapted online (Eq. 7) on the "
        "previous round's grasps (sims.adapt_vam_mjx; the MJX finger only, default 1)",
    )
    ap.add_argument("--steps", type=int, default=800)
    return ap


def run(a):
    if a.adapt_rounds is None:
        a.adapt_rounds = 1 if a.platform == "finger" else 0
    if a.objects < 1 or a.adapt_rounds < 0:
        raise SystemExit("error: --objects must be >= 1 and --adapt-rounds >= 0")
    Ks = common.parse_floats(a.Ks)
    if a.platform == "analytic":
        return run_analytic(a, Ks)

    import jax
    import jax.numpy as jnp

    import sims
    import stiffjax as sj
    from sims import closed_loop as CL
    from sims.program import N_LEVELS, N_POS

    lo, hi = 2, (N_POS if a.mode == "position" else N_LEVELS)  # Eq. 5's line needs >= 2
    if not lo <= a.samples <= hi:  # checked before the VAM and the map are learned
        raise SystemExit(f"error: --samples must be between {lo} and {hi} for {a.mode} control")

    common.enable_compilation_cache()
    options = dict(
        objects=a.objects,
        Ks=Ks,
        target_force=a.target_force,
        load=a.load,
        train=a.train,
        erg=a.erg,
        go_A=a.go_A,
        steps=a.steps,
        seed=a.seed,
        mode=a.mode,
        samples=a.samples,
        adapt_rounds=a.adapt_rounds,
        umbral=a.umbral,
        learn=a.learn,
        generator=a.generator,
    )
    if a.platform != "finger":
        options["platform"] = a.platform
    plat = sims.load("finger")
    # One program shape per kind: every press (training, the grasps'
    # sampling) and every settle (VAM, force lever, the grasps' closed loop)
    # runs as calls of --objects objects: one press and one closed-loop compile.
    batch = a.objects
    # opened first: a folder of other options is refused before the VAM and the lever are learned
    folder = common.RunFolder(a.out, options, extra={"versions": common.versions()}, fresh=a.fresh)
    vam, vres, used = CL.learn_vam_mjx(
        plat, jax.random.PRNGKey(a.seed + 100), a.erg, steps=a.steps, batch=batch
    )
    channel = CL.identify_force_channel(plat, steps=a.steps, batch=batch)
    folder.record(
        vam_W=np.asarray(vam.W),
        vam_residual=np.asarray(vres),
        vam_settled=used,
        force_channel=channel._asdict(),
    )
    train = sims.make_objects(jax.random.PRNGKey(a.seed + 200), a.train)
    cdF, cdt = sims.learning_curves(plat, train, max_force=10.0, points=32, batch=batch)
    tmap = sj.learn_map(cdF, cdt)
    policy = sj.fit_position_policy(cdF, cdt, a.samples) if a.mode == "position" else None
    objs = sims.make_objects(jax.random.PRNGKey(a.seed), a.objects)
    same = np.isin(np.asarray(objs.p1), np.asarray(train.p1)) & np.isin(
        np.asarray(objs.p2), np.asarray(train.p2)
    )
    if same.any():
        raise SystemExit(f"error: --seed {a.seed} draws training objects {np.flatnonzero(same)}")

    rows, trajs = [], {}
    for K in Ks:
        for load in (0.0, a.load):
            v = vam  # each (K, load) starts from the learned VAM and adapts on its own grasps
            for rnd in range(a.adapt_rounds + 1):

                def compute(K=K, load=load, v=v, rnd=rnd):
                    o = CL.grasp_mjx(
                        plat,
                        tmap,
                        v,
                        objs,
                        a.target_force,
                        K,
                        channel=channel,
                        load=load,
                        go_A=a.go_A,
                        steps=a.steps,
                        key=jax.random.PRNGKey(a.seed + 300),
                        n_samples=a.samples,
                        policy=policy,
                        batch=batch,
                        umbral=a.umbral,
                        learn_novel=a.learn,
                        generator=a.generator,
                    )
                    # the next round's VAM (none after the last; a round with no usable grasp keeps
                    # it)
                    final = rnd == a.adapt_rounds or not np.any(o.status == 0)
                    nxt = v if final else CL.adapt_vam_mjx(plat, v, o, channel=channel)[0]
                    return grasp_unit(
                        o, vam_next=np.asarray(nxt.W), vam_next_status=np.asarray(nxt.status)
                    )

                r = folder.unit(f"K{K:g}_load{load:g}" + (f"_round{rnd}" if rnd else ""), compute)
                v = sj.VAM(jnp.asarray(r["vam_next"]), jnp.asarray(r["vam_next_status"]))
                summary = summarize_unit(r)
                rows.append(dict(K=K, load_Nmm=load, adapt_round=rnd, **summary))
                if rnd == 0:
                    trajs[(K, load)] = r
    return write_outputs(a, Ks, folder, rows, trajs, "MJX finger", "hinge angle θ [deg]")


def write_outputs(a, Ks, folder, rows, trajs, where, theta_label):
    """The CSV, the printed table and the trajectory figure of object 0 at each (K, load)."""
    common.atomic_csv(folder.path("closed_loop.csv"), rows, COLUMNS)
    common.print_table(
        rows,
        COLUMNS,
        title=f"closed loop on the {where}, ΔF_T = {a.target_force:g} N, {a.objects} objects",
    )
    plt = common.import_pyplot()
    fig, ax = plt.subplots(1, 3, figsize=(14, 4), constrained_layout=True)
    for i, K in enumerate(Ks):
        for load, ls in ((0.0, "-"), (a.load, "--")):
            r = trajs[(K, load)]
            tag = f"K={K:g}" + (f", load {load:g} N·mm" if load else "")
            ax[0].plot(r["t"], r["A1"], ls, color=f"C{2 * i}", label=f"A1 {tag}")
            ax[0].plot(r["t"], r["A2"], ls, color=f"C{2 * i + 1}", label=f"A2 {tag}")
            ax[1].plot(r["t"], r["theta"], ls, color=f"C{2 * i}", label=tag)
            ax[2].plot(r["t"], r["F"], ls, color=f"C{2 * i}", label=tag)
    ax[2].axhline(a.target_force, color="0.3", lw=0.8, ls=":", label="F_T")
    ax[0].set(xlabel="t [s]", ylabel="muscle command [0..1]", title="VAM + GO tensions")
    ax[1].set(xlabel="t [s]", ylabel=theta_label, title=f"{where}: joint angle")
    ax[2].set(xlabel="t [s]", ylabel="ΔF [N]", title="contact force (object 0)")
    for x in ax:
        x.grid(alpha=0.3)
        x.legend(fontsize=7)
    common.save_png(fig, folder.path("closed_loop_traj.png"), dpi=130)
    print(folder.path("closed_loop.csv"))
    return rows


def grasp_unit(o, **extra) -> dict:
    """What a (K, load) unit keeps of a :class:`stiffjax.GraspOut`: the summary's fields and
    object 0's trajectories."""
    keep = (
        "rel_error",
        "overshoot_theta",
        "overshoot_F",
        "settle_time",
        "status",
        "force",
        "novel",
        "learned",
        "presses",
        "map_size",
    )
    return {
        **{k: np.asarray(getattr(o, k)) for k in keep},
        "t": np.asarray(o.t),
        **{k: np.asarray(getattr(o, k))[0] for k in ("A1", "A2", "theta", "F")},
        **extra,
    }


def run_analytic(a, Ks):
    """The closed loop of :func:`stiffjax.grasp`: the opponent-muscle joint of
    :mod:`stiffjax.joint` against the reference laws, VAM learned by ERG on that joint."""
    import functools

    import jax

    import stiffjax as sj
    from stiffjax import laws, pipeline

    if a.adapt_rounds:
        raise SystemExit("error: --adapt-rounds applies to the MJX finger (sims.adapt_vam_mjx)")
    common.enable_compilation_cache()
    options = dict(
        platform="analytic",
        objects=a.objects,
        Ks=Ks,
        target_force=a.target_force,
        load=a.load,
        train=a.train,
        erg=a.erg,
        go_A=a.go_A,
        seed=a.seed,
        mode=a.mode,
        samples=a.samples,
        umbral=a.umbral,
        learn=a.learn,
        generator=a.generator,
    )
    folder = common.RunFolder(a.out, options, extra={"versions": common.versions()}, fresh=a.fresh)
    tmap = pipeline.analytic_map(n_train=a.train, capacity=a.train + a.objects)
    vam = pipeline.learn_vam(jax.random.PRNGKey(a.seed + 100), n=max(a.erg, 16))
    train = laws.training_objects(a.train)
    policy = None
    if a.mode == "position":
        policy = sj.fit_position_policy(*laws.learning_curves(train, 10.0, 32), a.samples)
    objs = laws.sample_objects(jax.random.PRNGKey(a.seed), a.objects)
    grasp = jax.jit(
        functools.partial(
            pipeline.grasp_unchecked,
            n_samples=a.samples,
            umbral=a.umbral,
            generator=a.generator,
            learn_novel=a.learn,
            go_A=a.go_A,
        )
    )
    rows, trajs = [], {}
    for K in Ks:
        for load in (0.0, a.load):

            def compute(K=K, load=load):
                o = grasp(
                    tmap,
                    vam,
                    objs,
                    a.target_force,
                    K,
                    load=load,
                    policy=policy,
                    key=jax.random.PRNGKey(a.seed + 300),
                )
                return grasp_unit(o)

            r = folder.unit(f"K{K:g}_load{load:g}", compute)
            rows.append(dict(K=K, load_Nmm=load, adapt_round=0, **summarize_unit(r)))
            trajs[(K, load)] = r
    return write_outputs(a, Ks, folder, rows, trajs, "analytic joint", "joint angle θ [rad]")


def summarize_unit(r) -> dict:
    """One CSV row's numbers from a saved grasp unit (:func:`stiffjax.grasp_metrics.summarize`
    on the fields the unit keeps; NaN where no grasp was usable)."""
    from stiffjax.grasp_metrics import GraspOut, summarize

    res = summarize(GraspOut(**{f: r.get(f) for f in GraspOut._fields}))
    return {k: res.get(k, np.nan) for k in COLUMNS[3:]}


def main(argv=None):
    common.run_cli(run, build_parser().parse_args(argv))


if __name__ == "__main__":
    main()

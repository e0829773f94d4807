"""Closed loop on the MJX finger: force error, overshoot and settling per K, with and without a
load, on law objects or on physics objects (pin beds).

``python -m sweeps.grasp_study --objects 32 --out runs/closed_loop`` writes, atomically:

* ``closed_loop.csv``: one row per (K, load, adaptation round, family):
  median / p95 force error [%], the median signed error (below 0: short of
  F_T), worst overshoot of θ and F [%], median /
  p95 settling time [s], flagged, and what the paper's novelty rule learned
  (novel and learned fractions, presses per object, final map size).
  ``family`` is ``all`` (the whole batch) and, on physics objects, each
  family's own objects.  Round 0 grasps with the VAM learned by ERG; round
  r > 0 with that VAM adapted online (Eq. 7,
  :func:`sims.vam_learning.adapt_vam_mjx`) on round r - 1's grasps;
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
itself.  The VAM is learned by ERG on the MJX finger's free plate
(:func:`sims.vam_learning.learn_vam_mjx`).

Physics objects (``--families foam,layered,viscoelastic``): the map is
learned from presses of :func:`sims.physical.training_objects` beds, the
grasped objects are other beds, every press (training, samples, the press
through the range of a novel object) is read ``--sensing moving`` or
``held``, and the finger grasps the bed's own contact; the force is read
at the grasp's settled state by the objects' ground-truth rule
(:func:`sims.grasp_mjx`).  The VAM is the same robot's, learned on the law
finger's free plate (a pin-bed scene has none), and the force lever is the
reading's own (:func:`sims.force_channel.default_channel`).
"""

from __future__ import annotations

import argparse

import numpy as np

from . import common

COLUMNS = [
    "family",
    "K",
    "load_Nmm",
    "adapt_round",
    "n",
    "median_err_pct",
    "p95_err_pct",
    "median_signed_err_pct",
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
        ap,
        "mode",
        "samples",
        "generator",
        "train",
        "seed",
        "fresh",
        "families",
        "sensing",
        mode="force",
        seed=1,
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
    source = common.check_families(a.families, a.platform)
    if a.sensing == "held" and source != "physics":
        raise SystemExit("error: --sensing held reads physics objects: add --families foam,...")
    if a.platform == "analytic":
        return run_analytic(a, Ks)

    import jax
    import jax.numpy as jnp

    import sims
    import stiffjax as sj
    from sims import physical
    from sims.force_channel import default_channel, identify_force_channel
    from sims.program import N_LEVELS, N_POS
    from sims.vam_learning import adapt_vam_mjx, learn_vam_mjx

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
    families = tuple(f.strip() for f in a.families.split(",") if f.strip())
    if source == "physics":  # (law runs keep their folders' options)
        options.update(families=list(families), sensing=a.sensing)
    law_finger = sims.load("finger")
    plat = sims.load("finger", objects=source)
    # One program shape per kind: every press (training, the grasps'
    # sampling) and every settle (VAM, force lever, the grasps' closed loop)
    # runs as calls of --objects objects: one press and one closed-loop compile.
    batch = a.objects
    # opened first: a folder of other options is refused before the VAM and the lever are learned
    folder = common.RunFolder(a.out, options, extra={"versions": common.versions()}, fresh=a.fresh)
    vam, vres, used = learn_vam_mjx(
        law_finger, jax.random.PRNGKey(a.seed + 100), a.erg, steps=a.steps, batch=batch
    )
    if source == "physics":
        channel = default_channel(plat)
    else:
        channel = identify_force_channel(plat, steps=a.steps, batch=batch)
    folder.record(
        vam_W=np.asarray(vam.W),
        vam_residual=np.asarray(vres),
        vam_settled=used,
        force_channel=channel._asdict(),
    )
    sensing = a.sensing if source == "physics" else "moving"
    if source == "physics":
        train = physical.training_objects(a.train, families, grid=plat.grid)
        objs = sims.make_objects(jax.random.PRNGKey(a.seed), a.objects, families=families)
        same = np.isin(np.asarray(objs.k_pin[:, 0]), np.asarray(train.k_pin[:, 0]))
    else:
        train = sims.make_objects(jax.random.PRNGKey(a.seed + 200), a.train)
        objs = sims.make_objects(jax.random.PRNGKey(a.seed), a.objects, families=families)
        same = np.isin(np.asarray(objs.p1), np.asarray(train.p1)) & np.isin(
            np.asarray(objs.p2), np.asarray(train.p2)
        )
    if same.any():
        raise SystemExit(f"error: --seed {a.seed} draws training objects {np.flatnonzero(same)}")
    cdF, cdt = sims.learning_curves(
        plat, train, max_force=10.0, points=32, sensing=sensing, batch=batch
    )
    tmap = sj.learn_map(cdF, cdt)
    policy = sj.fit_position_policy(cdF, cdt, a.samples) if a.mode == "position" else None
    grasp_opts = sj.GraspOptions(
        n_samples=a.samples,
        umbral=a.umbral,
        generator=a.generator,
        learn_novel=a.learn,
        go_A=a.go_A,
        t_end=a.steps * plat.dt,
        dt=plat.dt,
        sensor=sims.DEFAULT_SENSOR,
        record_every=1,
    )
    fams = np.asarray(objs.family)

    rows, trajs = [], {}
    for K in Ks:
        for load in loads_of(a):
            v = vam  # each (K, load) starts from the learned VAM and adapts on its own grasps
            for rnd in range(a.adapt_rounds + 1):

                def compute(K=K, load=load, v=v, rnd=rnd):
                    o = sims.grasp_mjx(
                        plat,
                        tmap,
                        v,
                        objs,
                        a.target_force,
                        K,
                        grasp_opts.replace(load=load),
                        channel=channel,
                        key=jax.random.PRNGKey(a.seed + 300),
                        policy=policy,
                        sensing=sensing,
                        batch=batch,
                    )
                    # the next round's VAM (none after the last; a round with no usable grasp keeps
                    # it)
                    final = rnd == a.adapt_rounds or not np.any(o.status == 0)
                    nxt = v if final else adapt_vam_mjx(plat, v, o, channel=channel)[0]
                    return grasp_unit(
                        o, vam_next=np.asarray(nxt.W), vam_next_status=np.asarray(nxt.status)
                    )

                r = folder.unit(f"K{K:g}_load{load:g}" + (f"_round{rnd}" if rnd else ""), compute)
                v = sj.VAM(jnp.asarray(r["vam_next"]), jnp.asarray(r["vam_next_status"]))
                groups = [("all", None)]
                if source == "physics":
                    groups += [(f, fams == physical.CODES[f]) for f in families]
                for name, mask in groups:
                    if mask is not None and not mask.any():
                        continue
                    summary = summarize_unit(r, mask)
                    rows.append(dict(family=name, K=K, load_Nmm=load, adapt_round=rnd, **summary))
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
        for load, ls in zip(loads_of(a), ("-", "--")):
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
        "target_F",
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
        for load in loads_of(a):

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
            rows.append(dict(family="all", K=K, load_Nmm=load, adapt_round=0, **summarize_unit(r)))
            trajs[(K, load)] = r
    return write_outputs(a, Ks, folder, rows, trajs, "analytic joint", "joint angle θ [rad]")


def loads_of(a) -> tuple:
    """The study's loads [N·mm]: none, and ``--load`` unless it is 0."""
    return (0.0,) if a.load == 0 else (0.0, a.load)


def summarize_unit(r, mask=None) -> dict:
    """One CSV row's numbers from a saved grasp unit (:func:`stiffjax.grasp_metrics.summarize`
    on the fields the unit keeps, of the objects ``mask`` selects, default all; NaN where no
    grasp was usable)."""
    from stiffjax.grasp_metrics import GraspOut, summarize

    fields = {f: r.get(f) for f in GraspOut._fields}
    if mask is not None:
        per_object = ("rel_error", "overshoot_theta", "overshoot_F", "settle_time", "status")
        per_object += ("force", "target_F", "novel", "learned", "presses", "map_size")
        for f in per_object:
            if fields[f] is not None:
                fields[f] = np.asarray(fields[f])[mask]
    res = summarize(GraspOut(**fields))
    use = np.isfinite(np.asarray(fields["rel_error"], np.float64))
    if use.any() and fields["target_F"] is not None:  # short (< 0) or over (> 0) the target
        f, t = (np.asarray(fields[k], np.float64)[use] for k in ("force", "target_F"))
        res["median_signed_err_pct"] = float(100 * np.median((f - t) / t))
    return {k: res.get(k, np.nan) for k in COLUMNS[4:]}


def main(argv=None):
    common.run_cli(run, build_parser().parse_args(argv))


if __name__ == "__main__":
    main()

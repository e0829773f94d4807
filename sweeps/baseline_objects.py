"""The baselines study's conditions: training map, unknown objects, samples and truth per seed and
noise level, on the analytic laws (:func:`run_analytic`) or an MJX platform (:func:`run_mjx`)."""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

import stiffjax as sj
from stiffjax import laws

from .baseline_methods import estimate_conditions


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
        tr_dF, tr_dt = plat.training_curves(
            train, args.max_force, args.points, sensor, k["train_curves"],
            strict=getattr(args, "strict", False),
        )  # fmt: skip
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

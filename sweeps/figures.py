"""The paper's figures, each as a PNG with the CSV behind it.

    python -m sweeps.figures --out results/figures            # analytic, CPU, ~1 min
    python -m sweeps.figures --platform gripper --out ...     # learning curves etc. pressed in MJX

Fig. 2  learning-phase force/displacement curves of the training objects
Fig. 4  the position-control increment polynomial (Eq. 1) against the ideal increments
Fig. 5  two consecutive learned curves and the area that defines U
Fig. 6  error and map size vs U (runs ``sweeps.umbral`` with small defaults)
Fig. 9  the GO signal; Fig. 12 the tension trajectories (``sweeps.fig_vam``)
Fig. 11 three samples of an unknown object over the learned curves, and its estimate
"""

from __future__ import annotations

import argparse
import os
import sys

import jax
import jax.numpy as jnp
import numpy as np

import stiffjax as sj
from stiffjax.sampling import policy_training_pairs

from . import common, rigs


def _save(fig, path):
    common.save_png(fig, path)


def _csv(path, header, cols):
    rows = [dict(zip(header, vals)) for vals in zip(*cols)]
    common.atomic_csv(path, rows, header)


def learn(plat, args, sensor):
    fams = tuple(args.families.split(","))
    tobj = plat.training_objects(args.train, fams)
    cdF, cdt = plat.training_curves(
        tobj, args.max_force, args.points, sensor, jax.random.PRNGKey(args.seed)
    )
    return tobj, np.asarray(cdF), np.asarray(cdt)


def fig2(out, plat, cdF, cdt):
    plt = common.import_pyplot()
    fig, ax = plt.subplots(figsize=(6, 4.5))
    for k in range(cdF.shape[0]):
        ax.plot(cdt[k], cdF[k], ".-", ms=3, label=f"object {k}")
    ax.set_xlabel(f"joint displacement Δθ from contact [{plat.units}]")
    ax.set_ylabel("force increment ΔF [N]")
    ax.set_title(f"Fig. 2 — learning phase: force vs displacement ({plat.name})")
    ax.legend(fontsize=7, ncol=2)
    ax.grid(alpha=0.3)
    _save(fig, os.path.join(out, "fig02_learning_curves.png"))
    n, p = cdF.shape
    _csv(
        os.path.join(out, "fig02_learning_curves.csv"),
        ["object", "point", "dtheta", "dF"],
        [np.repeat(np.arange(n), p), np.tile(np.arange(p), n), cdt.ravel(), cdF.ravel()],
    )


def fig4(out, plat, cdF, cdt, policy, n):
    plt = common.import_pyplot()
    r, step, _, valid = (np.asarray(a) for a in policy_training_pairs(cdF, cdt, n))
    rr = np.linspace(0, float(policy.r_max), 200)
    fitted = np.asarray(jax.vmap(lambda x: sj.next_step(policy, x, 1.0))(jnp.asarray(rr)))
    fig, ax = plt.subplots(figsize=(6, 4.5))
    ax.plot(r[valid], step[valid], "o", label="ideal increments of the learned curves")
    ax.plot(
        rr,
        fitted,
        "-",
        label=f"Eq. 1 polynomial (degree {policy.coeffs.shape[0] - 1}), R_0 above R_max/2",
    )
    ax.axvline(float(policy.r_max) / 2, color="k", ls=":", label="R_max / 2")
    ax.set_xlabel(f"measured slope R = ΔF/Δθ [N/{plat.units}]")
    ax.set_ylabel(f"next joint increment Δθ_(i+1) [{plat.units}]")
    ax.set_title("Fig. 4 — position-control increment function")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    _save(fig, os.path.join(out, "fig04_position_control.png"))
    _csv(
        os.path.join(out, "fig04_position_control.csv"),
        ["R", "ideal_step", "policy_step"],
        [
            r[valid],
            step[valid],
            np.asarray(jax.vmap(lambda x: sj.next_step(policy, x, 1.0))(jnp.asarray(r[valid]))),
        ],
    )


def fig5(out, plat, tmap):
    plt = common.import_pyplot()
    z, rows = np.asarray(tmap.z), np.asarray(tmap.row_dF)
    n = int(tmap.size)
    order = np.argsort(np.asarray(tmap.col_mean[:n]))
    a, b = order[n // 2 - 1], order[n // 2]
    fig, ax = plt.subplots(figsize=(6, 4.5))
    ax.plot(z[:, a], rows, label=f"learned curve {a}")
    ax.plot(z[:, b], rows, label=f"learned curve {b}")
    ax.fill_betweenx(
        rows,
        z[:, a],
        z[:, b],
        alpha=0.3,
        color="C2",
        label="area between consecutive curves (U = 100 %)",
    )
    ax.set_xlabel(f"Δθ [{plat.units}]")
    ax.set_ylabel("ΔF [N]")
    ax.set_title(
        f"Fig. 5 — umbral unit: mean gap {float(tmap.gap):.3g} (Eq. 3 metric), "
        f"{float(tmap.gap_dtheta):.3g} {plat.units} (Δθ)",
        fontsize=9,
    )
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    _save(fig, os.path.join(out, "fig05_umbral_area.png"))
    _csv(
        os.path.join(out, "fig05_umbral_area.csv"),
        ["dF", f"dtheta_curve{a}", f"dtheta_curve{b}"],
        [rows, z[:, a], z[:, b]],
    )


def fig11(out, plat, args, sensor, tmap, policy, cdF, cdt):
    plt = common.import_pyplot()
    # four learned curves, as in the paper's figure
    m4 = sj.learn_map(
        cdF[:: max(1, len(cdF) // 4)][:4],
        cdt[:: max(1, len(cdF) // 4)][:4],
        rows=tmap.rows,
        capacity=8,
    )
    objs = plat.make_objects(jax.random.PRNGKey(args.seed + 7), 1, tuple(args.families.split(",")))
    sdF, sdt = plat.samples(
        objs, "position", 3, policy, None, sensor, jax.random.PRNGKey(args.seed + 8)
    )
    target = 0.8 * float(m4.row_dF[-1])
    e = sj.estimate(m4, sdF[0], sdt[0], target, 1e6)
    truth = float(np.asarray(plat.ground_truth(objs, jnp.asarray([target])))[0])
    ocdF, ocdt = plat.learning_curves(
        objs, args.max_force, args.points, sensor, jax.random.PRNGKey(args.seed + 9)
    )
    fig, ax = plt.subplots(figsize=(6, 4.5))
    rows = np.asarray(m4.row_dF)
    for j in range(4):
        ax.plot(
            np.asarray(m4.z[:, j]),
            rows,
            color="0.6",
            lw=1,
            label="learned curves" if j == 0 else None,
        )
    ax.plot(
        np.asarray(ocdt[0]),
        np.asarray(ocdF[0]),
        "k--",
        lw=1,
        label="unknown object (true, not used)",
    )
    ax.plot(
        np.asarray(sdt[0]), np.asarray(sdF[0]), "o", color="C0", ms=7, label="3 initial samples"
    )
    ax.plot(
        [float(e.dtheta)],
        [target],
        "*",
        color="C3",
        ms=14,
        label=f"estimate Δθ_T = {float(e.dtheta):.3g} (true {truth:.3g})",
    )
    ax.axhline(target, color="C3", ls=":", lw=1)
    ax.set_xlabel(f"Δθ [{plat.units}]")
    ax.set_ylabel("ΔF [N]")
    ax.set_title(
        f"Fig. 11 — displacement estimation (nearest column {int(e.column)}, DP = "
        f"{float(e.dp):.3g})"
    )
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    _save(fig, os.path.join(out, "fig11_estimation.png"))
    _csv(
        os.path.join(out, "fig11_estimation.csv"),
        ["kind", "dtheta", "dF"],
        [
            ["sample"] * 3 + ["estimate", "truth"],
            list(np.asarray(sdt[0])) + [float(e.dtheta), truth],
            list(np.asarray(sdF[0])) + [target, target],
        ],
    )


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m sweeps.figures",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    common.add_options(p, "platform", "train", "families", "max_force", "points", "noise", "seed")
    p.add_argument("--out", default="results/figures")
    p.add_argument(
        "--fig6-objects", type=int, default=256, help="objects per seed of the Fig. 6 sweep"
    )
    p.add_argument("--only", default="2,4,5,6,9,11,12", help="which figures")
    return p


def run(args):
    common.check_shared_options(args)
    os.makedirs(args.out, exist_ok=True)
    # what made these figures (each figure's CSV is beside its PNG)
    common.atomic_json(
        os.path.join(args.out, "config.json"),
        {"options": vars(args), "versions": common.versions(), "argv": sys.argv},
    )
    common.enable_compilation_cache()
    only = set(args.only.split(","))
    # MJX: the training press, Fig. 11's presses and the Fig. 6 sweep all run
    # the one press program shape (compiled once).
    plat = rigs.load_rig(args.platform).one_program()
    sensor = rigs.sensor_from(args.noise, 0.005, 25.0)
    tobj, cdF, cdt = learn(plat, args, sensor)
    tmap = sj.learn_map(cdF, cdt, rows=64, capacity=64)
    policy = sj.fit_position_policy(cdF, cdt, 3)
    done = []
    if "2" in only:
        fig2(args.out, plat, cdF, cdt), done.append("fig02_learning_curves.png")
    if "4" in only:
        fig4(args.out, plat, cdF, cdt, policy, 3), done.append("fig04_position_control.png")
    if "5" in only:
        fig5(args.out, plat, tmap), done.append("fig05_umbral_area.png")
    if "11" in only:
        (
            fig11(args.out, plat, args, sensor, tmap, policy, cdF, cdt),
            done.append("fig11_estimation.png"),
        )
    if "6" in only:
        from . import umbral

        umbral.main(
            [
                "--platform",
                args.platform,
                "--objects",
                str(args.fig6_objects),
                "--seeds",
                "3",
                "--out",
                os.path.join(args.out, "fig6_run"),
                "--no-progress",
            ]
        )
        import shutil

        for name in ("fig6.png", "umbral.csv"):
            shutil.copyfile(
                os.path.join(args.out, "fig6_run", name),
                os.path.join(args.out, "fig06_" + name.replace("fig6", "error_map_size")),
            )
        done.append("fig06_error_map_size.png")
    if only & {"9", "12"}:
        from . import fig_vam

        fig_vam.make_figures(args.out)
        done += ["fig09_go.png", "fig12_tensions.png"]
    print("wrote " + ", ".join(os.path.join(args.out, d) for d in done))


def main(argv=None):
    common.run_cli(run, build_parser().parse_args(argv))


if __name__ == "__main__":
    main()

"""Pictures of the physics objects: learning curves per family beside the law families', and a
filmstrip of one press rendered by MuJoCo.

    python -m sweeps.physics_figures --out results/physics_figures
    MUJOCO_GL=egl python -m sweeps.physics_figures --out DIR --filmstrip-only

The curves are pressed by MuJoCo C (:mod:`sims.cpress`: the same model,
parameters and press rules as MJX, equal within 1 %, and no compile), so
this runs in seconds on any CPU.  Outputs in ``--out``:

* ``physics_<family>.png`` (foam, layered, viscoelastic): (a) the family's
  learning curves on the gripper, (b) on the finger, (c) the law families'
  curves (:func:`stiffjax.laws.training_objects`) on the same axes;
  viscoelastic adds (d) load-hold-unload cycles (relaxation, hysteresis)
  and (e) the curve at three press speeds;
* ``physics_curves.csv``: every curve plotted;
* ``filmstrip_<platform>.png``: frames of one press (MuJoCo's renderer,
  ``MUJOCO_GL=egl`` or ``osmesa``; without a GL backend the script says so
  and writes the rest).
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

from . import common

FAMILY_TITLES = {
    "foam": "foam: pins + neighbour coupling under a rounded pad (geometric stiffening)",
    "layered": "layered: a soft layer on a stiffer one behind per-pin gaps",
    "viscoelastic": "viscoelastic: a standard linear solid per pin",
}


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m sweeps.physics_figures",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--out", default="results/physics_figures", help="output folder")
    p.add_argument("--per-family", type=int, default=6, help="objects per family and platform")
    p.add_argument("--points", type=int, default=32, help="points per curve")
    p.add_argument("--max-force", type=float, default=10.0, help="top of the press [N]")
    p.add_argument("--threads", type=int, default=0, help="MuJoCo C threads (0: all)")
    p.add_argument("--frames", type=int, default=5, help="filmstrip frames")
    p.add_argument("--filmstrip-only", action="store_true", help="only the filmstrips")
    p.add_argument("--no-filmstrip", action="store_true", help="skip the filmstrips")
    return p


def family_objects(family: str, n: int):
    """``n`` training beds of one family, stiff to soft (deterministic)."""
    from sims import physical

    return physical.training_objects(n, (family,))


def press_curves(platform: str, objs, max_force, points, threads=0, **overrides):
    """Learning curves of ``objs`` pressed by MuJoCo C on ``platform``: ``(dF, dtheta)``."""
    import sims
    from sims import cpress

    plat = sims.load(platform, objects="physics", **overrides)
    eng = cpress.Engine(plat, int(np.shape(objs.family)[0]), nthread=threads)
    return cpress.c_learning_curves(eng, objs, max_force, points)


def law_curves(n, max_force, points):
    from stiffjax import laws

    objs = laws.training_objects(n, laws.FAMILIES)
    dF, dth = laws.learning_curves(objs, max_force, points)
    return np.asarray(dF), np.asarray(dth), np.asarray(objs.family)


def plot_family(family, curves, law, args, path, cycles=None, speeds=None):
    plt = common.import_pyplot()
    from stiffjax import laws

    extra = (cycles is not None) + (speeds is not None)
    fig, axes = plt.subplots(1, 3 + extra, figsize=(4.2 * (3 + extra), 3.8))
    for ax, platform in zip(axes, ("gripper", "finger")):
        dF, dth, unit = curves[platform]
        for i in range(dth.shape[0]):
            ax.plot(dth[i], dF[i], "-", lw=1.3, color=plt.cm.viridis(i / max(dth.shape[0] - 1, 1)))
        ax.set(
            xlabel=f"Δθ from first contact ({unit})",
            ylabel="ΔF (N)",
            title=f"({'ab'[platform == 'finger']}) {family} on the {platform} (MuJoCo)",
        )
        ax.grid(alpha=0.3)
    ax = axes[2]
    dF, dth, fam = law
    for i in range(dth.shape[0]):
        ax.plot(dth[i], dF[i], "-", lw=1.0, color=f"C{int(fam[i])}")
    for code, name in enumerate(laws.FAMILIES):
        ax.plot([], [], color=f"C{code}", label=name)
    ax.legend(fontsize=8)
    ax.set(xlabel="δ (mm)", ylabel="ΔF (N)", title="(c) law families (stiffjax.laws)")
    ax.grid(alpha=0.3)
    k = 3
    if cycles is not None:
        ax = axes[k]
        k += 1
        theta, force, unit = cycles
        for i in range(theta.shape[0]):
            ax.plot(theta[i], force[i], "-", lw=1.0, color=plt.cm.plasma(i / max(len(theta), 1)))
        ax.set(
            xlabel=f"θ from the start pose ({unit})",
            ylabel="F (N)",
            title="(d) load, hold 0.1 s, unload (gripper)",
        )
        ax.grid(alpha=0.3)
    if speeds is not None:
        ax = axes[k]
        for j, (factor, (dF, dth)) in enumerate(speeds.items()):
            for i in range(dth.shape[0]):
                ax.plot(
                    dth[i], dF[i], "-", lw=1.0, color=f"C{j}", label=f"{factor:g}× speed" * (i == 0)
                )
        ax.legend(fontsize=8)
        ax.set(xlabel="Δθ (mm)", ylabel="ΔF (N)", title="(e) press speed (gripper)")
        ax.grid(alpha=0.3)
    fig.suptitle(FAMILY_TITLES[family], fontsize=10)
    fig.tight_layout()
    common.save_png(fig, path, dpi=100)


def curves_figures(args) -> list[str]:
    import sims
    from sims import cpress

    os.makedirs(args.out, exist_ok=True)
    law = law_curves(8, args.max_force, args.points)
    rows, written = [], []
    for family in ("foam", "layered", "viscoelastic"):
        objs = family_objects(family, args.per_family)
        curves = {}
        for platform in ("gripper", "finger"):
            dF, dth = press_curves(platform, objs, args.max_force, args.points, args.threads)
            curves[platform] = (dF, dth, sims.load(platform, objects="physics").unit)
            for i in range(dth.shape[0]):
                for f, t in zip(dF[i], dth[i]):
                    rows.append(
                        {"family": family, "platform": platform, "object": i, "dF": f, "dtheta": t}
                    )
        cycles = speeds = None
        if family == "viscoelastic":
            plat = sims.load("gripper", objects="physics")
            eng = cpress.Engine(plat, args.per_family, nthread=args.threads)
            depth = curves["gripper"][1][:, int(0.75 * args.points) - 1]
            theta, force = cpress.cycle(eng, objs, depth, hold_s=0.1)
            cycles = (theta, force, plat.unit)
            speeds = {}
            for factor in (0.5, 1.0, 2.0):
                speeds[factor] = press_curves(
                    "gripper",
                    objs,
                    args.max_force,
                    args.points,
                    args.threads,
                    press_speed=factor * plat.press_speed,
                )
        path = os.path.join(args.out, f"physics_{family}.png")
        plot_family(family, curves, law, args, path, cycles, speeds)
        written.append(path)
    common.atomic_csv(
        os.path.join(args.out, "physics_curves.csv"),
        rows,
        ["family", "platform", "object", "dF", "dtheta"],
    )
    return written


def filmstrip(platform: str, out: str, frames: int = 5, size=(240, 320)) -> str | None:
    """Frames of one foam press on ``platform`` rendered by MuJoCo; None (said) without GL."""
    try:
        import mujoco

        import sims
        from sims import physical, scene
    except ImportError as e:  # pragma: no cover
        print(f"filmstrip: MuJoCo unavailable ({e}); skipped", file=sys.stderr)
        return None
    plat = sims.load(platform, objects="physics")
    objs = physical.training_objects(3, ("foam",))
    one = sims.PhysicsObjects(*(np.asarray(x)[1] for x in objs))
    m = mujoco.MjModel.from_xml_string(scene.scene_xml(platform, plat.grid))
    base = {f: np.array(getattr(m, f)) for f in scene.MODEL_FIELDS}
    for f, v in scene.model_fields(plat.layout, base, one, xp=np).items():
        getattr(m, f)[...] = v
    try:
        renderer = mujoco.Renderer(m, height=size[0], width=size[1])
    except Exception as e:  # noqa: BLE001 -- no GL backend: say so, write the rest
        gl = os.environ.get("MUJOCO_GL", "(unset)")
        print(
            f"filmstrip: no OpenGL backend for MuJoCo's renderer (MUJOCO_GL={gl}: "
            f"{type(e).__name__}: {e}); set MUJOCO_GL=egl or osmesa where one exists. Skipped.",
            file=sys.stderr,
        )
        return None
    d = mujoco.MjData(m)
    v = plat.press_speed / plat.scale
    lay = plat.layout
    mid = lay.pin_dof[lay.pins // 2]
    if platform == "gripper":
        d.qvel[list(plat.dof_act)] = 0.5 * v
        d.qvel[lay.obj_dof[0]] = -0.5 * v
    else:
        d.qvel[plat.dof_act[0]] = v
    d.qvel[mid] = v * (plat.lever if platform == "finger" else 1.0)
    cam = mujoco.MjvCamera()
    cam.lookat[:] = scene.APEX[platform]
    cam.distance = 0.07
    cam.azimuth, cam.elevation = (150.0, -20.0) if platform == "gripper" else (120.0, -25.0)
    # press until 12 N (or 0.7 of the stroke), then render evenly spaced frames
    steps = int(0.7 * plat.stroke / plat.press_speed / plat.dt)
    states, forces, ref, load = [], [], 0.0, np.zeros(len(plat.dof_act))
    from sims.cpress import servo

    for _ in range(steps):
        states.append((d.qpos.copy(), d.qvel.copy()))
        ctrl = servo(plat, d.qpos[None], load[None], np.array([ref]), np.array([v]))[0]
        d.ctrl[:] = ctrl
        mujoco.mj_step(m, d)
        load = -d.qfrc_constraint[list(plat.dof_act)]
        forces.append(load.mean() if platform == "gripper" else load[0] / plat.lever)
        ref += v * plat.dt
        if forces[-1] > 12.0:
            break
    images, labels = [], []
    for k in np.linspace(0, len(states) - 1, frames).astype(int):
        d.qpos[:], d.qvel[:] = states[k]
        mujoco.mj_forward(m, d)
        renderer.update_scene(d, camera=cam)
        images.append(renderer.render().copy())
        labels.append(f"t = {1e3 * k * plat.dt:.0f} ms, F = {forces[k]:.1f} N")
    renderer.close()  # free the GL context now, not at interpreter exit
    plt = common.import_pyplot()
    fig, axes = plt.subplots(1, len(images), figsize=(2.6 * len(images), 2.4))
    for ax, img, lab in zip(np.atleast_1d(axes), images, labels):
        ax.imshow(img)
        ax.set_title(lab, fontsize=8)
        ax.axis("off")
    fig.suptitle(f"{platform} pressing a foam pin bed (MuJoCo renderer)", fontsize=9)
    fig.tight_layout()
    path = os.path.join(out, f"filmstrip_{platform}.png")
    common.save_png(fig, path, dpi=110)
    return path


def run(args) -> list[str]:
    os.makedirs(args.out, exist_ok=True)
    written = [] if args.filmstrip_only else curves_figures(args)
    if not args.no_filmstrip:
        for platform in ("gripper", "finger"):
            path = filmstrip(platform, args.out, args.frames)
            if path:
                written.append(path)
    for p in written:
        print(f"wrote {p}")
    return written


def main(argv=None):
    common.run_cli(run, build_parser().parse_args(argv))


if __name__ == "__main__":
    main()

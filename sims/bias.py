"""Why a moving press reads more force than the object holds: the bias decomposed on MuJoCo C.

A moving press (``sensing="moving"``) crosses a force level at a smaller Δθ
than the settled force reaches it.  :func:`decompose` measures that gap at
one level and how much of it each dynamic term of the scene makes, by
removing the terms one at a time from the same objects and press
(:mod:`sims.cpress`, the MuJoCo C twin of the press program):

* ``pin_damping``: the pins' joint dampers (``d_pin = 0``);
* ``contact_velocity``: the velocity term of the pad contacts' reference
  acceleration (solref's damping), extrapolated to zero from the project's
  and half of it (the same contact stiffness, written as a direct solref;
  an undamped contact rings instead of pressing);
* ``friction``: the pad contacts' friction (condim 1);
* ``inertia``: what the three leave of the bias: the pins' and pad's
  inertia (a pin struck at the press speed as the pad reaches it) and the
  terms' interactions.  Removing the mass itself is no clean test: MuJoCo's
  contact softness scales with the bodies' inverse mass, so a lighter pin
  is a softer contact with another settled force.

The bias of a variant is ``level / F_settled(Δθ_press) - 1``: the reading
at the variant's crossing over the settled force of the project's scene at
the same Δθ, from the same contact point (none of the terms moves a state
at rest).  A term's share is the base bias minus the bias without it.

    python -m sims.bias --platform finger --objects 12
"""

from __future__ import annotations

import argparse
import json
import re

import numpy as np

from . import cpress, scene
from . import physical as PH
from .platforms import Platform, load
from .settled import settled_truth

TERMS = ("pin_damping", "contact_velocity", "inertia", "friction")


def _direct_solref(xml: str, damping: float = 1.0) -> str:
    """The pad contacts' solref written directly (``-K -B``), the same stiffness and
    ``damping`` times the velocity term (MuJoCo divides a direct K by dmax^2 and B by dmax,
    as it does a time constant's 1/tc^2 and 2/tc)."""
    tc, ratio = scene.SOLREF
    k, b = 1.0 / (tc**2 * ratio**2), 2.0 * damping / tc
    return xml.replace(f'solref="{tc:g} {ratio:g}"', f'solref="{-k:.8g} {-b:.8g}"')


def _no_friction(xml: str) -> str:
    return re.sub(r'(<pair [^>]*)condim="3"', r'\1condim="1"', xml)


def press_bias(
    plat: Platform, objs, level: float, *, xml=None, press_objs=None, points=32, nthread=1
):
    """``[n]`` relative excess of the moving reading over the settled force at ``level``.

    The moving press of the scene ``xml`` (default the project's) crosses
    ``level`` (a row of its learning curve to ``2 level``) at some Δθ; the
    settled force there comes from the project's scene and ``objs``
    (``press_objs``: the pressed variant's parameters), reached from the
    same contact point (the terms removed, damping, velocity and inertia, do
    not move a state at rest; friction holds ~1e-11 N there).
    """
    n = int(np.shape(objs.family)[0])
    ref = cpress.Engine(plat, n, nthread=nthread)
    th0 = cpress.c_contact_points(ref, objs)
    eng = ref if xml is None else cpress.Engine(plat, n, nthread=nthread, xml=xml)
    pressed = objs if press_objs is None else press_objs
    dF, dth = cpress.c_learning_curves(eng, pressed, 2.0 * level, points, theta0=th0)
    row = int(np.argmin(np.abs(dF[0] - level)))
    ok = np.isfinite(dth[:, row])
    f, st = cpress.c_reach(ref, objs, np.where(ok, dth[:, row], 0.0), theta0=th0)
    return np.where((st == 0) & ok, dF[0, row] / (f + 1e-12) - 1.0, np.nan)


def decompose(platform: str = "finger", objs=None, level: float = 5.0, nthread: int = 1) -> dict:
    """The moving press's bias at ``level`` and each term's share (medians over ``objs``).

    Args:
      platform: ``"finger"`` or ``"gripper"``.
      objs: elastic physics objects (default: the foam and layered ones of
        ``training_objects(12)``).
      level: the force level ΔF [N].
      nthread: MuJoCo C threads.

    Returns:
      ``{"bias": [n], "share": {term: [n]}, "median": {...}}``
      (relative values; the viscoelastic family's relaxation is left out by default).
    """
    plat = load(platform, objects="physics")
    if objs is None:
        all_ = PH.training_objects(12)
        keep = np.flatnonzero(np.asarray(all_.family) != PH.VISCOELASTIC)
        objs = PH.PhysicsObjects(*(np.asarray(f)[keep] for f in all_))
    xml = scene.scene_xml(platform, plat.grid)
    base = press_bias(plat, objs, level, nthread=nthread)
    half = press_bias(plat, objs, level, xml=_direct_solref(xml, 0.5), nthread=nthread)
    share = {
        "pin_damping": base
        - press_bias(
            plat, objs, level, press_objs=objs._replace(d_pin=0 * objs.d_pin), nthread=nthread
        ),
        # linear in the velocity term: its share from the full and half term
        "contact_velocity": 2.0 * (base - half),
        "friction": base - press_bias(plat, objs, level, xml=_no_friction(xml), nthread=nthread),
    }
    share["inertia"] = base - sum(share.values())
    med = lambda a: float(np.nanmedian(a))  # noqa: E731
    return {
        "platform": platform,
        "level_N": level,
        "objects": int(np.shape(objs.family)[0]),
        "bias": base,
        "share": share,
        "median": {"bias": med(base), **{t: med(share[t]) for t in TERMS}},
    }


def penetration(platform: str = "finger", objs=None, target: float = 5.0, nthread: int = 1):
    """How far the pad sinks into the pins at each object's settled truth (MuJoCo C).

    Returns:
      ``(penetration [n] mm, travel [n] mm, family [n])``: the deepest pad contact's
      penetration and the pad's travel from the start pose (finger: at the pad, the
      hinge angle times the lever; gripper: the closing) at the Δθ whose settled force
      is ``target``.
    """
    import mujoco

    plat = load(platform, objects="physics")
    objs = PH.training_objects(12) if objs is None else objs
    n = int(np.shape(objs.family)[0])
    eng = cpress.Engine(plat, n, nthread=nthread)
    th0 = cpress.c_contact_points(eng, objs)
    truth, ok = settled_truth(
        plat,
        objs,
        np.full(n, target),
        np.full(n, np.nan),
        np.isfinite(th0),
        reach_fn=lambda o, x: cpress.c_reach(eng, o, x),
    )
    cpress.c_reach(eng, objs, np.where(ok, truth, 0.0), theta0=th0)
    pen = np.full(n, np.nan)
    for i in range(n):
        m, d = eng.batch.get_model(i), eng.batch.get_data(i)
        mujoco.mj_forward(m, d)
        dist = [d.contact[k].dist for k in range(d.ncon)]
        pen[i] = 1e3 * max(0.0, -min(dist, default=0.0))
    pose = (th0 + truth) / plat.scale  # model units from the start pose
    travel = 1e3 * pose * (plat.lever if platform == "finger" else 1.0)
    return np.where(ok, pen, np.nan), np.where(ok, travel, np.nan), np.asarray(objs.family)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m sims.bias", description=__doc__.split("\n\n")[0])
    p.add_argument("--platform", default="finger", choices=("finger", "gripper"))
    p.add_argument("--objects", type=int, default=12, help="training_objects(N), elastic ones")
    p.add_argument("--level", type=float, default=5.0)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--out", default=None, help="JSON file of the result")
    p.add_argument(
        "--penetration", action="store_true", help="the pad's penetration at 5 N per family"
    )
    return p


def main(argv=None):
    args = build_parser().parse_args(argv)
    if args.penetration:
        pen, travel, fam = penetration(args.platform, PH.training_objects(args.objects))
        for name, code in PH.CODES.items():
            sel = fam == code
            share = 100 * pen[sel] / travel[sel]
            lo, hi, mid = np.nanmin(share), np.nanmax(share), np.nanmedian(share)
            print(f"{args.platform} {name}: penetration at {args.level:g} N "
                  f"{np.nanmedian(pen[sel]):.3f} mm (median), {mid:.1f} % of the pad's travel "
                  f"(range {lo:.1f}-{hi:.1f} %)")  # fmt: skip
        return pen, travel, fam
    all_ = PH.training_objects(args.objects)
    keep = np.flatnonzero(np.asarray(all_.family) != PH.VISCOELASTIC)
    objs = PH.PhysicsObjects(*(np.asarray(f)[keep] for f in all_))
    res = decompose(args.platform, objs, args.level, args.threads)
    text = ", ".join(f"{k} {100 * v:+.2f} %" for k, v in res["median"].items())
    print(f"{args.platform}, {res['objects']} elastic objects, moving reading at {args.level:g} N "
          f"over the settled force (median): {text}")  # fmt: skip
    if args.out:
        with open(args.out, "w") as f:
            json.dump(
                {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in res.items()
                 if k != "share"} | {"share": {t: res["share"][t].tolist()
                 for t in TERMS}},
                f, indent=1,
            )  # fmt: skip
    return res


if __name__ == "__main__":
    main()

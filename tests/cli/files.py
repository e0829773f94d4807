"""Files the command-line tests write: presses, samples and grasp logs as a robot logs them."""

import os
import sys

import jax
import numpy as np

import stiffjax as sj
from stiffjax import cli, laws


def run_cli(argv):
    """``stiffjax ARGV`` in a child process (with the suite's compilation cache, where the
    suite has one): its exit status is the command's."""
    if os.environ.get("STIFFJAX_JAX_CACHE"):
        from sweeps.common import enable_compilation_cache

        enable_compilation_cache()
    sys.exit(cli.main(argv))


def _learning_curves(objs, top, points):
    return jax.jit(laws.learning_curves, static_argnums=(1, 2))(objs, top, points)


def write_curves(path, objs, points=20, stop=None):
    """One press per object up to 10 N; ``stop={k: F}`` ends object k's press at F (a short
    press)."""
    cdF, cdt = _learning_curves(objs, 10.0, points)
    lines = ["# training presses", "object,dF,dtheta"]
    for k in range(cdF.shape[0]):
        f, d = np.asarray(cdF[k]), np.asarray(cdt[k])
        keep = f <= (stop or {}).get(k, np.inf)
        lines += [f"obj{k},{a:.6f},{b:.6f}" for a, b in zip(f[keep], d[keep])]
    path.write_text("\n".join(lines) + "\n")


def write_samples(path, rows=((1, 1), (2, 2), (3, 3))):
    path.write_text("dF,dtheta\n" + "\n".join(f"{a},{b}" for a, b in rows) + "\n")


def write_log(path, groups, force=None):
    """``groups``: [(label, dF, dtheta)], rows in that order; ``force={label: F_T}`` adds a force
    column."""
    lines = ["# a log of grasps", "object,dF,dtheta" + (",force" if force else "")]
    for label, f, d in groups:
        lines += [
            f"{label},{a!r},{b!r}" + (f",{force[label]}" if force else "") for a, b in zip(f, d)
        ]
    path.write_text("\n".join(lines) + "\n")


def press_series(objs, top=10.5, sign=1.0, joint_hz=100.0, force_hz=250.0, t0=1.0e9):
    """A robot pressing each object in turn, as a joint and a force sensor log it.

    Per object: approach 0.2 s (0.5 free travel), press 1 s (through the
    deformation that gives ``top``), hold 0.2 s, retract 1 s, rest 0.3 s.
    The joint moves by ``sign``; the force is the object's law of its
    deformation past first contact.  Returns int ns stamps and values:
    ``(joint_t, joint_pos, force_t, force, contact)``, ``contact[k]`` the
    position of first contact of object k.
    """
    deform = np.asarray(jax.jit(laws.displacement)(objs, np.full(objs.family.shape, top)))
    law = jax.jit(laws.force)
    phases = np.array([0.0, 0.2, 1.2, 1.4, 2.4, 2.7])
    knots_t, knots_x, contact = [], [], []
    start, x_c = 0.0, 2.0
    for d in deform:
        xs = [x_c - 0.5, x_c, x_c + d, x_c + d, x_c - 0.5, x_c - 0.5]
        knots_t += list(start + phases)
        knots_x += xs
        contact.append(x_c)
        start += phases[-1]
        x_c += 0.1  # each object lies a little further
    knots_t, knots_x = np.array(knots_t), np.array(knots_x)
    jt = np.arange(0.0, start, 1.0 / joint_hz)
    ft = np.arange(0.0013, start, 1.0 / force_hz)
    pos = np.interp(jt, knots_t, knots_x)
    # the true position at force times, and which object is under the finger then
    x_at_f = np.interp(ft, knots_t, knots_x)
    obj = np.minimum((ft // phases[-1]).astype(int), len(deform) - 1)
    delta = np.maximum(x_at_f - np.array(contact)[obj], 0.0)
    one = jax.tree_util.tree_map(lambda a: a[obj], objs)
    force = np.where(delta > 0, np.asarray(law(one, delta), float), 0.0)
    ns = lambda t: (t0 + np.round(t * 1e9)).astype(np.int64)
    return ns(jt), sign * pos, ns(ft), force, np.array(contact)


def write_stream_log(path, objs, pressed, n=3, top=10.0, points=20, force=None, label="o"):
    """A stream log: every object's n samples at force levels, and a full press for those
    with ``pressed[k]`` (kind sample / press rows).  Returns the values written, as floats:
    ``[(label, samples_dF, samples_dtheta, press_dF or None, press_dtheta or None)]``."""
    sdF, sdt = jax.jit(laws.force_samples)(objs, sj.force_levels(top, n))
    cdF, cdt = _learning_curves(objs, top, points)
    lines, out = ["# a robot's session", "object,kind,dF,dtheta" + (",force" if force else "")], []
    end = f",{force}" if force else ""
    for k in range(len(pressed)):
        name = f"{label}{k}"
        s = [(float(a), float(b)) for a, b in zip(np.asarray(sdF[k]), np.asarray(sdt[k]))]
        lines += [f"{name},sample,{a!r},{b!r}{end}" for a, b in s]
        p = None
        if pressed[k]:
            p = [(float(a), float(b)) for a, b in zip(np.asarray(cdF[k]), np.asarray(cdt[k]))]
            lines += [f"{name},press,{a!r},{b!r}{end}" for a, b in p]
        out.append(
            (name, *map(np.array, zip(*s)), *(map(np.array, zip(*p)) if p else (None, None)))
        )
    path.write_text("\n".join(lines) + "\n")
    return out

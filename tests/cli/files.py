"""Files the command-line tests write: presses, samples and grasp logs as a robot logs them."""

import numpy as np

from stiffjax import laws


def write_curves(path, objs, points=20, stop=None):
    """One press per object up to 10 N; ``stop={k: F}`` ends object k's press at F (a short
    press)."""
    cdF, cdt = laws.learning_curves(objs, 10.0, points)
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

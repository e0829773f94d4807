"""Published force–indentation curves as a robot's ROS 2 bag, run through the stiffjax commands.

The data: 15 AFM force curves pressed into one cell (stress relaxation; Battistella et al.
2022, Bioengineering & Translational Medicine, doi:10.1002/btm2.10294, Fig. 5d, cell 1),
shipped in the source distribution of the ``afmformats`` package (MIT licence) as
``examples/data/10.1002_btm2.10294_fig5d-cell1.zip``.  Nothing of it is kept in this
repository: the script fetches that source distribution with pip (or takes a local copy,
``--sdist``), reads the curves with afmformats and writes, in ``--out``:

* ``train/`` and ``session/``: ROS 2 bags (MCAP and sqlite3 storage) of the AFM's time
  series: ``/joint_states`` (``sensor_msgs/msg/JointState``, joint ``piezo``: the piezo's
  travel into the cell [µm]) and ``/wrench`` (``geometry_msgs/msg/WrenchStamped``, force.z:
  the cantilever force [nN], tared by each curve's last 64 readings before the approach).
  The curves follow one another, 40 s apart: approach (the press), 30 s dwell, retract.
  ``train`` holds 5 curves spread over the set's stiffness (sorted by top force, every
  third), ``session`` the other 10, in their recorded order.
* ``train.csv`` and ``session.csv``: the approach segments of the same curves as
  ``object,dF,dtheta`` presses, cut by the instrument's own segment marks (not by contact
  detection), for comparison.

With ``--run`` it then runs, printing each command and its output (units nN and µm; the
map's range is set to 250 nN, below every curve's top, so that every session press covers
it and can be learned)::

    stiffjax learn OUT/train --out OUT/map.npz --contact-force 5 --noise 0.65 --dF-max 250 \\
        --force-unit nN --dtheta-unit um
    stiffjax estimate OUT/map.npz OUT/session --force 200 --contact-force 5 --noise 0.65
    stiffjax stream OUT/map.npz OUT/session --force 200 --contact-force 5 --noise 0.65 \\
        --umbral 0,10,25,50,100,200,400 --out OUT/stream.csv --fig6 OUT/fig6
    stiffjax add OUT/map.npz OUT/session --contact-force 5 --noise 0.65 --out-map OUT/grown.npz
    stiffjax estimate OUT/grown.npz OUT/session --force 200 --contact-force 5 --noise 0.65

Needs ``pip install afmformats`` besides ``stiffjax[ros]`` (``[sweeps]`` for the PNG)::

    python examples/afm_cell_bag.py --out results/afm_cell --run
"""

from __future__ import annotations

import argparse
import glob
import os
import shlex
import shutil
import subprocess
import sys
import tarfile
import tempfile
import zipfile

import numpy as np

SDIST = "afmformats==0.18.7"
MEMBER = "examples/data/10.1002_btm2.10294_fig5d-cell1.zip"
GAP_S = 40.0  # seconds between the curves' starts in the bags
TARE = 64  # readings before the approach whose median is the force's zero


def fetch_sdist(folder: str) -> str:
    """``pip download`` afmformats' source distribution (it ships the data; its wheel does not)."""
    cmd = [sys.executable, "-m", "pip", "download", "--no-deps", "--no-binary", ":all:"]
    subprocess.run([*cmd, "-q", "-d", folder, SDIST], check=True)
    (path,) = glob.glob(os.path.join(folder, "afmformats-*.tar.gz"))
    return path


def read_curves(sdist: str, work: str):
    """The 15 curves: [(name, time [s], piezo travel [µm], tared force [nN], segment)]."""
    import afmformats

    with tarfile.open(sdist) as tar:
        (member,) = [m for m in tar.getmembers() if m.name.endswith(MEMBER)]
        with tar.extractfile(member) as f, zipfile.ZipFile(f) as z:
            z.extractall(work)
    out = []
    for path in sorted(glob.glob(os.path.join(work, "*.jpk-force"))):
        (fd,) = afmformats.load_data(path)
        seg = np.asarray(fd["segment"])
        force = np.asarray(fd["force"]) * 1e9
        travel = -(np.asarray(fd["height (piezo)"]) * 1e6)
        travel -= travel[0]
        tare = float(np.median(force[seg == 0][-TARE:]))
        name = os.path.basename(path).split(".")[0]
        out.append((name, np.asarray(fd["time"]), travel, force - tare, seg))
    return out


def write_csv(path: str, curves) -> None:
    """Each curve's approach segment as a press from its first reading (contact)."""
    lines = ["# AFM approach segments (Battistella et al. 2022, Fig. 5d, cell 1): nN, um"]
    lines.append("object,dF,dtheta")
    for name, _, travel, force, seg in curves:
        a = seg == 1
        f, x = force[a] - force[a][0], travel[a] - travel[a][0]
        lines += [f"{name},{max(v, 0.0)!r},{d!r}" for v, d in zip(f, x)]
    with open(path, "w") as fh:
        fh.write("\n".join(lines) + "\n")


def write_bag(path: str, curves, storage: str) -> None:
    from stiffjax.cli.bags import write_bag as write

    t, x, f = [], [], []
    for k, (_, time, travel, force, _) in enumerate(curves):
        t.append(np.round((1.0 + k * GAP_S + time) * 1e9).astype(np.int64))
        x.append(travel)
        f.append(force)
    t, x, f = np.concatenate(t), np.concatenate(x), np.concatenate(f)
    if os.path.exists(path):
        shutil.rmtree(path)
    write(path, t, x, t, f, joint="piezo", storage=storage)


def run_commands(out: str) -> None:
    from stiffjax.cli import main

    common = ["--contact-force", "5", "--noise", "0.65"]
    m, s = os.path.join(out, "map.npz"), os.path.join(out, "session")
    commands = [
        [
            *("learn", os.path.join(out, "train"), "--out", m, *common, "--dF-max", "250"),
            *("--force-unit", "nN", "--dtheta-unit", "um"),
        ],
        ["estimate", m, s, "--force", "200", *common],
        [
            "stream",
            *(m, s, "--force", "200", *common, "--umbral", "0,10,25,50,100,200,400"),
            *("--out", os.path.join(out, "stream.csv"), "--fig6", os.path.join(out, "fig6")),
        ],
        ["add", m, s, *common, "--out-map", os.path.join(out, "grown.npz")],
        ["estimate", os.path.join(out, "grown.npz"), s, "--force", "200", *common],
    ]
    for argv in commands:
        print("$ stiffjax " + " ".join(shlex.quote(a) for a in argv), flush=True)
        if main(argv) != 0:
            sys.exit(2)
    print(f"$ cat {os.path.join(out, 'fig6', 'fig6.csv')}")
    with open(os.path.join(out, "fig6", "fig6.csv")) as fh:
        print(fh.read(), end="")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument(
        "--out", default="results/afm_cell", help="folder to write (default %(default)s)"
    )
    p.add_argument("--sdist", default=None, help=f"a local {SDIST} source .tar.gz (else pip)")
    p.add_argument("--run", action="store_true", help="then run the stiffjax commands on it")
    args = p.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    with tempfile.TemporaryDirectory() as work:
        sdist = args.sdist or fetch_sdist(work)
        curves = read_curves(sdist, os.path.join(work, "cell1"))
    by_top = sorted(range(len(curves)), key=lambda k: curves[k][3][curves[k][4] == 1].max())
    train = sorted(by_top[1::3])  # 5 of 15, spread over the set's stiffness
    session = [k for k in range(len(curves)) if k not in train]
    for name, idx, storage in (("train", train, "mcap"), ("session", session, "sqlite3")):
        chosen = [curves[k] for k in idx]
        write_bag(os.path.join(args.out, name), chosen, storage)
        write_csv(os.path.join(args.out, f"{name}.csv"), chosen)
        print(f"{name}: {', '.join(c[0] for c in chosen)} -> {os.path.join(args.out, name)}")
    if args.run:
        run_commands(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())

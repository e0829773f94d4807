"""A robot's ROS 2 bags, written as a robot records them, through the commands of docs/cli.md.

The robot: a finger joint (``finger_joint``, mm) on a wrist (``wrist``, listed first in every
``sensor_msgs/msg/JointState``, 1 kHz) and a force sensor (``geometry_msgs/msg/WrenchStamped``,
500 Hz, force.z, noise σ, tared to 0 off contact).  The two clocks are unaligned: each topic has
its own sampling phase, its own transport latency and a jitter on every receive stamp (the bag
time the commands read).  Each press approaches from free space at constant speed, presses until
the *measured* force reads ``--top`` N (a force controller), holds, retreats, pauses.  The laws
are F = k·d^1.5 and F = a·(e^{b·d} − 1) of the deformation d past first contact, and with
``--stiff N`` a stiff one, F = k·d + c·d³ reaching 10 N at d = 0.03-0.06 mm (pressed slower), so
every object's true displacement is known: Δθ_T = d(F_T) − d(F0).

Two bags: ``train`` (8 objects, 4 of each law, then N stiff ones) and ``session`` (the training
objects pressed again, then ``--new`` new ones and N new stiff ones).  The commands, as
docs/cli.md writes them::

    stiffjax learn train_bag/ --out map.npz --joint-topic /joint_states --joint finger_joint \\
        --force-topic /wrench --axis z --contact-force 0.2 --noise 0.02
    stiffjax estimate map.npz session_bag/ --force 5 --umbral U
    stiffjax stream map.npz session_bag/ --force 5 --umbral 0,U --out stream.csv
    stiffjax add map.npz session_bag/

with U the suggested U ``learn`` prints.  The figures: refused honest presses (there are no
others), the error of each Δθ_T against its law (stream at U = 0 learns every press and reads its
own column; estimate of the re-pressed training objects reads theirs), the contact point's error
against the law's, how many re-pressed training objects are novel at the suggested U, and how
many re-pressed and new objects are novel under each ``--dp`` at U = 10 % and the suggested U,
and how often a row's |Δθ_T − law| is within 1 and 2 of its ``dtheta_std`` (estimate, stream at
U = 0, the stiff objects' estimates)::

    python examples/robot_bag_study.py --seed 0 --out results/robot_bag
    python examples/robot_bag_study.py --seeds 0-5 --out results/robot_bag   # the DP table
    python examples/robot_bag_study.py --seeds 0-5 --stiff 2 --new 4 --sigma 0.03 --out results/rb
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import os
import sys
from contextlib import redirect_stderr, redirect_stdout

import numpy as np

F0 = 0.2  # --contact-force
TARGET = 5.0  # --force
JOINT_HZ, FORCE_HZ = 1000.0, 500.0
SPEED = 2.0  # mm/s pressing in
RETREAT = 4.0  # mm/s


def laws(rng, n: int):
    """``n`` objects, alternating F = k d^1.5 and F = a (e^{b d} - 1): (family, p, q)."""
    out = []
    for i in range(n):
        if i % 2 == 0:
            out.append(("power", float(rng.uniform(2.0, 9.0)), 1.5))
        else:
            out.append(("exponential", float(rng.uniform(0.3, 1.2)), float(rng.uniform(1.0, 2.5))))
    return out


def stiff_laws(rng, n: int):
    """``n`` stiff objects, F = k d + c d^3 reaching 10 N at d = 0.03 .. 0.06 (half to
    three quarters of it the linear term's): ("stiff", k, c)."""
    out = []
    for _ in range(n):
        d10, linear = float(rng.uniform(0.03, 0.06)), float(rng.uniform(0.5, 0.75))
        out.append(("stiff", linear * 10.0 / d10, (1.0 - linear) * 10.0 / d10**3))
    return out


def force(law, d):
    family, p, q = law
    d = np.maximum(d, 0.0)
    if family == "stiff":
        return p * d + q * d**3
    return p * d**1.5 if family == "power" else p * np.expm1(q * d)


def deformation(law, f):
    family, p, q = law
    if family == "stiff":  # the real root of q d^3 + p d - f = 0 (Cardano; p, q > 0)
        a, b = f / (2.0 * q), np.sqrt((f / (2.0 * q)) ** 2 + (p / (3.0 * q)) ** 3)
        return np.cbrt(a + b) + np.cbrt(a - b)
    return (f / p) ** (2.0 / 3.0) if family == "power" else np.log1p(f / p) / q


MIN_PRESS_S = 0.5  # a press through 1.2 x top lasts at least this long [s]
CONTACT = 3.0  # the finger's position at first contact (each object placed there in turn) [mm]
START = 2.5  # where each press starts, in free space


def session(objects, rng, sigma: float, top: float):
    """The robot pressing each object in turn: true time series of both joints and the force.

    Per object: rest 0.3 s at START, press in at SPEED until the *measured* force reads ``top``
    (the controller reacts at that force reading), hold 0.3 s, retreat to START.  A stiff object
    (its deformation at 1.2 ``top`` below START's distance to contact) is approached at SPEED to
    that deformation short of contact and pressed slower, in MIN_PRESS_S at least.  Returns
    ``(joint_t, finger, wrist, force_t, force)`` (seconds; mm; N) and, per object, the finger's
    position where its law reads F0 (the truth of the contact point).  ``top``: one force for
    every press, or one per object.
    """
    tops = np.broadcast_to(np.asarray(top, float), (len(objects),))
    dt = 1.0 / FORCE_HZ
    phase = float(rng.uniform(0.0, dt))  # the force sensor's sampling phase
    t = 0.0
    knots_t, knots_x, owner_t, at_f0 = [0.0], [START], [], []
    for law, top in zip(objects, tops):
        owner_t.append(t)
        at_f0.append(CONTACT + deformation(law, F0))
        t += 0.3
        knots_t.append(t)
        knots_x.append(START)
        deep = deformation(law, top * 1.2)
        start = max(START, CONTACT - deep)
        if start > START:  # a stiff object: approach it at SPEED first
            t += (start - START) / SPEED
            knots_t.append(t)
            knots_x.append(start)
        reach = CONTACT + deep - start
        speed = min(SPEED, reach / MIN_PRESS_S)
        t_first = phase + dt * np.ceil((t - phase) / dt)
        tt = t_first + dt * np.arange(int(reach / speed / dt) + 2)
        xx = start + speed * (tt - t)
        measured = force(law, xx - CONTACT) + rng.normal(0.0, sigma, tt.shape)
        stop = int(np.argmax(measured >= top))
        t_stop, x_stop = float(tt[stop]), float(xx[stop])
        t_back = t_stop + 0.3 + (x_stop - START) / RETREAT
        knots_t += [t_stop, t_stop + 0.3, t_back]
        knots_x += [x_stop, x_stop, START]
        t = t_back
    t += 0.3
    knots_t.append(t)
    knots_x.append(START)
    knots_t, knots_x = np.array(knots_t), np.array(knots_x)
    joint_t = np.arange(0.0, t, 1.0 / JOINT_HZ)
    finger = np.interp(joint_t, knots_t, knots_x)
    wrist = 0.1 * np.sin(0.5 * joint_t)  # the wrist moves too (another joint, another value)
    force_t = phase + np.arange(0.0, t - phase, dt)
    fx = np.interp(force_t, knots_t, knots_x)
    which = np.searchsorted(np.array(owner_t), force_t, side="right") - 1
    f = np.array([force(objects[w], x - CONTACT) for w, x in zip(which, fx)])
    f = f + rng.normal(0.0, sigma, f.shape)
    return (joint_t, finger, wrist, force_t, f), np.array(at_f0)


def write_bag(path, series, rng):
    """The series as a robot's rosbag2 (sqlite3): receive stamps with latency and jitter."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    T = store.types
    joint_t, finger, wrist, force_t, f = series
    t0 = 1_700_000_000.0
    # receive time = sampled time + latency + jitter, per topic (unaligned clocks)
    jr = joint_t + 0.0004 + rng.uniform(0.0, 0.0002, joint_t.shape)
    fr = force_t + 0.0011 + rng.uniform(0.0, 0.0004, force_t.shape)

    def ns(s):
        return int(round((t0 + s) * 1e9))

    def header(s):
        n = ns(s)
        return T["std_msgs/msg/Header"](
            stamp=T["builtin_interfaces/msg/Time"](sec=n // 10**9, nanosec=n % 10**9),
            frame_id="",
        )

    events = [(ns(r), 0, i) for i, r in enumerate(jr)] + [(ns(r), 1, i) for i, r in enumerate(fr)]
    events.sort()
    js, ws = "sensor_msgs/msg/JointState", "geometry_msgs/msg/WrenchStamped"
    zero = T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
    with Writer(path, version=9, storage_plugin=StoragePlugin.SQLITE3) as w:
        cj = w.add_connection("/joint_states", js, typestore=store)
        cf = w.add_connection("/wrench", ws, typestore=store)
        for stamp, kind, i in events:
            if kind == 0:
                msg = T[js](
                    header=header(joint_t[i]),
                    name=["wrist", "finger_joint"],
                    position=np.array([wrist[i], finger[i]]),
                    velocity=np.zeros(0),
                    effort=np.zeros(0),
                )
                w.write(cj, stamp, store.serialize_cdr(msg, js))
            else:
                wrench = T["geometry_msgs/msg/Wrench"](
                    force=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=float(f[i])), torque=zero
                )
                msg = T[ws](header=header(force_t[i]), wrench=wrench)
                w.write(cf, stamp, store.serialize_cdr(msg, ws))


def write_bags(
    out: str,
    seed: int,
    sigma: float = 0.02,
    top: float = 10.0,
    new: int = 8,
    again=None,
    stiff: int = 0,
):
    """``out/train_bag``, ``out/session_bag``; returns the truth: per session press its law and
    contact point, and the training laws.  ``again``: a seed for ``out/again_bag`` too, the
    session's objects pressed once more (other noise, other clock jitter).  ``stiff``: that many
    stiff objects (:func:`stiff_laws`, drawn apart: the others stay those of ``stiff=0``) after
    the training objects and after the new ones."""
    rng = np.random.default_rng(seed)
    train = laws(rng, 8)
    fresh = laws(rng, new)
    if stiff:
        more = stiff_laws(np.random.default_rng([seed, 7]), 2 * stiff)
        train, fresh = train + more[:stiff], fresh + more[stiff:]
    s_train, f0_train = session(train, rng, sigma, top)
    s_sess, f0_sess = session(train + fresh, rng, sigma, top)
    write_bag(os.path.join(out, "train_bag"), s_train, rng)
    write_bag(os.path.join(out, "session_bag"), s_sess, rng)
    if again is not None:
        rng2 = np.random.default_rng(again)
        write_bag(os.path.join(out, "again_bag"), session(train + fresh, rng2, sigma, top)[0], rng2)
    return {"train": train, "session": train + fresh, "f0_train": f0_train, "f0_session": f0_sess}


def run(argv):
    """``stiffjax ARGV`` in this process: (exit status, stdout, stderr)."""
    from stiffjax import cli

    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        rc = cli.main([str(a) for a in argv])
    return rc, out.getvalue(), err.getvalue()


def coverage(rows, want) -> dict:
    """How often each row's |Δθ_T - law| is within 2 of its ``dtheta_std`` (and within 1)."""
    got = np.array([float(r["dtheta"]) for r in rows])
    std = np.array([float(r["dtheta_std"]) for r in rows])
    ratio = np.abs(got - want) / std
    return {
        "rows": len(rows),
        "within_1_std": float(np.mean(ratio <= 1.0)),
        "within_2_std": float(np.mean(ratio <= 2.0)),
        "worst_error_over_std": float(np.max(ratio)),
        "median_std_percent": float(np.median(std / want * 100.0)),
    }


def study(out: str, seed: int, sigma: float = 0.02, new: int = 8, stiff: int = 0) -> dict:
    """The bags of ``seed`` through the commands; the figures of one seed."""
    os.makedirs(out, exist_ok=True)
    truth = write_bags(out, seed, sigma, new=new, stiff=stiff)
    m = os.path.join(out, "map.npz")
    train_bag, sess_bag = os.path.join(out, "train_bag"), os.path.join(out, "session_bag")
    learn = [
        *["learn", train_bag, "--out", m, "--joint-topic", "/joint_states"],
        *["--joint", "finger_joint", "--force-topic", "/wrench", "--axis", "z"],
        *["--contact-force", F0, "--noise", sigma],
    ]
    rc, text, err = run([*learn, "--json"])
    assert rc == 0, err
    info = json.loads(text)
    refused = {"learn": len(info["skipped"])}
    u = info["suggested_umbral_percent"]
    theta0 = np.array([c["theta0"] for c in info["contacts"]])
    dT_train = np.array([deformation(law, TARGET) - deformation(law, F0) for law in truth["train"]])
    contact_err = (theta0 - truth["f0_train"]) / dT_train * 100.0
    # estimate at the suggested U: every session press, sampled at 3 force levels
    rc, text, err = run(["estimate", m, sess_bag, "--force", TARGET, "--umbral", u, "--json"])
    assert rc == 0, err
    est = json.loads(text)
    refused["estimate"] = sum(1 for r in est if r.get("refused"))
    want = np.array([deformation(law, TARGET) - deformation(law, F0) for law in truth["session"]])
    n_train = len(truth["train"])
    got = np.array([r["dtheta"] for r in est])
    est_err = np.abs(got - want) / want * 100.0
    novel_repressed = int(sum(r["novel"] for r in est[:n_train]))
    # novel objects under each DP (--dp), at U = 10 % and at the suggested U: [re-pressed, new]
    novel_by_dp = {}
    for dp in ("eq3", "noise-aware"):
        for umbral in (10.0, u):
            if dp == "eq3" and umbral == u:
                rows = est
            else:
                argv = ["estimate", m, sess_bag, "--force", TARGET, "--umbral", umbral]
                rc, text, err = run([*argv, "--dp", dp, "--json"])
                assert rc == 0, err
                rows = json.loads(text)
            key = f"{dp} U={umbral:g}"
            novel_by_dp[key] = [
                sum(r["novel"] for r in rows[:n_train]),
                sum(r["novel"] for r in rows[n_train:]),
            ]
    # stream at U = 0 (every press learned: its own column) and at the suggested U
    sc = os.path.join(out, "stream.csv")
    rc, _, err = run(
        ["stream", m, sess_bag, "--force", TARGET, "--umbral", f"0,{u:g}", "--out", sc]
    )
    assert rc == 0, err
    rows = list(csv.DictReader(open(sc)))
    refused["stream"] = sum(1 for r in rows if r["learn_refused"].startswith("press refused"))
    u0 = [r for r in rows if float(r["umbral"]) == 0.0]
    s_err = np.abs(np.array([float(r["dtheta"]) for r in u0]) - want) / want * 100.0
    not_learned_u0 = [r["object"] for r in u0 if r["learned"] != "true"]
    at_u = [r for r in rows if float(r["umbral"]) == u]
    # add the session's presses (grown map beside the map), then re-read them at U
    grown = os.path.join(out, "grown.npz")
    rc, text, err = run(["add", m, sess_bag, "--out-map", grown, "--json"])
    assert rc == 0, err
    added = json.loads(text)
    refused["add"] = len(added["skipped"])
    return {
        "seed": seed,
        "sigma": sigma,
        "suggested_umbral_percent": u,
        "dp_noise_floor_percent": info["dp_noise_floor_percent"],
        "refused": refused,
        "presses": {"train": len(info["objects"]), "session": len(est)},
        "contact_error_percent_of_dtheta_T": {
            "mean": float(np.mean(contact_err)),
            "max_abs": float(np.max(np.abs(contact_err))),
        },
        "stream_u0_error_percent": {
            "median": float(np.median(s_err)),
            "max": float(np.max(s_err)),
        },
        "stream_u0_not_learned": not_learned_u0,
        "estimate_repressed_error_percent": {
            "median": float(np.median(est_err[:n_train])),
            "max": float(np.max(est_err[:n_train])),
        },
        "estimate_new_error_percent": {
            "median": float(np.median(est_err[n_train:])),
            "max": float(np.max(est_err[n_train:])),
        },
        "repressed_novel_at_suggested_u": novel_repressed,
        "novel_repressed_new_by_dp": novel_by_dp,
        "stream_at_u_learned": int(sum(r["learned"] == "true" for r in at_u)),
        "dtheta_std_coverage": {
            "estimate": coverage(est, want),
            "stream_u0": coverage(u0, want),
            "stiff_estimate": coverage(
                [r for r, law in zip(est, truth["session"]) if law[0] == "stiff"],
                np.array([w for w, law in zip(want, truth["session"]) if law[0] == "stiff"]),
            )
            if stiff
            else None,
        },
        "added": len(added["added"]),
        "extended": len(added["extended"]),
    }


def pooled(parts: list[dict]) -> dict:
    """Coverage figures of several seeds, pooled over their rows."""
    n = np.array([c["rows"] for c in parts], float)
    return {
        "rows": int(n.sum()),
        "within_1_std": float(np.sum(n * [c["within_1_std"] for c in parts]) / n.sum()),
        "within_2_std": float(np.sum(n * [c["within_2_std"] for c in parts]) / n.sum()),
        "worst_error_over_std": max(c["worst_error_over_std"] for c in parts),
        "median_std_percent_worst_seed": max(c["median_std_percent"] for c in parts),
    }


def seeds(text: str) -> list[int]:
    if "-" in text:
        a, b = text.split("-")
        return list(range(int(a), int(b) + 1))
    return [int(s) for s in text.split(",")]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--seeds", default=None, help="several: 0-5 or 0,3,7 (overrides --seed)")
    p.add_argument("--sigma", type=float, default=0.02, help="force noise std [N]")
    p.add_argument(
        "--stiff",
        type=int,
        default=0,
        help="stiff objects (F = k d + c d^3, 10 N at 0.03-0.06 mm) added to each bag",
    )
    p.add_argument("--new", type=int, default=8, help="new objects in the session")
    p.add_argument("--out", default="results/robot_bag")
    args = p.parse_args(argv)
    results = []
    for s in seeds(args.seeds) if args.seeds else [args.seed]:
        r = study(os.path.join(args.out, f"seed{s}"), s, args.sigma, args.new, args.stiff)
        results.append(r)
        print(json.dumps(r))
        sys.stdout.flush()
    if len(results) > 1:
        s_med = [r["stream_u0_error_percent"]["median"] for r in results]
        s_max = [r["stream_u0_error_percent"]["max"] for r in results]
        print(
            json.dumps(
                {
                    "seeds": len(results),
                    "refused_total": sum(sum(r["refused"].values()) for r in results),
                    "stream_u0_median_error_percent_worst_seed": max(s_med),
                    "stream_u0_max_error_percent_worst_seed": max(s_max),
                    "repressed_novel_at_suggested_u_total": sum(
                        r["repressed_novel_at_suggested_u"] for r in results
                    ),
                    "suggested_umbral_percent": [r["suggested_umbral_percent"] for r in results],
                    "dtheta_std_coverage": {
                        key: pooled([r["dtheta_std_coverage"][key] for r in results])
                        for key in ("estimate", "stream_u0", "stiff_estimate")
                        if results[0]["dtheta_std_coverage"][key]
                    },
                }
            )
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())

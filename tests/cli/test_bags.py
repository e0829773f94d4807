"""ROS 2 bags written with rosbags' own writer, read back through the commands.

The reference is the documented contact rule written out plainly (a loop
over the readings, in the test), its presses handed to the CSV path: a bag
and the CSV of the same presses must give the same map and estimates.
"""

import csv
import io
import json
import shutil
from types import SimpleNamespace

import jax
import numpy as np
import pytest

import stiffjax as sj
from stiffjax import cli, laws
from stiffjax.cli import bags

from .files import press_series

pytest.importorskip("rosbags")

F0 = 0.05  # --contact-force
POINTS = "60"  # one resampling length for every learn here: one compile of each map op


def reference_cut(jt, jp, ft, f, f0, noise, stem):
    """The presses of a bag by the rule in ``stiffjax --help-csv``, one reading at a time.

    A contact starts at a reading above f0 after one at or below it and ends
    at a reading at or below f0 - 4 noise; its first contact is the crossing
    (interpolated); the press is its readings up to the joint's deepest point
    (the direction it moved by the force peak), as (label, [(dF, dtheta)])
    with ΔF = F - f0 and Δθ from the crossing.
    """
    t0 = jt[0]
    tj, tf = (jt - t0).astype(float), (ft - t0).astype(float)
    th = np.interp(tf, tj, jp)
    contacts, inside, start = [], f[0] > f0, None
    for i in range(1, len(f)):
        if not inside and f[i] > f0:
            inside, start = True, i
        elif inside and f[i] <= f0 - 4 * noise:
            inside = False
            if start is not None:
                contacts.append((start, i))
    if inside and start is not None:
        contacts.append((start, len(f)))
    out = []
    for k, e in contacts:
        w = (f0 - f[k - 1]) / (f[k] - f[k - 1])
        tc = tf[k - 1] + w * (tf[k] - tf[k - 1])
        th0 = np.interp(tc, tj, jp)
        d = th[k:e] - th0
        peak = int(np.argmax(f[k:e]))
        if d[peak] < 0:
            d = -d
        deepest = max(range(len(d)), key=lambda i: (d[i], -i))  # first at the maximum
        label = f"{stem}@{(tc + t0) / 1e9:.3f}"
        out.append((label, list(zip(f[k : k + deepest + 1] - f0, d[: deepest + 1]))))
    return out


def write_presses_csv(path, presses):
    lines = ["object,dF,dtheta"]
    for label, pts in presses:
        lines += [f"{label},{float(a)!r},{float(b)!r}" for a, b in pts]
    path.write_text("\n".join(lines) + "\n")


@pytest.fixture(scope="module")
def training():
    objs = laws.training_objects(6)
    return objs, press_series(objs)


VARIANTS = [
    # storage, force message type, --axis, joint direction
    ("sqlite3", bags.WRENCH_STAMPED, "z", 1.0),
    ("mcap", bags.FLOAT64, None, 1.0),
    ("mcap", bags.WRENCH_STAMPED, "-z", -1.0),
]


@pytest.mark.parametrize("storage, ftype, axis, sign", VARIANTS)
def test_bag_learns_the_map_its_presses_give_as_csv(
    tmp_path, capsys, training, storage, ftype, axis, sign
):
    objs, (jt, jp, ft, f, contact) = training
    bag = tmp_path / "run"
    write_f = -f if axis == "-z" else f  # the sensor reads the pressing force as -z
    bags.write_bag(
        bag,
        jt,
        sign * jp,
        ft,
        write_f,
        joint="finger",
        force_type=ftype,
        storage=storage,
        axis="z",
    )
    flags = ["--contact-force", str(F0), "--points", POINTS] + ([f"--axis={axis}"] if axis else [])
    capsys.readouterr()
    assert cli.main(["learn", str(bag), "--out", str(tmp_path / "bag.npz"), *flags, "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    ref = reference_cut(jt, sign * jp, ft, f, F0, 0.0, "run")
    assert info["objects"] == [label for label, _ in ref] and len(ref) == 6
    write_presses_csv(tmp_path / "presses.csv", ref)
    assert (
        cli.main(
            [
                "learn",
                str(tmp_path / "presses.csv"),
                "--out",
                str(tmp_path / "csv.npz"),
                "--points",
                POINTS,
            ]
        )
        == 0
    )
    got, want = sj.load_map(tmp_path / "bag.npz"), sj.load_map(tmp_path / "csv.npz")
    np.testing.assert_allclose(np.asarray(got.z), np.asarray(want.z), rtol=1e-6, atol=1e-7)
    assert sj.load_map_labels(tmp_path / "bag.npz") == info["objects"]
    # and the columns are the objects' own laws: Δθ(ΔF) = δ(ΔF + F0) - δ(F0)
    rows = np.asarray(got.row_dF)
    law = jax.jit(jax.vmap(lambda o: laws.displacement(o, rows + F0) - laws.displacement(o, F0)))(
        objs
    )
    np.testing.assert_allclose(np.asarray(got.z)[:, :6], np.asarray(law).T, rtol=2e-2, atol=2e-3)


def test_noisy_bag_reads_the_laws_with_the_ramps_contact_point(tmp_path, training, capsys):
    objs, (jt, jp, ft, f, contact) = training
    sigma = 0.01
    noisy = f + np.random.default_rng(3).normal(0.0, sigma, f.shape)
    bags.write_bag(tmp_path / "noisy", jt, jp, ft, noisy, storage="sqlite3")
    f0 = 0.1
    base = ["--contact-force", str(f0), "--points", POINTS]
    out = tmp_path / "bag.npz"
    assert cli.main(["learn", str(tmp_path / "noisy"), "--out", str(out), *base, "--strict"]) == 2
    assert "pass --noise SIGMA" in capsys.readouterr().err
    argv = ["learn", str(tmp_path / "noisy"), "--out", str(out), *base]
    assert cli.main([*argv, "--noise", "0.03"]) == 2
    assert "within 4 sigma = 0.12" in capsys.readouterr().err and not out.exists()
    assert cli.main([*argv, "--noise", str(sigma), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["skipped"] == [] and len(info["objects"]) == 6
    # the contact point: where each law reads F0, within the fit's reported standard error
    at_f0 = contact + np.asarray(jax.jit(laws.displacement)(objs, np.full(6, f0)))
    got = np.array([c["theta0"] for c in info["contacts"]])
    std = np.array([c["theta0_std"] for c in info["contacts"]])
    assert np.all(np.abs(got - at_f0) < 4 * std + 1e-3) and np.all(std > 0)
    # the columns are the laws to within the noise: each cell Z (a Δθ from the contact where the
    # law reads F0) read back through the law gives its row's ΔF within 3 sigma
    tmap = sj.load_map(out)
    z = np.asarray(tmap.z)[:, :6]
    start = np.asarray(jax.jit(laws.displacement)(objs, np.full(6, f0)))
    force = jax.jit(jax.vmap(laws.force, in_axes=(0, 1), out_axes=1))(objs, z + start)
    np.testing.assert_allclose(
        np.asarray(force) - f0, np.asarray(tmap.row_dF)[:, None] + 0 * z, rtol=1e-2, atol=3 * sigma
    )
    # the map remembers how it was read: later commands take F0 and sigma from it
    assert sj.load_map_labels(out) == info["objects"]
    assert cli.main(["info", str(out), "--json"]) == 0
    prov = json.loads(capsys.readouterr().out)["provenance"]
    assert prov["noise"] == sigma and prov["contact_force"] == f0 and prov["axis"] == "z"


@pytest.fixture(scope="module")
def novel_bag(tmp_path_factory):
    """A second session: five drawn objects pressed through, in an MCAP bag."""
    d = tmp_path_factory.mktemp("session")
    objs = jax.jit(laws.sample_objects, static_argnums=1)(jax.random.PRNGKey(11), 5)
    series = press_series(objs, t0=100.0e9)
    bags.write_bag(d / "session.mcap", *series[:4], storage="mcap")
    return d / "session.mcap", objs, series


def test_bag_estimate_samples_each_press_at_force_levels(learned, novel_bag, tmp_path, capsys):
    d, _ = learned
    bag, objs, (jt, jp, ft, f, _) = novel_bag
    capsys.readouterr()
    assert (
        cli.main(
            ["estimate", str(d / "map.npz"), str(bag), "--force", "6", "--contact-force", str(F0)]
        )
        == 0
    )
    rows = list(csv.DictReader(io.StringIO(capsys.readouterr().out)))
    # the reference: each press's first reading at or above dF = 0.5 x 10 x k/3, as a samples.csv
    levels = 0.5 * 10.0 * np.arange(1, 4) / 3
    lines = ["object,dF,dtheta"]
    for label, pts in reference_cut(jt, jp, ft, f, F0, 0.0, "session"):
        pts = np.array(pts)
        for lv in levels:
            i = int(np.argmax(pts[:, 0] >= lv))
            lines.append(f"{label},{float(pts[i, 0])!r},{float(pts[i, 1])!r}")
    (tmp_path / "s.csv").write_text("\n".join(lines) + "\n")
    assert (
        cli.main(
            [
                "estimate",
                str(d / "map.npz"),
                str(tmp_path / "s.csv"),
                "--force",
                "6",
                "--contact-force",
                str(F0),
            ]
        )
        == 0
    )
    want = list(csv.DictReader(io.StringIO(capsys.readouterr().out)))
    contact_cols = ("theta0", "theta0_std", "theta_T")
    assert [{k: v for k, v in r.items() if k not in contact_cols} for r in rows] == [
        {k: v for k, v in r.items() if k not in contact_cols} for r in want
    ]
    assert len(rows) == 5
    # a bag's press knows its contact: the joint's position where the law reads F0, and the
    # joint command theta_T = theta0 + dtheta_T
    at_f0 = novel_bag[2][4] + np.asarray(laws.displacement(objs, np.full(5, F0)))
    theta0 = np.array([float(r["theta0"]) for r in rows])
    np.testing.assert_allclose(theta0, at_f0, atol=2e-3)
    for r in rows:
        assert float(r["theta_T"]) == pytest.approx(float(r["theta0"]) + float(r["dtheta"]))
    # and the estimates are the objects' own displacements at F_T (novel ones less well)
    truth = np.asarray(laws.displacement(objs, np.full(5, 6.0)) - laws.displacement(objs, F0))
    est = np.array([float(r["dtheta"]) for r in rows])
    assert np.median(np.abs(est - truth) / truth) < 0.05


def test_bag_errors_name_the_topics_and_fix(tmp_path, training, capsys, learned):
    _, (jt, jp, ft, f, _) = training
    bag = tmp_path / "b"
    bags.write_bag(bag, jt[:300], jp[:300], ft[:700], f[:700], joint="elbow", force_topic="/ft")
    out = str(tmp_path / "m.npz")
    cases = [
        (
            ["--force-topic", "/wrench"],
            "no topic /wrench (--force-topic); the bag has /ft (geometry_msgs/msg/WrenchStamped), "
            "/joint_states (sensor_msgs/msg/JointState)",
        ),
        (
            ["--force-topic", "/joint_states"],
            "--force-topic /joint_states is a sensor_msgs/msg/JointState, not a "
            "geometry_msgs/msg/WrenchStamped or",
        ),
        (["--joint", "wrist"], "no position of joint 'wrist' (--joint); its joints are elbow"),
        (
            ["--contact-force", "50"],
            "no contact on /ft: its force never rises through --contact-force 50",
        ),
    ]
    for flags, match in cases:
        assert cli.main(["learn", str(bag), "--out", out, *flags]) == cli.EXIT_BAD_INPUT
        err = capsys.readouterr().err
        assert match in err and str(bag) in err and len(err.strip().splitlines()) == 1, err
    (tmp_path / "c.csv").write_text("object,dF,dtheta\nA,0,0\nA,1,1\nB,0,0\nB,1,2\n")
    assert cli.main(["learn", str(tmp_path / "c.csv"), "--out", out, "--joint", "elbow"]) == 2
    assert "--joint reads a ROS 2 bag, and" in capsys.readouterr().err
    (tmp_path / "old.bag").write_bytes(b"#ROSBAG V2.0\n")
    assert cli.main(["learn", str(tmp_path / "old.bag"), "--out", out]) == 2
    assert (
        "a ROS 1 bag; convert it to ROS 2 first: rosbags-convert --src" in capsys.readouterr().err
    )
    d, _ = learned
    assert (
        cli.main(["estimate", str(d / "map.npz"), str(bag), "--force", "6", "--samples", "1"]) == 2
    )
    assert "--samples must be >= 2" in capsys.readouterr().err


def test_bag_add_and_stream_learn_the_same_columns(learned, novel_bag, tmp_path, capsys):
    d, _ = learned
    bag = novel_bag[0]
    f0 = ["--contact-force", str(F0)]
    added, streamed = tmp_path / "added.npz", tmp_path / "streamed.npz"
    assert cli.main(["add", str(d / "map.npz"), str(bag), *f0, "--out-map", str(added)]) == 0
    capsys.readouterr()
    argv = ["stream", str(d / "map.npz"), str(bag), *f0, "--force", "6", "--umbral", "0"]
    assert cli.main([*argv, "--out-map", str(streamed), "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert all(r["learned"] and r["pressed"] for r in rows) and len(rows) == 5
    a, s = sj.load_map(added), sj.load_map(streamed)
    np.testing.assert_allclose(np.asarray(a.z), np.asarray(s.z), rtol=1e-6, atol=1e-7)
    assert sj.load_map_labels(added) == sj.load_map_labels(streamed)
    assert sj.load_map_labels(added)[6:] == [r["object"] for r in rows]
    # a learned object's estimate is read from its own column: its measured press at F_T
    for r in rows:
        assert r["dtheta"] == pytest.approx(r["measured_dtheta"], rel=2e-3)
    # adding the same bag again is refused: its presses are columns already (each skipped)
    assert cli.main(["add", str(added), str(bag), *f0]) == 2
    err = capsys.readouterr().err
    assert "'session@" in err and ": already column 6 of" in err and "no press to add" in err


def test_a_bag_read_again_is_read_from_its_files(training, tmp_path):
    """The series of a bag read twice in one process is the first read's only while its files
    are unchanged: a bag written anew at the same path is decoded again."""
    jt, jp, ft, f, _ = training[1]
    bag = tmp_path / "one.mcap"
    flags = SimpleNamespace(joint_topic=None, joint=None, force_topic=None, axis=None)
    bags.write_bag(bag, jt[:400], jp[:400], ft[:900], f[:900], storage="mcap")
    first = bags.read_series(str(bag), flags)
    assert bags.read_series(str(bag), flags) is first and not first.force.flags.writeable
    shutil.rmtree(bag)
    bags.write_bag(bag, jt[:400], jp[:400], ft[:900], 2.0 * f[:900], storage="mcap")
    again = bags.read_series(str(bag), flags)
    np.testing.assert_array_equal(again.force, 2.0 * first.force)
    np.testing.assert_array_equal(again.t, first.t)

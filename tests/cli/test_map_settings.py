"""The reading settings a map holds (F0, σ, joint, topics, axis, units) are the default of every
later command, whatever other flags are given; a flag that conflicts is refused in one line.

The map: a robot's noisy bag (examples/robot_bag_study.py: σ = 0.02 N, F0 = 0.2 N, joint
``finger_joint`` second in every JointState), learned with every reading flag given.  The
reference for an accepted flag is the same command with no reading flag at all (the map's
settings), and the target ΔF_T = F_T - F0 = 5 - 0.2 = 4.8 N.
"""

import json

import numpy as np
import pytest

import stiffjax as sj
from stiffjax import cli

from .test_docs import study

pytest.importorskip("rosbags")

SIGMA, F0, FORCE = 0.02, 0.2, 5.0
LEARNED = {
    "--joint-topic": "/joint_states",
    "--joint": "finger_joint",
    "--force-topic": "/wrench",
    "--axis": "z",
    "--contact-force": "0.2",
    "--noise": "0.02",
    "--force-unit": "N",
    "--dtheta-unit": "mm",
}


@pytest.fixture(scope="module")
def robot(tmp_path_factory):
    d = tmp_path_factory.mktemp("settings")
    mod = study()
    rng = np.random.default_rng(5)
    train, new = mod.laws(rng, 4), mod.laws(rng, 2)
    mod.write_bag(str(d / "train_bag"), mod.session(train, rng, SIGMA, 10.0)[0], rng)
    mod.write_bag(str(d / "session_bag"), mod.session(new, rng, SIGMA, 10.0)[0], rng)
    flags = [x for kv in LEARNED.items() for x in kv]
    argv = ["learn", str(d / "train_bag"), "--out", str(d / "map.npz"), *flags]
    assert cli.main(argv) == 0
    return d


def command(d, name, flags, out):
    m, bag = str(d / "map.npz"), str(d / "session_bag")
    if name == "add":
        return ["add", m, bag, "--out-map", str(out), "--json", *flags]
    return [name, m, bag, "--force", str(FORCE), "--umbral", "0", "--json", *flags]


def result(name, out_text, out_map):
    """What the command made: its records (estimate, stream) or the grown map's columns."""
    if name == "add":
        return np.asarray(sj.load_map(out_map).z)
    return json.loads(out_text)


AGREE = [
    ["--noise", "0.02"],
    ["--contact-force", "0.2"],
    ["--noise", "0.02", "--contact-force", "0.2"],
    ["--noise", "0.020", "--joint", "finger_joint", "--axis", "z"],
    ["--joint-topic", "/joint_states", "--force-topic", "/wrench", "--noise", "0.02"],
    ["--force-unit", "N", "--dtheta-unit", "mm", "--noise", "0.02"],
    ["--samples", "3", "--noise", "0.02"],
]


@pytest.mark.parametrize("name", ["estimate", "stream", "add"])
@pytest.mark.parametrize("flags", AGREE, ids=[" ".join(f) for f in AGREE])
def test_flags_that_agree_with_the_map_read_as_the_map(robot, tmp_path, capsys, name, flags):
    if name == "add" and "--samples" in flags:
        flags = flags[2:]  # (add reads full presses: no samples)
    capsys.readouterr()
    assert cli.main(command(robot, name, [], tmp_path / "plain.npz")) == 0
    plain = result(name, capsys.readouterr().out, tmp_path / "plain.npz")
    rc = cli.main(command(robot, name, flags, tmp_path / "flags.npz"))
    io = capsys.readouterr()
    assert rc == 0, io.err
    got = result(name, io.out, tmp_path / "flags.npz")
    if name == "add":
        np.testing.assert_array_equal(got, plain)
        assert int(sj.load_map(tmp_path / "flags.npz").size) == 6
    else:
        assert got == plain and len(got) == 2
        # the target is measured from the map's F0: 5 - 0.2
        assert all(r["target_dF"] == pytest.approx(FORCE - F0) for r in got)


CONFLICT = [
    (["--noise", "0.03"], "--noise 0.03", "--noise 0.02"),
    (["--noise", "0.01", "--contact-force", "0.2"], "--noise 0.01", "--noise 0.02"),
    (["--contact-force", "0.3"], "--contact-force 0.3", "--contact-force 0.2"),
    (["--contact-force", "0.05", "--noise", "0.02"], "--contact-force 0.05", "--contact-force 0.2"),
    (["--joint", "wrist", "--noise", "0.02"], "--joint wrist", "--joint finger_joint"),
    (["--axis=-z"], "--axis -z", "--axis z"),
    (["--force-topic", "/ft", "--noise", "0.02"], "--force-topic /ft", "--force-topic /wrench"),
    (["--joint-topic", "/js"], "--joint-topic /js", "--joint-topic /joint_states"),
    (["--force-unit", "kN"], "--force-unit kN", "--force-unit N"),
    (["--dtheta-unit", "rad", "--noise", "0.02"], "--dtheta-unit rad", "--dtheta-unit mm"),
]


@pytest.mark.parametrize("name", ["estimate", "stream", "add"])
@pytest.mark.parametrize("flags, given, learned", CONFLICT, ids=[" ".join(c[0]) for c in CONFLICT])
def test_a_flag_that_conflicts_with_the_map_is_refused_naming_both(
    robot, tmp_path, capsys, name, flags, given, learned
):
    capsys.readouterr()
    assert cli.main(command(robot, name, flags, tmp_path / "out.npz")) == 2
    io = capsys.readouterr()
    m = str(robot / "map.npz")
    assert f"{given} conflicts with {m}, learned with {learned}:" in io.err, io.err
    assert len(io.err.strip().splitlines()) == 1 and io.out == ""
    assert not (tmp_path / "out.npz").exists()

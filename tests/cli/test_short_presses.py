"""A press that cannot be learned as it stands is handled per press: ``add`` learns the presses
it can (one stopping within 10 σ of the map's top extended to it by its own fit, flagged) and
skips the others with a warning and a line saying why; ``stream`` learns the same presses.

The bags: examples/robot_bag_study.py's robot at σ = 0.02 N, F0 = 0.2 N; four training objects
pressed until the sensor reads 10 N, a session of three new objects stopped by the force
controller at 9.9, 9.85 and 9.0 N.  The reference is each object's law.
"""

import json

import numpy as np
import pytest

import stiffjax as sj
from stiffjax import cli

from .test_docs import study

pytest.importorskip("rosbags")

SIGMA, F0 = 0.02, 0.2
TOPS = [9.9, 9.85, 9.0]


@pytest.fixture(scope="module")
def robot(tmp_path_factory):
    d = tmp_path_factory.mktemp("short")
    mod = study()
    rng = np.random.default_rng(2)
    train, new = mod.laws(rng, 4), mod.laws(rng, 3)
    mod.write_bag(str(d / "train_bag"), mod.session(train, rng, SIGMA, 10.0)[0], rng)
    mod.write_bag(str(d / "session_bag"), mod.session(new, rng, SIGMA, TOPS)[0], rng)
    argv = ["learn", str(d / "train_bag"), "--out", str(d / "map.npz"), "--joint", "finger_joint"]
    assert cli.main([*argv, "--contact-force", str(F0), "--noise", str(SIGMA)]) == 0
    return d, mod, new


def test_add_learns_the_presses_it_can_and_skips_the_rest(robot, tmp_path, capsys):
    d, mod, new = robot
    m, bag = str(d / "map.npz"), str(d / "session_bag")
    top = float(sj.load_map(m).row_dF[-1])
    assert abs(top - (10.0 - F0)) < 4 * SIGMA  # the lowest training top force, less F0
    capsys.readouterr()
    grown = tmp_path / "grown.npz"
    assert cli.main(["add", m, bag, "--out-map", str(grown), "--json"]) == 0
    io = capsys.readouterr()
    info = json.loads(io.out)
    assert len(info["added"]) == 2 and len(info["skipped"]) == 1 and info["size"] == 6
    # the two stopped near the top are learned extended, by less than 10 sigma
    assert [e["object"] for e in info["extended"]] == info["added"]
    assert all(0 < e["short_dF"] <= 10 * SIGMA for e in info["extended"])
    # the one stopped at 9 N (dF 8.8) is skipped, saying how short, in one warning line
    (skip,) = info["skipped"]
    assert (
        "its press stops at dF 8.8" in skip["reason"]
        and "short of the map's range" in skip["reason"]
    )
    assert io.err.count("press skipped; --strict stops instead") == 1
    # each learned column is its object's law from F0, also on the rows its press did not reach:
    # each cell Z (a Δθ from where the law reads F0) read back through the law gives its row's
    # ΔF within 3 sigma
    tmap = sj.load_map(grown)
    rows = np.asarray(tmap.row_dF)
    for k, law in enumerate(new[:2]):
        z = np.asarray(tmap.z)[:, 4 + k]
        force = mod.force(law, mod.deformation(law, F0) + z) - F0
        np.testing.assert_allclose(force, rows, rtol=1e-2, atol=3 * SIGMA)
    # --strict: the first press it cannot learn stops the command, nothing written
    assert cli.main(["add", m, bag, "--out-map", str(tmp_path / "s.npz"), "--strict"]) == 2
    err = capsys.readouterr().err
    assert "its press stops at dF 8.8" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "s.npz").exists()


def test_stream_learns_the_presses_add_learns(robot, tmp_path, capsys):
    d, _, _ = robot
    m, bag = str(d / "map.npz"), str(d / "session_bag")
    capsys.readouterr()
    assert cli.main(["add", m, bag, "--out-map", str(tmp_path / "added.npz"), "--json"]) == 0
    added = json.loads(capsys.readouterr().out)
    argv = ["stream", m, bag, "--force", "5", "--umbral", "0", "--json"]
    assert cli.main([*argv, "--out-map", str(tmp_path / "streamed.npz")]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["object"] for r in rows if r["learned"]] == added["added"]
    (far,) = [r for r in rows if not r["learned"]]
    assert far["pressed"] and far["learn_refused"] == added["skipped"][0]["reason"]
    assert far["extended_dF"] is None
    short = {e["object"]: e["short_dF"] for e in added["extended"]}
    assert {r["object"]: r["extended_dF"] for r in rows if r["learned"]} == pytest.approx(short)
    a, s = sj.load_map(tmp_path / "added.npz"), sj.load_map(tmp_path / "streamed.npz")
    np.testing.assert_allclose(np.asarray(a.z), np.asarray(s.z), rtol=1e-6, atol=1e-7)
    assert sj.load_map_labels(tmp_path / "added.npz") == sj.load_map_labels(
        tmp_path / "streamed.npz"
    )

"""``stiffjax add``: novel objects' presses become columns, press by press, in one atomic write."""

import json
import multiprocessing
import os
import re
import subprocess
import sys

import jax
import numpy as np
import pytest

import stiffjax as sj
from stiffjax import cli, laws

from .files import run_cli, write_curves


@pytest.fixture(scope="module")
def maps(tmp_path_factory):
    """A map of 6 training objects (capacity 9), and presses of 3 novel ones."""
    d = tmp_path_factory.mktemp("add")
    train = laws.training_objects(6)
    novel = jax.jit(laws.sample_objects, static_argnums=1)(jax.random.PRNGKey(3), 3)
    write_curves(d / "train.csv", train)
    write_curves(d / "novel.csv", novel)
    assert (
        cli.main(["learn", str(d / "train.csv"), "--out", str(d / "map.npz"), "--capacity", "9"])
        == 0
    )
    return d, train, novel


def relabel(src, dst, prefix):
    """Copy a presses file naming its objects PREFIX0, PREFIX1, ... instead of obj0, obj1, ..."""
    dst.write_text(re.sub(r"\nobj(\d)", rf"\n{prefix}\1", src.read_text()))


def test_add_appends_the_columns_learn_gives(maps, tmp_path, capsys):
    d, train, novel = maps
    relabel(d / "novel.csv", tmp_path / "novel.csv", "new")
    grown = tmp_path / "grown.npz"
    capsys.readouterr()
    argv = ["add", str(d / "map.npz"), str(tmp_path / "novel.csv"), "--out-map", str(grown)]
    assert cli.main([*argv, "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info == {
        "map": str(grown),
        "added": ["new0", "new1", "new2"],
        "size": 9,
        "capacity": 9,
        "free": 0,
        "extended": [],
        "skipped": [],
    }
    # the same presses learned with the training ones give the same columns
    both = tmp_path / "both.csv"
    both.write_text(
        (d / "train.csv").read_text()
        + "\n".join((tmp_path / "novel.csv").read_text().splitlines()[2:])
        + "\n"
    )
    assert (
        cli.main(["learn", str(both), "--out", str(tmp_path / "ref.npz"), "--capacity", "9"]) == 0
    )
    got, ref, old = (sj.load_map(p) for p in (grown, tmp_path / "ref.npz", d / "map.npz"))
    np.testing.assert_allclose(np.asarray(got.z), np.asarray(ref.z), rtol=1e-6, atol=1e-7)
    np.testing.assert_array_equal(np.asarray(got.active), np.asarray(ref.active))
    assert float(got.gap) == float(old.gap)  # U's unit stays the training set's
    assert sj.load_map_labels(grown) == [f"obj{k}" for k in range(6)] + ["new0", "new1", "new2"]
    capsys.readouterr()
    assert (
        cli.main(
            [
                "add",
                str(d / "map.npz"),
                str(tmp_path / "novel.csv"),
                "--out-map",
                str(tmp_path / "g2.npz"),
            ]
        )
        == 0
    )
    assert (
        capsys.readouterr().out
        == f"added 3 objects to {tmp_path / 'g2.npz'}: 9 columns, 0 of 9 columns free\n"
    )


def test_strict_refuses_a_press_it_cannot_learn_leaving_the_map_unchanged(maps, tmp_path, capsys):
    d, train, novel = maps
    m = tmp_path / "map.npz"
    m.write_bytes((d / "map.npz").read_bytes())
    before = m.read_bytes()
    write_curves(tmp_path / "short.csv", novel, stop={1: 7.0})
    relabel(tmp_path / "short.csv", tmp_path / "short.csv", "new")
    relabel(d / "novel.csv", tmp_path / "dup.csv", "new")
    (tmp_path / "dup.csv").write_text((tmp_path / "dup.csv").read_text().replace("new2,", "obj4,"))
    write_curves(tmp_path / "many.csv", laws.training_objects(4))
    relabel(tmp_path / "many.csv", tmp_path / "many.csv", "more")
    cases = [
        ("short.csv", "object 'new1': its press stops at dF", "short of the map's range 0..10"),
        ("dup.csv", "object 'obj4': already column 4 of", "rename it, or leave it out"),
        (
            "many.csv",
            "4 presses for 3 of 9 columns free in",
            "add at most 3, or learn the map again with a larger --capacity",
        ),
    ]
    for name, what, fix in cases:
        argv = ["add", str(m), str(tmp_path / name), "--strict"]
        assert cli.main(argv) == cli.EXIT_BAD_INPUT
        err = capsys.readouterr().err
        assert (
            what in err
            and fix in err
            and str(tmp_path / name) in err
            and len(err.strip().splitlines()) == 1
        ), err
        assert m.read_bytes() == before
    rows = [line.split(",") for line in (tmp_path / "short.csv").read_text().splitlines()[2:]]
    last = max(i for i, r in enumerate(rows) if r[0] == "new1") + 3  # its last row's line
    assert cli.main(["add", str(m), str(tmp_path / "short.csv"), "--strict"]) == 2
    assert f"row {last}: object 'new1'" in capsys.readouterr().err
    # more presses than room is refused without --strict too (the map's capacity, not a press)
    assert cli.main(["add", str(m), str(tmp_path / "many.csv")]) == 2
    assert m.read_bytes() == before


def test_a_press_it_cannot_learn_is_skipped_the_others_added(maps, tmp_path, capsys):
    """Without --strict: a short press and a label the map has are skipped, each with a warning
    and a line saying why; the other presses become the columns learn gives them."""
    d, train, novel = maps
    m = tmp_path / "map.npz"
    m.write_bytes((d / "map.npz").read_bytes())
    write_curves(tmp_path / "mixed.csv", novel, stop={1: 7.0})
    text = re.sub(r"\nobj(\d)", r"\nnew\1", (tmp_path / "mixed.csv").read_text())
    (tmp_path / "mixed.csv").write_text(text.replace("new2,", "obj4,"))
    capsys.readouterr()
    assert cli.main(["add", str(m), str(tmp_path / "mixed.csv"), "--json"]) == 0
    io = capsys.readouterr()
    info = json.loads(io.out)
    assert info["added"] == ["new0"] and info["size"] == 7
    top = max(float(r.split(",")[1]) for r in text.splitlines() if r.startswith("new1,"))
    assert [(s["label"], s["reason"].split(":")[0]) for s in info["skipped"]] == [
        ("new1", f"its press stops at dF {top:.4g}, {10 - top:.4g} short of the map's range 0..10"),
        ("obj4", "already column 4 of " + str(m)),
    ]
    warnings = io.err.strip().splitlines()
    assert len(warnings) == 2 and all(
        "(press skipped; --strict stops instead)" in w for w in warnings
    )
    # the added column is the one learning new0 with the training objects gives
    write_curves(
        tmp_path / "both.csv",
        jax.tree_util.tree_map(lambda a, b: np.concatenate([a, b[:1]]), train, novel),
    )
    assert cli.main(["learn", str(tmp_path / "both.csv"), "--out", str(tmp_path / "ref.npz")]) == 0
    got, ref = sj.load_map(m), sj.load_map(tmp_path / "ref.npz")
    np.testing.assert_allclose(
        np.asarray(got.z)[:, 6], np.asarray(ref.z)[:, 6], rtol=1e-6, atol=1e-7
    )


def test_interrupted_add_leaves_the_map_intact(maps, tmp_path, capsys, monkeypatch):
    d, _, _ = maps
    m = tmp_path / "map.npz"
    m.write_bytes((d / "map.npz").read_bytes())
    before = m.read_bytes()
    relabel(d / "novel.csv", tmp_path / "novel.csv", "new")

    # Ctrl-C while the new map is being written (its bytes in a temporary file, not renamed)
    def interrupted(src, dst):
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "replace", interrupted)
    with pytest.raises(KeyboardInterrupt):
        cli.main(["add", str(m), str(tmp_path / "novel.csv")])
    monkeypatch.undo()
    assert m.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".tmp-")] == []
    # the process killed outright while the new map is being written (after its bytes, before
    # the rename): the old map stays, whole
    code = (
        "import os, sys; from stiffjax.cli import main\n"
        "os.fsync = lambda fd: os._exit(9)\n"
        f"main(['add', {str(m)!r}, {str(tmp_path / 'novel.csv')!r}])\n"
    )
    env = {**os.environ, "JAX_PLATFORMS": "cpu"}
    assert subprocess.run([sys.executable, "-c", code], env=env).returncode == 9
    assert m.read_bytes() == before and sj.load_map_labels(m) == [f"obj{k}" for k in range(6)]
    # the killed write left its temporary file beside the map ...
    (left,) = [p for p in tmp_path.iterdir() if p.name.startswith(".tmp-")]
    assert left.name.endswith("map.npz") and left.stat().st_size > 0
    assert cli.main(["add", str(m), str(tmp_path / "novel.csv")]) == 0  # and it then adds
    assert int(sj.load_map(m).size) == 9
    # ... which the next writer removed under the map's lock
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".tmp-")] == []


def test_concurrent_adds_lose_no_object(learned, tmp_path):
    """Eight `stiffjax add` processes on one map at once, each with another object: the map
    ends with all eight (each add reads the map under its lock and writes before letting go),
    each column its own object's (as added one after another)."""
    d, _ = learned  # 6 columns of 64
    m, one = tmp_path / "map.npz", tmp_path / "one.npz"
    m.write_bytes((d / "map.npz").read_bytes())
    one.write_bytes(m.read_bytes())
    drawn = jax.jit(laws.sample_objects, static_argnums=1)(jax.random.PRNGKey(21), 8)
    write_curves(tmp_path / "all.csv", drawn)
    lines = (tmp_path / "all.csv").read_text().splitlines()[2:]
    for k in range(8):
        rows = [line.replace(f"obj{k},", f"c{k},") for line in lines if line.startswith(f"obj{k},")]
        (tmp_path / f"c{k}.csv").write_text("object,dF,dtheta\n" + "\n".join(rows) + "\n")
        assert cli.main(["add", str(one), str(tmp_path / f"c{k}.csv")]) == 0  # one after another
    # separate processes forked from one that imported stiffjax (and ran nothing), with the
    # suite's compilation cache: the eight adds start together, not one import apart
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(["tests.cli.files"])
    procs = [
        ctx.Process(target=run_cli, args=(["add", str(m), str(tmp_path / f"c{k}.csv")],))
        for k in range(8)
    ]
    for p in procs:
        p.start()
    for p in procs:
        p.join(300)
    assert [p.exitcode for p in procs] == [0] * 8
    labels = sj.load_map_labels(m)
    assert sorted(labels[6:]) == [f"c{k}" for k in range(8)] and int(sj.load_map(m).size) == 14
    z, ref = np.asarray(sj.load_map(m).z), np.asarray(sj.load_map(one).z)
    for j, label in enumerate(labels):
        np.testing.assert_array_equal(z[:, j], ref[:, sj.load_map_labels(one).index(label)])

"""Outputs that cannot be written: one line naming the flag and the path, exit 2, no traceback."""

import re

import pytest

from stiffjax import cli

from .files import write_curves


@pytest.fixture(scope="module")
def files(learned, tmp_path_factory):
    d, objs = learned
    t = tmp_path_factory.mktemp("errors")
    (t / "a_file").write_text("not a folder\n")
    (t / "a_dir").mkdir()
    write_curves(t / "presses.csv", objs)
    text = (t / "presses.csv").read_text()
    (t / "presses.csv").write_text(re.sub(r"(?m)^obj(\d)", r"x\1", text))  # labels the map lacks
    (t / "s.csv").write_text("dF,dtheta\n1,0.9\n2,1.5\n3,2\n")
    (t / "log.csv").write_text(
        "object,kind,dF,dtheta\na,sample,1,0.9\na,sample,2,1.5\na,sample,3,2\n"
    )
    return d, t


CASES = [
    (["learn", "{d}/curves.csv", "--out", "{t}/a_file/map.npz"], "--out {t}/a_file/map.npz"),
    (["learn", "{d}/curves.csv", "--out", "{t}/a_dir"], "--out {t}/a_dir: cannot write"),
    (
        ["add", "{d}/map.npz", "{t}/presses.csv", "--out-map", "{t}/a_file/m.npz"],
        "--out-map {t}/a_file/m.npz",
    ),
    (
        ["estimate", "{d}/map.npz", "{t}/s.csv", "--force", "5", "--out", "{t}/a_dir"],
        "--out {t}/a_dir: cannot write",
    ),
    (
        ["stream", "{d}/map.npz", "{t}/log.csv", "--force", "5", "--fig6", "{t}/a_file"],
        "--fig6 {t}/a_file/fig6.csv: cannot write",
    ),
]


@pytest.mark.parametrize("argv, match", CASES, ids=[c[0][0] + str(i) for i, c in enumerate(CASES)])
def test_unwritable_outputs_are_one_line(files, capsys, argv, match):
    d, t = files
    capsys.readouterr()
    assert cli.main([a.format(d=d, t=t) for a in argv]) == cli.EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert match.format(d=d, t=t) in err and len(err.strip().splitlines()) == 1, err
    assert (d / "map.npz").exists()

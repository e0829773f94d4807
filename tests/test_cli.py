"""The `stiffjax` console script on real-looking CSV logs."""

import json

import jax
import numpy as np
import pytest

import stiffjax as sj
from stiffjax import cli, laws


def _write_curves(path, objs, points=20):
    cdF, cdt = laws.learning_curves(objs, 10.0, points)
    lines = ["# training presses", "object,dF,dtheta"]
    for k in range(cdF.shape[0]):
        lines += [f"obj{k},{f:.6f},{d:.6f}" for f, d in zip(np.asarray(cdF[k]), np.asarray(cdt[k]))]
    path.write_text("\n".join(lines) + "\n")


@pytest.fixture(scope="module")
def learned(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    objs = laws.training_objects(6)
    _write_curves(d / "curves.csv", objs)
    assert cli.main(["learn", str(d / "curves.csv"), "--out", str(d / "map.npz")]) == 0
    return d, objs


def test_learn_then_estimate_json(learned, capsys):
    d, objs = learned
    one = jax.tree_util.tree_map(lambda x: x[2:3], objs)  # a training object: recovered
    sdF, sdt = laws.force_samples(one, sj.force_levels(10.0, 3))
    (d / "s.csv").write_text("dF,dtheta\n" + "\n".join(f"{a},{b}" for a, b in zip(sdF[0], sdt[0])) + "\n")
    capsys.readouterr()
    assert cli.main(["estimate", str(d / "map.npz"), str(d / "s.csv"), "--force", "6.0", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    truth = float(laws.ground_truth(jax.tree_util.tree_map(lambda x: x[0], one), 6.0))
    assert res["column"] == 2 and not res["novel"] and res["status"] == "ok"
    assert abs(res["dtheta"] - truth) / truth < 5e-3


@pytest.mark.parametrize("content, match", [
    ("", "empty"),
    ("object,dF\nA,1\n", "missing column"),
    ("object,dF,dtheta\nA,1,x\nA,2,2\n", "row 2: column dtheta is 'x', not a number"),
    ("object,dF,dtheta\nA,1,1\nA,0.5,2\nB,1,1\nB,2,2\n", "row 3: object 'A': dF falls"),
    ("object,dF,dtheta\nA,1,1\nA,2,1\nB,1,1\nB,2,2\n", "dtheta 1.0 does not increase"),
    ("object,dF,dtheta\nA,1,1\nA,2,2\n", "needs >= 2 training objects"),
    ("object,dF,dtheta\nA,1,1\nB,1,1\nA,2,2\nB,2,2\n", "not together"),
])
def test_learn_bad_files(tmp_path, capsys, content, match):
    f = tmp_path / "bad.csv"
    f.write_text(content)
    out = tmp_path / "map.npz"
    assert cli.main(["learn", str(f), "--out", str(out)]) == cli.EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert match in err and str(f) in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_estimate_bad_inputs(learned, tmp_path, capsys):
    d, _ = learned
    (tmp_path / "s.csv").write_text("dF,dtheta\n1,1\n")
    assert cli.main(["estimate", str(d / "map.npz"), str(tmp_path / "s.csv"), "--force", "5"]) == 2
    assert "one sample" in capsys.readouterr().err
    (tmp_path / "s.csv").write_text("dF,dtheta\n1,1\n2,2\n")
    assert cli.main(["estimate", str(tmp_path / "nomap.npz"), str(tmp_path / "s.csv"), "--force", "5"]) == 2
    assert "no such map" in capsys.readouterr().err
    assert cli.main(["estimate", str(d / "map.npz"), str(tmp_path / "s.csv"), "--force", "50"]) == 2
    assert "above the learned range" in capsys.readouterr().err

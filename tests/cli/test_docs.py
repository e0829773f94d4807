"""Every ``stiffjax`` command of docs/cli.md and of the README's "From your robot's bag to a map"
runs as written, on files this test writes: CSV presses, samples and logs, and a robot's bags
(examples/robot_bag_study.py: two joints, unaligned jittered clocks, σ = 0.02 N, a force
controller).  On the bags the figures are checked against the known laws.
"""

import csv
import importlib.util
import io
import re
import shlex
from pathlib import Path

import jax
import numpy as np
import pytest

from stiffjax import cli, laws

from .files import write_curves, write_stream_log

ROOT = Path(__file__).resolve().parents[2]


def commands(text: str) -> list[str]:
    """The ``stiffjax ...`` lines of a markdown text's bash blocks (continuations joined,
    comments dropped)."""
    out = []
    for block in re.findall(r"```bash\n(.*?)```", text, re.S):
        for line in block.replace("\\\n", " ").splitlines():
            line = line.split("  #")[0].strip()
            if line.startswith("stiffjax "):
                out.append(line)
    return out


def readme_section() -> str:
    text = (ROOT / "README.md").read_text()
    start = text.index("## From your robot's bag to a map")
    return text[start : text.index("\n## ", start + 3)]


def study():
    spec = importlib.util.spec_from_file_location(
        "robot_bag_study", ROOT / "examples" / "robot_bag_study.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def write_csv_inputs(d: Path):
    """The CSV files the docs' commands name."""
    train = laws.training_objects(6)
    write_curves(d / "curves.csv", train)
    drawn = jax.jit(laws.sample_objects, static_argnums=1)(jax.random.PRNGKey(2), 3)
    write_curves(d / "presses.csv", drawn)
    text = (d / "presses.csv").read_text()
    (d / "presses.csv").write_text(re.sub(r"(?m)^obj(\d)", r"new\1", text))  # labels the map lacks
    (d / "samples.csv").write_text("dF,dtheta\n1.0,0.9\n2.5,1.6\n4.0,2.1\n")
    write_stream_log(d / "log.csv", drawn, [True, False, True], label="s")
    rows = ["object,dF,dtheta,force", "g0,1,0.9,6", "g0,2.5,1.6,6", "g1,1,0.6,7", "g1,2,1.0,7"]
    (d / "grasps.csv").write_text("\n".join(rows) + "\n")


def run(line: str, capsys) -> str:
    capsys.readouterr()
    rc = cli.main(shlex.split(line)[1:])
    io_ = capsys.readouterr()
    assert rc == 0, f"{line}\n{io_.err}"
    return io_.out


def test_csv_commands_run_as_written(tmp_path, monkeypatch, capsys):
    doc = (ROOT / "docs" / "cli.md").read_text()
    bag_part = doc.index("## From your robot's bag to a map")
    lines = commands(doc[:bag_part]) + [
        c for c in commands(readme_section()) if ".csv" in c or c.startswith("stiffjax info")
    ]
    assert len(lines) >= 6
    write_csv_inputs(tmp_path)
    monkeypatch.chdir(tmp_path)
    for line in dict.fromkeys(lines):  # (the README repeats docs/cli.md's lines: run once)
        if line.startswith("stiffjax add"):  # grow a copy: the later lines read the learned map
            line = line + " --out-map grown.npz"
        run(line, capsys)
    assert (tmp_path / "fig6" / "fig6.csv").exists() and (tmp_path / "estimates.csv").exists()


@pytest.fixture(scope="module")
def robot_bags(tmp_path_factory):
    d = tmp_path_factory.mktemp("robot")
    truth = study().write_bags(str(d), seed=0, new=2, again=1)
    return d, truth


def test_bag_commands_run_as_written_and_read_the_laws(robot_bags, monkeypatch, capsys):
    d, truth = robot_bags
    mod = study()
    doc = (ROOT / "docs" / "cli.md").read_text()
    lines = commands(doc[doc.index("## From your robot's bag to a map") :])
    lines = [c for c in lines if "train_bag" in c or "session_bag" in c or "info" in c]
    assert lines[0].startswith("stiffjax learn train_bag/") and "--noise 0.02" in lines[0]
    assert any(c.startswith("stiffjax learn") for c in commands(readme_section()))
    monkeypatch.chdir(d)
    out = {}
    for line in lines:
        out[line.split()[1]] = run(line, capsys)
    assert "skipped" not in out["learn"] and "suggested --umbral >=" in out["learn"]
    u = float(re.search(r"suggested --umbral >= (\d+)", out["learn"]).group(1))
    (estimate,) = [c for c in lines if c.startswith("stiffjax estimate")]
    used = float(re.search(r"--umbral (\d+)", estimate).group(1))
    assert u <= used  # the docs' U is at or above the one learn suggests for these bags
    # no honest press refused by any command; every press read
    est = list(csv.DictReader(io.StringIO(out["estimate"])))
    assert len(est) == 10 and all(r["refused"] == "" for r in est)
    # the re-pressed training objects are not novel at the docs' U, and read their laws
    want = np.array(
        [mod.deformation(law, 5.0) - mod.deformation(law, 0.2) for law in truth["session"]]
    )
    assert [r["novel"] for r in est[:8]] == ["false"] * 8
    err = np.abs(np.array([float(r["dtheta"]) for r in est]) - want) / want * 100
    assert np.median(err[:8]) <= 0.5 and np.max(err) <= 1.0
    # stream at U = 0 learns every press: its own column, read against its law
    rows = [r for r in csv.DictReader(open(d / "stream.csv")) if float(r["umbral"]) == 0]
    assert all(r["learned"] == "true" and r["pressed"] == "true" for r in rows)
    s_err = np.abs(np.array([float(r["dtheta"]) for r in rows]) - want) / want * 100
    assert np.median(s_err) <= 0.3 and np.max(s_err) <= 1.0
    # theta_T is the joint command: theta0 + dtheta (the finger presses in +)
    for r in rows:
        assert float(r["theta_T"]) == pytest.approx(float(r["theta0"]) + float(r["dtheta"]))
    assert "added 10 objects" in out["add"] and "skipped" not in out["add"]
    assert "joint: finger_joint" in out["info"] and "noise: 0.02" in out["info"]
    # the objects just added are not novel against their own columns when pressed again, at
    # the U learn suggested (a fresh press: other noise, other clock jitter)
    again = run(f"stiffjax estimate map.npz again_bag/ --force 5 --umbral {u:g}", capsys)
    again = list(csv.DictReader(io.StringIO(again)))
    assert len(again) == 10 and [r["novel"] for r in again] == ["false"] * 10
    # the map remembers its reading flags: a different one is refused in one line
    capsys.readouterr()
    assert cli.main(["estimate", "map.npz", "again_bag/", "--force", "5", "--joint", "wrist"]) == 2
    err = capsys.readouterr().err
    assert "--joint wrist conflicts with map.npz, learned with --joint finger_joint" in err
    assert len(err.strip().splitlines()) == 1

"""The tuning study (python -m sweeps.tuning_study): its --quick run's CSV, config, summary and
figure (the tuned rule never grows the map more than the paper's); bad options and the MJX platform
without MuJoCo refused; the help.  tests/test_tune.py runs the study's jitted helpers at the same
shapes (one xdist group: one compile)."""

import csv
import json
import sys

import pytest

from sweeps import tuning_study


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("tune") / "quick"
    tuning_study.main(["--out", str(out), "--quick"])
    return out


def _rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def test_quick_sweep_runs_and_writes_outputs(quick):
    out = quick
    rows = _rows(out / "tune.csv")
    assert {
        "method",
        "split",
        "error_percent_median",
        "error_percent_p95",
        "extra_presses",
        "map_size",
    } <= set(rows[0])
    assert {r["method"] for r in rows} >= {"paper", "tuned"}
    assert {r["split"] for r in rows} >= {"train", "heldout", "heldout_family"}
    by = {(r["method"], r["split"]): r for r in rows}
    for split in (
        "train",
        "heldout",
        "heldout_family",
    ):  # equal map size: tuned never grows the map more
        assert int(by[("tuned", split)]["map_size"]) <= int(by[("paper", split)]["map_size"])
        assert (
            int(by[("paper", split)]["extra_presses"]) == int(by[("paper", split)]["map_size"]) - 8
        )
    for r in rows:
        assert 0 <= float(r["error_percent_median"]) <= float(r["error_percent_p95"])
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["options"]["quick"] is True and cfg["seed"] == 0 and "jax" in cfg["versions"]
    summ = json.loads((out / "summary.json").read_text())
    assert summ["hard_objective_train"]["tuned"] < summ["hard_objective_train"]["paper"]
    assert summ["params"]["paper"]["umbral_percent"] == 50.0
    assert (out / "fig_tune_policy.png").stat().st_size > 20_000
    assert not [
        p for p in out.iterdir() if p.name.startswith(".tmp-")
    ]  # atomic writes left no temp files


@pytest.mark.parametrize(
    "argv, msg",
    [
        (["--steps", "0"], "steps"),
        (["--column-temp", "0"], "temperature"),
        (["--umbral", "-5"], "umbral"),
        (["--families", "wood"], "unknown families"),
    ],
)
def test_sweep_rejects_bad_options(tmp_path, argv, msg):
    with pytest.raises(SystemExit, match=msg):
        tuning_study.main(["--out", str(tmp_path / "x"), "--quick", *argv])


def test_mjx_branch_fails_clearly_without_sims(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "sims", None)  # MuJoCo MJX not installed
    with pytest.raises(SystemExit, match="needs MuJoCo MJX"):
        tuning_study.main(["--out", str(tmp_path / "g"), "--quick", "--platform", "gripper"])


def test_help_lists_options(capsys):
    with pytest.raises(SystemExit) as e:
        tuning_study.build_parser().parse_args(["--help"])
    assert e.value.code == 0
    text = capsys.readouterr().out
    assert "--quick" in text and "--platform" in text and "--penalty" in text

"""The baselines study (python -m sweeps.baseline_study and its modules): CSV, config and figure of
a small run, the options refused, the MJX platform without MuJoCo (every method timed:
test_baseline_rates.py)."""

import csv
import json
import os
import sys

import pytest

from sweeps import baseline_methods, baseline_stats, baseline_study

from .conftest import BASELINE_STUDY


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("study") / "bl"
    args = baseline_study.build_parser().parse_args(
        [*BASELINE_STUDY, "--out", str(out), "--no-timing"]
    )
    rows = baseline_study.run(args)
    return out, rows


def test_study_writes_csv_config_and_png(study):
    out, rows = study
    names = baseline_methods.method_names([0.0, 1e6])
    with open(out / "baselines.csv") as fh:
        table = list(csv.DictReader(fh))
    assert len(table) == len(rows) and set(baseline_stats.CSV_COLUMNS) <= set(table[0])
    assert {r["method"] for r in table} == set(names)
    cfg = json.loads((out / "config.json").read_text())
    assert (
        cfg["options"]["objects"] == 12 and "jax" in cfg["versions"] and "wall_s" in cfg["timing"]
    )
    assert "map U=0%" in cfg["summary"]
    assert os.path.getsize(out / "baselines.png") > 1000
    assert not [p for p in os.listdir(out) if p.startswith(".tmp")]
    get = lambda m, x: next(
        r for r in rows if r["method"] == m and r["noise_N"] == x and r["group"] == "all"
    )
    # U = 0 learns every object (one extra press each); U = 1e6 none.
    assert get("map U=0%", 0.0)["extra_presses_per_object"] == 1.0
    assert get("map U=1e+06%", 0.0)["extra_presses_per_object"] == 0.0
    # Without noise the object's own learned curve is (nearly) exact.
    assert get("map U=0%", 0.0)["disp_err_median_percent"] < 0.5
    assert get("linear", 0.0)["estimates_per_s"] is None  # --no-timing


def test_study_refuses_bad_options():
    for bad in (
        ["--samples", "1,3"],
        ["--noise", "-1"],
        ["--targets", "0.5,2"],
        ["--test-families", "cubic"],
    ):
        with pytest.raises(SystemExit):
            baseline_study.check_args(baseline_study.build_parser().parse_args(bad))


def test_mjx_platform_without_sims_fails_clearly(monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "sims", None)  # MuJoCo MJX not installed
    with pytest.raises(SystemExit, match="needs MuJoCo MJX"):
        baseline_study.run(
            baseline_study.build_parser().parse_args(
                ["--platform", "finger", "--out", str(tmp_path / "x")]
            )
        )
    assert not (tmp_path / "x").exists()

"""sweeps.grasp_study: the closed-loop study on the MJX finger (online adaptation, resume) and on
the analytic joint.  Its MJX calls have tests/sims/conftest.py's shape (N objects a call): the
test runs in the law finger's xdist group, beside the programs it shares."""

import numpy as np
import pytest

sims = pytest.importorskip("sims")
from sims import vam_learning as VL  # noqa: E402

N = 6  # tests/sims/conftest.py's N: one press program and one closed loop for both


@pytest.mark.xdist_group("law_finger")  # the law finger's programs (tests/sims/conftest.py)
def test_closed_loop_sweep_adapts_online_and_resumes(tmp_path, monkeypatch):
    """sweeps.grasp_study: round 1 grasps with the VAM adapted on round 0's (the load's error
    shrinks), and a rerun into the same folder recomputes nothing and writes the same CSV."""
    import json
    import os

    from sweeps import grasp_study

    out = tmp_path / "cl"
    argv = ["--objects", str(N), "--Ks", "0.5", "--erg", "12", "--train", "4", "--out", str(out)]
    rows = grasp_study.run(grasp_study.build_parser().parse_args(argv))
    by = {(r["load_Nmm"], r["adapt_round"]): r for r in rows}
    assert sorted(by) == [(0.0, 0), (0.0, 1), (100.0, 0), (100.0, 1)]
    assert by[(100.0, 0)]["median_err_pct"] > 5.0
    assert by[(100.0, 1)]["median_err_pct"] < by[(100.0, 0)]["median_err_pct"] / 5
    u = out / "units"
    saved = {p: os.stat(u / p).st_mtime_ns for p in os.listdir(u) if p.endswith(".npz")}
    csv = (out / "closed_loop.csv").read_text()
    grasp_study.run(grasp_study.build_parser().parse_args(argv))
    assert saved and {p: os.stat(u / p).st_mtime_ns for p in saved} == saved
    assert (out / "closed_loop.csv").read_text() == csv
    with pytest.raises(SystemExit, match="--samples"):
        grasp_study.run(
            grasp_study.build_parser().parse_args(
                [*argv, "--mode", "position", "--samples", "1", "--fresh"]
            )
        )
    cfg = json.loads((out / "config.json").read_text())
    assert np.asarray(cfg["vam_W"]).shape == (2, 3) and cfg["force_channel"]["c0"] > 90
    # a folder of other options is refused before anything is learned on MJX
    calls = []
    monkeypatch.setattr(VL, "learn_vam_mjx", lambda *a, **k: calls.append(1))
    with pytest.raises(SystemExit, match="other options"):
        grasp_study.run(grasp_study.build_parser().parse_args([*argv, "--target-force", "4"]))
    assert calls == []


def test_closed_loop_sweep_on_the_analytic_joint(tmp_path):
    """sweeps.grasp_study --platform analytic: stiffjax.grasp's study, no MuJoCo in the loop;
    U = 0 learns every object (two presses each), --no-learn none."""
    import csv

    from sweeps import grasp_study

    base = ["--platform", "analytic", "--objects", "8", "--Ks", "0.3", "--umbral", "0"]
    grasp_study.main([*base, "--out", str(tmp_path / "learn")])
    grasp_study.main([*base, "--no-learn", "--out", str(tmp_path / "keep")])
    rows = {
        k: list(csv.DictReader(open(tmp_path / k / "closed_loop.csv"))) for k in ("learn", "keep")
    }
    assert [float(r["load_Nmm"]) for r in rows["learn"]] == [0.0, 100.0]
    learn, keep = rows["learn"][0], rows["keep"][0]
    assert float(learn["learned_fraction"]) == 1.0 and float(learn["presses_per_object"]) == 2.0
    assert float(keep["learned_fraction"]) == 0.0 and int(keep["map_size"]) == 8
    assert int(learn["map_size"]) == 16
    assert float(learn["median_err_pct"]) < float(keep["median_err_pct"])
    with pytest.raises(SystemExit):
        grasp_study.main([*base, "--adapt-rounds", "1", "--out", str(tmp_path / "x")])

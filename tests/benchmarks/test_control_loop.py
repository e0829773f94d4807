"""benchmarks.control_loop runs: one second of the 1 kHz MuJoCo C finger loop with the estimator in
it (whether it meets its deadlines is the benchmark's to measure, not a test's)."""

import json

import pytest

pytest.importorskip("mujoco")


def test_one_second_of_the_finger_loop(tmp_path):
    from benchmarks import control_loop

    r = control_loop.main(["--seconds", "1", "--out", str(tmp_path)])
    assert r["ticks"] == 1000 and r["deadline_misses"] is not None
    # a press takes ~100 ticks: several objects met, estimated in the loop and learned (U = 10 %
    # adds the first objects of a stream), each reaching its target force
    assert r["objects"] >= 3 and r["estimates"] >= r["objects"] and r["learned"] >= 1
    assert r["map_columns"] == 8 + r["learned"]
    assert r["force_error_percent_median"] < 2.0
    assert r["tick_work_estimate"]["median_us"] > 0 and r["tick_work_learn"]["median_us"] > 0
    saved = json.loads((tmp_path / "control_loop_finger.json").read_text())
    assert saved["ticks"] == 1000

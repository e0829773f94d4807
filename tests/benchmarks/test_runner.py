"""The benchmark runner (benchmarks.runner): card names, the suite registry, a suite's context
(sizes, result paths, commands with a timeout, kept files)."""

import io
import json

import pytest

from benchmarks import runner


def test_card_names_of_device_kinds():
    assert runner.card_name("NVIDIA H100 80GB HBM3") == "h100"
    assert runner.card_name("NVIDIA H200") == "h200"
    assert runner.card_name("NVIDIA A100-SXM4-40GB") == "a100"
    assert runner.card_name("NVIDIA GeForce RTX 4090") == "rtx4090"
    assert runner.card_name("NVIDIA") == "gpu"


def test_a_suite_name_is_registered_once():
    from benchmarks import suites  # noqa: F401 -- registers the suites

    with pytest.raises(ValueError, match="twice"):
        runner.suite("latency", "again")(lambda ctx: [])


def test_context_sizes_paths_commands_and_kept_files(tmp_path):
    log = io.StringIO()
    ctx = runner.Context("demo", "cpu", "small", tmp_path / "out", tmp_path, {}, log)
    (tmp_path / "out").mkdir()
    assert ctx.pick(small=1, cpu=2, gpu=3) == 1 and not ctx.gpu and not ctx.full
    full = runner.Context("demo", "h100", "full", tmp_path, tmp_path, {}, log)
    assert full.pick(small=1, cpu=2, gpu=3) == 3
    assert ctx.path("x", "json") == tmp_path / "out" / "x_cpu.json"
    done = ctx.py("-c", "print('hello')", timeout=60)
    assert done.ok and "hello" in done.output and "hello" in log.getvalue()
    late = ctx.py("-c", "import time; time.sleep(30)", timeout=0.5)
    assert late.rc is None and not late.ok and late.wall_s < 20
    (tmp_path / "r.json").write_text(json.dumps({"v": 1}))
    assert ctx.keep("r.json", "r", "json") == {"v": 1}
    assert json.loads((tmp_path / "out" / "r_cpu.json").read_text()) == {"v": 1}
    assert ctx.keep("missing.json", "m", "json") is None
    assert runner.fmt(float("nan")) == "–" and runner.fmt(12345.0) == "1.234e+04"

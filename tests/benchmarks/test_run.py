"""The benchmarks' command line (benchmarks.run): it lists the registered suites in order and
refuses an unknown one."""

import pytest

from benchmarks import run, runner


def test_list_names_every_suite_and_an_unknown_one_is_refused(capsys):
    assert run.main(["--list"]) == 0
    listed = [ln.split()[0] for ln in capsys.readouterr().out.splitlines()]
    assert listed == list(runner.SUITES)
    with pytest.raises(SystemExit, match="unknown suite nope"):
        run.main(["nope"])

"""The benchmark suites (benchmarks.suites): importing the module registers every suite, the ones
the documentation runs among them."""

from benchmarks import runner, suites


def test_every_suite_is_a_function_of_the_module_and_the_documented_ones_are_there():
    assert runner.SUITES and all(s.fn.__module__ == suites.__name__ for s in runner.SUITES.values())
    assert {"latency", "estimator", "fig6-default", "tests"} <= set(runner.SUITES)

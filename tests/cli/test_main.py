"""The console script itself: every option documented, the formats page, the dispatch."""

import importlib

import pytest

from stiffjax import cli


def subcommands():
    p = cli.build_parser()
    sub = next(a for a in p._actions if a.dest == "cmd")
    return sub.choices


@pytest.mark.parametrize("name", ["learn", "estimate", "add", "stream", "info"])
def test_help_covers_every_option(name, capsys):
    parser = subcommands()[name]
    for action in parser._actions:
        assert action.help, f"stiffjax {name}: {action.option_strings or action.dest} has no help"
    with pytest.raises(SystemExit):
        cli.main([name, "--help"])
    out = " ".join(capsys.readouterr().out.split())
    for action in parser._actions:
        for flag in action.option_strings:
            assert flag in out


def test_every_command_is_dispatched_and_documented(capsys):
    assert (
        set(subcommands())
        == set(importlib.import_module("stiffjax.cli.main").COMMANDS)
        == {"learn", "estimate", "add", "stream", "info"}
    )
    assert cli.main(["--help-csv"]) == 0
    doc = capsys.readouterr().out
    for words in ("curves.csv", "samples.csv", "log.csv", "ROS 2 bags", "--noise SIGMA"):
        assert words in doc
    assert cli.main([]) == cli.EXIT_BAD_INPUT


def test_console_script_entry_point():
    """pyproject's console script ``stiffjax = stiffjax.cli:main`` is this main."""
    from importlib.metadata import entry_points

    (script,) = [e for e in entry_points(group="console_scripts") if e.name == "stiffjax"]
    assert script.value == "stiffjax.cli:main" and script.load() is cli.main

"""The console script itself: every option documented, the formats page, the dispatch."""

import importlib
import os
import subprocess
import sys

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


def test_python_m_stiffjax_runs_the_command_line(tmp_path):
    """``python -m stiffjax`` is the console script: its help, and a refused input's status."""
    env = {**os.environ, "JAX_PLATFORMS": "cpu"}
    run = [sys.executable, "-m", "stiffjax"]
    out = subprocess.run([*run, "--help"], env=env, capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout.startswith("usage: stiffjax")
    missing = str(tmp_path / "none.npz")
    out = subprocess.run([*run, "info", missing], env=env, capture_output=True, text=True)
    assert out.returncode == 2 and out.stderr.startswith("stiffjax: error: ")
    assert len(out.stderr.strip().splitlines()) == 1

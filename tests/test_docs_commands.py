"""Every ``python -m sweeps.* / sims.* / benchmarks.*`` command that README.md and docs/ quote
parses with its program's own options (placeholders such as ``P`` or ``DIR`` filled in), and
``benchmarks.run`` names only suites that exist; the held physics baselines command of
docs/results.md runs at a small size (``slow``).  A documented flag that no longer exists
fails here, not on a user's machine."""

import importlib
import importlib.util
import re
import shlex
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ("README.md", "docs/results.md", "docs/simulation.md", "docs/scaling.md", "docs/method.md")
# placeholders of the docs -> a value their program takes
FILL = {"P": "finger", "S": "held", "DIR": "/tmp/stiffjax-docs", "N": "4"}


def quoted_commands(text: str) -> list[str]:
    """The commands in backticks and in indented or fenced code lines (continuations joined)."""
    text = text.replace("\\\n", " ")
    found = [" ".join(m.split()) for m in re.findall(r"`(python3? [^`]+)`", text)]
    for line in text.splitlines():
        line = line.split("  #")[0].strip()
        if line.startswith(("python -m ", "python benchmarks/")):
            found.append(" ".join(line.split()))
    return [c for c in found if re.match(r"python3? (-m )?(sweeps|sims|benchmarks)[./]", c)]


def _module(target: str):
    if target.endswith(".py"):
        spec = importlib.util.spec_from_file_location(Path(target).stem, ROOT / target)
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        return mod
    return importlib.import_module(target)


def documented():
    out = {}
    for doc in DOCS:
        for c in quoted_commands((ROOT / doc).read_text()):
            out.setdefault(c, doc)
    return sorted(out.items())


COMMANDS = documented()


def test_the_docs_quote_commands():
    assert len(COMMANDS) >= 25, COMMANDS
    assert any("sweeps.baseline_study" in c and "--sensing held" in c for c, _ in COMMANDS)


@pytest.mark.parametrize("command,doc", COMMANDS, ids=[c[:70] for c, _ in COMMANDS])
def test_documented_command_parses(command, doc):
    argv = shlex.split(command)[1:]
    target, args = (argv[1], argv[2:]) if argv[0] == "-m" else (argv[0], argv[1:])
    if "--" in args:  # sweeps.launch: the program after -- is a command of its own
        args = args[: args.index("--")]
    args = [FILL.get(a, a) for a in args if a not in ("…", "...") and not a.endswith("…")]
    args = [a for a in args if not re.fullmatch(r"\[.*\]|SUITE|#.*", a)]
    mod = _module(target)
    if target == "benchmarks.run":
        from benchmarks import runner

        names = [a for a in args if not a.startswith("-") and a not in ("small", "full")]
        unknown = set(names) - set(runner.SUITES) - {"all"}
        assert not unknown, f"{doc}: {command}: no suite {sorted(unknown)}"
        return
    parser = getattr(mod, "build_parser", None)
    if parser is None:
        pytest.skip(f"{target} has no build_parser")
    try:
        parser().parse_args(args)
    except SystemExit as e:
        if e.code:
            pytest.fail(f"{doc}: `{command}` does not parse")


@pytest.mark.slow
def test_held_physics_baselines_command_runs_small(tmp_path):
    """docs/results.md's held physics baselines command, 3 objects instead of 72."""
    from sweeps import baseline_study

    (cmd,) = {c for c, _ in COMMANDS if "baseline_study" in c and "--sensing held" in c}
    argv = shlex.split(cmd)[3:]
    argv[argv.index("--objects") + 1] = "3"
    assert baseline_study.main([*argv, "--out", str(tmp_path)]) in (0, None)
    assert any(tmp_path.rglob("*.csv"))

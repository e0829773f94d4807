"""The ``stiffjax`` console script: the argument parser and the dispatch to each command."""

from __future__ import annotations

import argparse
import sys

from . import add, estimate, info, learn, stream
from .errors import EXIT_BAD_INPUT, CliError

COMMANDS = {"learn": learn, "estimate": estimate, "add": add, "stream": stream, "info": info}


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="stiffjax",
        description="Tactile stiffness estimation with a topographic map: learn a map from "
        "presses, estimate grasps, grow it with novel objects.",
        epilog="CSV and bag formats: see `stiffjax --help-csv`.",
    )
    p.add_argument(
        "--help-csv", action="store_true", help="describe the CSV and bag inputs and exit"
    )
    sub = p.add_subparsers(dest="cmd")
    for command in COMMANDS.values():
        command.add_parser(sub)
    return p


def main(argv=None) -> int:
    from . import __doc__ as formats

    p = build_parser()
    args = p.parse_args(argv)
    if args.help_csv:
        print(formats)
        return 0
    if args.cmd is None:
        p.print_help()
        return EXIT_BAD_INPUT
    try:
        return COMMANDS[args.cmd].run(args)
    except CliError as e:
        print(f"stiffjax: error: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())

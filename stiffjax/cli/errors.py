"""How the command line fails and warns: one stderr line naming file, row or flag, and the fix."""

from __future__ import annotations

import contextlib
import sys

# the exit status of every refused input (argparse's own usage errors exit 2 too)
EXIT_BAD_INPUT = 2


class CliError(Exception):
    """A refused input: ``main`` prints ``stiffjax: error: MESSAGE`` and exits with status 2."""


def warn(message: str) -> None:
    """A one-line ``stiffjax: warning: ...`` on stderr (the command goes on)."""
    print(f"stiffjax: warning: {message}", file=sys.stderr)


@contextlib.contextmanager
def library_errors(prefix: str):
    """Turn a :class:`stiffjax.StiffjaxInputError` raised inside into a :class:`CliError`.

    The message gets ``prefix`` (the file, the object) in front, and the
    library's keyword advice becomes the command line's flag
    (``pass extrapolate=True`` -> ``pass --extrapolate``).
    """
    from ..validate import StiffjaxInputError

    try:
        yield
    except StiffjaxInputError as err:
        text = str(err).replace("pass extrapolate=True", "pass --extrapolate")
        raise CliError(f"{prefix}{text}") from None

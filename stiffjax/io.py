"""Saving and loading learned maps (a user's map outlives the process)."""

from __future__ import annotations

import os
import tempfile

import jax.numpy as jnp
import numpy as np

from . import validate
from .types import TopoMap

FORMAT = "stiffjax.TopoMap"
VERSION = 1
# optional: the names of the active columns (a map written without them reads the same)
LABELS = "__labels__"


def _umask() -> int:
    """The process umask, read without changing it where Linux allows
    (``os.umask`` can only be read by setting it, which races with threads
    that create files, e.g. JAX's compilation cache writers)."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except OSError:
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def atomic_write_bytes(path, data: bytes):
    """Write ``data`` to ``path`` via a temporary file and ``os.replace``.

    A reader never sees a half-written file, and an interrupted write leaves
    the old file (if any) in place.
    """
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=".tmp-", suffix=os.path.basename(path))
    try:
        # mkstemp creates the file 0600; give it the mode open() would (0666
        # less the umask), so a map or a result is readable as any file is.
        try:
            os.fchmod(fd, 0o666 & ~_umask())
        except (
            AttributeError,
            OSError,
        ):  # no fchmod (Windows < 3.13) or a filesystem without modes
            pass
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def save_map(path, tmap: TopoMap, labels=None):
    """Save a map to an ``.npz`` file, atomically.

    Args:
      path: the file to write.
      tmap: the map.
      labels: optional names of the active columns, one string per column
        ``0 .. size-1`` (e.g. the objects a command line learned), read back
        with :func:`load_map_labels`; ``""`` for a column without a name.

    Raises:
      StiffjaxInputError: ``labels`` of another length than ``tmap.size``.
    """
    import io

    buf = io.BytesIO()
    arrays = {name: np.asarray(getattr(tmap, name)) for name in TopoMap._fields}
    extra = {}
    if labels is not None:
        labels = [str(x) for x in labels]
        if len(labels) != int(tmap.size):
            validate.fail(
                f"save_map: {len(labels)} labels for a map of {int(tmap.size)} columns: give one "
                "per active column."
            )
        extra[LABELS] = np.asarray(labels, dtype=str)
    np.savez(buf, __format__=np.asarray(FORMAT), __version__=np.asarray(VERSION), **arrays, **extra)
    atomic_write_bytes(path, buf.getvalue())


def load_map_labels(path) -> list[str] | None:
    """The column labels :func:`save_map` stored with a map, or None if it stored none.

    Call after :func:`load_map` (which reports a missing or foreign file).
    """
    with np.load(os.fspath(path), allow_pickle=False) as f:
        return [str(x) for x in f[LABELS]] if LABELS in f else None


def load_map(path) -> TopoMap:
    """Load a map written by :func:`save_map`.

    Raises:
      StiffjaxInputError: missing file, not a stiffjax map, or a newer format.
    """
    path = os.fspath(path)
    if not os.path.exists(path):
        validate.fail(
            f"{path}: no such map file (create one with `stiffjax learn` or stiffjax.save_map)."
        )
    try:
        with np.load(path, allow_pickle=False) as f:
            if "__format__" not in f or str(f["__format__"]) != FORMAT:
                validate.fail(f"{path}: not a stiffjax map file.")
            if int(f["__version__"]) > VERSION:
                validate.fail(
                    f"{path}: map format version {int(f['__version__'])} is newer than this "
                    f"stiffjax ({VERSION}); upgrade stiffjax."
                )
            missing = [n for n in TopoMap._fields if n not in f]
            if missing:
                validate.fail(f"{path}: map file lacks fields {missing}.")
            return TopoMap(**{n: jnp.asarray(f[n]) for n in TopoMap._fields})
    except (OSError, ValueError) as e:  # zip/npz corruption
        if isinstance(e, validate.StiffjaxInputError):
            raise
        validate.fail(f"{path}: cannot read map file ({e}).")

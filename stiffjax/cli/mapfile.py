"""Map files on the command line: reading one (or saying why it is not a map), writing one
atomically with the names of its columns, and how much room it has left."""

from __future__ import annotations

import os
import zipfile

from ..io import load_map, load_map_labels, load_map_provenance, map_lock, save_map
from ..validate import StiffjaxInputError
from .errors import CliError


def read(path: str, usage: str):
    """``(map, column labels)``; a file that is not a readable map is reported as such.

    A damaged map (a field that does not read, shapes or values no map has)
    is refused in one line naming the file and the field.

    ``usage`` is the command's synopsis, quoted in the error (e.g.
    ``stiffjax estimate MAP.npz SAMPLES.csv``).  Columns without a stored
    label (a map saved from Python without labels) are named ``""``.
    """
    not_map = (
        f"{path}: not a stiffjax map (expected the .npz written by `stiffjax learn` or "
        f"stiffjax.save_map); the command is `{usage}`."
    )
    if os.path.isfile(path) and not os.access(path, os.R_OK):  # is_zipfile would say "not a map"
        raise CliError(f"{path}: cannot read the map file (permission denied).")
    # an .npz is a zip: anything else (a CSV, a .npy, a truncated download) cannot be a map
    if os.path.isdir(path) or (os.path.exists(path) and not zipfile.is_zipfile(path)):
        raise CliError(not_map)
    try:
        tmap = load_map(path)
        labels = load_map_labels(path)
    except StiffjaxInputError as e:
        if "not a stiffjax map" in str(e):
            raise CliError(not_map) from None
        raise CliError(str(e)) from None
    size = int(tmap.size)
    if labels is None or len(labels) != size:
        labels = (labels or [])[:size] + [""] * (size - len(labels or []))
    return tmap, labels


def read_provenance(path: str) -> dict | None:
    """The map's stored provenance (:mod:`stiffjax.cli.provenance`), None if it has none or
    the file does not read (``read`` then says why)."""
    try:
        return load_map_provenance(path)
    except StiffjaxInputError:
        return None


def write(path: str, tmap, labels, flag: str, provenance=None) -> None:
    """Save atomically (a crash leaves the old file); ``flag`` names where the path came from."""
    try:
        save_map(path, tmap, labels, provenance)
    except OSError as e:
        raise CliError(f"{flag} {path}: cannot write ({e.strerror or e}).") from None


def locked(path: str, flag: str):
    """The exclusive lock of the map file ``path`` (:func:`stiffjax.io.map_lock`): a command
    that changes a map reads it and writes it under this lock."""
    return _Locked(path, flag)


class _Locked:
    def __init__(self, path, flag):
        self.lock, self.path, self.flag = map_lock(path), path, flag

    def __enter__(self):
        try:
            self.lock.__enter__()
        except OSError as e:
            raise CliError(
                f"{self.flag} {self.path}: cannot lock the map ({e.strerror or e})."
            ) from None
        return self

    def __exit__(self, *exc):
        return self.lock.__exit__(*exc)


def room(tmap) -> str:
    """``"N of C columns free"``."""
    return f"{tmap.capacity - int(tmap.size)} of {tmap.capacity} columns free"

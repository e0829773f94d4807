"""Saving and loading learned maps (a user's map outlives the process)."""

from __future__ import annotations

import contextlib
import json
import os
import re
import tempfile
import zipfile

import jax.numpy as jnp
import numpy as np

from . import validate
from .types import TopoMap

FORMAT = "stiffjax.TopoMap"
VERSION = 1
VERSIONS = (1,)  # the format versions this stiffjax reads
# optional: the names of the active columns (a map written without them reads the same)
LABELS = "__labels__"
# optional: how the map was learned (a JSON object: joint, topics, units, ...), see save_map
PROVENANCE = "__provenance__"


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


def save_map(path, tmap: TopoMap, labels=None, provenance=None):
    """Save a map to an ``.npz`` file, atomically.

    Args:
      path: the file to write.
      tmap: the map.
      labels: optional names of the active columns, one string per column
        ``0 .. size-1`` (e.g. the objects a command line learned), read back
        with :func:`load_map_labels`; ``""`` for a column without a name.
      provenance: optional JSON-serialisable dict of how the map was learned
        (the command line stores the joint, topics, axis, F0, sensor noise,
        units, ΔF range and the library version), read back with
        :func:`load_map_provenance`.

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
    if provenance is not None:
        extra[PROVENANCE] = np.asarray(json.dumps(provenance, sort_keys=True))
    np.savez(buf, __format__=np.asarray(FORMAT), __version__=np.asarray(VERSION), **arrays, **extra)
    atomic_write_bytes(path, buf.getvalue())


@contextlib.contextmanager
def _npz(path):
    """The opened ``.npz`` (no pickles); any damage to the zip is a StiffjaxInputError."""
    path = os.fspath(path)
    if not os.path.exists(path):
        validate.fail(
            f"{path}: no such map file (create one with `stiffjax learn` or stiffjax.save_map)."
        )
    try:
        f = np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as e:
        validate.fail(f"{path}: cannot read map file ({type(e).__name__}: {e}).")
    if not isinstance(f, np.lib.npyio.NpzFile):  # a plain .npy array
        validate.fail(f"{path}: not a stiffjax map file.")
    with f:
        yield f


def _field(path, f, name):
    """One stored array, read (decompressed, unpickled never) with its damage named."""
    try:
        return f[name]
    except ValueError as e:
        if "allow_pickle" in str(e) or "Object arrays" in str(e):
            validate.fail(
                f"{path}: field {name} holds pickled Python objects, which a map never stores "
                "(refused, not unpickled); write the map again with stiffjax.save_map."
            )
        validate.fail(f"{path}: field {name} cannot be read ({e}).")
    except Exception as e:  # BadZipFile, EOFError, zlib.error, KeyError, OSError: a damaged file
        validate.fail(f"{path}: field {name} is damaged ({type(e).__name__}: {e}).")


def load_map_labels(path) -> list[str] | None:
    """The column labels :func:`save_map` stored with a map, or None if it stored none.

    Raises:
      StiffjaxInputError: a damaged file, or labels that are not one string per column.
    """
    path = os.fspath(path)
    with _npz(path) as f:
        if LABELS not in f.files:
            return None
        labels = _field(path, f, LABELS)
    if labels.ndim != 1 or labels.dtype.kind != "U":
        validate.fail(
            f"{path}: field {LABELS} must be a 1-D array of strings, got {labels.dtype} of "
            f"shape {labels.shape}."
        )
    return [str(x) for x in labels]


def load_map_provenance(path) -> dict | None:
    """How the map was learned (the dict given to :func:`save_map`), or None if not stored.

    Raises:
      StiffjaxInputError: a damaged file or a provenance that is not a JSON object.
    """
    path = os.fspath(path)
    with _npz(path) as f:
        if PROVENANCE not in f.files:
            return None
        raw = _field(path, f, PROVENANCE)
    try:
        if raw.ndim != 0 or raw.dtype.kind != "U":
            raise ValueError(f"a {raw.dtype} array of shape {raw.shape}")
        out = json.loads(str(raw))
        if not isinstance(out, dict):
            raise ValueError(f"a JSON {type(out).__name__}")
    except ValueError as e:
        validate.fail(f"{path}: field {PROVENANCE} is not a JSON object string ({e}).")
    return out


def _check(path, a: dict) -> None:
    """The stored fields of a map, as :func:`stiffjax.learn_map` makes them."""

    def bad(name, what):
        validate.fail(f"{path}: field {name} {what}; the map file is damaged: learn it again.")

    z = a["z"]
    if z.ndim != 2 or z.shape[0] < 2 or z.shape[1] < 1:
        bad("z", f"has shape {z.shape}, not [rows >= 2, capacity >= 1]")
    rows, capacity = z.shape
    for name, shape in (
        ("row_dF", (rows,)),
        ("active", (capacity,)),
        ("col_mean", (capacity,)),
        ("size", ()),
        ("gap", ()),
        ("gap_dtheta", ()),
        ("dropped", ()),
    ):
        if a[name].shape != shape:
            bad(name, f"has shape {a[name].shape}, not {shape} (z is {rows} x {capacity})")
    for name in TopoMap._fields:
        kind = a[name].dtype.kind
        if kind not in ("b" if name == "active" else "iu" if name in ("size", "dropped") else "f"):
            bad(name, f"has dtype {a[name].dtype}")
    for name in ("z", "row_dF", "col_mean", "gap", "gap_dtheta"):
        if not np.all(np.isfinite(a[name])):
            bad(name, "holds non-finite values (NaN or inf)")
    size = int(a["size"])
    if not 0 <= size <= capacity:
        bad("size", f"is {size}, outside 0..{capacity} (the capacity)")
    if int(a["dropped"]) < 0:
        bad("dropped", f"is {int(a['dropped'])} < 0")
    row = a["row_dF"]
    if row[0] < 0 or np.any(np.diff(row) <= 0):
        bad("row_dF", "is not an increasing grid from >= 0")
    if np.count_nonzero(a["active"]) != size:
        bad("active", f"marks {np.count_nonzero(a['active'])} columns active, not size = {size}")
    if not a["gap"] > 0:
        bad("gap", f"is {float(a['gap'])}, not > 0 (the unit of U)")
    if not a["gap_dtheta"] >= 0:
        bad("gap_dtheta", f"is {float(a['gap_dtheta'])} < 0")


def load_map(path) -> TopoMap:
    """Load a map written by :func:`save_map`, checked field by field.

    Raises:
      StiffjaxInputError: missing file, not a stiffjax map, a format version
        this stiffjax does not know, or a damaged file (an unreadable zip or
        field, pickled fields, shapes that do not fit together, size beyond
        the capacity or < 0, non-finite values, a row grid that does not
        increase, gap <= 0); the message names the file and the field.
    """
    path = os.fspath(path)
    with _npz(path) as f:
        if "__format__" not in f.files or str(_field(path, f, "__format__")) != FORMAT:
            validate.fail(f"{path}: not a stiffjax map file.")
        if "__version__" not in f.files:
            validate.fail(f"{path}: field __version__ is missing; the map file is damaged.")
        raw = _field(path, f, "__version__")
        version = int(raw) if raw.ndim == 0 and raw.dtype.kind in "iu" else None
        if version not in VERSIONS:
            newer = version is not None and version > VERSION
            validate.fail(
                f"{path}: field __version__ is {raw!r}, not a map format version this stiffjax "
                f"reads ({', '.join(map(str, VERSIONS))})"
                + ("; upgrade stiffjax." if newer else "; the map file is damaged.")
            )
        missing = [n for n in TopoMap._fields if n not in f.files]
        if missing:
            validate.fail(f"{path}: map file lacks fields {missing}.")
        arrays = {n: _field(path, f, n) for n in TopoMap._fields}
    _check(path, arrays)
    return TopoMap(**{n: jnp.asarray(v) for n, v in arrays.items()})


def map_lock(path, timeout: float = 600.0):
    """An exclusive lock on the map file ``path`` while a command reads, grows and writes it.

    The lock is a POSIX ``fcntl.flock`` on the sidecar ``PATH.lock`` (the map
    itself is replaced by each atomic write, so it cannot carry the lock);
    every process that changes the map takes it, reads the map under it and
    writes before letting go, so two writers never lose each other's update.
    Where ``fcntl`` is missing (Windows), no lock is taken.

    Once it holds the lock, it removes the temporary files a killed writer of
    this map left beside it (:func:`remove_stale_temporaries`): no writer of
    the map is under way then.
    """
    return _MapLock(os.fspath(path) + ".lock", timeout)


def remove_stale_temporaries(path) -> list[str]:
    """Remove the temporary files of interrupted :func:`atomic_write_bytes` calls for ``path``
    (``.tmp-XXXXXXXXNAME`` beside it, ``NAME`` its file name; :func:`tempfile.mkstemp`'s 8
    random characters) -> the paths removed.  Call it only while no write of ``path`` runs
    (:func:`map_lock` does, under the lock)."""
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    pattern = re.compile(r"\.tmp-[a-z0-9_]{8}" + re.escape(os.path.basename(path)) + r"\Z")
    removed = []
    try:
        names = os.listdir(folder)
    except OSError:
        return removed
    for name in names:
        if pattern.match(name):
            stale = os.path.join(folder, name)
            try:
                os.unlink(stale)
            except OSError:  # gone already, or not ours to remove: the map is unaffected
                continue
            removed.append(stale)
    return removed


class _MapLock:
    def __init__(self, lock_path: str, timeout: float):
        self.lock_path, self.timeout, self.fd = lock_path, timeout, None

    def __enter__(self):
        try:
            import fcntl
        except ImportError:  # no POSIX locks: the write stays atomic, not serialised
            return self
        import time

        folder = os.path.dirname(os.path.abspath(self.lock_path))
        os.makedirs(folder, exist_ok=True)
        self.fd = os.open(self.lock_path, os.O_RDWR | os.O_CREAT, 0o666)
        deadline = time.monotonic() + self.timeout
        while True:
            try:
                fcntl.flock(self.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                remove_stale_temporaries(self.lock_path[: -len(".lock")])
                return self
            except BlockingIOError:
                if time.monotonic() > deadline:
                    os.close(self.fd)
                    self.fd = None
                    raise TimeoutError(
                        f"{self.lock_path}: another process has held the map's lock for "
                        f"{self.timeout:g} s"
                    ) from None
                time.sleep(0.01)

    def __exit__(self, *exc):
        if self.fd is not None:
            import fcntl

            fcntl.flock(self.fd, fcntl.LOCK_UN)
            os.close(self.fd)
            self.fd = None
        return False

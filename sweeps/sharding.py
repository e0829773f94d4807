"""Scaling a sweep past one device, and past one process, with JAX's own machinery.

Two kinds of work:

* **simulation** (samples, learning curves, ground truth) is independent per
  object: a chunk's object batch is split over the process's devices (a 1-D
  ``jax.sharding.Mesh``, axis ``"objects"``, ``NamedSharding``; XLA
  partitions the vmapped physics);
* **estimation over a stream** is sequential per stream (each object sees
  the map its predecessors grew), so one stream cannot be split by objects;
  the independent streams, one per U value, are split over every device of
  every process instead (axis name ``"objects"`` is reused: it is the device
  axis).

Uneven batches are padded to a multiple of the device count with copies of
the last element; every result is sliced back before any statistic sees it.

Several processes (hosts, or several on one box: ``python -m sweeps.launch``):
set ``JAX_COORDINATOR_ADDRESS=host:port``, ``JAX_NUM_PROCESSES=N`` and
``JAX_PROCESS_ID=i`` for every process and run the same command with
``--devices all``.  :func:`init_distributed` calls ``jax.distributed.initialize``
before anything starts the backend (CPU collectives: gloo); ``jax.devices()``
then lists every process's devices.  The processes share the work by units
(:class:`ProcessFolder`):

* units of one process's work (a simulation chunk, a seed's reaches) are dealt
  round-robin: each process computes its own on its own devices, then every
  unit is broadcast from its owner (``multihost_utils.broadcast_one_to_all``).
  A unit is the same computation, with the same keys, as in a one-process
  sweep: MJX's host-side scheduling (sort, pad, split into calls) never sees
  another process's devices;
* the estimation is one collective: every process places the same host arrays
  (``jax.make_array_from_callback`` hands over only its own shards of U) and
  gathers the result (``multihost_utils.process_allgather``).

Only process 0 reads and writes the results folder: it decides which units are
saved and saves every unit, whoever computed it; the others get saved units by
broadcast.  So no two processes write one file, no shared filesystem is
needed, and the folder is the one a one-process sweep writes: a sweep resumes
from it with any process or device count.  An error in one process ends it at
once (:func:`fail_fast`: no graceful shutdown, which would wait for its peers);
the others stop at once when a collective finds the peer gone, else within
``STIFFJAX_DIST_TIMEOUT_S`` seconds (default 100, JAX's heartbeat timeout)
when the coordination service reports it missing.

The mesh is built as ``Mesh(np.array(devices), ("objects",))``:
``jax.make_mesh`` defaults to explicit axis types in new JAX, under which an
``.at[].set`` inside MJX raised a sharding type error in a probe.
"""

from __future__ import annotations

import contextlib
import functools
import io
import os
import sys
import traceback
from collections.abc import Callable

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from stiffjax.io import atomic_write_bytes

from . import common
from .stream_sweep import sweep_fn

AXIS = "objects"
ENV = ("JAX_COORDINATOR_ADDRESS", "JAX_NUM_PROCESSES", "JAX_PROCESS_ID")
TIMEOUT_ENV = "STIFFJAX_DIST_TIMEOUT_S"
ABORT_ENV = "STIFFJAX_ABORT_AFTER_UNITS"  # the test hook of sweeps.common.RunFolder.unit


def distributed_env() -> tuple[str, int, int] | None:
    """``(coordinator address, number of processes, this process's id)`` from the
    environment, or ``None`` when ``JAX_COORDINATOR_ADDRESS`` is unset (SystemExit on
    bad values)."""
    addr = os.environ.get(ENV[0])
    if not addr:
        return None
    host, sep, port = addr.rpartition(":")
    if not (sep and host and port.isdigit()):
        raise SystemExit(f"error: JAX_COORDINATOR_ADDRESS={addr!r}: expected host:port")
    try:
        n, i = int(os.environ[ENV[1]]), int(os.environ[ENV[2]])
    except (KeyError, ValueError):
        raise SystemExit(
            "error: JAX_COORDINATOR_ADDRESS is set: set JAX_NUM_PROCESSES=N and JAX_PROCESS_ID=i "
            "(integers, 0 <= i < N) for every process too"
        ) from None
    if not 0 <= i < n:
        raise SystemExit(f"error: JAX_PROCESS_ID={i} must be in 0..{n - 1} (JAX_NUM_PROCESSES={n})")
    return addr, n, i


def dist_timeout() -> int:
    """Seconds before a process that stopped answering counts as dead
    (``STIFFJAX_DIST_TIMEOUT_S``, default 100: JAX's heartbeat timeout)."""
    text = os.environ.get(TIMEOUT_ENV, "100")
    try:
        t = int(float(text))
    except ValueError:
        t = 0
    if t < 1:
        raise SystemExit(f"error: {TIMEOUT_ENV}={text!r}: expected a number of seconds >= 1")
    return t


def init_distributed(devices="all") -> bool:
    """Join a multi-process run when ``JAX_COORDINATOR_ADDRESS`` is set (idempotent).

    Must run before anything starts JAX's backend (a computation,
    ``jax.devices()``, ``jax.process_count()``...).  A multi-process sweep
    needs ``devices="all"``: with one device each, the processes would be
    independent sweeps racing on one folder.

    Returns:
      whether this process is one of several.
    """
    env = distributed_env()
    if env is None:
        return False
    addr, n, i = env
    if devices != "all":
        raise SystemExit(
            f"error: --devices {devices}: JAX_COORDINATOR_ADDRESS is set (a {n}-process run); "
            "use --devices all, or unset JAX_COORDINATOR_ADDRESS for a one-process sweep"
        )
    if jax.distributed.is_initialized():
        return n > 1
    timeout = dist_timeout()
    # CPU devices of several processes talk through gloo (jax 0.10's default, named so that no
    # CPU run goes without cross-process collectives); GPU/TPU devices are unaffected.
    jax.config.update("jax_cpu_collectives_implementation", "gloo")
    jax.distributed.initialize(
        coordinator_address=addr,
        num_processes=n,
        process_id=i,
        initialization_timeout=max(timeout, 60),  # (every peer's imports, on a loaded box)
        heartbeat_timeout_seconds=timeout,
        # (JAX's 300 s: at a normal exit the others wait there for process 0's last writes;
        # a dead peer is seen by the heartbeat, and fail_fast skips the wait)
        shutdown_timeout_seconds=max(timeout, 300),
    )
    return n > 1


def is_writer() -> bool:
    """Whether this process writes results (process 0; the only one of a one-process run)."""
    return jax.process_index() == 0


def _multiprocess() -> bool:
    return jax.distributed.is_initialized() and jax.process_count() > 1


@contextlib.contextmanager
def fail_fast():
    """End this process at once (``os._exit``) on any error of a multi-process run.

    A Python exit would shut JAX's distributed client down gracefully, which
    waits (``shutdown_timeout``) for every peer to shut down too, while the
    peers wait in a collective for this one.  Exiting at once lets them see it
    gone.  The error is printed first, naming the process.  A one-process run
    raises as usual.
    """
    try:
        yield
    except BaseException as e:
        if not _multiprocess():
            raise
        who = f"process {jax.process_index()} of {jax.process_count()}"
        if isinstance(e, SystemExit):
            code = e.code if isinstance(e.code, int) else 1
            if e.code is not None and not isinstance(e.code, int):
                print(f"{e.code} ({who})", file=sys.stderr)
        elif isinstance(e, KeyboardInterrupt):
            code = 130
            print(f"interrupted ({who}): {e}", file=sys.stderr)
        else:
            code = 1
            traceback.print_exc()
            text = (str(e).strip().splitlines() or [""])[0]
            hint = any(w in text.lower() for w in ("gloo", "nccl", "connection", "peer"))
            print(
                f"error: {who} stopped: {type(e).__name__}: {text}"
                + (" (a collective lost a peer: did another process die? see its output)" * hint),
                file=sys.stderr,
            )
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)


def broadcast_bytes(data: bytes | None, source: int = 0) -> bytes:
    """Process ``source``'s ``data`` on every process (the others pass anything, e.g. ``None``).

    Two collectives: the length, then the bytes padded to a power of two of at
    least 64 KiB (a few program shapes, not one compile per length).  They are sums of one
    process's ``uint8`` values and zeros, so the bytes arrive exact.
    """
    if jax.process_count() == 1:
        return data
    from jax.experimental import multihost_utils

    mine = jax.process_index() == source
    n = len(data) if mine else 0
    hi, lo = (
        int(v)
        for v in multihost_utils.broadcast_one_to_all(
            np.array(divmod(n, 1 << 30), np.int32), is_source=mine
        )
    )
    n = (hi << 30) + lo
    buf = np.zeros(max(1 << 16, 1 << max(n - 1, 0).bit_length()), np.uint8)
    if mine:
        buf[:n] = np.frombuffer(data, np.uint8)
    return np.asarray(multihost_utils.broadcast_one_to_all(buf, is_source=mine))[:n].tobytes()


def _npz_bytes(arrays: dict) -> bytes:
    out = io.BytesIO()
    np.savez(out, **{k: np.asarray(v) for k, v in arrays.items()})
    return out.getvalue()


def _from_npz_bytes(data: bytes) -> dict:
    with np.load(io.BytesIO(data), allow_pickle=False) as f:
        return {k: f[k] for k in f.files}


class ProcessFolder:
    """A sweep's results folder (:class:`sweeps.common.RunFolder`) for every process of a run.

    Process 0 holds the folder: it opens it (checking the options), loads and
    saves units; the others hold none.  Each decision is process 0's,
    broadcast: whether the folder opened (else every process exits with its
    error) and which units are saved.  A unit's arrays are the same on every
    process: process 0's for :meth:`unit`, the owner's for :meth:`units`.
    ``path`` names a file of process 0's folder: write there only where
    :func:`is_writer`.

    The abort hook of ``RunFolder.unit`` (``STIFFJAX_ABORT_AFTER_UNITS=N``,
    for tests) counts the units this process computed.
    """

    def __init__(self, out: str, config: dict, extra: dict | None = None, fresh: bool = False):
        self.out = out
        self.computed = 0
        self.folder, error = None, ""
        if is_writer():
            try:
                self.folder = common.RunFolder(out, config, extra=extra, fresh=fresh)
            except SystemExit as e:
                error = str(e.code)
        error = broadcast_bytes(error.encode()).decode()
        if error:
            raise SystemExit(error)

    def path(self, name: str) -> str:
        return os.path.join(self.out, name)

    def unit_path(self, name: str) -> str:
        return os.path.join(self.out, "units", name + ".npz")

    def saved(self, names: list[str]) -> list[bool]:
        """Which of ``names`` are saved units (process 0's folder, agreed by every process)."""
        flags = bytes(self.folder.has(n) for n in names) if self.folder else None
        return [bool(b) for b in broadcast_bytes(flags)]

    def has(self, name: str) -> bool:
        return self.saved([name])[0]

    def _load(self, name: str) -> dict:
        """Saved unit ``name``'s arrays: process 0 loads them and broadcasts them, or the
        error naming the unit's file when it is damaged (every process then exits with it)."""
        data = None
        if self.folder:  # (b"=" + the arrays as .npz bytes, or b"!" + the error)
            try:
                data = b"=" + _npz_bytes(common.load_unit(self.unit_path(name)))
            except SystemExit as e:
                data = b"!" + str(e.code).encode()
        data = broadcast_bytes(data)
        if data[:1] == b"!":
            raise SystemExit(data[1:].decode())
        return _from_npz_bytes(data[1:])

    def _save(self, name: str, data: bytes) -> dict:
        """Unit ``name``'s arrays from its broadcast ``.npz`` bytes, saved by process 0."""
        if self.folder:
            atomic_write_bytes(self.unit_path(name), data)
        return _from_npz_bytes(data)

    def _computed_one(self):
        self.computed += 1
        if self.computed == int(os.environ.get(ABORT_ENV, "0") or 0):
            raise KeyboardInterrupt(f"{ABORT_ENV}={self.computed}")

    def unit(self, name: str, compute: Callable[[], dict]) -> dict:
        """Load unit ``name`` if saved, else compute it on every process (a
        collective computation, or the same one everywhere) and save process 0's result."""
        if self.has(name):
            return self._load(name)
        mine = compute()
        result = self._save(name, broadcast_bytes(_npz_bytes(mine) if is_writer() else None))
        self._computed_one()
        return result

    def units(self, items: list[tuple[str, Callable[[], dict]]], progress=None) -> list[dict]:
        """Units that are each one process's work, shared out: the unsaved ones are dealt
        round-robin, each process computes its own, and each round's units are broadcast
        from their owners (and saved by process 0).

        Args:
          items: ``(name, compute)`` pairs; ``compute`` must not run collectives.
          progress: wraps the iterable of rounds (a progress bar), or ``None``.

        Returns:
          every unit's arrays, in the order of ``items``.
        """
        n_proc, me = jax.process_count(), jax.process_index()
        done = self.saved([name for name, _ in items])
        out = [self._load(name) if d else None for (name, _), d in zip(items, done)]
        todo = [i for i, d in enumerate(done) if not d]
        rounds = [todo[k : k + n_proc] for k in range(0, len(todo), n_proc)]
        for rnd in progress(rounds) if progress else rounds:
            mine = items[rnd[me]][1]() if me < len(rnd) else None
            for owner, i in enumerate(rnd):
                data = broadcast_bytes(_npz_bytes(mine) if owner == me else None, source=owner)
                out[i] = self._save(items[i][0], data)
            if me < len(rnd):
                self._computed_one()
        return out


def run_folder(out: str, config: dict, extra: dict | None = None, fresh: bool = False):
    """The sweep's results folder: a :class:`sweeps.common.RunFolder` in a one-process
    run, a :class:`ProcessFolder` in a multi-process one."""
    if jax.process_count() > 1:
        return ProcessFolder(out, config, extra=extra, fresh=fresh)
    return common.RunFolder(out, config, extra=extra, fresh=fresh)


def units(folder, items: list[tuple[str, Callable[[], dict]]], progress=None) -> list[dict]:
    """``[folder.unit(name, compute) for name, compute in items]``, shared out over the
    processes when ``folder`` is a :class:`ProcessFolder` (see :meth:`ProcessFolder.units`).
    ``progress`` wraps the iterable of units (one process) or of rounds (several)."""
    if isinstance(folder, ProcessFolder):
        return folder.units(items, progress)
    it = progress(items) if progress else items
    return [folder.unit(name, compute) for name, compute in it]


def make_mesh(devices="all", local: bool = False) -> Mesh:
    """A 1-D mesh over ``"all"`` devices or the first ``int(devices)``: every
    process's, or with ``local`` this process's own."""
    devs = jax.local_devices() if local else jax.devices()
    if devices != "all":
        k = int(devices)
        if not 1 <= k <= len(devs):
            raise SystemExit(f"error: --devices {devices}: this process sees {len(devs)} device(s)")
        devs = devs[:k]
    return Mesh(np.array(devs), (AXIS,))


def padded_size(n: int, mesh: Mesh) -> int:
    return -(-n // mesh.size) * mesh.size


def shard_leading(tree, mesh: Mesh):
    """Pad every leaf's leading axis to the device count and split it over the mesh.

    Returns:
      ``(sharded tree, n)`` where ``n`` is the unpadded length.
    """
    leaves = jax.tree_util.tree_leaves(tree)
    n = int(np.shape(leaves[0])[0])
    m = padded_size(n, mesh)
    sharding = NamedSharding(mesh, PartitionSpec(AXIS))

    def place(x):
        x = np.asarray(x)
        if m > n:  # pad with copies of the last element: valid inputs, sliced off later
            x = np.concatenate([x, np.repeat(x[-1:], m - n, axis=0)])
        return jax.make_array_from_callback(x.shape, sharding, lambda idx: x[idx])

    return jax.tree_util.tree_map(place, tree), n


def to_host(x):
    """A (possibly multi-process) global array as a NumPy array on every process."""
    if getattr(x, "is_fully_addressable", True):
        return np.asarray(x)
    from jax.experimental import multihost_utils

    return np.asarray(multihost_utils.process_allgather(x, tiled=True))


def unpad(tree, n: int):
    return jax.tree_util.tree_map(lambda x: to_host(x)[:n], tree)


def sharded_sweep(
    tmap0, streams, umbrals, *, order=2, norm="training", generator="monotone", devices="all"
):
    """:func:`sweeps.stream_sweep.sweep_fn` with the U axis split over the devices
    (of every process: a collective in a multi-process run).

    Args:
      streams: a :class:`stiffjax.Stream` ``[objects, ...]``, or stacked
        ``[seeds, objects, ...]`` (then the result has axes ``[U, seeds]``).

    Returns:
      A host-side :class:`stiffjax.StreamOut` with a leading U axis, equal to
      the single-device result to float tolerance, on every process.
    """
    mesh = make_mesh(devices)
    u_sh, n_u = shard_leading(np.asarray(umbrals, np.float32), mesh)
    everywhere = NamedSharding(
        mesh, PartitionSpec()
    )  # every device scans every stream for its share of U
    tmap0, streams = jax.device_put((tmap0, streams), everywhere)
    f = _sweep_program(mesh, order, norm, generator)
    return unpad(f(tmap0, streams, u_sh), n_u)


@functools.cache
def _sweep_program(mesh: Mesh, order, norm, generator):
    """The jitted sharded sweep, one per (mesh, options): the map and streams
    are arguments, not closure constants, so U groups of one sweep share a
    compile (and no stream is baked into the program)."""
    sweep = functools.partial(sweep_fn, order=order, norm=norm, generator=generator)
    return jax.jit(sweep, out_shardings=NamedSharding(mesh, PartitionSpec(AXIS)))


def sharded_map(fn, tree, devices="all"):
    """Apply a batched function ``fn(tree) -> pytree`` to object-sharded inputs.

    ``fn`` works on a whole batch (leading axis = objects, e.g. a vmapped
    simulation); its inputs are padded and split over this process's devices
    and jit propagates the split.  Returns host arrays sliced to the true batch.
    """
    mesh = make_mesh(devices, local=True)
    sharded, n = shard_leading(tree, mesh)
    return unpad(fn(sharded), n)


def describe(x) -> str:
    """Sharding summary of an array, for logs and tests."""
    s = x.sharding
    return f"{type(s).__name__}{getattr(s, 'spec', '')} over {len(s.device_set)} device(s)"


__all__ = [
    "distributed_env",
    "dist_timeout",
    "init_distributed",
    "is_writer",
    "fail_fast",
    "broadcast_bytes",
    "ProcessFolder",
    "run_folder",
    "units",
    "make_mesh",
    "shard_leading",
    "sharded_sweep",
    "sharded_map",
    "to_host",
    "unpad",
    "describe",
]

"""Scaling a sweep past one device with JAX's own sharding machinery.

Two kinds of work, two axes of one ``jax.sharding.Mesh``:

* **simulation** (samples, learning curves, ground truth) is independent per
  object: the object batch is split over the mesh axis ``"objects"``
  (``NamedSharding``; XLA partitions the vmapped physics);
* **estimation over a stream** is sequential per stream (each object sees
  the map its predecessors grew), so one stream cannot be split by objects;
  the independent streams, one per U value, are split over the same devices
  instead (axis name ``"objects"`` is reused: it is the device axis).

Uneven batches are padded to a multiple of the device count with copies of
the last element; every result is sliced back before any statistic sees it.

Several hosts: set ``JAX_COORDINATOR_ADDRESS=host:port``,
``JAX_NUM_PROCESSES=N`` and ``JAX_PROCESS_ID=i`` on every host and run the
same command; :func:`init_distributed` calls ``jax.distributed.initialize``,
``jax.devices()`` then lists every host's devices, inputs are placed with
``jax.make_array_from_callback`` (each process builds the same host arrays
from the same keys and hands over only its own shards), and results are
gathered with ``multihost_utils.process_allgather``.  Only process 0 writes.

The mesh is built as ``Mesh(np.array(devices), ("objects",))``:
``jax.make_mesh`` defaults to explicit axis types in new JAX, under which an
``.at[].set`` inside MJX raised a sharding type error in a probe.
"""

from __future__ import annotations

import functools
import os

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding
from jax.sharding import PartitionSpec as P

import stiffjax as sj

AXIS = "objects"


def init_distributed() -> bool:
    """Join a multi-host run when ``JAX_COORDINATOR_ADDRESS`` is set (idempotent)."""
    addr = os.environ.get("JAX_COORDINATOR_ADDRESS")
    if not addr or jax.process_count() > 1:
        return jax.process_count() > 1
    jax.distributed.initialize(
        coordinator_address=addr,
        num_processes=int(os.environ["JAX_NUM_PROCESSES"]),
        process_id=int(os.environ["JAX_PROCESS_ID"]),
    )
    return True


def make_mesh(devices="all") -> Mesh:
    """A 1-D mesh over ``"all"`` devices or the first ``int(devices)``."""
    devs = jax.devices()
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
    sharding = NamedSharding(mesh, P(AXIS))

    def place(x):
        x = np.asarray(x)
        if m > n:  # pad with copies of the last element: valid inputs, sliced off later
            x = np.concatenate([x, np.repeat(x[-1:], m - n, axis=0)])
        return jax.make_array_from_callback(x.shape, sharding, lambda idx: x[idx])

    return jax.tree_util.tree_map(place, tree), n


def to_host(x):
    """A (possibly multi-host) global array as a NumPy array on every process."""
    if getattr(x, "is_fully_addressable", True):
        return np.asarray(x)
    from jax.experimental import multihost_utils

    return np.asarray(multihost_utils.process_allgather(x, tiled=True))


def unpad(tree, n: int):
    return jax.tree_util.tree_map(lambda x: to_host(x)[:n], tree)


def sharded_sweep(
    tmap0, streams, umbrals, *, order=2, norm="training", generator="monotone", devices="all"
):
    """``vmap(run_stream)`` over U (and seeds) with the U axis split over the devices.

    Args:
      streams: a :class:`stiffjax.Stream` ``[objects, ...]``, or stacked
        ``[seeds, objects, ...]`` (then the result has axes ``[U, seeds]``).

    Returns:
      A host-side :class:`stiffjax.StreamOut` with a leading U axis, equal to
      the single-device result to float tolerance.
    """
    mesh = make_mesh(devices)
    u_sh, n_u = shard_leading(np.asarray(umbrals, np.float32), mesh)
    everywhere = NamedSharding(mesh, P())  # every device scans every stream for its share of U
    tmap0, streams = jax.device_put((tmap0, streams), everywhere)
    f = _sweep_program(mesh, order, norm, generator, np.ndim(streams.target_dF) == 2)
    return unpad(f(tmap0, streams, u_sh), n_u)


@functools.cache
def _sweep_program(mesh: Mesh, order, norm, generator, stacked: bool):
    """The jitted sharded sweep, one per (mesh, options): the map and streams
    are arguments, not closure constants, so U groups of one sweep share a
    compile (and no stream is baked into the program)."""
    from .umbral import drop_final_maps

    def one(tmap0, st, u):
        return sj.run_stream(
            tmap0, st, u, order=order, norm=norm, generator=generator, slots="per_object"
        )

    per_u = jax.vmap(one, in_axes=(None, 0, None)) if stacked else one
    sweep = lambda tmap0, streams, us: jax.vmap(
        lambda u: drop_final_maps(per_u(tmap0, streams, u))
    )(us)
    return jax.jit(sweep, out_shardings=NamedSharding(mesh, P(AXIS)))


def sharded_map(fn, tree, devices="all"):
    """Apply a batched function ``fn(tree) -> pytree`` to object-sharded inputs.

    ``fn`` works on a whole batch (leading axis = objects, e.g. a vmapped
    simulation); its inputs are padded and split over the mesh and jit
    propagates the split.  Returns host arrays sliced to the true batch.
    """
    mesh = make_mesh(devices)
    sharded, n = shard_leading(tree, mesh)
    return unpad(fn(sharded), n)


def describe(x) -> str:
    """Sharding summary of an array, for logs and tests."""
    s = x.sharding
    return f"{type(s).__name__}{getattr(s, 'spec', '')} over {len(s.device_set)} device(s)"


__all__ = [
    "init_distributed",
    "make_mesh",
    "shard_leading",
    "sharded_sweep",
    "sharded_map",
    "to_host",
    "unpad",
    "describe",
]

"""The traced press program kept across processes (``jax.export``).

JAX's persistent compilation cache saves the *compile* of the MJX press
program, but every process still *traces* it first (a vmap over a while loop
over a scan of ``mjx.step``: seconds of Python) just to find the cache key.
:class:`TracedProgram` stores the traced program as serialized StableHLO
next to that cache and, in a later process, deserializes it instead of
tracing; the compile then comes from the persistent cache.

The key covers everything the trace depends on: the source of ``sims`` and
``stiffjax`` (models included), the platform's constants, the program's
static sizes, the argument shapes and dtypes, the versions of JAX, jaxlib
and MuJoCo, the backend and the JAX options that change tracing.  A stale
entry therefore cannot be found, only left behind.  Any failure to export or
load falls back to the plain jitted program (with one warning).  Off unless a
persistent compilation cache directory is set; ``STIFFJAX_TRACE_CACHE=0``
turns it off.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import functools
import hashlib
import os
import pathlib
import threading
import warnings

import jax
import numpy as np

_PACKAGES = ("sims", "stiffjax")
_JAX_OPTIONS = ("jax_enable_x64", "jax_threefry_partitionable", "jax_default_matmul_precision")


@functools.cache
def _environment_digest() -> str:
    """Source of the traced packages + versions + tracing options."""
    h = hashlib.sha256()
    root = pathlib.Path(__file__).resolve().parent.parent
    for pkg in _PACKAGES:
        for path in sorted((root / pkg).rglob("*")):
            if path.suffix in (".py", ".xml") and "__pycache__" not in path.parts:
                h.update(str(path.relative_to(root)).encode())
                h.update(path.read_bytes())
    import jaxlib
    import mujoco

    h.update(
        repr(
            (
                jax.__version__,
                jaxlib.__version__,
                mujoco.__version__,
                jax.default_backend(),
                [getattr(jax.config, o, None) for o in _JAX_OPTIONS],
            )
        ).encode()
    )
    return h.hexdigest()


@functools.cache
def _background() -> concurrent.futures.ThreadPoolExecutor:
    """The thread that compiles precompiled programs (one worker: they queue behind each other)."""
    return concurrent.futures.ThreadPoolExecutor(
        max_workers=1, thread_name_prefix="stiffjax-compile"
    )


def _folder():
    if os.environ.get("STIFFJAX_TRACE_CACHE", "1") == "0":
        return None
    base = jax.config.jax_compilation_cache_dir
    return None if not base else pathlib.Path(base) / "stiffjax-traced"


def platform_key(plat) -> tuple:
    """The platform's scalar constants (the model itself follows from its source)."""
    return tuple(
        (f.name, repr(getattr(plat, f.name)))
        for f in dataclasses.fields(plat)
        if isinstance(getattr(plat, f.name), (str, int, float, bool, tuple))
    )


class TracedProgram:
    """``jitted(*args)`` whose trace is stored and reused across processes.

    Args:
      jitted: a ``jax.jit`` function whose pytree arguments and result are
        NamedTuples of arrays (flattened for the export, rebuilt on return).
      result_type: the NamedTuple type of the result (flat: arrays only).
      key: hashable description of everything static in ``jitted`` besides
        the sources (platform constants, sizes).
      store: False: never stored (a program ``jax.export`` cannot serialize).

    Threads: call it and :meth:`precompile` from one thread (the caller's);
    only the XLA compile runs in the background, so ``_calls`` is written by
    that thread alone.
    """

    def __init__(self, jitted, result_type, key, store=True):
        self.jitted, self.result_type, self.key = jitted, result_type, key
        self.store = store
        self._calls = {}  # argument signature -> a jitted flat callable
        self._pending = {}  # argument signature -> Future of a background precompile
        self._lock = threading.Lock()

    @staticmethod
    def _signature(args):
        leaves, tree = jax.tree_util.tree_flatten(args)
        specs = tuple(jax.ShapeDtypeStruct(np.shape(x), x.dtype) for x in leaves)  # arrays or specs
        return leaves, tree, specs, (str(tree), tuple((s.shape, str(s.dtype)) for s in specs))

    def __call__(self, *args):
        leaves, tree, specs, sig = self._signature(args)
        pending = self._pending.get(sig)
        if pending is not None:
            # the background compile for these shapes: wait for it rather
            # than compile the same program twice (its failure, if any, is
            # left to this call to raise again in the foreground)
            concurrent.futures.wait([pending])
        folder = _folder() if self.store else None
        if folder is None:
            return self.jitted(*args)
        call = self._calls.get(sig)
        if call is None:
            call = self._calls[sig] = self._load_or_export(folder, tree, specs, sig)
        return self.jitted(*args) if call is False else self.result_type(*call(*leaves))

    def precompile(self, *arg_specs) -> concurrent.futures.Future:
        """Trace (or load) the program for these argument shapes now; compile it in a background
        thread.

        A cold MJX press program takes seconds to trace (Python, holding the
        GIL: beside other Python work both would only slow down) and more to
        compile (XLA, releasing the GIL).  So the trace runs here and the
        compile overlaps with whatever the caller does next (object draws,
        other compiles); the first call with these shapes waits for it
        instead of compiling again.  ``arg_specs`` mirror the call's
        arguments, with ``jax.ShapeDtypeStruct`` (or arrays) as leaves; a
        call whose shapes differ is unaffected.

        Returns:
          The future of the compile (its result: the compiled executable).
        """
        _, tree, specs, sig = self._signature(arg_specs)
        with self._lock:
            if sig in self._pending:
                return self._pending[sig]
            folder = _folder() if self.store else None
            call = False
            if folder is not None:
                call = self._calls.get(sig)
                if call is None:
                    call = self._calls[sig] = self._load_or_export(folder, tree, specs, sig)
            # AOT lowering fills the jit's own cache: the later call with arrays
            # of these shapes dispatches the compiled executable
            if call is False:
                lowered = self.jitted.lower(*jax.tree_util.tree_unflatten(tree, specs))
            else:
                lowered = call.lower(*specs)
            self._pending[sig] = _background().submit(lowered.compile)
            return self._pending[sig]

    def _load_or_export(self, folder, tree, specs, sig):
        name = hashlib.sha256(repr((_environment_digest(), self.key, sig)).encode()).hexdigest()[
            :32
        ]
        path = folder / f"{name}.jaxexport"
        try:
            if path.exists():
                exported = jax.export.deserialize(bytearray(path.read_bytes()))
            else:

                def flat(*leaves):
                    return tuple(self.jitted(*jax.tree_util.tree_unflatten(tree, leaves)))

                exported = jax.export.export(jax.jit(flat))(*specs)
                folder.mkdir(parents=True, exist_ok=True)
                tmp = path.with_suffix(f".tmp{os.getpid()}")
                tmp.write_bytes(exported.serialize())
                os.replace(tmp, path)  # atomic: a concurrent reader sees all or nothing
            return jax.jit(exported.call)
        except Exception as e:  # an export JAX refuses here (e.g. a custom call): trace it
            warnings.warn(
                f"stiffjax: program not exported ({type(e).__name__}: {e}); tracing it each run",
                stacklevel=3,
            )
            return False

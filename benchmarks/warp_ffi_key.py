"""What Warp's JAX FFI does in Python on every MJX Warp step before its CUDA graph launches.

In its default graph mode (``WARP``) Warp's ``jax_callable`` runs a Python callback on each
call: it reads the device pointer of every array argument through ctypes and hashes them to
find the CUDA graph it captured for those buffers, then launches it.  An ``mjx.step`` of the
pin-bed scene passes several hundred arrays, so this lookup is a host-side cost of every step,
at any number of worlds, and it holds the GIL.  This measures it without a GPU: the step's
callable traced on Warp's CPU device (its argument count), then the same pointer scan and
hash over that many ctypes buffers (``warp._src.jax.ffi.XLA_FFI_Buffer``).

``python -m benchmarks.warp_ffi_key [--platform finger] [--calls 2000]`` (needs ``warp-lang``).
"""

from __future__ import annotations

import argparse
import ctypes
import json
import timeit


def step_arrays(platform: str) -> dict:
    """The Warp step callables' argument counts after one traced pool call of 6 reaches."""
    import jax
    import numpy as np
    from mujoco.mjx.warp import ffi

    import sims
    from sims import program
    from stiffjax.sensor import IDEAL

    plat = sims.load(platform, objects="physics", impl="warp", chunk=6, batch=6)
    objs = sims.make_objects(
        jax.random.PRNGKey(0), 6, families=("foam", "layered", "viscoelastic"), grid=plat.grid
    )
    jobs = program.make_jobs(
        objs, jax.random.PRNGKey(0), mode=program.REACH, target=np.full(6, 0.1, np.float32),
        theta0=np.zeros(6),
    )  # fmt: skip
    program.run(plat, jobs, program.make_shared(None, IDEAL, plat.contact_force), batch=6)
    found = [
        dict(inputs=c.num_inputs, array_inputs=len(c.array_input_indices))
        for c in ffi._JAX_CALLABLE_VARIADIC_TUPLE_REGISTRY.values()
    ]
    return max(found, key=lambda c: c["array_inputs"]) if found else {}


def key_scan_us(n_arrays: int, calls: int) -> float:
    """Microseconds a call of Warp's graph lookup (pointer scan + hash) takes on this host."""
    from warp._src.jax.ffi import XLA_FFI_Buffer

    bufs = [XLA_FFI_Buffer() for _ in range(n_arrays)]
    arr = (ctypes.POINTER(XLA_FFI_Buffer) * n_arrays)(*[ctypes.pointer(b) for b in bufs])
    inputs = ctypes.cast(arr, ctypes.POINTER(ctypes.POINTER(XLA_FFI_Buffer)))
    idx = list(range(n_arrays))

    def lookup():  # the lines of warp._src.jax.ffi.FfiCallable.ffi_callback (graph mode WARP)
        ip = [inputs[i].contents.data for i in idx]
        return hash((0, 0, *ip))

    return 1e6 * timeit.timeit(lookup, number=calls) / calls


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--platform", default="finger", choices=("finger", "gripper"))
    p.add_argument("--calls", type=int, default=2000)
    args = p.parse_args(argv)
    counts = step_arrays(args.platform)
    n = int(counts.get("array_inputs", 0))
    out = dict(
        platform=args.platform, **counts, lookup_us=key_scan_us(n, args.calls) if n else None
    )
    print(json.dumps(out))
    return out


if __name__ == "__main__":
    main()

"""Does grouping position-control objects by map row before the fused kernel pay?

    python -m benchmarks.group_rows --batch 30000000 --out DIR

Position-control samples give every object its own ΔF_n, so each lane of the fused kernel gathers
its own map rows, and the kernel is bound by those L1 gathers.  Objects that share their rows would
make the gathers broadcasts.  This measures, on the benchmark's position inputs
(`benchmarks.workload.inputs`):

- ``plain``: `estimate_fused` as it is (the default configuration);
- ``argsort``: `jnp.argsort` of one int32 row key per object alone (the least a grouping costs);
- ``grouped``: the whole grouped call: the key, the argsort, the inputs gathered into that order,
  the kernel, and the outputs scattered back to the caller's order (checked equal to ``plain``);
- ``presorted``: the kernel on inputs already in row order (the upper bound, if a caller's objects
  came grouped), for the default configuration and two row-major (``rows``) ones.

The key is the three samples' row indices, ``i1 * R^2 + i2 * R + i3`` (R rows), so that equal keys
share all three rows.
"""

from __future__ import annotations

import argparse
import json
import os

import jax
import jax.numpy as jnp
import numpy as np

from stiffjax.fused import estimate_fused

from .workload import inputs, setup, timeit


def row_key(tmap, sdF):
    step = tmap.row_dF[1] - tmap.row_dF[0]
    rows = tmap.z.shape[0]
    i = jnp.clip(jnp.floor(sdF / step), 0, rows - 2).astype(jnp.int32)
    key = jnp.zeros(sdF.shape[:1], jnp.int32)
    for k in range(sdF.shape[1]):
        key = key * rows + i[:, k]
    return key


def main(argv=None):
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--batch", type=int, default=30_000_000)
    p.add_argument("--repeat", type=int, default=10)
    p.add_argument("--out", default=None)
    a = p.parse_args(argv)
    tmap = setup()
    sdF, sdt, tgt = inputs("position", a.batch)
    b = a.batch

    def fused(m, x, y, t, **kw):
        return estimate_fused(m, x, y, t, 10.0, extrapolate=True, **kw)

    plain = jax.jit(fused)
    argsort = jax.jit(lambda m, x: jnp.argsort(row_key(m, x)))

    @jax.jit
    def grouped(m, x, y, t):
        perm = jnp.argsort(row_key(m, x))
        e = fused(m, x[perm], y[perm], t[perm])
        inv = jnp.zeros_like(perm).at[perm].set(jnp.arange(b, dtype=perm.dtype))
        return jax.tree.map(lambda v: v[inv], e)

    rows = []

    def record(name, f, *args, ref=None):
        out = jax.block_until_ready(f(*args))
        t = float(np.median(timeit(lambda: f(*args), repeat=a.repeat)))
        row = dict(case=name, batch=b, median_s=t, per_s=b / t)
        if ref is not None:
            row["same_as_plain"] = bool(
                np.array_equal(np.asarray(out.column), np.asarray(ref.column))
                and np.array_equal(np.asarray(out.dtheta), np.asarray(ref.dtheta), equal_nan=True)
            )
        rows.append(row)
        print(json.dumps(row), flush=True)
        return out

    ref = record("plain", plain, tmap, sdF, sdt, tgt)
    record("argsort", argsort, tmap, sdF)
    record("grouped", grouped, tmap, sdF, sdt, tgt, ref=ref)
    perm = jax.block_until_ready(argsort(tmap, sdF))
    key = np.asarray(row_key(tmap, sdF))
    print(
        json.dumps(
            dict(
                distinct_keys=int(np.unique(key).size),
                distinct_first_rows=int(np.unique(key // 64**2).size),
            )
        )
    )
    xs, ys, ts = jax.block_until_ready((sdF[perm], sdt[perm], tgt[perm]))
    record("presorted", plain, tmap, xs, ys, ts)
    record(
        "presorted_rows_32_16_2",
        jax.jit(
            lambda m, x, y, t: fused(m, x, y, t, block=32, col_tile=16, num_warps=2, layout="rows")
        ),
        tmap,
        xs,
        ys,
        ts,
    )
    record(
        "presorted_rows_64_4_1",
        jax.jit(
            lambda m, x, y, t: fused(m, x, y, t, block=64, col_tile=4, num_warps=1, layout="rows")
        ),
        tmap,
        xs,
        ys,
        ts,
    )
    if a.out:
        os.makedirs(a.out, exist_ok=True)
        with open(os.path.join(a.out, "group_rows.json"), "w") as fh:
            json.dump(
                dict(device=str(jax.devices()[0]), jax=jax.__version__, rows=rows), fh, indent=1
            )


if __name__ == "__main__":
    main()

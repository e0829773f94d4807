"""Grid of `stiffjax.estimate_fused` kernel configurations, and one-config runs for Nsight Compute.

    python -m benchmarks.fused_tune --grid --batches 10000000,30000000 --out DIR   # timing table
    python -m benchmarks.fused_tune --grid --kernel-alone --inputs position,force,shared \
        --configs 'default;128,4,2,0,p;64,4,1,0,r' --batches 30000000
    ncu --kernel-name regex:estimate_fused --launch-skip 2 --launch-count 1 --set full \
        python -m benchmarks.fused_tune --one default --inputs position --batches 10000000

A configuration is ``block,col_tile,num_warps,num_stages[,layout]``: ``num_stages`` 0 is Triton's
default; ``layout`` is ``r`` (the row-major map) or ``p`` (the map transposed with rows i and i + 1
side by side), absent = the input kind's default layout.  ``default`` alone is the kind's default
configuration (`stiffjax.fused.DEFAULT_CONFIG`).  Every row of a grid says whether its result is
bit-identical to the first configuration's (Δθ_T and column of every object).  ``--kernel-alone``
also times `stiffjax.fused.launch` on map operands prepared outside the timed call, i.e. the call
without the map preparation and output glue.

Map and inputs of `benchmarks.workload` (capacity 256, 64 active columns).  Inputs (``--inputs``):

* ``force``: the benchmark's force-control samples as ``[objects, n]`` (every object has the same
  ΔF_n, so the kernel's row gathers are broadcasts);
* ``shared``: the same samples with ΔF passed once as ``[n]`` (the kernel's shared-levels path);
* ``position``: position-control samples (Eqs. 1-2): every object its own ΔF_n, divergent gathers;
  ``extrapolate=True``, since stiff objects' last samples can pass the map's top.
"""

from __future__ import annotations

import argparse
import json
import os

import jax
import numpy as np

from .workload import inputs, setup, timeit

GRID = (
    "default",
    "32,16,2,0",
    "64,16,4,0",
    "32,16,2,1",
    "32,16,2,2",
    "32,16,2,4",
    "32,8,2,0",
    "64,8,2,0",
    "128,8,4,0",
    "16,16,1,0",
    "32,16,1,0",
    "64,16,2,0",
    "32,4,1,0",
    "64,4,1,0",
    "128,4,2,0",
    "256,4,4,0",
    "128,16,4,0",
    "128,16,8,0",
    "16,32,2,0",
    "64,32,4,0",
    "32,8,1,0",
    "64,4,2,0",
    "256,8,8,0",
)


def parse(cfg):
    """``block,col_tile,num_warps,num_stages[,layout]`` (or ``default``) as keyword arguments."""
    if cfg == "default":
        return dict(block=None, col_tile=None, num_warps=None, num_stages=None, layout=None)
    f = cfg.split(",")
    layouts = {"r": "rows", "p": "pairs"}
    try:
        blk, ct, w, st = (int(x) for x in f[:4])
    except ValueError:
        blk = None
    if blk is None or len(f) not in (4, 5) or (len(f) == 5 and f[4] not in layouts):
        raise SystemExit(
            f"fused_tune: configuration {cfg!r}: write block,col_tile,num_warps,num_stages[,layout]"
            " with integers and layout r (rows) or p (pairs), e.g. 128,8,4,0,p; or 'default'"
        )
    layout = layouts[f[4]] if len(f) == 5 else None
    return dict(block=blk, col_tile=ct, num_warps=w, num_stages=st or None, layout=layout)


def fn(cfg, extrapolate=False):
    from stiffjax.fused import estimate_fused

    kw = parse(cfg)
    return jax.jit(
        lambda m, a, c, d: estimate_fused(m, a, c, d, 10.0, extrapolate=extrapolate, **kw)
    )


def kernel_fn(cfg, shared):
    """The kernel alone (``stiffjax.fused.launch``), on map operands prepared outside the timed
    call.

    Returns (prepare, run): ``prepare(tmap)`` gives the operands once, ``run(ops, sdF, sdt, tgt)``
    the raw outputs.  The column loop keeps its run-time bound, as in :func:`fn` (the map is traced
    there)."""
    from stiffjax import fused

    kw = parse(cfg)
    block, tile, warps, layout = fused.resolve_config(
        shared, kw["block"], kw["col_tile"], kw["num_warps"], kw["layout"]
    )
    prepare = jax.jit(
        lambda m: fused.map_operands(m, 10.0, norm="training", col_tile=tile, layout=layout)[:4]
    )
    run = jax.jit(
        lambda ops, a, c, t: fused.launch(
            fused.MapOperands(*ops, None),
            a,
            c,
            t,
            block=block,
            col_tile=tile,
            num_warps=warps,
            num_stages=kw["num_stages"],
            layout=layout,
            interpret=jax.default_backend() != "gpu",
        )
    )
    return prepare, run


def main(argv=None):
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--grid", action="store_true", help="time every configuration in GRID")
    p.add_argument("--one", default=None, help="run one configuration 4 times (for ncu)")
    p.add_argument("--batches", default="10000000,30000000")
    p.add_argument("--inputs", default="force", help="comma list of force, shared, position")
    p.add_argument(
        "--configs", default=None, help="configurations separated by ';' (default: GRID)"
    )
    p.add_argument("--repeat", type=int, default=10)
    p.add_argument(
        "--kernel-alone",
        action="store_true",
        help="also time the kernel alone on prepared map operands (kernel_s: what the glue costs)",
    )
    p.add_argument("--out", default=None)
    args = p.parse_args(argv)
    tmap = setup()
    rows = []
    grid = tuple(args.configs.split(";")) if args.configs else GRID
    for kind in args.inputs.split(","):
        for b in (int(x) for x in args.batches.split(",")):
            sdF, sdt, tgt = inputs(kind, b)
            ext = kind == "position"
            if args.one:
                f = fn(args.one, ext)
                for _ in range(4):
                    jax.block_until_ready(f(tmap, sdF, sdt, tgt))
                print(f"ran {args.one} on {kind} inputs at {b}")
                continue
            ref = None
            for cfg in grid:
                try:
                    f = fn(cfg, ext)
                    out = jax.block_until_ready(f(tmap, sdF, sdt, tgt))
                    if ref is None:
                        ref = out
                    same = bool(
                        np.array_equal(np.asarray(out.column), np.asarray(ref.column))
                        and np.array_equal(
                            np.asarray(out.dtheta), np.asarray(ref.dtheta), equal_nan=True
                        )
                    )
                    t = float(np.median(timeit(lambda: f(tmap, sdF, sdt, tgt), repeat=args.repeat)))
                    row = dict(
                        inputs=kind,
                        batch=b,
                        config=cfg,
                        median_s=t,
                        per_s=b / t,
                        same_as_first=same,
                    )
                    if args.kernel_alone:  # the same call minus the map preparation and output glue
                        prep, run = kernel_fn(cfg, sdF.ndim == 1)
                        ops = jax.block_until_ready(prep(tmap))
                        raw = run(
                            ops, sdF, sdt, tgt
                        )  # (dtheta, dp, column, ...): the same as the whole call
                        same_k = bool(
                            np.array_equal(np.asarray(raw[2]), np.asarray(out.column))
                            and np.array_equal(
                                np.asarray(raw[0]), np.asarray(out.dtheta), equal_nan=True
                            )
                        )
                        tk = float(
                            np.median(timeit(lambda: run(ops, sdF, sdt, tgt), repeat=args.repeat))
                        )
                        row.update(kernel_s=tk, kernel_per_s=b / tk, kernel_same_as_call=same_k)
                except (
                    Exception
                ) as e:  # a config Triton rejects (registers, shapes) is a row, not a crash
                    row = dict(
                        inputs=kind,
                        batch=b,
                        config=cfg,
                        error=f"{type(e).__name__}: {str(e)[:200]}",
                    )
                rows.append(row)
                print(json.dumps(row), flush=True)
            sdF = sdt = tgt = ref = out = (
                None  # free these buffers before the next inputs are drawn
            )
    if args.out and rows:
        os.makedirs(args.out, exist_ok=True)
        with open(os.path.join(args.out, "fused_tune.json"), "w") as fh:
            json.dump(
                dict(device=str(jax.devices()[0]), jax=jax.__version__, rows=rows), fh, indent=1
            )


if __name__ == "__main__":
    main()

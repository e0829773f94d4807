"""Grid of `stiffjax.estimate_fused` kernel configurations, and one-config runs for Nsight Compute.

    python -m benchmarks.fused_tune --grid --batches 10000000,30000000 --out DIR   # timing table
    ncu --kernel-name regex:estimate_fused --launch-skip 2 --launch-count 1 --set full \\
        python -m benchmarks.fused_tune --one 32,16,2,0,0 --batches 10000000          # counters of one launch

A configuration is ``block,col_tile,num_warps,num_stages,paired[,unroll]`` (num_stages 0 = Triton's default;
paired 1 = rows i, i + 1 interleaved so one load brings both; unroll = column tiles per loop trip, default 1).  Inputs as `benchmarks.estimator` (capacity 256, 64 active).
"""

from __future__ import annotations

import argparse
import json
import os

import jax
import numpy as np

from benchmarks.estimator import objects, setup, timeit

GRID = ("32,16,2,0,0", "32,16,2,0,1", "64,16,4,0,0", "64,16,4,0,1", "32,16,2,1,0", "32,16,2,2,0",
        "32,16,2,4,0", "32,8,2,0,0", "32,8,2,0,1", "64,8,2,0,0", "64,8,2,0,1", "128,8,4,0,0",
        "128,8,4,0,1", "16,16,1,0,0", "32,16,1,0,0", "64,16,2,0,0", "64,16,2,0,1", "32,4,1,0,0",
        "64,4,1,0,1", "128,4,2,0,0", "128,4,4,0,1", "256,4,4,0,0", "128,16,8,0,0", "16,32,2,0,0", "32,16,2,0,0,2", "32,16,2,0,0,4",
        "32,16,2,0,1,2", "32,8,2,0,0,4", "64,8,2,0,0,4", "64,16,4,0,0,2", "64,8,4,0,1,4", "32,16,4,0,0,2")


def parse(cfg):
    blk, ct, w, st, pr, *un = (int(x) for x in cfg.split(","))
    return dict(block=blk, col_tile=ct, num_warps=w, num_stages=st or None, _paired=bool(pr),
                _unroll=un[0] if un else 1)


def fn(cfg):
    from stiffjax.fused import estimate_fused

    kw = parse(cfg)
    return jax.jit(lambda m, a, c, d: estimate_fused(m, a, c, d, 10.0, **kw))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--grid", action="store_true", help="time every configuration in GRID")
    p.add_argument("--one", default=None, help="run one configuration 4 times (for ncu)")
    p.add_argument("--batches", default="10000000,30000000")
    p.add_argument("--repeat", type=int, default=10)
    p.add_argument("--out", default=None)
    args = p.parse_args(argv)
    tmap = setup()
    rows = []
    for b in (int(x) for x in args.batches.split(",")):
        sdF, sdt, tgt = jax.block_until_ready(objects(b))
        if args.one:
            f = fn(args.one)
            for _ in range(4):
                jax.block_until_ready(f(tmap, sdF, sdt, tgt))
            print(f"ran {args.one} at {b}")
            continue
        ref = None
        for cfg in GRID:
            try:
                f = fn(cfg)
                out = jax.block_until_ready(f(tmap, sdF, sdt, tgt))
                if ref is None:
                    ref = out
                same = bool(np.array_equal(np.asarray(out.column), np.asarray(ref.column))
                            and np.array_equal(np.asarray(out.dtheta), np.asarray(ref.dtheta), equal_nan=True))
                t = float(np.median(timeit(lambda: f(tmap, sdF, sdt, tgt), repeat=args.repeat)))
                row = dict(batch=b, config=cfg, median_s=t, per_s=b / t, same_as_default=same)
            except Exception as e:  # a config Triton rejects (registers, shapes) is a row, not a crash
                row = dict(batch=b, config=cfg, error=f"{type(e).__name__}: {str(e)[:200]}")
            rows.append(row)
            print(json.dumps(row), flush=True)
    if args.out and rows:
        os.makedirs(args.out, exist_ok=True)
        with open(os.path.join(args.out, "fused_tune.json"), "w") as fh:
            json.dump(dict(device=str(jax.devices()[0]), jax=jax.__version__, rows=rows), fh, indent=1)


if __name__ == "__main__":
    main()

"""Latency of one estimate on the host: jit, AOT, ``sj.RealtimeEstimator`` and the NumPy reference.

    python -m benchmarks.latency_probe [--calls 5000] [--out FILE.json]

Inputs come from the host and the result goes back to it on every call, as in a control loop.
Map as ``benchmarks.estimator_bench`` (capacity 256, 64 active columns, 3 samples).  Prints one
line per path (median and 99th percentile of ``--calls`` calls) and, with ``--out``, writes them
as JSON.
"""

import argparse
import json
import os
import time

import jax
import numpy as np

import stiffjax as sj
from benchmarks.estimator_bench import bench_latency, objects, setup


def main(argv=None):
    p = argparse.ArgumentParser(
        prog="python -m benchmarks.latency_probe", description=__doc__.split("\n\n")[0]
    )
    p.add_argument("--calls", type=int, default=5000, help="timed calls per path")
    p.add_argument("--out", default=None, help="write the rows to this JSON file")
    args = p.parse_args(argv)
    if args.calls < 1:
        raise SystemExit("latency_probe: --calls must be >= 1")
    tmap = setup()
    rows = bench_latency(tmap, args.calls)
    rt = sj.RealtimeEstimator(tmap, 10.0)
    sdF, sdt, tgt = (np.asarray(a) for a in objects(1))
    a, b, t = sdF[0], sdt[0], float(tgt[0])
    rt(a, b, t)
    ts = []
    for _ in range(args.calls):
        t0 = time.perf_counter()
        rt(a, b, t)
        ts.append(time.perf_counter() - t0)
    ts = np.array(ts)
    rows.append(
        {
            "path": "RealtimeEstimator (packed, AOT, compacted map)",
            "median_us": float(np.median(ts) * 1e6),
            "p99_us": float(np.percentile(ts, 99) * 1e6),
        }
    )
    for r in rows:
        print(f"{r['path']:50s} median {r['median_us']:8.1f} us   p99 {r['p99_us']:8.1f} us")
    if args.out:
        meta = dict(
            date=time.strftime("%Y-%m-%d"),
            device=jax.devices()[0].device_kind,
            cores=os.cpu_count(),
            jax=jax.__version__,
            calls=args.calls,
        )
        with open(args.out, "w") as f:
            json.dump(dict(meta=meta, rows=rows), f, indent=1, default=float)


if __name__ == "__main__":
    main()

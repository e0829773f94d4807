"""Quick CPU latency probe of the single-object paths (see benchmarks/estimator.py for the full
suite)."""

import time

import numpy as np

import stiffjax as sj
from benchmarks.estimator import bench_latency, objects, setup


def main(calls=5000):
    tmap = setup()
    rows = bench_latency(tmap, calls)
    rt = sj.RealtimeEstimator(tmap, 10.0)
    sdF, sdt, tgt = (np.asarray(a) for a in objects(1))
    a, b, t = sdF[0], sdt[0], float(tgt[0])
    rt(a, b, t)
    ts = []
    for _ in range(calls):
        t0 = time.perf_counter()
        rt(a, b, t)
        ts.append(time.perf_counter() - t0)
    ts = np.array(ts)
    rows.append(
        {
            "path": "RealtimeEstimator (packed, AOT, compacted map)",
            "median_us": np.median(ts) * 1e6,
            "p99_us": np.percentile(ts, 99) * 1e6,
        }
    )
    for r in rows:
        print(f"{r['path']:50s} median {r['median_us']:8.1f} us   p99 {r['p99_us']:8.1f} us")


if __name__ == "__main__":
    main()

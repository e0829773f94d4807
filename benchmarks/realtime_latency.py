"""One-object estimate latency from Python, host arrays in, result out, every path in one run.

    python -m benchmarks.realtime_latency                 # ~1 min on 2 cores
    python -m benchmarks.realtime_latency --calls 2000 --blocks 20 --out results/bench

Paths, each called with the same 64 objects in turn (force-control samples of
:func:`stiffjax.laws.sample_objects`, a map of 64 learned columns in a
capacity of 256, 64 rows, U = 10 %):

* ``RealtimeEstimator`` (numba backend: :mod:`stiffjax.host_estimator`);
* ``RealtimeEstimator(backend="xla")``: one AOT-compiled XLA call;
* ``jax.jit(estimate_unchecked)``: the library's jitted estimate;
* the NumPy reference: the estimator's algorithm vectorised per object in
  NumPy (column choice, Eq. 3, DP, the monotone generator), the one
  ``benchmarks/estimator_bench.py`` times: the yardstick of the ratio;
* ``add_curve``: a novel object learned on the numba path (checks, resample, column write).

The machine is shared, so the paths are interleaved: ``--blocks`` rounds,
each timing every path for ``--calls`` calls, so a burst of load hits all
of them alike.  Reported per path: median and p99 over all calls, the
spread of the per-block medians, and the ratio of the NumPy reference's
median to each path's, per block (median and range).  Results go to
``OUT/realtime_latency.json`` with the machine, date and commit.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import platform
import subprocess
import time

import jax
import numpy as np

import stiffjax as sj
from stiffjax import laws

from .estimator_bench import numpy_estimator


def setup(capacity=256, active=64, rows=64, objects=64):
    cdF, cdt = laws.learning_curves(laws.training_objects(active), 10.0, 32)
    tmap = sj.learn_map(cdF, cdt, rows=rows, capacity=capacity)
    objs = laws.sample_objects(jax.random.PRNGKey(1), objects)
    sdF, sdt = laws.force_samples(
        objs, sj.force_levels(10.0, 3), sensor=sj.SensorModel(), key=jax.random.PRNGKey(2)
    )
    tgt = jax.random.uniform(jax.random.PRNGKey(3), (objects,), minval=1.0, maxval=9.5)
    curves = laws.learning_curves(laws.sample_objects(jax.random.PRNGKey(4), objects), 10.0, 32)
    return (
        tmap,
        np.asarray(sdF, np.float64),
        np.asarray(sdt, np.float64),
        [float(t) for t in np.asarray(tgt)],
        tuple(np.asarray(c, np.float64) for c in curves),
    )


def numpy_reference(tmap):
    """:func:`benchmarks.estimator_bench.numpy_estimator` (the estimator with its default
    generator, vectorised per object in NumPy) called on one object."""
    run = numpy_estimator(tmap)
    return lambda a, b, t: run(a[None], b[None], np.array([t]))


def paths(tmap):
    rt = sj.RealtimeEstimator(tmap, 10.0)
    rt_xla = sj.RealtimeEstimator(tmap, 10.0, backend="xla")
    f = jax.jit(sj.estimate_unchecked, static_argnames=("order", "norm", "generator"))

    def jitted(a, b, t):  # host inputs in, host result out: what a control loop pays
        e = f(tmap, a, b, t, 10.0)
        return float(e.dtheta), bool(e.novel)

    return {
        "RealtimeEstimator (numba)": rt,
        "RealtimeEstimator (backend='xla')": rt_xla,
        "jax.jit(estimate)": jitted,
        "NumPy reference": numpy_reference(tmap),
    }


def time_block(fn, objs, calls):
    sdF, sdt, tgt = objs
    m = len(tgt)
    out = np.empty(calls)
    clock = time.perf_counter
    for c in range(calls):
        k = c % m
        a, b, t = sdF[k], sdt[k], tgt[k]
        t0 = clock()
        fn(a, b, t)
        out[c] = clock() - t0
    return out


def time_add_curve(tmap, curves, adds):
    """Seconds per RealtimeEstimator.add_curve (fresh estimators, capacity permitting)."""
    ts = []
    rt = sj.RealtimeEstimator(tmap, 10.0)
    cdF, cdt = curves
    for c in range(adds):
        if rt.size >= rt.capacity:
            rt = sj.RealtimeEstimator(tmap, 10.0)
        k = c % len(cdF)
        t0 = time.perf_counter()
        rt.add_curve(cdF[k], cdt[k], extrapolate=True)  # (ends within float32 of the range)
        ts.append(time.perf_counter() - t0)
    return np.array(ts)


def machine() -> dict:
    cpu = platform.processor()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next(line.split(":", 1)[1].strip() for line in f if "model name" in line)
    except (OSError, StopIteration):
        pass
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=False
        ).stdout.strip()
    except OSError:
        commit = ""
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "load_average": os.getloadavg(),
        "python": platform.python_version(),
        "jax": jax.__version__,
        "numpy": np.__version__,
        "date": time.strftime("%Y-%m-%d %H:%M"),
        "commit": commit,
    }


def run(calls=2000, blocks=10, adds=400):
    tmap, sdF, sdt, tgt, curves = setup()
    objs = (sdF, sdt, tgt)
    fns = paths(tmap)
    for fn in fns.values():  # warm every path
        time_block(fn, objs, 200)
    before = machine()
    per = {name: [] for name in fns}
    gc.collect()
    for _ in range(blocks):
        for name, fn in fns.items():
            per[name].append(time_block(fn, objs, calls))
    add = time_add_curve(tmap, curves, adds)
    after = machine()["load_average"]
    ref_blocks = np.array([np.median(b) for b in per["NumPy reference"]])
    rows = []
    for name, bl in per.items():
        allc = np.concatenate(bl)
        meds = np.array([np.median(b) for b in bl])
        ratio = ref_blocks / meds
        rows.append(
            {
                "path": name,
                "median_us": float(np.median(allc) * 1e6),
                "p99_us": float(np.percentile(allc, 99) * 1e6),
                "block_median_us_min": float(meds.min() * 1e6),
                "block_median_us_max": float(meds.max() * 1e6),
                "numpy_ratio_median": float(np.median(ratio)),
                "numpy_ratio_min": float(ratio.min()),
                "numpy_ratio_max": float(ratio.max()),
            }
        )
    rows.append(
        {
            "path": "RealtimeEstimator.add_curve (numba)",
            "median_us": float(np.median(add) * 1e6),
            "p99_us": float(np.percentile(add, 99) * 1e6),
            "max_us": float(add.max() * 1e6),
        }
    )
    return {
        "machine": before,
        "load_average_after": after,
        "calls_per_block": calls,
        "blocks": blocks,
        "rows": rows,
    }


def print_table(res):
    m = res["machine"]
    print(
        f"{m['cpu']} ({m['cores']} cores), load {m['load_average'][0]:.1f} -> "
        f"{res['load_average_after'][0]:.1f}, {m['date']}, commit {m['commit']}; "
        f"{res['blocks']} blocks x {res['calls_per_block']} calls"
    )
    print(
        f"{'path':38s} {'median us':>10s} {'p99 us':>9s} {'block medians us':>18s} "
        f"{'NumPy ref / path (per block)':>30s}"
    )
    for r in res["rows"]:
        if "numpy_ratio_median" in r:
            print(
                f"{r['path']:38s} {r['median_us']:10.1f} {r['p99_us']:9.1f} "
                f"{r['block_median_us_min']:8.1f}-{r['block_median_us_max']:<8.1f} "
                f"{r['numpy_ratio_median']:12.1f}x ({r['numpy_ratio_min']:.1f}-"
                f"{r['numpy_ratio_max']:.1f})"
            )
        else:
            print(
                f"{r['path']:38s} {r['median_us']:10.1f} {r['p99_us']:9.1f}   max {r['max_us']:.1f}"
            )


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m benchmarks.realtime_latency", description=__doc__)
    p.add_argument("--calls", type=int, default=2000, help="calls per path per block")
    p.add_argument("--blocks", type=int, default=10, help="interleaved rounds over the paths")
    p.add_argument("--adds", type=int, default=400, help="add_curve calls timed")
    p.add_argument("--out", default="results/bench", help="folder for realtime_latency.json")
    args = p.parse_args(argv)
    res = run(args.calls, args.blocks, args.adds)
    os.makedirs(args.out, exist_ok=True)
    from stiffjax.io import atomic_write_bytes

    atomic_write_bytes(
        os.path.join(args.out, "realtime_latency.json"),
        (json.dumps(res, indent=2) + "\n").encode(),
    )
    print_table(res)


if __name__ == "__main__":
    main()

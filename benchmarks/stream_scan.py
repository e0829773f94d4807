"""The stream scan of the Fig. 6 sweep and the README's GPU commands, measured in one run.

    python -m benchmarks.stream_scan                      # everything (GPU: ~3-5 min)
    python -m benchmarks.stream_scan --sections stream,scan --objects 8192   # a CPU-sized check

Sections (``--sections``, comma-separated; results in ``OUT/stream_scan.json``,
a short table printed last):

* ``stream``: ``run_stream(..., slots="per_object")`` vmapped over 21 U x 16
  seeds x 4,096 objects (the sweep's layout), the library's scan against
  :func:`reference_per_object` (the straightforward scan, every step an
  :func:`stiffjax.estimate_unchecked` against the whole map) in the same run:
  first call (compile) and median.
* ``scan``: the Fig. 6 sweep's scan alone, 21 U x 3 seeds x ``--objects``
  (default 65,536) analytic position-control streams, with the bytes-moved
  roofline: per step the rows around each sample's force over every
  candidate column (``2 n x capacity`` float32 per seed) plus each (U, seed)
  mask (``capacity`` bytes, read by the argmin), against the
  measured time: achieved GB/s and the fraction of the card's bandwidth.
  The reference is timed too with ``--reference-scan`` (slow at 65,536).
  Also the device memory of the compiled sweep (XLA's ``memory_analysis``)
  at two sizes, hence the largest stream the card holds, and from the
  scan's quadratic cost the largest it sweeps in 10 minutes.
* ``readme``: ``python -m sweeps.umbral --platform gripper --objects 65536
  --seeds 3 --u-batch 0`` exactly as the README has it, and with default
  options (``--seeds 3``), each from a cold start (fresh compilation and
  trace caches, empty output folder) in a subprocess: wall time, the
  sweep's own ``timing.json`` (simulation / estimation) and the chunk it
  chose (``config.json``).  ``--readme-objects`` changes the size.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import jax
import jax.numpy as jnp
import numpy as np

import stiffjax as sj
from stiffjax import laws
from stiffjax.estimator import estimate_unchecked
from stiffjax.status import Status
from stiffjax.topomap import mean_over_rows, row_coords
from stiffjax.types import StreamOut

UMBRALS_21 = (
    0,
    5,
    10,
    15,
    20,
    30,
    40,
    50,
    60,
    70,
    80,
    90,
    100,
    125,
    150,
    200,
    300,
    500,
    700,
    1e3,
    1e6,
)
# HBM bandwidth of the cards this project is lent (GB/s, vendor figures)
PEAK_GBS = {"H100": 3350.0, "H200": 4800.0}


def reference_per_object(tmap, stream, umbral, order=2, norm="training", generator="monotone"):
    """``run_stream(..., slots="per_object")`` written straightforwardly: each step runs
    :func:`stiffjax.estimate_unchecked` against the whole map with the current mask: the
    yardstick of this benchmark (the tests hold the scan against ``tests/npref.py``)."""
    columns = sj.stream_columns(tmap, stream)
    dtype = tmap.z.dtype
    n_obj = np.shape(stream.target_dF)[0]
    size0 = tmap.size
    xs = (
        jnp.asarray(stream.samples_dF, dtype),
        jnp.asarray(stream.samples_dtheta, dtype),
        jnp.asarray(stream.target_dF, dtype),
        columns,
        jnp.arange(n_obj, dtype=jnp.int32),
    )
    z_all = jax.lax.dynamic_update_slice_in_dim(tmap.z, columns.T, size0, axis=1)
    mean_all = jax.lax.dynamic_update_slice_in_dim(
        tmap.col_mean, mean_over_rows(columns.T), size0, 0
    )
    base = tmap._replace(z=z_all, col_mean=mean_all)
    u = jnp.asarray(umbral, dtype)

    def step(carry, x):
        active, size, dropped = carry
        s_dF, s_dt, t_dF, col, k = x
        tm = base._replace(active=active, size=size, dropped=dropped)
        est = estimate_unchecked(
            tm, s_dF, s_dt, t_dF, u, order=order, norm=norm, generator=generator
        )
        slot = size0 + k
        room = slot < tmap.capacity
        added = est.novel & room
        j = jnp.minimum(slot, tmap.capacity - 1)
        active = jax.lax.dynamic_update_slice_in_dim(active, (active[j] | added)[None], j, 0)
        size = size + added.astype(jnp.int32)
        dropped = dropped + (est.novel & ~room).astype(jnp.int32)
        i, t = row_coords(tm, t_dF)
        own = col[i] * (1.0 - t) + col[i + 1] * t
        cap = jnp.where(est.novel & ~room, int(Status.CAPACITY_FULL), 0).astype(jnp.int32)
        out = (
            jnp.where(added, own, est.dtheta),
            est.dp,
            jnp.where(added, slot, est.column),
            est.novel,
            added,
            size,
            est.status | cap,
        )
        return (active, size, dropped), out

    (active, size, dropped), out = jax.lax.scan(step, (tmap.active, tmap.size, tmap.dropped), xs)
    final = tmap._replace(active=active, size=size, dropped=dropped, z=None, col_mean=None)
    return StreamOut(*out, tmap=final)


def library_per_object(tmap, stream, umbral):
    out = sj.run_stream(tmap, stream, umbral, slots="per_object")
    return out._replace(tmap=out.tmap._replace(z=None, col_mean=None, active=None))


def sweep(fn):
    """vmap over U (outer) and seeds (inner), as sweeps.stream_sweep.sweep_fn lays it out."""
    per_seed = jax.vmap(fn, in_axes=(None, 0, None))
    return jax.jit(jax.vmap(per_seed, in_axes=(None, None, 0)))


def streams(n_seeds, n_obj, mode="position", seed=0):
    """Analytic streams [seeds, objects] and a map of 8 training curves with room for all."""
    # (every step jitted: a few compiles instead of hundreds of eager ones)
    curves = jax.jit(laws.learning_curves, static_argnames=("points",))
    cdF, cdt = curves(laws.training_objects(8), 10.0, points=32)
    sj.check_curves(cdF, cdt)
    tmap = jax.jit(sj.learn_map, static_argnames=("rows", "capacity"))(
        cdF, cdt, rows=64, capacity=8 + n_obj
    )
    policy = jax.jit(sj.fit_position_policy, static_argnames=("n",))(cdF, cdt, n=3)
    sampled = jax.jit(laws.sample_objects, static_argnames=("n",))
    pos = jax.jit(laws.position_samples, static_argnames=("n",))
    out = []
    for s in range(n_seeds):
        k = jax.random.split(jax.random.PRNGKey(seed * 1000 + s), 4)
        objs = sampled(k[0], n=n_obj)
        if mode == "position":
            sdF, sdt = pos(objs, policy, n=3, sensor=sj.SensorModel(), key=k[1])
        else:
            sdF, sdt = laws.force_samples(
                objs, sj.force_levels(10.0, 3), sensor=sj.SensorModel(), key=k[1]
            )
        cdF_o, cdt_o = curves(objs, 10.0, points=32, sensor=sj.SensorModel(), key=k[2])
        tgt = jax.random.uniform(k[3], (n_obj,), minval=1.0, maxval=9.5)
        out.append(sj.Stream(sdF, sdt, cdF_o, cdt_o, tgt))
    return tmap, jax.tree_util.tree_map(lambda *x: jnp.stack(x), *out)


def timed(f, *args, repeat=3):
    t0 = time.perf_counter()
    out = jax.block_until_ready(f(*args))
    first = time.perf_counter() - t0
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        jax.block_until_ready(f(*args))
        ts.append(time.perf_counter() - t0)
    return out, first, float(np.median(ts))


def section_stream(n_u=21, n_seeds=16, n_obj=4096):
    tmap, st = streams(n_seeds, n_obj, mode="force")
    us = jnp.linspace(0.0, 200.0, n_u)
    rows = []
    outs = {}
    for name, fn in (("library", library_per_object), ("reference", reference_per_object)):
        outs[name], first, med = timed(sweep(fn), tmap, st, us)
        rows.append({"scan": name, "first_call_s": first, "median_s": med})
    same = bool(
        np.array_equal(outs["library"].map_size, outs["reference"].map_size)
        and np.array_equal(outs["library"].novel, outs["reference"].novel)
        and np.allclose(outs["library"].dtheta, outs["reference"].dtheta, rtol=1e-6, atol=1e-6)
    )
    return {"U": n_u, "seeds": n_seeds, "objects": n_obj, "rows": rows, "equal": same}


def scan_bytes(n_obj, capacity, n_seeds, n_u, n=3):
    """Bytes one sweep's scan must move: per step, 2n interpolation rows over every candidate
    column per seed (float32) and every (U, seed) mask (bool, read by the argmin; its one-byte
    update is left out), the rest (the chosen column's few cells, scalars) being negligible."""
    rows = n_seeds * 2 * n * capacity * 4
    masks = n_seeds * n_u * capacity
    return {
        "per_step": rows + masks,
        "rows_per_step": rows,
        "masks_per_step": masks,
        "total": n_obj * (rows + masks),
    }


def device_memory(fn, tmap, st, us):
    c = sweep(fn).lower(tmap, st, us).compile()
    m = c.memory_analysis()
    return int(m.argument_size_in_bytes + m.output_size_in_bytes + m.temp_size_in_bytes)


def section_scan(n_obj, reference=False, n_seeds=3, unrolls=(1,)):
    import stiffjax.stream

    us = jnp.asarray(UMBRALS_21, jnp.float32)
    tmap, st = streams(n_seeds, n_obj)
    by_unroll = {}
    for u in unrolls:  # (each a fresh jit: the unroll is read at trace time)
        stiffjax.stream.SCAN_UNROLL = u
        out, first, med = timed(sweep(library_per_object), tmap, st, us, repeat=2)
        by_unroll[u] = {"first_call_s": first, "median_s": med}
    best = min(by_unroll, key=lambda u: by_unroll[u]["median_s"])
    stiffjax.stream.SCAN_UNROLL = unrolls[0]
    first, med = by_unroll[unrolls[0]]["first_call_s"], by_unroll[unrolls[0]]["median_s"]
    res = {
        "U": len(UMBRALS_21),
        "seeds": n_seeds,
        "objects": n_obj,
        "capacity": tmap.capacity,
        "first_call_s": first,
        "median_s": med,
        "map_size_U0": int(out.map_size[0, 0, -1]),
        "map_sizes": np.asarray(out.map_size[:, 0, -1]).tolist(),
        "unroll": unrolls[0],
        "by_unroll": by_unroll,
        "fastest_unroll": best,
    }
    b = scan_bytes(n_obj, tmap.capacity, n_seeds, len(UMBRALS_21))
    res["bytes"] = b
    res["achieved_GBs"] = b["total"] / med / 1e9
    kind = jax.devices()[0].device_kind
    peak = next((v for k, v in PEAK_GBS.items() if k in kind), None)
    res["roofline_s"] = b["total"] / (peak * 1e9) if peak else None
    res["steps_per_s"] = n_obj / med
    res["us_per_step"] = med / n_obj * 1e6
    if reference:
        _, rfirst, rmed = timed(sweep(reference_per_object), tmap, st, us, repeat=1)
        res["reference"] = {"first_call_s": rfirst, "median_s": rmed}
    # memory: two sizes, per object slope, the card's limit
    small = max(min(1024, n_obj // 2), n_obj // 8)
    t_s, st_s = streams(n_seeds, small)
    mem_small = device_memory(library_per_object, t_s, st_s, us)
    mem_big = device_memory(library_per_object, tmap, st, us)
    per_obj = (mem_big - mem_small) / (n_obj - small)
    stats = jax.devices()[0].memory_stats() or {}
    limit = stats.get("bytes_limit")
    res["memory"] = {
        "bytes": {small: mem_small, n_obj: mem_big},
        "per_object": per_obj,
        "bytes_limit": limit,
        "largest_stream_memory": int(limit / per_obj) if limit else None,
    }
    # time: the scan is linear in steps times capacity: t = a n + b n^2 through the two sizes
    _, _, med_s = timed(sweep(library_per_object), t_s, st_s, us, repeat=2)
    b2 = (med / n_obj - med_s / small) / (n_obj - small)
    a = med / n_obj - b2 * n_obj
    roots = np.roots([b2, a, -600.0]) if b2 > 0 else []
    res["largest_stream_10min"] = int(max(r.real for r in roots)) if len(roots) else None
    res["time_small"] = {"objects": small, "median_s": med_s}
    return res


def cold_sweep(args_list, objects, label):
    with tempfile.TemporaryDirectory(prefix="stiffjax_cold_") as tmp:
        out = os.path.join(tmp, "out")
        env = dict(os.environ, STIFFJAX_JAX_CACHE=os.path.join(tmp, "jax_cache"))
        cmd = [
            sys.executable,
            "-m",
            "sweeps.umbral",
            "--platform",
            "gripper",
            "--objects",
            str(objects),
            "--seeds",
            "3",
            *args_list,
            "--out",
            out,
            "--no-progress",
        ]
        t0 = time.perf_counter()
        p = subprocess.run(cmd, env=env, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        res = {"label": label, "command": " ".join(cmd[1:]), "wall_s": wall, "rc": p.returncode}
        if p.returncode:
            res["stderr_tail"] = p.stderr[-2000:]
            return res
        with open(os.path.join(out, "timing.json")) as f:
            res["timing"] = json.load(f)
        with open(os.path.join(out, "config.json")) as f:
            cfg = json.load(f)
        res["chunk"] = cfg.get("chunk_chosen", cfg.get("options", {}).get("chunk"))
        return res


def section_readme(objects):
    return [
        cold_sweep(["--u-batch", "0"], objects, "README command (--u-batch 0)"),
        cold_sweep([], objects, "default options"),
    ]


def print_table(res):
    print(f"\n{res['device']} | {res['date']} | commit {res['commit']}")
    if "stream" in res:
        s = res["stream"]
        for r in s["rows"]:
            print(
                f"stream {s['U']} U x {s['seeds']} seeds x {s['objects']:,} [{r['scan']}]: "
                f"median {r['median_s'] * 1e3:.1f} ms, first call {r['first_call_s']:.2f} s"
            )
        print(f"  results equal to the reference: {s['equal']}")
    if "scan" in res:
        s = res["scan"]
        b = s["bytes"]
        print(
            f"scan {s['U']} U x {s['seeds']} seeds x {s['objects']:,} (capacity {s['capacity']:,}):"
            f" median {s['median_s']:.3f} s ({s['us_per_step']:.1f} us/step), first call "
            f"{s['first_call_s']:.2f} s"
        )
        rl = f"{s['roofline_s']:.3f} s" if s["roofline_s"] else "n/a"
        print(
            f"  bytes/step {b['per_step'] / 1e6:.2f} MB (rows {b['rows_per_step'] / 1e6:.2f}, "
            f"masks {b['masks_per_step'] / 1e6:.2f}), total {b['total'] / 1e9:.1f} GB; achieved "
            f"{s['achieved_GBs']:.0f} GB/s; bandwidth roofline {rl}"
        )
        if "reference" in s:
            print(f"  reference scan: median {s['reference']['median_s']:.3f} s")
        for u, r in s["by_unroll"].items():
            print(
                f"  unroll {u}: median {r['median_s']:.3f} s, first call {r['first_call_s']:.2f} s"
            )
        m = s["memory"]
        print(
            f"  device memory {m['per_object']:.0f} B/object -> largest stream held "
            f"{m['largest_stream_memory'] or 'n/a'}; swept in 10 min: {s['largest_stream_10min']}"
        )
    for r in res.get("readme", []):
        if r["rc"]:
            print(f"{r['label']}: FAILED rc={r['rc']}\n{r.get('stderr_tail', '')}")
            continue
        t = r["timing"]
        print(
            f"{r['label']}: wall {r['wall_s']:.1f} s (sweep {t['wall_s']:.1f}, simulate "
            f"{t['simulate_s']:.1f}, estimate {t['estimate_s']:.1f}), chunk {r['chunk']}"
        )


def main(argv=None):
    p = argparse.ArgumentParser(
        prog="python -m benchmarks.stream_scan",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--sections", default="stream,scan,readme")
    p.add_argument("--objects", type=int, default=65536, help="stream length of the scan section")
    p.add_argument("--readme-objects", type=int, default=65536)
    p.add_argument("--stream-objects", type=int, default=4096, help="stream section's length")
    p.add_argument("--stream-seeds", type=int, default=16, help="stream section's seeds")
    p.add_argument("--reference-scan", action="store_true", help="also time the reference scan")
    p.add_argument(
        "--unroll",
        default="1,4",
        help="stiffjax.stream.SCAN_UNROLL values to time in the scan section (the first is kept)",
    )
    p.add_argument("--out", default="results/bench")
    args = p.parse_args(argv)
    sections = args.sections.split(",")
    from .realtime_latency import machine

    m = machine()
    res = {
        "device": f"{jax.devices()[0].device_kind} ({jax.default_backend()})",
        "date": m["date"],
        "commit": m["commit"],
        "jax": jax.__version__,
    }
    if "stream" in sections:
        res["stream"] = section_stream(n_seeds=args.stream_seeds, n_obj=args.stream_objects)
    if "scan" in sections:
        unrolls = tuple(int(u) for u in args.unroll.split(","))
        res["scan"] = section_scan(args.objects, reference=args.reference_scan, unrolls=unrolls)
    if "readme" in sections:
        res["readme"] = section_readme(args.readme_objects)
    from stiffjax.io import atomic_write_bytes

    os.makedirs(args.out, exist_ok=True)
    atomic_write_bytes(
        os.path.join(args.out, "stream_scan.json"),
        (json.dumps(res, indent=2, default=str) + "\n").encode(),
    )
    print_table(res)
    return res


if __name__ == "__main__":
    main()

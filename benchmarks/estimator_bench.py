"""Estimator benchmarks: single-object latency, batch throughput, the U-sweep stream.

    python -m benchmarks.estimator_bench                      # all sections, sizes for this CPU
    python -m benchmarks.estimator_bench --sections latency
    python -m benchmarks.estimator_bench --batches 1,1000,1000000,10000000 --out results/bench

Every number is measured in this run, on this machine; the NumPy reference
loop over objects (tests/npref.py's algorithm, vectorised per object) runs
in the same call so the ratio is like for like.  Results go to
``OUT/estimator.json`` and a Markdown table is printed.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import jax
import jax.numpy as jnp
import numpy as np

import stiffjax as sj
from stiffjax import laws

from .workload import inputs, objects, setup, timeit


# ------------------------------------------------------------------ latency
def bench_latency(tmap, calls=2000):
    sdF, sdt, tgt = (np.asarray(a) for a in objects(1))
    s_dF, s_dt, t = sdF[0], sdt[0], float(tgt[0])
    f = jax.jit(sj.estimate_unchecked, static_argnames=("order", "norm"))

    def call():  # host inputs in, host result out: what a control loop pays
        e = f(tmap, s_dF, s_dt, t, 10.0)
        return float(e.dtheta), bool(e.novel)

    call()
    ts = np.array([_timed(call) for _ in range(calls)])
    aot = f.lower(tmap, s_dF, s_dt, t, 10.0).compile()

    def call_aot():
        e = aot(tmap, s_dF, s_dt, t, 10.0)
        return float(e.dtheta), bool(e.novel)

    call_aot()
    ta = np.array([_timed(call_aot) for _ in range(calls)])
    # the NumPy reference for one object
    ref = numpy_estimator(tmap)
    tn = np.array(
        [_timed(lambda: ref(s_dF[None], s_dt[None], np.array([t]))) for _ in range(calls)]
    )
    return [
        {
            "path": "jax.jit(estimate), host in/out",
            "median_us": np.median(ts) * 1e6,
            "p99_us": np.percentile(ts, 99) * 1e6,
        },
        {
            "path": "AOT .lower().compile(), host in/out",
            "median_us": np.median(ta) * 1e6,
            "p99_us": np.percentile(ta, 99) * 1e6,
        },
        {
            "path": "NumPy reference, one object",
            "median_us": np.median(tn) * 1e6,
            "p99_us": np.percentile(tn, 99) * 1e6,
        },
    ]


def _timed(fn):
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


# ------------------------------------------------------------------ NumPy reference
def numpy_estimator(tmap):
    """Vectorised-per-object NumPy estimator (float32 like the JAX one, the default monotone
    generator), a loop-free baseline."""
    z = np.asarray(tmap.z)[:, : int(tmap.size)]
    step = float(tmap.row_dF[1] - tmap.row_dF[0])
    gap = float(tmap.gap)
    R = z.shape[0]

    def run(s_dF, s_dt, tgt, umbral=10.0):
        pos = s_dF / step
        i = np.clip(np.floor(pos), 0, R - 2).astype(int)
        t = (pos - i)[..., None]
        zs = z[i] * (1 - t) + z[i + 1] * t  # [B, n, C]
        j = np.argmin(((s_dt[..., None] - zs) ** 2).sum(1), axis=1)
        zn = np.take_along_axis(zs, j[:, None, None], 2)[..., 0]
        d = s_dt**2 - zn**2
        err = np.sign(d) * np.sqrt(np.abs(d))
        dp = np.abs(err).max(1)
        pt = tgt / step
        it = np.clip(np.floor(pt), 0, R - 2).astype(int)
        tt = pt - it
        zt = z[it, j] * (1 - tt) + z[it + 1, j] * tt
        # the monotone generator (stiffjax.displacement): knots (0, 0) and the samples' running
        # maxima; a power of the column between the knots around the target, the column scaled
        # through the first sample below it, the last segment's exponent (capped) beyond
        zero = np.zeros((len(tgt), 1), s_dF.dtype)
        kF = np.concatenate([zero, np.maximum.accumulate(s_dF, 1)], 1)
        kT = np.concatenate([zero, np.maximum.accumulate(s_dt, 1)], 1)
        kZ = np.concatenate([zero, np.maximum.accumulate(zn, 1)], 1)
        n = s_dF.shape[1]
        above = (kF[:, 1:] <= tgt[:, None]).sum(1)
        a = np.minimum(above, n - 1)
        rows_ = np.arange(len(tgt))
        Fa, Ta, Za = kF[rows_, a], kT[rows_, a], kZ[rows_, a]
        Fb, Tb, Zb = kF[rows_, a + 1], kT[rows_, a + 1], kZ[rows_, a + 1]
        beyond = above >= n
        with np.errstate(divide="ignore", invalid="ignore"):
            lz = np.log(np.where(Zb > 0, Zb, 1) / np.where(Za > 0, Za, 1))
            power_ok = (a > 0) & (Za > 0) & (Ta > 0) & (lz > 1e-4)
            p = np.log(np.where(Tb > 0, Tb, 1) / np.where(Ta > 0, Ta, 1)) / np.where(
                power_ok, lz, 1
            )
            p = np.where(beyond, np.minimum(p, 4.0), p)
            Tr, Zr = np.where(beyond, Tb, Ta), np.where(beyond, Zb, Za)
            power = Tr * (np.where(zt > 0, zt, 1) / np.where(Zr > 0, Zr, 1)) ** p
            lin_z = Ta + (Tb - Ta) * (zt - Za) / np.where(Zb > Za, Zb - Za, 1)
            lin_f = np.where(
                Fb > Fa, Ta + (Tb - Ta) * (tgt - Fa) / np.where(Fb > Fa, Fb - Fa, 1), Tb
            )
        v = np.where(power_ok, np.where(zt > 0, power, 0), np.where(Zb > Za, lin_z, lin_f))
        v = np.where(beyond, np.maximum(v, Tb), np.clip(v, Ta, Tb))
        return v, dp > umbral / 100 * gap

    return run


# ------------------------------------------------------------------ throughput
# (block, col_tile, num_warps) of the fused kernel over its per-object layout (the inputs here are
# [objects, n]); the first is the default (stiffjax.fused.DEFAULT_CONFIG["per_object"])
FUSED_CONFIGS = (
    (128, 8, 4),
    (128, 4, 2),
    (64, 4, 1),
    (256, 4, 4),
    (32, 16, 2),
)


def _fused_fn(block, col_tile, warps, baked=None):
    """The fused kernel jitted with the map as an argument (run-time tile bound),
    or with ``baked`` closed over (a constant: unrolled tiles)."""
    from stiffjax.fused import estimate_fused

    if baked is not None:
        return jax.jit(
            lambda m, a, c, d: estimate_fused(
                baked, a, c, d, 10.0, block=block, col_tile=col_tile, num_warps=warps
            )
        )
    return jax.jit(
        lambda m, a, c, d: estimate_fused(
            m, a, c, d, 10.0, block=block, col_tile=col_tile, num_warps=warps
        )
    )


def xla_batched(tmap, sdF, sdt, tgt, umbral=10.0):
    """Δθ_T written at batch level for XLA (no vmap): the per-sample reads and
    the sum of squares unrolled into one expression, the chosen column re-read
    by a second gather, so the only consumer of the ``[B, C]`` reads is the
    argmin (a candidate for one reduction fusion).  A benchmark variant."""
    from stiffjax.displacement import monotone_displacement
    from stiffjax.topomap import row_coords

    i, w = row_coords(tmap, sdF)
    n = sdF.shape[1]
    sse = 0.0
    for k in range(n):
        zk = tmap.z[i[:, k]] * (1 - w[:, k, None]) + tmap.z[i[:, k] + 1] * w[:, k, None]
        sse = sse + (sdt[:, k, None] - zk) ** 2
    j = jnp.argmin(jnp.where(tmap.active, sse, jnp.inf), axis=1)
    zn = tmap.z[i, j[:, None]] * (1 - w) + tmap.z[i + 1, j[:, None]] * w
    it, wt = row_coords(tmap, tgt)
    zt = tmap.z[it, j] * (1 - wt) + tmap.z[it + 1, j] * wt
    dtheta, _ = monotone_displacement(tuple(sdF.T), tuple(sdt.T), tuple(zn.T), tgt, zt)
    return dtheta


def bench_throughput(
    tmap, batches, repeat=10, chunk=65536, fused=True, fused_configs=FUSED_CONFIGS
):
    """Estimates/s per batch size and method.

    ``out`` says what the timed function returns: ``dtheta`` only (XLA then
    drops the other fields' work) or the ``full`` :class:`Estimate`.  The
    fused kernel always computes and writes every field.
    """
    rows = []
    compact = sj.compact_map(tmap)
    on_gpu = jax.default_backend() == "gpu"
    for b in batches:
        sdF, sdt, tgt = objects(min(b, 1_000_000))
        if b > sdF.shape[0]:  # tile a million distinct objects up to the batch
            reps = -(-b // sdF.shape[0])
            sdF, sdt, tgt = (
                jnp.tile(a, (reps,) + (1,) * (a.ndim - 1))[:b] for a in (sdF, sdt, tgt)
            )
        variants = [
            ("vmap, full capacity", "dtheta", tmap, None),
            ("vmap, compacted to active", "dtheta", compact, None),
            ("vmap, compacted to active", "full", compact, None),
        ]
        if b >= 4 * chunk:
            variants.append((f"lax.map chunks of {chunk}, compacted", "dtheta", compact, chunk))
        variants.append(("XLA batch-level, unrolled samples, compacted", "dtheta", compact, "xla"))
        fns = {}
        for label, out, m, ch in variants:
            if ch == "xla":
                fns[(label, out)] = (m, jax.jit(xla_batched))
            elif out == "dtheta":
                fns[(label, out)] = (
                    m,
                    jax.jit(
                        lambda m, a, c, d, ch=ch: (
                            sj.estimate_batch(m, a, c, d, 10.0, chunk=ch).dtheta
                        )
                    ),
                )
            else:
                fns[(label, out)] = (
                    m,
                    jax.jit(
                        lambda m, a, c, d, ch=ch: sj.estimate_batch(m, a, c, d, 10.0, chunk=ch)
                    ),
                )
        if fused and (on_gpu or b <= 1000):  # the interpreter off GPU is only a smoke test
            for blk, ct, w in fused_configs if on_gpu else fused_configs[:1]:
                name = f"fused Pallas kernel, full capacity, block {blk}, col_tile {ct}, warps {w}"
                fns[(name, "full")] = (tmap, _fused_fn(blk, ct, w))
            for blk, ct, w in fused_configs[:3] if on_gpu else ():
                fns[
                    (
                        f"fused Pallas kernel, map baked in (unrolled tiles), block {blk}, "
                        f"col_tile {ct}, warps {w}",
                        "full",
                    )
                ] = (tmap, _fused_fn(blk, ct, w, baked=tmap))
        for (label, out), (m, f) in fns.items():
            try:
                t0 = time.perf_counter()
                jax.block_until_ready(f(m, sdF, sdt, tgt))
                first = time.perf_counter() - t0
                ts = timeit(lambda: f(m, sdF, sdt, tgt), repeat=repeat)
            except Exception as e:  # e.g. out of device memory at the largest batch
                rows.append(
                    {
                        "batch": b,
                        "method": label,
                        "out": out,
                        "capacity": m.capacity,
                        "median_s": float("nan"),
                        "estimates_per_s": float("nan"),
                        "first_call_s": float("nan"),
                        "error": f"{type(e).__name__}: {str(e)[:200]}",
                    }
                )
                continue
            rows.append(
                {
                    "batch": b,
                    "method": label,
                    "out": out,
                    "capacity": m.capacity,
                    "median_s": float(np.median(ts)),
                    "estimates_per_s": b / float(np.median(ts)),
                    "first_call_s": first,
                }
            )
        if b <= 1_000_000:
            ref = numpy_estimator(tmap)
            a, c, d = (np.asarray(x) for x in (sdF, sdt, tgt))
            tn = timeit(lambda: ref(a, c, d), repeat=max(1, min(repeat, 3)), warmup=1)
            rows.append(
                {
                    "batch": b,
                    "method": "NumPy reference (vectorised)",
                    "out": "dtheta",
                    "capacity": int(tmap.size),
                    "median_s": float(np.median(tn)),
                    "estimates_per_s": b / float(np.median(tn)),
                }
            )
    return rows


def check_fused(tmap, n=1_000_000):
    """Fused kernel vs vmap(estimate) on the same objects: the worst disagreement.

    Three input kinds (``benchmarks.workload.inputs``): force-control samples per object, the same
    with the ΔF levels shared (``[n]``), and position-control samples (per-object ΔF,
    extrapolate=True)."""
    from stiffjax.fused import estimate_fused

    res = {}
    for kind in ("force", "shared", "position"):
        sdF, sdt, tgt = inputs(kind, n)
        ext = kind == "position"
        full = jnp.broadcast_to(sdF, sdt.shape)
        ref = jax.jit(lambda m, a, c, d: sj.estimate_batch(m, a, c, d, 10.0, extrapolate=ext))(
            tmap, full, sdt, tgt
        )
        out = jax.jit(lambda m, a, c, d: estimate_fused(m, a, c, d, 10.0, extrapolate=ext))(
            tmap, sdF, sdt, tgt
        )
        rel = lambda f: float(
            jnp.max(jnp.abs(getattr(out, f) - getattr(ref, f)) / (jnp.abs(getattr(ref, f)) + 1e-3))
        )
        res[kind] = {
            "objects": n,
            "dtheta_max_rel": rel("dtheta"),
            "dp_max_rel": rel("dp"),
            "dtheta_bit_identical": float(jnp.mean(out.dtheta == ref.dtheta)),
            "column_agree": float(jnp.mean(out.column == ref.column)),
            "novel_agree": float(jnp.mean(out.novel == ref.novel)),
            "status_agree": float(jnp.mean(out.status == ref.status)),
        }
    return res


def roofline(repeat=20):
    """Measured copy bandwidth and the per-estimate work of the default case.

    Per estimate (3 samples, 64 active columns): HBM bytes = 7 input floats
    + the full Estimate (dtheta, dp, column, novel, err x3, err_T, Z_T,
    U_abs, status = 11 words) = 72 B; arithmetic = 64 x 3 x 6 flops for the
    column scan (lerp 3, difference 1, square-accumulate 2) + ~100 for the
    rest ~ 1.25 kflop.
    """
    x = jnp.ones((1 << 28,), jnp.float32)  # 1 GiB
    f = jax.jit(lambda x: x * 1.0001)
    ts = timeit(lambda: f(x), repeat=repeat)
    bw = 2 * x.nbytes / float(np.median(ts))
    y = jnp.ones((1 << 24,), jnp.float32)

    def chain(v):  # one fused elementwise kernel of 512 dependent FMAs per element
        for _ in range(512):
            v = v * 0.999 + 0.001
        return v

    g = jax.jit(chain)
    tf = timeit(lambda: g(y), repeat=5)
    flops = 2 * 512 * y.size / float(np.median(tf))
    return {
        "copy_bandwidth_B_per_s": bw,
        "fma_flops_per_s": flops,
        "bytes_per_estimate": 72,
        "flops_per_estimate": 64 * 3 * 6 + 100,
        "memory_bound_estimates_per_s": bw / 72,
        "compute_bound_estimates_per_s": flops / (64 * 3 * 6 + 100),
    }


# ------------------------------------------------------------------ stream sweep
def bench_stream(n_u=21, n_seeds=16, n_obj=4096, rows=64, repeat=3):
    train = laws.training_objects(8)
    tmap = sj.learn_map(*laws.learning_curves(train, 10.0, 32), rows=rows, capacity=8 + n_obj)
    streams = []
    for s in range(n_seeds):
        objs = laws.sample_objects(jax.random.PRNGKey(100 + s), n_obj)
        sdF, sdt = laws.force_samples(
            objs, sj.force_levels(10.0, 3), sensor=sj.SensorModel(), key=jax.random.PRNGKey(200 + s)
        )
        cdF, cdt = laws.learning_curves(
            objs, 10.0, 32, sensor=sj.SensorModel(), key=jax.random.PRNGKey(300 + s)
        )
        streams.append(
            sj.Stream(
                sdF,
                sdt,
                cdF,
                cdt,
                jax.random.uniform(jax.random.PRNGKey(400 + s), (n_obj,), minval=1, maxval=9.5),
            )
        )
    stream = jax.tree_util.tree_map(lambda *x: jnp.stack(x), *streams)
    us = jnp.linspace(0.0, 200.0, n_u)
    rows = []
    for slots in ("compact", "per_object"):
        f = jax.jit(
            jax.vmap(
                jax.vmap(
                    lambda st, u: sj.run_stream(tmap, st, u, slots=slots).dtheta, in_axes=(None, 0)
                ),
                in_axes=(0, None),
            )
        )
        t0 = time.perf_counter()
        jax.block_until_ready(f(stream, us))
        compile_s = time.perf_counter() - t0
        ts = timeit(lambda: f(stream, us), repeat=repeat, warmup=1)
        med = float(np.median(ts))
        rows.append(
            {
                "slots": slots,
                "U": n_u,
                "seeds": n_seeds,
                "objects": n_obj,
                "capacity": tmap.capacity,
                "first_call_s": compile_s,
                "median_s": med,
                "object_estimates_per_s": n_u * n_seeds * n_obj / med,
            }
        )
    return rows


def markdown(title, rows):
    if not rows:
        return ""
    cols = list(rows[0])
    out = [f"### {title}", "", "| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for r in rows:
        out.append(
            "| "
            + " | ".join(f"{v:.4g}" if isinstance(v, float) else str(v) for v in r.values())
            + " |"
        )
    return "\n".join(out) + "\n"


def main(argv=None):
    p = argparse.ArgumentParser(
        prog="python -m benchmarks.estimator_bench", description=__doc__.split("\n\n")[0]
    )
    p.add_argument(
        "--sections",
        default="latency,throughput,stream",
        help="comma list of latency, throughput, stream, fused_check, roofline",
    )
    p.add_argument("--batches", default="1,100,10000,1000000")
    p.add_argument(
        "--stream", default="21,16,4096", help="U values, seeds, objects for the stream section"
    )
    p.add_argument("--calls", type=int, default=2000)
    p.add_argument(
        "--check-objects", type=int, default=1_000_000, help="objects per kind in fused_check"
    )
    p.add_argument(
        "--no-fused", action="store_true", help="skip the Pallas kernel in the throughput section"
    )
    p.add_argument("--out", default="results/bench")
    args = p.parse_args(argv)
    dev = jax.devices()[0]
    meta = {
        "date": time.strftime("%Y-%m-%d"),
        "device": dev.device_kind,
        "platform": dev.platform,
        "cpu": platform.processor() or platform.machine(),
        "cores": os.cpu_count(),
        "jax": jax.__version__,
    }
    print(json.dumps(meta))
    res = {"meta": meta}
    tmap = setup()
    sections = args.sections.split(",")
    if "latency" in sections:
        res["latency"] = bench_latency(tmap, args.calls)
        print(markdown("Latency, one object (capacity 256, 64 active)", res["latency"]))
    if "throughput" in sections:
        res["throughput"] = bench_throughput(
            tmap, [int(b) for b in args.batches.split(",")], fused=not args.no_fused
        )
        print(markdown("Throughput, vmap(estimate) and the fused kernel", res["throughput"]))
    if "fused_check" in sections:
        res["fused_check"] = check_fused(tmap, args.check_objects)
        print(json.dumps(res["fused_check"]))
    if "roofline" in sections:
        res["roofline"] = roofline()
        print(json.dumps(res["roofline"]))
    if "stream" in sections:
        u, s, n = (int(x) for x in args.stream.split(","))
        res["stream"] = bench_stream(u, s, n)
        print(markdown("Stream sweep, vmap over U and seeds of run_stream", res["stream"]))
    os.makedirs(args.out, exist_ok=True)
    with open(os.path.join(args.out, "estimator.json"), "w") as f:
        json.dump(res, f, indent=2, default=float)


if __name__ == "__main__":
    main()

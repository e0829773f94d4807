"""The benchmark suites, one function each, registered by name with :func:`benchmarks.runner.suite`.

To add a suite, write one function that takes the :class:`benchmarks.runner.Context` and returns
its headline rows, and register it with ``@suite``::

    @suite("control-loop", "1 kHz control loop: missed deadlines")    # gpu=True if it needs one
    def control_loop(ctx):
        n = ctx.pick(small=50, cpu=1000, gpu=1000)                 # per --size and card
        ctx.py("-m", "benchmarks.control_loop", "--ticks", str(n), "--out", ctx.scratch("cl.json"),
               timeout=120, label=f"{n} ticks")
        res = ctx.keep("cl.json", "control_loop", "json")         # -> OUT/control_loop_<card>.json
        return [Row("missed deadlines", res["missed"], "")]

``ctx.py`` runs ``python ARGS`` (``ctx.cmd`` any command) with the suite's environment and a
timeout, appends its output to the suite's log and returns a :class:`benchmarks.runner.Done`;
``ctx.keep`` copies a scratch file to OUT under the naming rule and returns its parsed JSON (or
``None``).
"""

from __future__ import annotations

import contextlib
import glob
import json
import os
import re
import shutil
import sys
from pathlib import Path

from .runner import RECORDED, Context, Row, suite


# ------------------------------------------------------------------ helpers of the suites
def _json_lines(text: str) -> list[dict]:
    out = []
    for ln in text.splitlines():
        ln = ln.strip()
        if ln.startswith("{") and ln.endswith("}"):
            with contextlib.suppress(json.JSONDecodeError):
                out.append(json.loads(ln))
    return out


def _same_csv(ctx: Context, produced: Path, name: str) -> str:
    """Whether a sweep's CSV is byte-identical to the recorded one of this card, else of another
    GPU card (the H100 and H200 give the same bits)."""
    if not ctx.gpu or not produced.exists():
        return ""
    ref = ctx.recorded(name, "csv") or next(iter(sorted(RECORDED.glob(f"{name}_*.csv"))), None)
    if ref is None:
        return ""
    same = produced.read_bytes() == ref.read_bytes()
    return f"CSV {'identical to' if same else 'DIFFERS from'} {ref.name}"


def _sweep(ctx, platform, objects, seeds, tag, cache, timeout, extra=()):
    """One ``sweeps.umbral`` run in its own folder with compile cache ``cache``; returns
    (timing.json or {}, process seconds, folder)."""
    folder = ctx.scratch(f"s_{tag}")
    args = ["-m", "sweeps.umbral", "--platform", platform, "--objects", str(objects)]
    args += ["--seeds", str(seeds), "--out", folder, "--no-progress"]
    if platform != "analytic":
        args += ["--u-batch", "0", "--chunk", str(objects)]
    d = ctx.py(
        *args,
        *extra,
        timeout=timeout,
        label=f"Fig. 6 {platform} {objects} x {seeds} {tag}",
        env={"STIFFJAX_JAX_CACHE": ctx.scratch(cache)},
    )
    timing = Path(folder, "timing.json")
    return (json.loads(timing.read_text()) if d.ok and timing.exists() else {}), d.wall_s, folder


# ------------------------------------------------------------------ suites
@suite("latency", "one object on the host: RealtimeEstimator (numba, XLA), jit, NumPy; add_curve")
def latency(ctx):
    calls = ctx.pick(small=200, cpu=2000, gpu=2000)
    blocks = ctx.pick(small=2, cpu=10, gpu=10)
    args = ["-m", "benchmarks.realtime_latency", "--calls", str(calls), "--blocks", str(blocks)]
    ctx.py(*args, "--out", ctx.scratch(), timeout=600, label=f"{blocks} x {calls} calls")
    res = ctx.keep("realtime_latency.json", "latency", "json") or {"rows": []}
    rows = []
    for r in res["rows"]:
        note = f"p99 {r['p99_us']:.1f} µs"
        if "numpy_ratio_median" in r:
            note += f", NumPy ref / path {r['numpy_ratio_median']:.1f}x"
        rows.append(Row(r["path"], r["median_us"], "µs", note))
    return rows


@suite("control-loop", "MuJoCo C finger at 1 kHz with the estimator in the loop: deadline misses")
def control_loop(ctx):
    seconds = ctx.pick(small=2, cpu=60, gpu=60)
    args = ["-m", "benchmarks.control_loop", "--seconds", str(seconds), "--out", ctx.scratch()]
    ctx.py(*args, timeout=seconds + 300, label=f"{seconds} s")
    res = ctx.keep("control_loop_finger.json", "control_loop", "json")
    if not res:
        return []
    return [Row("deadline misses", res["deadline_misses"], "", f"of {res['ticks']:,} ticks")]


@suite(
    "stream-scan", "the Fig. 6 scan: 21 U x 16 x 4,096 stream, 65,536 scan roofline, README cmds"
)
def stream_scan(ctx):
    args = ["-m", "benchmarks.stream_scan", "--out", ctx.scratch()]
    if not ctx.gpu or not ctx.full:
        args += [
            "--sections",
            "stream,scan",
            "--objects",
            str(ctx.pick(small=512, cpu=8192, gpu=8192)),
        ]
        args += ["--stream-objects", str(ctx.pick(small=256, cpu=1024, gpu=1024))]
    ctx.py(*args, timeout=ctx.pick(small=900, cpu=1800, gpu=600), label="stream scan")
    res = ctx.keep("stream_scan.json", "stream_scan", "json")
    if not res:
        return []
    rows = []
    if "stream" in res:
        st = res["stream"]
        for r in st["rows"]:
            case = f"stream {st['U']} U x {st['seeds']} x {st['objects']:,}, {r['scan']}"
            rows.append(
                Row(case, r["median_s"] * 1e3, "ms", f"first call {r['first_call_s']:.1f} s")
            )
    if "scan" in res:
        sc = res["scan"]
        case = f"scan {sc['U']} U x {sc['seeds']} x {sc['objects']:,}"
        rows.append(Row(case, sc["median_s"], "s", f"{sc['achieved_GBs']:.1f} GB/s achieved"))
    return rows


@suite("physics", "physics objects on MJX: Fig. 6, baselines, objects/s against MuJoCo C, dt/4")
def physics(ctx):
    args = [
        "benchmarks/physics_gpu.py",
        "--out",
        ctx.scratch("physics"),
        "--work",
        ctx.scratch("pw"),
    ]
    if not ctx.gpu or not ctx.full:
        args += ["--tiny"]
    ctx.py(*args, timeout=ctx.pick(small=1800, cpu=3600, gpu=1800), label="physics suite")
    ctx.keep(ctx.scratch("physics", "summary.json"), "physics", "json")
    ctx.keep(ctx.scratch("physics", "physics_gpu.tar.gz"), "physics", "tar.gz")
    done = os.path.exists(ctx.path("physics", "tar.gz"))
    return [Row("physics suite outputs", "written" if done else "missing", "", "summary.json")]


@suite(
    "physics-speed",
    "held pin-bed acquisitions: raw step rate against MuJoCo C, steps run/needed per stage, C twin",
)
def physics_speed(ctx):
    size = "gpu" if ctx.gpu and ctx.full else "cpu"
    args = ["-m", "benchmarks.physics_speed", "--out", ctx.scratch("ps"), "--size", size]
    if not ctx.full:
        args += ["--platforms", "finger", "--objects", "12", "--c-objects", "6"]
    ctx.py(*args, timeout=ctx.pick(small=2400, cpu=3600, gpu=1500), label="physics speed")
    res = ctx.keep(ctx.scratch("ps", "physics_speed.json"), "physics_speed", "json") or {}
    rows = []
    for plat, r in (res.get("raw") or {}).items():
        best = max((x.get("object_steps_per_s", 0) for x in r.get("mjx", [])), default=0)
        c = max((x["object_steps_per_s"] for x in r.get("c", [])), default=0)
        rows.append(Row(f"{plat}: raw mjx.step, best", best, "object-steps/s", f"C {c:.3g}"))
    for plat, r in (res.get("stages") or {}).items():
        for cfg, v in r.items():
            if isinstance(v, dict) and "objects_per_s" in v:
                worst = max(x["run_per_needed"] for x in v["stages"].values())
                rows.append(
                    Row(
                        f"{plat} {cfg}",
                        v["objects_per_s"],
                        "objects/s",
                        f"run/needed <= {worst:.2f}",
                    )
                )
    return rows


@suite("estimator", "vmap(estimate) and the fused kernel by batch; stream sweep; agreement")
def estimator(ctx):
    batches = ctx.pick(small="1,1000", cpu="1000,100000,1000000", gpu=GPU_BATCHES)
    stream = ctx.pick(small="4,2,256", cpu="21,2,512", gpu="21,16,4096")
    check = ctx.pick(small=1000, cpu=10_000, gpu=1_000_000)  # the interpreter off a GPU is slow
    sections = "throughput,stream,fused_check" + (",roofline" if ctx.gpu and ctx.full else "")
    args = ["-m", "benchmarks.estimator_bench", "--sections", sections, "--batches", batches]
    args += ["--stream", stream, "--check-objects", str(check), "--out", ctx.scratch()]
    ctx.py(*args, timeout=ctx.pick(small=900, cpu=1800, gpu=400), label=f"batches {batches}")
    res = ctx.keep("estimator.json", "estimator", "json")
    if not res:
        return []
    rows = []
    top = max(r["batch"] for r in res["throughput"])
    for r in res["throughput"]:
        if r["batch"] == top and r.get("out") == "full":
            rows.append(Row(f"{r['method']} @ {top:,}", r["estimates_per_s"], "estimates/s"))
    for r in res.get("stream", []):
        case = f"stream {r['U']} U x {r['seeds']} seeds x {r['objects']}, {r['slots']}"
        rows.append(Row(case, r["median_s"] * 1e3, "ms"))
    for kind, c in res.get("fused_check", {}).items():
        agree = min(c["column_agree"], c["novel_agree"], c["status_agree"])
        same, rel = c["dtheta_bit_identical"], c["dtheta_max_rel"]
        note = f"Δθ_T bit-identical {same:.3g}, max rel. diff. {rel:.2g}"
        rows.append(Row(f"fused = vmap, {kind} ({c['objects']:,})", agree, "column/status", note))
    if "roofline" in res:
        rf = res["roofline"]
        rows.append(Row("copy bandwidth", rf["copy_bandwidth_B_per_s"], "B/s"))
        rows.append(Row("dependent-FMA rate", rf["fma_flops_per_s"], "flop/s"))
    return rows


GPU_BATCHES = "1000,1000000,10000000,30000000"
# the kind's default, then the fastest alternatives per input kind on an H100
FUSED_CONFIGS = "default;128,4,2,0,p;64,4,1,0,r;64,4,1,0,p;32,16,2,0,r"


@suite("fused-tune", "fused kernel configurations per input kind; the kernel alone beside the call")
def fused_tune(ctx):
    batch = ctx.pick(small=1000, cpu=1000, gpu=30_000_000)
    configs = FUSED_CONFIGS if ctx.gpu and ctx.full else "default;32,16,2,0,r"
    args = ["-m", "benchmarks.fused_tune", "--grid", "--kernel-alone"]
    args += ["--inputs", "position,force,shared", "--configs", configs]
    args += ["--batches", str(batch), "--out", ctx.scratch()]
    ctx.py(*args, timeout=ctx.pick(small=600, cpu=600, gpu=300), label=f"{batch:,} objects")
    res = ctx.keep("fused_tune.json", "fused_tune", "json")
    rows = []
    for r in (res or {}).get("rows", []):
        case = f"{r['inputs']}, {r['config']}"
        if "per_s" not in r:
            rows.append(Row(case, "error", "", r.get("error", "")[:60]))
            continue
        notes = [] if r.get("same_as_first", True) else ["DIFFERS from the first config"]
        if "kernel_per_s" in r:
            notes.append(f"kernel alone {r['kernel_per_s']:.3g}/s")
        rows.append(Row(case, r["per_s"], "estimates/s", "; ".join(notes)))
    return rows


@suite("group-rows", "position samples grouped by map row before the fused kernel, against plain")
def group_rows(ctx):
    batch = ctx.pick(small=2048, cpu=2048, gpu=30_000_000)
    args = ["-m", "benchmarks.group_rows", "--batch", str(batch), "--out", ctx.scratch()]
    ctx.py(*args, timeout=ctx.pick(small=600, cpu=600, gpu=300), label=f"{batch:,} objects")
    res = ctx.keep("group_rows.json", "group_rows", "json")
    return [Row(r["case"], r["per_s"], "estimates/s") for r in (res or {}).get("rows", [])]


NCU_METRICS = (
    "Duration",
    "L1/TEX Cache Throughput",
    "DRAM Throughput",
    "Issue Slots Busy",
    "Registers Per Thread",
    "Achieved Occupancy",
)


@suite("ncu", "Nsight Compute counters of one default fused-kernel launch per input kind", gpu=True)
def ncu(ctx):
    found = sorted(glob.glob("/opt/nvidia/nsight-compute/*/ncu"))
    exe = shutil.which("ncu") or (found[-1] if found else None)
    if exe is None:
        ctx.note("no ncu on this machine: skipped")
        return []
    rows = []
    for kind in ("position", "force"):
        rep = ctx.scratch(f"ncu_{kind}")
        argv = [exe, "--clock-control", "none", "--kernel-name", "regex:estimate_fused"]
        argv += ["--launch-skip", "2", "--launch-count", "1", "--set", "full", "-o", rep]
        argv += [sys.executable, "-m", "benchmarks.fused_tune", "--one", "default"]
        argv += ["--inputs", kind, "--batches", "10000000"]
        ctx.cmd(argv, timeout=180, label=f"{kind} inputs, 10^7 objects")
        d = ctx.cmd([exe, "--import", rep + ".ncu-rep", "--page", "details"], timeout=120)
        txt = ctx.scratch(f"ncu_{kind}.txt")
        Path(txt).write_text(d.output)
        ctx.keep(txt, f"ncu_{kind}", "txt")
        for ln in d.output.splitlines():
            m = re.match(r"\s*(.+?)\s{2,}(\S+)\s+([\d.,]+)\s*$", ln)
            if m and m.group(1) in NCU_METRICS:
                rows.append(Row(f"{kind}: {m.group(1)}", m.group(3), m.group(2)))
    return rows


@suite("sims", "MJX press throughput against MuJoCo C (Python loop, mujoco.batch, rollout)")
def sims(ctx):
    sizes = ctx.pick(
        small=["--batch", "64", "--chunk", "64", "--c-batch", "64", "--c-objects", "4"],
        cpu=["--batch", "64", "1024", "--c-batch", "1024"],
        gpu=["--batch", "4096", "65536", "--chunk", "65536", "--c-batch", "4096"],
    )
    rows = []
    for plat in ("gripper", "finger"):
        out = ctx.scratch(f"sims_{plat}.json")
        args = ["-m", "benchmarks.sims_bench", "--platform", plat, *sizes, "--skip-separate"]
        args += ["--repeats", str(ctx.pick(small=1, cpu=3, gpu=3))]
        args += ["--cache", ctx.scratch("jc"), "--out", out]
        ctx.py(*args, timeout=ctx.pick(small=900, cpu=1800, gpu=300), label=plat)
        res = ctx.keep(out, f"sims_{plat}", "json")
        if not res:
            continue
        last = res["mjx"][-1]
        one = last["mjx_onepress"]["objects_per_s"]
        rows.append(Row(f"{plat}: MJX one press @ {last['batch']:,}", one, "objects/s"))
        for k in ("c_rollout", "c_batch"):
            if k in res["c"]:
                rows.append(Row(f"{plat}: MuJoCo C {k[2:]}", res["c"][k]["objects_per_s"], "obj/s"))
        if "ratio_onepress_to_best_c" in last:
            rows.append(Row(f"{plat}: MJX / best C", last["ratio_onepress_to_best_c"], "x"))
    return rows


@suite("fig6", "MJX Fig. 6 sweeps, gripper and finger: cold (empty caches), then warm (rerun)")
def fig6(ctx):
    sizes = ctx.pick(small=(64,), cpu=(256,), gpu=(4096, 65536))
    seeds = ctx.pick(small=1, cpu=2, gpu=3)
    rows, timings = [], []
    for n in sizes:
        for plat in ("gripper", "finger"):
            cache = f"jc_{plat}_{n}"  # one empty cache per platform and size; warm reuses it
            for run in ("cold", "warm"):
                limit = ctx.pick(small=900, cpu=1800, gpu=120 if n <= 4096 else 240)
                t, proc, folder = _sweep(ctx, plat, n, seeds, f"{plat}_{n}_{run}", cache, limit)
                name, csv = f"umbral_{plat}_{n}", Path(folder, "umbral.csv")
                note = _same_csv(ctx, csv, name)
                if run == "cold" and csv.exists():
                    ctx.keep(str(csv), name, "csv")
                timings.append(dict(platform=plat, objects=n, seeds=seeds, run=run, **t))
                timings[-1]["process_s"] = proc
                wall = t.get("wall_s", float("nan"))
                rows.append(Row(f"{plat} {n:,} x {seeds} {run}", wall, "s", note))
    path = ctx.scratch("fig6.json")
    Path(path).write_text(json.dumps(dict(meta=ctx.meta, runs=timings), indent=1))
    ctx.keep(path, "fig6", "json")
    return rows


@suite("fig6-default", "the default Fig. 6 job (analytic objects, 512 x 3), cold")
def fig6_default(ctx):
    t, proc, _ = _sweep(ctx, "analytic", 512, 3, "default", "jc_default", 900)
    path = ctx.scratch("fig6_default.json")
    Path(path).write_text(json.dumps(dict(t, process_s=proc, meta=ctx.meta), indent=1))
    ctx.keep(path, "fig6_default", "json")
    wall = t.get("wall_s", float("nan"))
    return [Row("analytic 512 x 3, cold", wall, "s", f"process {proc:.1f} s")]


@suite("profile", "where a cold MJX Fig. 6 sweep's time goes: compiles by source line, press calls")
def profile(ctx):
    n, seeds = ctx.pick(small=(64, 1), cpu=(256, 2), gpu=(4096, 3))
    rows = []
    for plat in ("gripper", "finger"):
        js = ctx.scratch(f"profile_{plat}.json")
        args = ["-m", "benchmarks.sweep_profile", "--cold", "--cache", ctx.scratch(f"jc_{plat}")]
        args += ["--json", js, "--", "--platform", plat, "--objects", str(n), "--seeds", str(seeds)]
        args += ["--u-batch", "0", "--chunk", str(n), "--no-progress"]
        args += ["--out", ctx.scratch(f"s_{plat}")]
        ctx.py(*args, timeout=ctx.pick(small=900, cpu=1800, gpu=180), label=f"{plat} {n} cold")
        res = ctx.keep(js, f"profile_{plat}_{n}_cold", "json")
        if res:
            note = f"{res['backend_compiles']} compiles, {res['compile_s']} s"
            rows.append(Row(f"{plat} {n:,} x {seeds} cold", res["run_s"], "s", note))
    return rows


@suite("press-stages", "the MJX press program's cold start by stage: trace, lower, export, compile")
def press_stages(ctx):
    lines = []
    for i in range(ctx.pick(small=1, cpu=2, gpu=2)):
        for plat in ("finger", "gripper"):
            d = ctx.py(
                "-m",
                "benchmarks.press_stages",
                "--platform",
                plat,
                timeout=ctx.pick(small=600, cpu=600, gpu=180),
                label=f"{plat}, process {i + 1}",
            )
            lines += [dict(r, run=i + 1) for r in _json_lines(d.output) if "trace_s" in r]
    path = ctx.scratch("press_stages.jsonl")
    Path(path).write_text("".join(json.dumps(r) + "\n" for r in lines))
    ctx.keep(path, "press_stages", "jsonl")
    rows = []
    for r in lines:
        note = f"trace {r['trace_s']} s, lower {r['lower_s']} s, export {r['export_s']} s"
        rows.append(Row(f"{r['platform']} compile, process {r['run']}", r["compile_s"], "s", note))
    return rows


@suite("memory", "peak device memory of the Fig. 6 sweep per object; largest batch", gpu=True)
def memory(ctx):
    sizes = ctx.pick(small="1024,4096", cpu="1024,4096", gpu="65536,262144")
    args = ["-m", "benchmarks.memory", "--objects", sizes, "--out", ctx.scratch("mem")]
    ctx.py(*args, "--", "--seeds", "3", "--u-batch", "0", timeout=300, label=f"{sizes} objects")
    res = ctx.keep("mem/memory.json", "memory", "json")
    if not res or "bytes_per_object" not in res:
        return []
    n = res["largest_objects_extrapolated"]
    return [
        Row("peak device memory per object", res["bytes_per_object"], "B"),
        Row("largest batch per seed (extrapolated)", n, "objects"),
    ]


@suite("tests", "the test suite, cold (empty compilation cache), wall time: make test, then slow")
def tests(ctx):
    res, rows = {"meta": ctx.meta}, []
    for part, marker in (("main", "not slow"), ("slow", "slow")):
        env = {"STIFFJAX_JAX_CACHE": ctx.scratch(f"jc_{part}")}
        args = ("-m", "pytest", "-q", "-p", "no:cacheprovider", "-m", marker)
        d = ctx.py(*args, timeout=1800, env=env, label=f"pytest -m '{marker}', empty cache")
        closing = [ln for ln in d.output.splitlines() if re.search(r"\d+ (passed|failed)", ln)]
        summary = closing[-1].strip("= ") if closing else ""
        res[part] = dict(rc=d.rc, wall_s=d.wall_s, summary=summary)
        rows.append(Row(f"pytest -m '{marker}', cold", d.wall_s, "s", summary))
    path = ctx.scratch("tests.json")
    Path(path).write_text(json.dumps(res, indent=1))
    ctx.keep(path, "tests", "json")
    return rows

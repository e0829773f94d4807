"""Where a sweep's wall time goes: XLA compiles, persistent-cache hits, press calls.

    python -m benchmarks.sweep_profile --cold -- --platform gripper --objects 256 --seeds 2 \
        --u-batch 0 --chunk 4096 --out /tmp/prof --no-progress

Runs ``sweeps.umbral`` (or ``--sweep NAME``) in-process, arguments after
``--`` being its own, with JAX's monitoring listeners attached, and prints
a JSON report: the number of backend compiles (a persistent-cache hit counts
as one, short) with their total seconds, each with the line of this project
that triggered it, grouped by that line; cache hits and misses; jaxpr
traces; every ``sims.program.run`` call (jobs, fixed call size, seconds);
and the sweep's ``timing.json``.  ``--cache DIR`` points the persistent
compilation cache at DIR and ``--cold`` empties it first, so cold and warm
starts can be compared on any machine.  ``--host-profile N`` also runs the
sweep under ``cProfile`` (its main thread: the imports inside the sweep, the
platform's load, the traces, the draws, the waits on the device) and reports
the N functions of most cumulative and of most own time; the profiler slows
the Python it sees (the host phases), not the device's work, so read its
shares, not its seconds.
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import shutil
import sys
import time
import traceback


def main(argv=None):
    argv = sys.argv[1:] if argv is None else list(argv)
    if "--" in argv:
        i = argv.index("--")
        own, sweep_argv = argv[:i], argv[i + 1 :]
    else:
        own, sweep_argv = argv, []
    p = argparse.ArgumentParser(prog="python -m benchmarks.sweep_profile")
    p.add_argument(
        "--cache", default="/tmp/stiffjax-profile-cache", help="persistent compilation cache folder"
    )
    p.add_argument("--cold", action="store_true", help="empty the cache first")
    p.add_argument("--sweep", default="umbral", help="sweeps.<name> to run")
    p.add_argument("--json", default=None, help="also write the report here")
    p.add_argument(
        "--host-profile",
        type=int,
        default=0,
        metavar="N",
        help="run the sweep under cProfile and report its N top functions",
    )
    a = p.parse_args(own)
    if a.cold:
        shutil.rmtree(a.cache, ignore_errors=True)
    os.environ["STIFFJAX_JAX_CACHE"] = a.cache

    t0 = time.time()
    import jax
    from jax import monitoring

    compiles, traces, events = [], collections.Counter(), collections.Counter()

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

    def caller():
        """The innermost frame of this project (outside this script) that led to a compile."""
        for fr in reversed(traceback.extract_stack()):
            if fr.filename.startswith(root) and not fr.filename.endswith("sweep_profile.py"):
                return f"{os.path.relpath(fr.filename, root)}:{fr.lineno}"
        return "?"

    import threading

    t_run0 = [time.time()]  # reset when the sweep starts: event times are relative to it

    def on_duration(event, secs, **kw):
        if event == "/jax/core/compile/backend_compile_duration":
            compiles.append(
                (
                    kw.get("fun_name", "?"),
                    secs,
                    caller(),
                    time.time() - t_run0[0],
                    threading.current_thread().name,
                )
            )
        elif event == "/jax/core/compile/jaxpr_trace_duration":
            traces[kw.get("fun_name", "?")] += 1

    def on_event(event, **kw):
        events[event] += 1

    monitoring.register_event_duration_secs_listener(on_duration)
    monitoring.register_event_listener(on_event)

    import importlib

    sweep = importlib.import_module(f"sweeps.{a.sweep}")
    program_calls = []
    try:
        import sims.program as G

        orig = G.run

        def timed_run(plat, jobs, shared, **kw):
            t = time.time()
            out = orig(plat, jobs, shared, **kw)
            jax.block_until_ready(out)
            program_calls.append(
                (int(jobs.mode.shape[0]), kw.get("batch"), time.time() - t, t - t_run0[0])
            )
            return out

        G.run = timed_run
    except ImportError:  # pragma: no cover - no MuJoCo
        pass
    # host-side steps that are not compiles or presses: the figure and the result files
    spans = []

    def timed(mod, name):
        f = getattr(mod, name, None)
        if f is None:
            return

        def g(*a, **k):
            t = time.time()
            try:
                return f(*a, **k)
            finally:
                spans.append((name, round(t - t_run0[0], 2), round(time.time() - t, 3)))

        setattr(mod, name, g)

    from sweeps import common

    for mod, name in (
        (sweep, "plot_fig6"),
        (common, "atomic_csv"),
        (common, "atomic_json"),
        (common, "atomic_npz"),
    ):
        timed(mod, name)
    t_import = time.time() - t0
    args = sweep.build_parser().parse_args(sweep_argv)
    t1 = t_run0[0] = time.time()
    prof = None
    if a.host_profile:
        import cProfile

        prof = cProfile.Profile()
        prof.enable()
    try:
        sweep.run(args)
    finally:
        if prof is not None:
            prof.disable()
    t_run = time.time() - t1

    rows = [
        {"name": name, "seconds": round(secs, 3), "at": at, "end_s": round(end, 2), "thread": th}
        for name, secs, at, end, th in compiles
    ]
    by_site = collections.defaultdict(lambda: [0, 0.0])
    for r in rows:
        by_site[r["at"]][0] += 1
        by_site[r["at"]][1] += r["seconds"]
    report = {
        "import_s": round(t_import, 2),
        "run_s": round(t_run, 2),
        "backend_compiles": len(compiles),
        "compile_s": round(sum(r["seconds"] for r in rows), 2),
        "cache_hits": events["/jax/compilation_cache/cache_hits"],
        "cache_misses": events["/jax/compilation_cache/cache_misses"],
        "traces": sum(traces.values()),
        "program_calls": [
            {"jobs": n, "batch": b, "seconds": round(s, 2), "start_s": round(t, 2)}
            for n, b, s, t in program_calls
        ],
        "spans": [{"name": n, "start_s": t, "seconds": d} for n, t, d in spans],
        "slowest_compiles": sorted(rows, key=lambda r: -r["seconds"])[:15],
        "compiles": rows,
        "compiles_by_site": sorted(
            ([k, n, round(t, 2)] for k, (n, t) in by_site.items()), key=lambda x: -x[1]
        ),
    }
    if prof is not None:
        report["host_profile"] = _top_functions(prof, a.host_profile, root)
    timing = os.path.join(getattr(args, "out", ""), "timing.json")
    if os.path.exists(timing):
        with open(timing) as f:
            report["timing"] = json.load(f)
    text = json.dumps(report, indent=1)
    print(text)
    if a.json:
        with open(a.json, "w") as f:
            f.write(text + "\n")


def _top_functions(prof, n: int, root: str) -> dict:
    """The ``n`` functions of most cumulative and of most own time in ``prof``'s stats, each
    as ``{"function": "file:line(name)", "calls", "own_s", "cumulative_s"}`` (paths of
    this project relative to it, others from their ``site-packages``)."""
    import pstats

    st = pstats.Stats(prof).stats  # {(file, line, name): (cc, nc, tt, ct, callers)}

    def where(key):
        f, line, name = key
        if "site-packages" in f:
            f = f.split("site-packages" + os.sep, 1)[1]
        elif f.startswith(root):
            f = os.path.relpath(f, root)
        return f"{f}:{line}({name})"

    rows = [
        {
            "function": where(k),
            "calls": v[1],
            "own_s": round(v[2], 3),
            "cumulative_s": round(v[3], 3),
        }
        for k, v in st.items()
    ]
    return {
        "by_cumulative": sorted(rows, key=lambda r: -r["cumulative_s"])[:n],
        "by_own": sorted(rows, key=lambda r: -r["own_s"])[:n],
    }


if __name__ == "__main__":
    main()

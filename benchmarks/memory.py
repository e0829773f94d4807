"""Peak device memory of the Fig. 6 sweep per object, and the largest batch that fits.

    python -m benchmarks.memory --platform analytic --objects 65536,262144 --out DIR [-- extra sweep
    args]

Each size runs ``sweeps.umbral`` in a fresh process (the allocator's peak is
per process) and reads ``jax.devices()[0].memory_stats()`` at the end
(GPU only; the CPU backend reports no statistics).  The per-object cost is
the slope of the peak between the sizes; the largest batch is the card's
limit over that slope after the fixed part (an extrapolation, said as such
in the output, unless ``--confirm`` also runs it).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

_CHILD = r"""
import json, runpy, sys, time
import jax
sys.argv = ["sweeps.umbral"] + json.loads(sys.argv[1])
t0 = time.perf_counter()
try:
    runpy.run_module("sweeps.umbral", run_name="__main__")
    rc = 0
except SystemExit as e:
    rc = e.code or 0
stats = jax.devices()[0].memory_stats() or {}
print("MEMSTATS " + json.dumps({"rc": rc, "wall_s": time.perf_counter() - t0,
                                "peak_bytes_in_use": stats.get("peak_bytes_in_use"),
                                "bytes_limit": stats.get("bytes_limit"), "device":
                                jax.devices()[0].device_kind}))
"""


def run_one(n, out, extra):
    args = [
        "--objects",
        str(n),
        "--out",
        os.path.join(out, f"sweep_{n}"),
        "--fresh",
        "--no-progress",
        "--no-plot",
    ] + extra
    env = dict(
        os.environ,
        XLA_PYTHON_CLIENT_ALLOCATOR=os.environ.get("XLA_PYTHON_CLIENT_ALLOCATOR", "default"),
    )
    p = subprocess.run(
        [sys.executable, "-c", _CHILD, json.dumps(args)],
        capture_output=True,
        text=True,
        env=env,
        check=False,
    )
    line = [ln for ln in p.stdout.splitlines() if ln.startswith("MEMSTATS ")]
    if not line:
        return {"objects": n, "error": (p.stderr or p.stdout)[-800:]}
    return {"objects": n, **json.loads(line[-1][len("MEMSTATS ") :])}


def main(argv=None):
    p = argparse.ArgumentParser(
        prog="python -m benchmarks.memory", description=__doc__.split("\n\n")[0]
    )
    p.add_argument("--objects", default="65536,262144", help="comma list of objects per seed")
    p.add_argument(
        "--confirm", action="store_true", help="also run the extrapolated largest batch (x0.9)"
    )
    p.add_argument("--out", default="results/memory")
    args, extra = p.parse_known_args(argv)
    extra = [a for a in extra if a != "--"]
    os.makedirs(args.out, exist_ok=True)
    rows = [run_one(int(n), args.out, extra) for n in args.objects.split(",")]
    for r in rows:
        print(json.dumps(r))
    ok = [r for r in rows if r.get("peak_bytes_in_use")]
    res = {"date": time.strftime("%Y-%m-%d"), "sweep_args": extra, "runs": rows}
    if len(ok) >= 2:
        a, b = ok[0], ok[-1]
        slope = (b["peak_bytes_in_use"] - a["peak_bytes_in_use"]) / (b["objects"] - a["objects"])
        fixed = a["peak_bytes_in_use"] - slope * a["objects"]
        limit = b["bytes_limit"]
        res.update(
            bytes_per_object=slope,
            fixed_bytes=fixed,
            largest_objects_extrapolated=int((limit - fixed) / slope) if slope > 0 else None,
        )
        print(
            f"peak per object {slope:.0f} B, fixed {fixed / 2**20:.0f} MiB, card limit "
            f"{limit / 2**30:.1f} GiB "
            f"-> largest batch ~{res['largest_objects_extrapolated']:,} objects per seed "
            "(extrapolated)"
        )
        if args.confirm and res["largest_objects_extrapolated"]:
            n = int(0.9 * res["largest_objects_extrapolated"])
            res["confirm"] = run_one(n, args.out, extra)
            print(json.dumps(res["confirm"]))
    with open(os.path.join(args.out, "memory.json"), "w") as f:
        json.dump(res, f, indent=2)


if __name__ == "__main__":
    main()

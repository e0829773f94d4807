"""The MJX press program's cold start, stage by stage: trace, lower, export, compile.

    python -m benchmarks.press_stages --platform finger    # one fresh process, one JSON line
    XLA_FLAGS=--xla_gpu_autotune_level=0 python -m benchmarks.press_stages --platform finger

A cold Fig. 6 sweep waits for this program before its first press: its trace and compile are the
sweep's critical path.  This times each stage once, in a process with the persistent compilation
cache off, for the fixed call shape the sweeps use (``Platform.one_program``: the platform's vmap
chunk):

* ``trace``: ``jax.jit(...).trace`` of the batch program (jaxpr: Python, the MJX step under
  ``vmap``);
* ``lower``: that trace to StableHLO;
* ``export``: ``sims.trace_cache``'s export of the same program (what a cold sweep does instead of
  the two above; the jaxpr is cached by then, so this is its lowering and wrapping) and its
  serialization;
* ``compile``: XLA's compile of the lowering.

Sizes: StableHLO characters, serialized export bytes.
"""

from __future__ import annotations

import argparse
import json
import time


def main(argv=None):
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--platform", default="finger", choices=("finger", "gripper"))
    args = p.parse_args(argv)
    t0 = time.perf_counter()
    import jax

    jax.config.update(
        "jax_compilation_cache_dir", None
    )  # a cold compile, whatever the environment says
    from sims import program
    from sweeps import rigs

    plat = rigs.load_rig(args.platform).one_program()
    out = dict(
        platform=args.platform,
        device=str(jax.devices()[0]),
        jax=jax.__version__,
        import_s=time.perf_counter() - t0,
    )
    chunk, per_call, max_blocks = program.call_shape(plat.sim, plat.batch, None, None, plat.batch)
    tp = program.compiled(plat.sim, chunk, max_blocks)
    specs = (program.shared_spec(), program.job_spec(per_call))

    t = time.perf_counter()
    traced = tp.jitted.trace(*specs)
    out["trace_s"] = time.perf_counter() - t
    t = time.perf_counter()
    lowered = traced.lower()
    out["lower_s"] = time.perf_counter() - t
    out["stablehlo_chars"] = len(lowered.as_text())

    leaves, tree = jax.tree_util.tree_flatten(specs)

    def flat(*xs):  # as sims.trace_cache.TracedProgram exports it
        return tuple(tp.jitted(*jax.tree_util.tree_unflatten(tree, xs)))

    t = time.perf_counter()
    blob = jax.export.export(jax.jit(flat))(*leaves).serialize()
    out["export_s"] = time.perf_counter() - t
    out["export_bytes"] = len(blob)

    t = time.perf_counter()
    lowered.compile()
    out["compile_s"] = time.perf_counter() - t
    out.update(batch=per_call, chunk=chunk, total_s=time.perf_counter() - t0)
    print(
        json.dumps({k: round(v, 3) if isinstance(v, float) else v for k, v in out.items()}),
        flush=True,
    )


if __name__ == "__main__":
    main()

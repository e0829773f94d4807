"""The estimator benchmarks' shared workload: the map, the objects, the input kinds, a timer.

`benchmarks.estimator_bench`, `benchmarks.fused_tune` and `benchmarks.group_rows` time the
estimator on these, so their numbers are on the same map and objects:

* :func:`setup`: a map of ``capacity`` columns, ``active`` of them learned on
  ``stiffjax.laws.training_objects`` (noise-free 32-point presses to 10 N);
* :func:`objects`: ``n`` objects of ``laws.sample_objects``, force-control samples at three levels
  through the default sensor, targets uniform in [1, 9.5] N;
* :func:`inputs`: those samples as one of three kinds (``force``, ``shared``, ``position``);
* :func:`timeit`: seconds per call of a function, after warm-up, every call waited for.
"""

from __future__ import annotations

import time

import jax
import numpy as np

import stiffjax as sj
from stiffjax import laws

INPUT_KINDS = ("force", "shared", "position")


def _block(x):
    return jax.block_until_ready(x)


def timeit(fn, repeat=50, warmup=3):
    """``[repeat]`` seconds of ``fn()`` (each result waited for), after ``warmup`` calls."""
    for _ in range(warmup):
        _block(fn())
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        _block(fn())
        ts.append(time.perf_counter() - t0)
    return np.array(ts)


def setup(capacity=256, active=64, rows=64, seed=0):
    """The map: ``active`` training objects' presses in a map of ``capacity`` columns."""
    train = laws.training_objects(active)
    cdF, cdt = laws.learning_curves(train, 10.0, 32)
    return sj.learn_map(cdF, cdt, rows=rows, capacity=capacity)


def objects(n, seed=1):
    """``(samples_dF [n, 3], samples_dtheta [n, 3], target_dF [n])`` of ``n`` unknown objects."""
    objs = laws.sample_objects(jax.random.PRNGKey(seed), n)
    sdF, sdt = laws.force_samples(
        objs, sj.force_levels(10.0, 3), sensor=sj.SensorModel(), key=jax.random.PRNGKey(2)
    )
    tgt = jax.random.uniform(jax.random.PRNGKey(3), (n,), minval=1.0, maxval=9.5)
    return sdF, sdt, tgt


def inputs(kind, b):
    """``b`` objects' estimator inputs of one kind (:data:`INPUT_KINDS`).

    ``force``: :func:`objects` as ``[b, 3]`` (every object the same ΔF levels); ``shared``: the
    same with ΔF passed once as ``[3]``; ``position``: position-control samples (Eqs. 1-2, a
    policy fitted on 64 training objects), every object its own ΔF levels.
    """
    sdF, sdt, tgt = objects(b)
    if kind == "shared":
        assert bool(jax.numpy.all(sdF == sdF[0]))
        sdF = sdF[0]
    elif kind == "position":
        train = laws.training_objects(64)
        policy = sj.fit_position_policy(*laws.learning_curves(train, 10.0, 32), n=3)
        objs = laws.sample_objects(jax.random.PRNGKey(1), b)
        sdF, sdt = jax.jit(laws.position_samples, static_argnums=2)(
            objs, policy, 3, sensor=sj.SensorModel(), key=jax.random.PRNGKey(2)
        )
    return jax.block_until_ready((sdF, sdt, tgt))


__all__ = ["INPUT_KINDS", "inputs", "objects", "setup", "timeit"]

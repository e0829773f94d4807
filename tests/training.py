"""The analytic data the estimator's tests share: the training presses, their map, random streams,
streams of position-control samples.

Cached per process, so the test modules that run on one worker learn the map once and compile
:func:`random_stream` once per size.
"""

import functools

import jax
import numpy as np

import stiffjax as sj
from stiffjax import laws

F_MAX = 10.0


_learning_curves = jax.jit(laws.learning_curves, static_argnames=("points",))  # one compile


@functools.cache
def training():
    """The 8 training objects and their presses up to F_MAX (32 points, ideal sensor, NumPy)."""
    objs = laws.training_objects(8)
    cdF, cdt = _learning_curves(objs, F_MAX, points=32)
    return objs, np.asarray(cdF), np.asarray(cdt)


@functools.cache
def training_map(capacity: int = 64):
    """The map of :func:`training`: 64 rows, room for ``capacity`` columns."""
    _, cdF, cdt = training()
    return sj.learn_map(cdF, cdt, rows=64, capacity=capacity)


STREAM_OBJECTS = 64
_position_samples = jax.jit(laws.position_samples, static_argnames=("n",))


@functools.cache
def position_streams():
    """The map of :func:`training` with room for every object, the training presses (float64) and
    2 streams of STREAM_OBJECTS objects (position-control samples through the default sensor,
    noisy presses, targets in 1-9.5 N)."""
    _, cdF, cdt = training()
    tmap = training_map(len(cdF) + STREAM_OBJECTS)
    policy = sj.fit_position_policy(cdF, cdt, n=3)
    out = []
    for s in range(2):
        k = jax.random.split(jax.random.PRNGKey(3000 + s), 4)
        objs = laws.sample_objects(k[0], STREAM_OBJECTS)
        sdF, sdt = _position_samples(objs, policy, n=3, sensor=sj.SensorModel(), key=k[1])
        cdF_o, cdt_o = _learning_curves(objs, F_MAX, points=32, sensor=sj.SensorModel(), key=k[2])
        tgt = jax.random.uniform(k[3], (STREAM_OBJECTS,), minval=1.0, maxval=9.5)
        out.append(sj.Stream(sdF, sdt, cdF_o, cdt_o, tgt))
    return tmap, (np.asarray(cdF, float), np.asarray(cdt, float)), out


@functools.partial(jax.jit, static_argnums=(1, 3))  # one program per n (not one per operation)
def random_stream(key, n, sensor=sj.SensorModel(), families=("power", "exponential")):
    """``n`` random power and exponential objects and their :class:`stiffjax.Stream`: 3
    force-control samples and a 32-point press through ``sensor``, targets in 1-9.5 N."""
    ko, ks, kc, kt = jax.random.split(key, 4)
    objs = laws.sample_objects(ko, n, families)
    sdF, sdt = laws.force_samples(objs, sj.force_levels(F_MAX, 3), sensor=sensor, key=ks)
    cdF, cdt = laws.learning_curves(objs, F_MAX, 32, sensor=sensor, key=kc)
    tgt = jax.random.uniform(kt, (n,), minval=1.0, maxval=9.5)
    return objs, sj.Stream(sdF, sdt, cdF, cdt, tgt)

"""Random maps and objects that meet every guard of the estimator, and the batched JAX estimate
they are held against (tests/test_host_estimator.py, tests/test_realtime.py)."""

import jax
import numpy as np

import stiffjax as sj

F_MAX = 10.0


def random_map(rng, n, capacity, rows=64):
    """A map learned from ``n`` random nonlinear presses up to F_MAX (NumPy curves)."""
    cdF = np.tile(np.linspace(0.0, F_MAX, 32), (n, 1))
    k = np.sort(rng.uniform(0.3, 12.0, n))[:, None]
    a = rng.uniform(0.5, 1.3, (n, 1))
    c = rng.uniform(0.0, 0.1, (n, 1))
    return sj.learn_map(cdF, (cdF / k) ** a + c * cdF, rows=rows, capacity=capacity)


def random_objects(rng, m, top, n=3):
    """``m`` objects' samples ``[m, n]`` and targets ``[m]`` (float32) with every case the
    estimator guards: unordered samples, a sample at zero, a steep last segment (the exponent
    cap), objects stiffer than the map (Eq. 6 without a root), two samples at one force,
    targets below the first sample, and forces above the learned range (a fifth of them)."""
    sdF = np.sort(rng.uniform(0.02 * top, top, (m, n)), axis=1)
    up = rng.random(m) < 0.2
    sdF[up] *= 1.2
    k = rng.uniform(0.2, 15.0, (m, 1))
    a = rng.uniform(0.4, 1.5, (m, 1))
    sdt = np.abs((sdF / k) ** a * (1 + 0.02 * rng.standard_normal((m, n))))
    tgt = rng.uniform(0.02 * top, top, m) * np.where(rng.random(m) < 0.2, 1.4, 1.0)
    case = rng.integers(0, 10, m)
    r = np.arange(m)
    col = rng.integers(0, n - 1, m)
    for arr in (sdF, sdt):  # unordered: two neighbours swapped
        pick = (case == 1) & (rng.random(m) < 0.6)
        i, j = r[pick], col[pick]
        arr[i, j], arr[i, j + 1] = arr[i, j + 1].copy(), arr[i, j].copy()
    sdF[(case == 2) & (rng.random(m) < 0.5), 0] = 0.0
    sdt[(case == 2) & (rng.random(m) < 0.5), 0] = 0.0
    sdt[case == 3, -1] *= rng.uniform(2.0, 8.0, (case == 3).sum())
    sdt[case == 4] *= rng.uniform(0.02, 0.3, ((case == 4).sum(), 1))
    sdF[case == 5, 1] = sdF[case == 5, 0]
    low = case == 6
    tgt[low] = rng.uniform(0.0, 1.0, low.sum()) * sdF[low, 0] + 1e-3
    return sdF.astype(np.float32), sdt.astype(np.float32), tgt.astype(np.float32)


def jax_batch(tmap, objs, umbral, generator, norm, order):
    f = jax.jit(
        jax.vmap(
            lambda a, b, c: sj.estimate_unchecked(
                tmap, a, b, c, umbral, order=order, norm=norm, generator=generator
            )
        )
    )
    return f(*objs)

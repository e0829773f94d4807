"""The host twin of the estimator (stiffjax.host_estimator), numba-compiled and as Python.

The twin is held against stiffjax.estimate on thousands of random objects covering every guard
(both generators, every umbral norm, Eq. 5 orders 1-4, novelty, status bits): against the
float32 JAX estimate users get, to float32 rounding, and against the same JAX code run in float64
on the same float32 data, to float64 rounding (where float32 JAX itself is ill-conditioned: Eq. 5
of order >= 3, a segment barely above the linear threshold).  The compiled twin equals its Python
source, and shares the estimator's constants.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import stiffjax as sj
from stiffjax import displacement, host_estimator

from .random_cases import jax_batch, random_map, random_objects

NUMBA = host_estimator.numba_available()


def meta_for(tmap, umbral, order, norm, generator, step=None):
    """The twin's parameters as RealtimeEstimator builds them (every force accepted)."""
    row_dF = np.asarray(tmap.row_dF, np.float32)
    meta = np.zeros(host_estimator.META_LEN)
    meta[host_estimator.M_STEP] = float(row_dF[1] - row_dF[0]) if step is None else step
    meta[host_estimator.M_TOP] = float(row_dF[-1])
    meta[host_estimator.M_GAP] = float(tmap.gap)
    meta[host_estimator.M_GAP_DTHETA] = float(tmap.gap_dtheta)
    meta[host_estimator.M_UMBRAL] = umbral
    meta[host_estimator.M_F_HI] = host_estimator.F32_MAX
    meta[host_estimator.M_SIZE] = int(tmap.size)
    meta[host_estimator.M_ORDER] = order
    meta[host_estimator.M_NORM] = host_estimator.NORM_CODES[norm]
    meta[host_estimator.M_GENERATOR] = host_estimator.GENERATOR_CODES[generator]
    return meta


def twin(kernel, tmap, meta, sdF, sdt, tgt):
    z, cm = np.array(tmap.z, np.float32), np.array(tmap.col_mean, np.float32)
    res = [
        kernel(z, cm, meta, sdF[i].astype(float), sdt[i].astype(float), float(tgt[i]))
        for i in range(len(tgt))
    ]
    names = ("accepted", "dtheta", "dp", "column", "novel", "status")
    return {k: np.array([r[c] for r in res]) for c, k in enumerate(names)}


def sse(tmap, s_dF, s_dt, j):
    """Σ_n (Δθ_n - Z_j(ΔF_n))² in float64 (to judge a near tie between two columns)."""
    z = np.asarray(tmap.z, np.float64)
    pos = s_dF / float(tmap.row_dF[1] - tmap.row_dF[0])
    i = np.clip(np.floor(pos), 0, z.shape[0] - 2).astype(int)
    t = pos - i
    return float(np.sum((s_dt - (z[i, j] * (1 - t) + z[i + 1, j] * t)) ** 2))


def assert_twin_matches(tw, e, tmap, sdF, sdt, rtol, rtol_all):
    """Discrete results equal (but for near ties, judged in float64), values to ``rtol`` for
    99 % of the objects and ``rtol_all`` for every one."""
    col, ecol = tw["column"], np.asarray(e.column)
    tie = np.zeros(len(col), bool)
    for i in np.flatnonzero(col != ecol):
        a, b = (sse(tmap, sdF[i].astype(float), sdt[i].astype(float), j) for j in (col[i], ecol[i]))
        assert abs(a - b) <= 1e-5 * max(a, b), f"object {i}: column {col[i]} vs {ecol[i]}"
        tie[i] = True
    ok = ~tie
    assert tie.mean() < 0.01
    u_abs, dp = np.asarray(e.umbral_abs), np.asarray(e.dp)
    near = np.abs(dp - u_abs) <= 1e-5 * np.abs(u_abs)
    np.testing.assert_array_equal(tw["novel"][ok & ~near], np.asarray(e.novel)[ok & ~near])
    np.testing.assert_array_equal(tw["status"][ok], np.asarray(e.status)[ok])
    for name in ("dtheta", "dp"):
        got, ref = tw[name][ok], np.asarray(getattr(e, name), np.float64)[ok]
        close = np.isclose(got, ref, rtol=rtol, atol=1e-6)
        assert close.mean() >= 0.99, f"{name}: {np.sum(~close)} of {len(ref)} beyond {rtol}"
        np.testing.assert_allclose(got, ref, rtol=rtol_all, atol=1e-6, err_msg=name)


@pytest.fixture(scope="module")
def kernel():
    return host_estimator.compiled().estimate_one if NUMBA else host_estimator.estimate_one


@pytest.fixture(scope="module")
def cases():
    rng = np.random.default_rng(7)
    tmap = random_map(rng, 20, capacity=28)
    top = float(tmap.row_dF[-1])
    return tmap, random_objects(rng, 2000, top), random_objects(rng, 500, top, n=4)


@pytest.mark.parametrize(
    "generator, norm, order",
    [
        ("monotone", "training", 2),
        ("monotone", "bracket", 2),
        ("paper", "training_dtheta", 2),
        ("paper", "bracket", 1),
    ],
)
def test_twin_equals_float32_estimate(cases, kernel, generator, norm, order):
    tmap, objs, _ = cases
    e = jax_batch(tmap, objs, 300.0, generator, norm, order)
    tw = twin(kernel, tmap, meta_for(tmap, 300.0, order, norm, generator), *objs)
    assert np.all(tw["accepted"])
    assert_twin_matches(tw, e, tmap, *objs[:2], rtol=1e-4, rtol_all=3e-3)
    # every guard was met: extrapolation, both generator bits, Eq. 6's fallback
    bits = np.bitwise_or.reduce(tw["status"])
    want = sj.Status.TARGET_EXTRAPOLATED | sj.Status.SAMPLE_EXTRAPOLATED
    if generator == "monotone":
        want |= sj.Status.SAMPLES_UNORDERED | sj.Status.EXPONENT_CLIPPED
    else:
        want |= sj.Status.EQ6_CLIPPED
    assert bits & want == want
    assert 0.1 < np.mean(tw["novel"]) < 0.9, np.mean(tw["novel"])


@pytest.mark.parametrize(
    "generator, norm, order, n",
    [
        ("monotone", "training_dtheta", 2, 3),
        ("paper", "bracket", 2, 3),
        ("paper", "training", 3, 3),
        ("paper", "training", 4, 4),
    ],
)
def test_twin_equals_float64_estimate(cases, kernel, generator, norm, order, n):
    tmap, objs3, objs4 = cases
    objs = objs3 if n == 3 else objs4
    with jax.enable_x64(True):
        m64 = tmap._replace(
            z=jnp.asarray(np.asarray(tmap.z), jnp.float64),
            row_dF=jnp.asarray(np.asarray(tmap.row_dF), jnp.float64),
            col_mean=jnp.asarray(np.asarray(tmap.col_mean), jnp.float64),
            gap=jnp.asarray(float(tmap.gap), jnp.float64),
            gap_dtheta=jnp.asarray(float(tmap.gap_dtheta), jnp.float64),
        )
        e = jax_batch(m64, tuple(o.astype(np.float64) for o in objs), 300.0, generator, norm, order)
        e = jax.tree_util.tree_map(np.asarray, e)
        step = float(m64.row_dF[1] - m64.row_dF[0])
    tw = twin(kernel, tmap, meta_for(tmap, 300.0, order, norm, generator, step=step), *objs)
    # (the twin rounds dtheta and dp to float32 at the end)
    assert_twin_matches(tw, e, tmap, *objs[:2], rtol=1e-6, rtol_all=1e-6)


def test_twin_as_python_equals_compiled(cases, kernel):
    tmap, objs, _ = cases
    objs = tuple(o[:150] for o in objs)
    for generator, norm, order in (("monotone", "bracket", 2), ("paper", "training", 3)):
        meta = meta_for(tmap, 300.0, order, norm, generator)
        a, b = twin(kernel, tmap, meta, *objs), twin(host_estimator.estimate_one, tmap, meta, *objs)
        for name in a:
            np.testing.assert_array_equal(a[name], b[name])


def test_twin_constants_are_the_estimators():
    assert host_estimator.LOG_RATIO_MIN == displacement._LOG_RATIO_MIN
    assert host_estimator.EXPONENT_MAX == displacement.EXPONENT_MAX
    assert tuple(host_estimator.NORM_CODES) == sj.estimator.UMBRAL_NORMS

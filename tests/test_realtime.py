"""RealtimeEstimator (stiffjax.realtime): one object per control-loop tick, on every backend.

It agrees with stiffjax.estimate (its results Python scalars), refuses what sj.estimate refuses,
with the same errors, reports a gappy map's own column numbers, and its add_curve equals
sj.add_curve.  Its numba kernel, the host twin of the estimator, is held against the JAX estimate
in tests/test_host_estimator.py.
"""

import jax.numpy as jnp
import numpy as np
import pytest

import stiffjax as sj
from stiffjax import host_estimator

from .random_cases import F_MAX, jax_batch, random_objects

S_DF = np.array([1.0, 2.0, 3.0])
S_DT = np.array([1.0, 1.5, 2.0])
NUMBA = host_estimator.numba_available()


@pytest.fixture(scope="module")
def tmap():
    # 8 presses of nonlinear springs up to F_MAX, built in NumPy (laws.learning_curves
    # would add seconds of eager compiles; the map is learned as in test_estimator.py).
    cdF = np.tile(np.linspace(0.0, F_MAX, 32), (8, 1))
    cdt = (cdF / np.geomspace(0.5, 8.0, 8)[:, None]) ** 0.8 + 0.05 * cdF
    return sj.learn_map(cdF, cdt, rows=64, capacity=64)


@pytest.fixture(scope="module")
def rt(tmap):
    return sj.RealtimeEstimator(tmap, 10.0)


@pytest.fixture(scope="module")
def rt_extrap(tmap):
    return sj.RealtimeEstimator(tmap, 10.0, extrapolate=True)


def assert_same(r, e, atol=1e-6):
    assert r.status == int(e.status)
    assert r.column == int(e.column) and r.novel == bool(e.novel)
    np.testing.assert_allclose(
        [r.dtheta, r.dp], [float(e.dtheta), float(e.dp)], rtol=1e-5, atol=atol
    )


# ------------------------------------------------------------- RealtimeEstimator
@pytest.mark.parametrize(
    "s_dF, s_dt, t",
    [
        (S_DF, S_DT, 5.0),
        (np.array([0.5, 3.0, 7.0]), np.array([0.4, 2.0, 4.5]), 9.0),
        ([1.0, 2.0, 3.0], [1.0, 1.5, 2.0], np.float32(4.0)),  # lists and a NumPy scalar
        (S_DF.astype(np.float32), np.arange(6.0)[::2] * 0.5 + 1.0, 5),  # float32, a strided view
    ],
)
def test_agrees_with_estimate(tmap, rt, s_dF, s_dt, t):
    assert_same(rt(s_dF, s_dt, t), sj.estimate(tmap, np.asarray(s_dF), np.asarray(s_dt), t, 10.0))


def test_result_is_python_scalars(rt):
    r = rt(S_DF, S_DT, 5.0)
    assert [type(v) for v in r] == [float, float, int, bool, int]


def test_a_target_the_float32_cast_zeroes_is_flagged_like_estimate(tmap, rt):
    # estimate accepts 1e-50 (> 0) and computes with float32 0: NaN with NONFINITE
    r, e = rt(S_DF, S_DT, 1e-50), sj.estimate(tmap, S_DF, S_DT, 1e-50, 10.0)
    assert r.status == int(e.status) and r.status & sj.Status.NONFINITE
    assert np.isnan(r.dtheta) and np.isnan(float(e.dtheta)) and not r.novel


@pytest.mark.parametrize("backend", ["xla", "python"])
def test_other_backends_agree_and_refuse(tmap, backend):
    r = sj.RealtimeEstimator(tmap, 10.0, generator="paper", norm="bracket", backend=backend)
    for s_dF, s_dt, t in [(S_DF, S_DT, 5.0), (np.array([0.5, 3.0, 7.0]), S_DT * 2, 9.0)]:
        e = sj.estimate(tmap, s_dF, s_dt, t, 10.0, generator="paper", norm="bracket")
        assert_same(r(s_dF, s_dt, t), e)
    with pytest.raises(sj.StiffjaxInputError, match="above the learned range"):
        r(S_DF, S_DT, 2 * F_MAX)


def test_unknown_backend_refused(tmap):
    with pytest.raises(sj.StiffjaxInputError, match="unknown backend"):
        sj.RealtimeEstimator(tmap, backend="gpu")


def test_map_with_gaps_reports_the_maps_column_numbers(tmap):
    active = np.asarray(tmap.active).copy()
    active[[1, 4]] = False
    gappy = tmap._replace(active=jnp.asarray(active), size=jnp.asarray(6, jnp.int32))
    r = sj.RealtimeEstimator(gappy, 10.0)
    rng = np.random.default_rng(3)
    sdF, sdt, tgt = random_objects(rng, 40, F_MAX)
    e = jax_batch(gappy, (sdF, sdt, np.minimum(tgt, F_MAX)), 10.0, "monotone", "training", 2)
    fast = [
        r(sdF[i], sdt[i], float(min(tgt[i], F_MAX))) for i in range(40) if sdF[i].max() <= F_MAX
    ]
    keep = sdF.max(1) <= F_MAX
    np.testing.assert_array_equal([f.column for f in fast], np.asarray(e.column)[keep])
    assert not set(np.asarray(e.column)[keep]) & {1, 4}


# ------------------------------------------------------------- learning in the loop
def test_add_curve_equals_sj_add_curve(tmap):
    r = sj.RealtimeEstimator(tmap, 10.0, norm="bracket")
    cdF = np.linspace(0.0, F_MAX, 40)
    curves = [(cdF, (cdF / k) ** 0.9 + 0.02 * cdF) for k in (1.7, 3.3, 0.9)]
    ref = tmap
    for i, (a, b) in enumerate(curves):
        assert r.add_curve(a, b) == 8 + i
        ref = sj.add_curve(ref, a, b)
    assert r.size == 11
    m = r.to_map()
    np.testing.assert_allclose(m.z, ref.z, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(m.col_mean, ref.col_mean, rtol=1e-6)
    np.testing.assert_array_equal(m.active, ref.active)
    assert int(m.size) == int(ref.size) and int(m.dropped) == int(ref.dropped)
    # an object like the first added curve is now estimated from it
    s_dF = np.array([2.0, 4.0, 6.0])
    s_dt = (s_dF / 1.7) ** 0.9 + 0.02 * s_dF
    got, e = r(s_dF, s_dt, 7.0), sj.estimate(ref, s_dF, s_dt, 7.0, 10.0, norm="bracket")
    # (DP of an object on a column, sqrt|Δθ² - Z²| with Δθ ~ Z, moves by 1e-4 relative
    # with the last bit of Z: the column resampled in NumPy or in JAX)
    assert_same(got, e, atol=1e-5)
    assert got.column == 8 and not got.novel


def test_learned_columns_equal_sj_add_curve_on_edge_presses(tmap):
    rng = np.random.default_rng(5)
    cdF = np.linspace(0.0, F_MAX, 24)
    presses = [
        (np.r_[cdF[:-1], cdF[-2]], np.linspace(0.0, 9.0, 24)),  # last two at one force
        (np.r_[0.0, 0.0, 0.0, cdF[3:]], np.linspace(0.1, 5.0, 24)),  # flat start
        (np.linspace(0.0, 2 * F_MAX / 63 * 63, 64), np.linspace(0.0, 4.0, 64)),  # on the rows
        (cdF * 0.7, np.sqrt(cdF) + 0.1 * cdF),  # short: extrapolated
        (np.sort(rng.uniform(0, F_MAX, 32)), np.cumsum(rng.uniform(0.01, 0.3, 32))),
    ]
    for backend in ("numba", "python") if NUMBA else ("python",):
        r, ref = sj.RealtimeEstimator(tmap, 10.0, backend=backend), tmap
        for a, b in presses:
            r.add_curve(a, b, extrapolate=True)
            ref = sj.add_curve(ref, a, b, extrapolate=True)
        m = r.to_map()
        np.testing.assert_allclose(m.z, ref.z, rtol=2e-6, atol=1e-6)
        np.testing.assert_allclose(m.col_mean, ref.col_mean, rtol=2e-6, atol=1e-6)


def test_add_curve_refuses_like_sj_add_curve(tmap):
    r = sj.RealtimeEstimator(tmap, 10.0)
    cdF = np.linspace(0.0, F_MAX, 16)
    bad = [
        (cdF, cdF[::-1]),  # not a press
        (cdF[:, None], cdF[:, None]),  # not one curve
        (cdF[:1], cdF[:1]),  # one point
        (cdF, np.where(cdF > 5, np.nan, cdF)),  # a dropout
        (cdF * 0.5, np.linspace(0.0, 3.0, 16)),  # short of the range
    ]
    for a, b in bad:
        with pytest.raises(sj.StiffjaxInputError) as ref:
            sj.add_curve(tmap, a, b)
        with pytest.raises(sj.StiffjaxInputError) as got:
            r.add_curve(a, b)
        assert str(got.value) == str(ref.value)
    full = sj.RealtimeEstimator(sj.compact_map(tmap), 10.0)
    with pytest.raises(sj.StiffjaxInputError, match="the map is full"):
        full.add_curve(cdF, np.linspace(0.0, 3.0, 16))
    assert r.size == 8  # nothing was added


def test_add_curve_on_the_xla_backend(tmap):
    r = sj.RealtimeEstimator(tmap, 10.0, backend="xla")
    cdF = np.linspace(0.0, F_MAX, 40)
    r.add_curve(cdF, (cdF / 1.7) ** 0.9)
    ref = sj.add_curve(tmap, cdF, (cdF / 1.7) ** 0.9)
    assert_same(r(S_DF, S_DT, 5.0), sj.estimate(ref, S_DF, S_DT, 5.0, 10.0))


# ------------------------------------------------------------- refusals
@pytest.mark.parametrize("k", [2, 4])
def test_wrong_sample_count_is_a_clear_input_error(rt, k):
    with pytest.raises(sj.StiffjaxInputError, match=r"n_samples=3.*shape \(3,\)"):
        rt(np.arange(1.0, k + 1), np.arange(1.0, k + 1), 5.0)


@pytest.mark.parametrize(
    "s_dF, s_dt, t, match",
    [
        (S_DF, S_DT[:2], 5.0, "same shape"),
        (S_DF[None], S_DT[None], 5.0, "1 dimension"),
        (S_DF, S_DT, np.array([5.0, 6.0]), "scalar"),
    ],
)
def test_bad_shapes_refused_like_estimate(tmap, rt, s_dF, s_dt, t, match):
    with pytest.raises(sj.StiffjaxInputError, match=match):
        sj.estimate(tmap, s_dF, s_dt, t, 10.0)
    with pytest.raises(sj.StiffjaxInputError, match=match):
        rt(s_dF, s_dt, t)


def test_target_above_range_refused_by_default(tmap, rt):
    t = 1.5 * F_MAX
    with pytest.raises(sj.StiffjaxInputError) as ref:
        sj.estimate(tmap, S_DF, S_DT, t, 10.0)
    with pytest.raises(
        sj.StiffjaxInputError, match="above the learned range.*extrapolate=True"
    ) as got:
        rt(S_DF, S_DT, t)
    assert str(got.value) == str(ref.value)


@pytest.mark.parametrize("s_dF, t", [(S_DF, 1.5 * F_MAX), (np.array([1.0, 2.0, 1.2 * F_MAX]), 5.0)])
def test_extrapolate_allows_and_flags_like_estimate(tmap, rt_extrap, s_dF, t):
    r = rt_extrap(s_dF, S_DT, t)
    e = sj.estimate(tmap, s_dF, S_DT, t, 10.0, extrapolate=True)
    assert_same(r, e)
    assert r.status & (sj.Status.TARGET_EXTRAPOLATED | sj.Status.SAMPLE_EXTRAPOLATED)


@pytest.mark.parametrize(
    "case",
    [
        "sample_above",
        "nan_dF",
        "inf_dt",
        "neg_dt",
        "neg_dF",
        "target_zero",
        "target_neg",
        "target_nan",
        "target_inf",
    ],
)
def test_bad_values_refused_with_estimates_message(tmap, rt, case):
    s_dF, s_dt, t = S_DF.copy(), S_DT.copy(), 5.0
    if case == "sample_above":
        s_dF[2] = 1.2 * F_MAX
    elif case == "nan_dF":
        s_dF[1] = np.nan
    elif case == "inf_dt":
        s_dt[0] = np.inf
    elif case == "neg_dt":
        s_dt[1] = -1.5
    elif case == "neg_dF":
        s_dF[0] = -0.5
    else:
        t = {"target_zero": 0.0, "target_neg": -2.0, "target_nan": np.nan, "target_inf": np.inf}[
            case
        ]
    with pytest.raises(sj.StiffjaxInputError) as ref:
        sj.estimate(tmap, s_dF, s_dt, t, 10.0)
    with pytest.raises(sj.StiffjaxInputError) as got:
        rt(s_dF, s_dt, t)
    assert str(got.value) == str(ref.value)


def test_bad_values_refused_even_with_extrapolate(rt_extrap):
    with pytest.raises(sj.StiffjaxInputError, match="non-finite"):
        rt_extrap(np.array([1.0, np.inf, 3.0]), S_DT, 5.0)
    with pytest.raises(sj.StiffjaxInputError, match="positive"):
        rt_extrap(S_DF, S_DT, 0.0)


def test_estimator_still_usable_after_a_refusal(tmap, rt):
    with pytest.raises(sj.StiffjaxInputError):
        rt(S_DF[:2], S_DT[:2], 5.0)
    assert_same(rt(S_DF, S_DT, 5.0), sj.estimate(tmap, S_DF, S_DT, 5.0, 10.0))

"""RealtimeEstimator: agrees with sj.estimate and refuses what it refuses, with the same errors."""

import numpy as np
import pytest

import stiffjax as sj

F_MAX = 10.0
S_DF = np.array([1.0, 2.0, 3.0])
S_DT = np.array([1.0, 1.5, 2.0])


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


def assert_same(r, e):
    assert r.status == int(e.status)
    assert r.column == int(e.column) and r.novel == bool(e.novel)
    np.testing.assert_allclose(
        [r.dtheta, r.dp], [float(e.dtheta), float(e.dp)], rtol=1e-5, atol=1e-6
    )


@pytest.mark.parametrize(
    "s_dF, s_dt, t",
    [
        (S_DF, S_DT, 5.0),
        (np.array([0.5, 3.0, 7.0]), np.array([0.4, 2.0, 4.5]), 9.0),
        ([1.0, 2.0, 3.0], [1.0, 1.5, 2.0], np.float32(4.0)),  # lists and a NumPy scalar
    ],
)
def test_agrees_with_estimate(tmap, rt, s_dF, s_dt, t):
    assert_same(rt(s_dF, s_dt, t), sj.estimate(tmap, np.asarray(s_dF), np.asarray(s_dt), t, 10.0))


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
    assert r.status & (sj.STATUS_TARGET_EXTRAPOLATED | sj.STATUS_SAMPLE_EXTRAPOLATED)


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

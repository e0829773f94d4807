"""The topographic map (stiffjax.topomap): learning by hand (rows, cells, the gap, reading between
rows) and against the NumPy reference; a new curve grows the map and is chosen; bad curves refused
eagerly, and flagged in the status of a jitted learn_map; a full map.

The status's reference is the eager NumPy validation (``stiffjax.check_curves``): for random
training curves with a value injected (NaN, inf, negative, a dip in force or in displacement, a
flat press), the jitted ``learn_map(..., with_status=True)`` sets a status bit exactly when
``check_curves`` refuses the curves, NONFINITE for a bad value and SAMPLES_UNORDERED for a
curve that is not a press; a clean set gives 0 and the same map as without the status.
"""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import stiffjax as sj
from stiffjax import laws

from . import npref, training
from .training import F_MAX

CURVES, POINTS, ROWS, CAP = 5, 9, 12, 8
_learn = jax.jit(functools.partial(sj.learn_map, rows=ROWS, capacity=CAP, with_status=True))
_learn_plain = jax.jit(functools.partial(sj.learn_map, rows=ROWS, capacity=CAP))


@pytest.fixture(scope="module")
def train():
    return training.training()


@pytest.fixture(scope="module")
def tmap():
    return training.training_map()


@st.composite
def curve_sets(draw):
    rng = np.random.default_rng(draw(st.integers(0, 2**31 - 1)))
    f = np.sort(rng.uniform(0.1, 20.0, (CURVES, POINTS)), axis=1)
    t = np.cumsum(rng.uniform(0.05, 2.0, (CURVES, POINTS)), axis=1)
    damage = draw(
        st.sampled_from(("none", "nan", "inf", "-inf", "negative", "dip_dF", "dip_dt", "flat"))
    )
    arr = draw(st.sampled_from(("dF", "dt")))
    c, k = draw(st.integers(0, CURVES - 1)), draw(st.integers(1, POINTS - 2))
    x = f if arr == "dF" else t
    if damage in ("nan", "inf", "-inf"):
        x[c, k] = float(damage)
    elif damage == "negative":
        x[c, 0] = -draw(st.floats(1e-3, 5.0))
    elif damage == "dip_dF":
        f[c, k + 1] = f[c, k] * draw(st.floats(0.1, 0.999))
    elif damage == "dip_dt":
        t[c, k + 1] = t[c, k] * draw(st.floats(0.1, 1.0))  # (1.0: a repeated reading)
    elif damage == "flat":
        f[c, :] = f[c, 0]
    return damage, f.astype(np.float32), t.astype(np.float32)


@given(curve_sets())
@settings(max_examples=40)
def test_jitted_status_matches_the_eager_checks(case):
    damage, f, t = case
    tmap, status = _learn(f, t)
    status = int(status)
    try:
        sj.check_curves(f, t)
        refused = None
    except sj.StiffjaxInputError as e:
        refused = str(e)
    assert (status != 0) == (refused is not None), (damage, status, refused)
    if refused is None:
        assert status == 0
        for a, b in zip(tmap, _learn_plain(f, t)):
            np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
        return
    bad_value = (
        not (np.all(np.isfinite(f)) and np.all(np.isfinite(t))) or (f < 0).any() or (t < 0).any()
    )
    expect = sj.Status.NONFINITE if bad_value else sj.Status.SAMPLES_UNORDERED
    assert status == expect, (damage, sj.describe_status(status), refused)
    if not np.all(np.isfinite(tmap.z)):  # a NaN map is flagged by its estimates too
        assert int(status) & sj.Status.NONFINITE


def test_estimates_on_a_map_learned_from_nan_curves_are_flagged():
    """The issue's case: a jitted learn_map on bad curves, then estimate: NaN DP, status 0,
    novel False, so the object was never learned."""
    f = np.tile(np.linspace(1.0, 10.0, POINTS, dtype=np.float32), (CURVES, 1))
    t = (np.geomspace(1, 6, CURVES)[:, None] * (f / 10.0) ** 0.6).astype(np.float32)
    t[2, 4] = np.nan
    tmap, status = _learn(f, t)
    assert int(status) == sj.Status.NONFINITE and not np.isfinite(float(tmap.gap))
    e = jax.jit(sj.estimate)(tmap, np.array([2.0, 4.0, 6.0]), np.array([1.0, 1.5, 2.0]), 8.0, 10.0)
    assert np.isnan(float(e.dp)) and int(e.status) & sj.Status.NONFINITE and not bool(e.novel)


def test_dF_max_and_counts_are_checked():
    f = np.tile(np.linspace(1.0, 10.0, POINTS, dtype=np.float32), (CURVES, 1))
    t = (np.geomspace(1, 6, CURVES)[:, None] * (f / 10.0) ** 0.6).astype(np.float32)
    learn = jax.jit(lambda a, b, m: sj.learn_map(a, b, 12, 8, m, with_status=True))
    assert int(learn(f, t, np.float32(np.nan))[1]) == sj.Status.NONFINITE
    assert int(learn(f, t, np.float32(-1.0))[1]) == sj.Status.NONFINITE
    assert int(learn(f, t, np.float32(5.0))[1]) == 0
    for kw, match in (
        (dict(rows=True), "rows must be an integer count >= 2, got the bool True"),
        (dict(capacity=8.0), "capacity must be an integer count"),
    ):
        with pytest.raises(sj.StiffjaxInputError, match=match):
            sj.learn_map(f, t, **kw)
    tmap = _learn_plain(f, t)
    with pytest.raises(sj.StiffjaxInputError, match="spare must be an integer count >= 0"):
        sj.compact_map(tmap, spare=-1)


# ------------------------------------------------------------- learning and growth
def test_learn_map_hand_case():
    # Two linear springs: Δθ = ΔF / 2 and Δθ = ΔF / 1, pressed to 4 and 6.
    dF = np.array([[1.0, 2.0, 4.0], [2.0, 4.0, 6.0]])
    dt = np.array([[0.5, 1.0, 2.0], [2.0, 4.0, 6.0]])
    m = sj.learn_map(dF, dt, rows=5, capacity=3)
    np.testing.assert_allclose(m.row_dF, [0, 1, 2, 3, 4])  # top = min(4, 6)
    np.testing.assert_allclose(m.z[:, 0], [0, 0.5, 1.0, 1.5, 2.0], rtol=1e-6)
    np.testing.assert_allclose(m.z[:, 1], [0, 1, 2, 3, 4], rtol=1e-6)
    np.testing.assert_allclose(m.z[:, 2], 0)
    assert int(m.size) == 2 and m.active.tolist() == [True, True, False]
    # gap in the Eq. 3 metric: mean over ΔF of sqrt(ΔF² - ΔF²/4) = (√3/2) mean ΔF = (√3/2)·2
    np.testing.assert_allclose(m.gap, np.sqrt(3.0), rtol=1e-5)
    np.testing.assert_allclose(m.gap_dtheta, 1.0, rtol=1e-5)  # mean ΔF/2 = 1
    # reading between rows is linear interpolation
    np.testing.assert_allclose(sj.read_cell(m, 2.5, 0), 1.25, rtol=1e-6)


def test_gap_matches_reference(train, tmap):
    _, cdF, cdt = train
    ref = npref.Map(cdF, cdt)
    np.testing.assert_allclose(tmap.gap, ref.gap, rtol=1e-4)


def test_add_curve_grows_and_is_used(train, tmap):
    objs = laws.objects_from_params(1, 0.4, 0.5)  # an exponential object unlike the training set
    cdF, cdt = laws.learning_curves(jax.tree_util.tree_map(lambda x: x[None], objs), F_MAX, 40)
    m2 = sj.add_curve(tmap, cdF[0], cdt[0])
    assert int(m2.size) == int(tmap.size) + 1 and bool(m2.active[int(tmap.size)])
    assert int(tmap.size) == 8  # the input map is unchanged (pure)
    lv = sj.force_levels(F_MAX, 3)
    sdF, sdt = laws.force_samples(jax.tree_util.tree_map(lambda x: x[None], objs), lv)
    e = sj.estimate(m2, sdF[0], sdt[0], 7.0, 10.0)
    assert int(e.column) == 8
    truth = laws.ground_truth(objs, 7.0)
    assert abs(float(e.dtheta) - float(truth)) / float(truth) < 5e-3


@pytest.mark.parametrize(
    "case, match",
    [
        ("not_monotone", "decreases"),
        ("dt_repeat", "strictly increasing"),
        ("one_curve", "at least 2 training curves"),
        ("capacity", "capacity"),
        ("nan", "non-finite"),
        ("ndim", "2 dimension"),
    ],
)
def test_learn_map_bad_input(case, match):
    dF = np.array([[1.0, 2.0, 3.0], [2.0, 4.0, 6.0]])
    dt = np.array([[1.0, 2.0, 3.0], [1.0, 2.0, 3.0]])
    kw = {}
    if case == "not_monotone":
        dF[1, 2] = 3.0
    elif case == "dt_repeat":
        dt[0, 1] = 1.0
    elif case == "one_curve":
        dF, dt = dF[:1], dt[:1]
    elif case == "capacity":
        kw["capacity"] = 1
    elif case == "nan":
        dt[1, 1] = np.inf
    elif case == "ndim":
        dF, dt = dF[0], dt[0]
    with pytest.raises(sj.StiffjaxInputError, match=match):
        sj.learn_map(dF, dt, rows=8, **kw)
    if case not in ("one_curve", "capacity"):  # per-curve checks: check_curves makes the same ones
        with pytest.raises(sj.StiffjaxInputError, match=match):
            sj.check_curves(dF, dt)


def test_check_curves_passes_good_curves_and_is_what_jit_skips():
    dF = np.array([[1.0, 2.0, 3.0], [2.0, 4.0, 6.0]])
    dt = np.array([[1.0, 2.0, 3.0], [1.0, 2.0, 2.5]])
    sj.check_curves(dF, dt)
    bad = dt.copy()
    bad[0, 2] = 0.5  # Δθ decreases: caught eagerly, not under jit (traced values)
    jax.jit(lambda a, b: sj.learn_map(a, b, rows=8, capacity=4))(dF, bad)
    with pytest.raises(sj.StiffjaxInputError, match="strictly increasing"):
        sj.check_curves(dF, bad)


def test_add_curve_capacity_overflow():
    dF = np.array([[1.0, 2.0, 3.0], [2.0, 4.0, 6.0]])
    dt = np.array([[1.0, 2.0, 3.0], [1.0, 2.0, 3.0]])
    m = sj.learn_map(dF, dt, rows=8, capacity=2)
    with pytest.raises(sj.StiffjaxInputError, match="full"):
        sj.add_curve(m, dF[0], dt[0])
    m2 = jax.jit(sj.add_curve)(m, jnp.asarray(dF[0]), jnp.asarray(dt[0]))
    assert int(m2.size) == 2 and int(m2.dropped) == 1
    with pytest.raises(sj.StiffjaxInputError, match="short of the learned range"):
        sj.add_curve(
            sj.learn_map(dF, dt, rows=8, capacity=3), np.array([0.5, 1.0]), np.array([0.5, 1.0])
        )

"""learn_map under jit reports bad curves in its status, as the eager checks refuse them.

The reference is the eager NumPy validation (``stiffjax.check_curves``): for random training
curves with a value injected (NaN, inf, negative, a dip in force or in displacement, a flat
press), the jitted ``learn_map(..., with_status=True)`` sets a status bit exactly when
``check_curves`` refuses the curves, NONFINITE for a bad value and SAMPLES_UNORDERED for a
curve that is not a press; a clean set gives 0 and the same map as without the status.
"""

import functools

import jax
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import stiffjax as sj

CURVES, POINTS, ROWS, CAP = 5, 9, 12, 8
_learn = jax.jit(functools.partial(sj.learn_map, rows=ROWS, capacity=CAP, with_status=True))
_learn_plain = jax.jit(functools.partial(sj.learn_map, rows=ROWS, capacity=CAP))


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

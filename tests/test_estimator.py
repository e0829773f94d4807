"""The estimator (stiffjax.estimator): Eq. 3's signed error by hand, the estimate against the NumPy
reference, analytic objects, batching, the umbral norms, bad input."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import stiffjax as sj
from stiffjax import laws

from . import npref, training
from .training import F_MAX, random_stream


@pytest.fixture(scope="module")
def train():
    return training.training()


@pytest.fixture(scope="module")
def tmap():
    return training.training_map()


# ------------------------------------------------------------- Eq. 3
def test_signed_error_hand_cases():
    # Δθ=5, Z=4 -> sqrt(25-16)=3 ; Δθ=4, Z=5 -> -3 ; equal -> 0
    np.testing.assert_allclose(sj.signed_error(5.0, 4.0), 3.0, rtol=1e-6)
    np.testing.assert_allclose(sj.signed_error(4.0, 5.0), -3.0, rtol=1e-6)
    assert float(sj.signed_error(2.0, 2.0)) == 0.0


# ------------------------------------------------------------- estimate vs reference
def _check_against_reference(est, r, k):
    assert int(est.column[k]) == r["column"]
    np.testing.assert_allclose(est.err[k], r["err"], rtol=1e-3, atol=1e-3)
    np.testing.assert_allclose(est.dp[k], r["dp"], rtol=1e-3, atol=1e-4)
    np.testing.assert_allclose(est.dtheta[k], r["dtheta"], rtol=2e-3, atol=1e-3)


@pytest.mark.parametrize(
    "generator,order", [("paper", 1), ("paper", 2), ("paper", 3), ("monotone", 2)]
)
def test_estimate_matches_numpy_reference(train, tmap, generator, order):
    _, cdF, cdt = train
    ref = npref.Map(cdF, cdt)
    _, st = random_stream(jax.random.PRNGKey(11), 64)
    est = jax.vmap(
        lambda a, b, c: sj.estimate(tmap, a, b, c, 50.0, order=order, generator=generator)
    )(st.samples_dF, st.samples_dtheta, st.target_dF)
    for k in range(64):
        args = (
            ref,
            np.asarray(st.samples_dF[k], float),
            np.asarray(st.samples_dtheta[k], float),
            float(st.target_dF[k]),
            50.0,
        )
        if generator == "paper":
            r = npref.estimate(*args, order)
        else:
            r = npref.estimate_monotone(*args)
        _check_against_reference(est, r, k)
        if abs(r["dp"] - 0.5 * ref.gap) > 1e-3:
            assert bool(est.novel[k]) == r["novel"]


# ------------------------------------------------------------- analytic objects
def test_learned_object_recovered_at_noise_floor(train, tmap):
    objs, _, _ = train
    lv = sj.force_levels(F_MAX, 3)
    sdF, sdt = laws.force_samples(objs, lv)
    tgt = jnp.full(8, 6.5)
    est = jax.vmap(sj.estimate, in_axes=(None, 0, 0, 0, None))(tmap, sdF, sdt, tgt, 10.0)
    np.testing.assert_array_equal(est.column, np.arange(8))
    truth = laws.ground_truth(objs, tgt)
    rel = np.abs(np.asarray(est.dtheta) - np.asarray(truth)) / np.asarray(truth)
    # noise off: only the 64-row resampling of the curve remains
    assert rel.max() < 2e-3
    # the sqrt of Eq. 3 magnifies that resampling error, still far below U = 10 %
    assert np.all(np.asarray(est.dp) < 0.1 * float(tmap.gap))


def test_object_between_two_learned_ones_is_interpolated(train, tmap):
    objs, _, _ = train
    # halfway (in δ_ref and shape) between training objects 2 and 4 (both power laws)
    n_mid = 0.5 * (float(objs.p2[2]) + float(objs.p2[4]))
    d_mid = np.sqrt(
        float(laws.displacement(jax.tree_util.tree_map(lambda x: x[2], objs), F_MAX))
        * float(laws.displacement(jax.tree_util.tree_map(lambda x: x[4], objs), F_MAX))
    )
    mid = laws.objects_from_params(0, F_MAX / d_mid**n_mid, n_mid)
    one = jax.tree_util.tree_map(lambda x: x[None], mid)
    sdF, sdt = laws.force_samples(one, sj.force_levels(F_MAX, 3))
    e = sj.estimate(tmap, sdF[0], sdt[0], 8.0, 100.0)
    assert float(e.dp) < float(e.umbral_abs) and not bool(e.novel)
    truth = float(laws.ground_truth(mid, 8.0))
    nearest = float(sj.read_cell(tmap, 8.0, e.column))
    # interpolating err (Eqs. 5-6) beats the nearest learned curve alone
    assert abs(float(e.dtheta) - truth) < 0.5 * abs(nearest - truth)


def test_jit_and_vmap_estimate_equal_unbatched(tmap):
    _, st = random_stream(jax.random.PRNGKey(5), 16)
    batched = jax.jit(jax.vmap(sj.estimate, in_axes=(None, 0, 0, 0, None)))(
        tmap, st.samples_dF, st.samples_dtheta, st.target_dF, 20.0
    )
    for k in (0, 7, 15):
        e = sj.estimate(tmap, st.samples_dF[k], st.samples_dtheta[k], st.target_dF[k], 20.0)
        for a, b in zip(e, batched):
            np.testing.assert_allclose(np.asarray(a), np.asarray(b[k]), rtol=1e-5, atol=1e-6)
    over_u = jax.vmap(sj.estimate, in_axes=(None, None, None, None, 0))(
        tmap, st.samples_dF[0], st.samples_dtheta[0], st.target_dF[0], jnp.array([0.0, 20.0, 1e9])
    )
    assert over_u.novel.tolist()[0] and not over_u.novel.tolist()[2]


def test_bracket_norm(train, tmap):
    objs, _, _ = train
    sdF, sdt = laws.force_samples(objs, sj.force_levels(F_MAX, 3))
    e = sj.estimate(tmap, sdF[3], sdt[3], 5.0, 100.0, norm="bracket")
    # unit = mean Eq. 3 gap from column 3 to its stiffness neighbours
    order = np.argsort(np.asarray(tmap.col_mean[:8]))
    pos = int(np.where(order == 3)[0][0])
    z = np.asarray(tmap.z)
    gaps = [
        npref.area_mean(np.sqrt(np.abs(z[:, 3] ** 2 - z[:, order[p]] ** 2)))
        for p in (pos - 1, pos + 1)
        if 0 <= p < 8
    ]
    np.testing.assert_allclose(e.umbral_abs, np.mean(gaps), rtol=1e-4)


# ------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "case, match",
    [
        ("nan_sample", "non-finite"),
        ("neg_sample", "negative"),
        ("one_sample", "at least 2 samples"),
        ("order_high", "polynomial order"),
        ("target_out", "above the learned range"),
        ("target_zero", "positive"),
        ("umbral_neg", "umbral"),
        ("shape", "same shape"),
        ("norm", "unknown umbral norm"),
    ],
)
def test_estimate_bad_input(tmap, case, match):
    s = dict(
        s_dF=np.array([1.0, 2.0, 3.0]),
        s_dt=np.array([1.0, 1.5, 2.0]),
        t=5.0,
        u=10.0,
        order=2,
        norm="training",
    )
    if case == "nan_sample":
        s["s_dF"] = np.array([1.0, np.nan, 3.0])
    elif case == "neg_sample":
        s["s_dt"] = np.array([1.0, -1.5, 2.0])
    elif case == "one_sample":
        s["s_dF"], s["s_dt"] = np.array([1.0]), np.array([1.0])
    elif case == "order_high":
        s["order"] = 4
    elif case == "target_out":
        s["t"] = 50.0
    elif case == "target_zero":
        s["t"] = 0.0
    elif case == "umbral_neg":
        s["u"] = -1.0
    elif case == "shape":
        s["s_dt"] = np.array([1.0, 2.0])
    elif case == "norm":
        s["norm"] = "area"
    with pytest.raises(sj.StiffjaxInputError, match=match):
        sj.estimate(tmap, s["s_dF"], s["s_dt"], s["t"], s["u"], order=s["order"], norm=s["norm"])


def test_extrapolation_allowed_when_asked(tmap):
    e = sj.estimate(
        tmap, np.array([1.0, 2.0, 3.0]), np.array([1.0, 1.5, 2.0]), 12.0, 10.0, extrapolate=True
    )
    assert int(e.status) & sj.Status.TARGET_EXTRAPOLATED and np.isfinite(float(e.dtheta))


def test_jit_path_flags_instead_of_raising(tmap):
    f = jax.jit(sj.estimate)
    e = f(tmap, jnp.array([1.0, jnp.nan, 3.0]), jnp.array([1.0, 1.5, 2.0]), 5.0, 10.0)
    assert int(e.status) & sj.Status.NONFINITE and np.isnan(float(e.dtheta)) and not bool(e.novel)
    e = f(tmap, jnp.array([1.0, 2.0, 3.0]), jnp.array([1.0, 1.5, 2.0]), 15.0, 10.0)
    assert int(e.status) == sj.Status.TARGET_EXTRAPOLATED
    assert sj.describe_status(int(e.status)) == "target outside learned range"
    e = f(tmap, jnp.array([1.0, 2.0, 3.0]), jnp.array([1.0, 1.5, 2.0]), 5.0, 10.0)
    assert int(e.status) == sj.Status.OK

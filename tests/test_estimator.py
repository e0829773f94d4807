"""Displacement neural estimator: hand cases, NumPy reference, analytic objects, batching, bad
input."""

import functools
import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import stiffjax as sj
from stiffjax import laws
from stiffjax.polynomial import polyfit, polyval

from . import npref

F_MAX = 10.0


@pytest.fixture(scope="module")
def train():
    objs = laws.training_objects(8)
    cdF, cdt = laws.learning_curves(objs, F_MAX, 32)
    return objs, np.asarray(cdF), np.asarray(cdt)


@pytest.fixture(scope="module")
def tmap(train):
    _, cdF, cdt = train
    return sj.learn_map(cdF, cdt, rows=64, capacity=64)


# ------------------------------------------------------------- Eqs. 3-6
def test_signed_error_hand_cases():
    # Δθ=5, Z=4 -> sqrt(25-16)=3 ; Δθ=4, Z=5 -> -3 ; equal -> 0
    np.testing.assert_allclose(sj.signed_error(5.0, 4.0), 3.0, rtol=1e-6)
    np.testing.assert_allclose(sj.signed_error(4.0, 5.0), -3.0, rtol=1e-6)
    assert float(sj.signed_error(2.0, 2.0)) == 0.0
    # Eq. 6 by hand: err=3, Z=4 -> sqrt(9+16)=5 ; err=-3, Z=5 -> sqrt(25-9)=4
    np.testing.assert_allclose(sj.invert_error(3.0, 4.0), 5.0, rtol=1e-6)
    np.testing.assert_allclose(sj.invert_error(-3.0, 5.0), 4.0, rtol=1e-6)
    # err_T more negative than Z allows: clipped at 0, not NaN
    assert float(sj.invert_error(-6.0, 5.0)) == 0.0


def test_eq6_inverts_eq3_exactly():
    k1, k2 = jax.random.split(jax.random.PRNGKey(3))
    dt = jax.random.uniform(k1, (1000,), minval=0.0, maxval=20.0)
    z = jax.random.uniform(k2, (1000,), minval=0.0, maxval=20.0)
    back = np.asarray(sj.invert_error(sj.signed_error(dt, z), z), np.float64)
    dt, z = np.asarray(dt, np.float64), np.asarray(z, np.float64)
    # exact up to float32 rounding of Δθ² - Z² + Z² (a few ulps of max(Δθ², Z²))
    assert np.all(np.abs(back**2 - dt**2) <= 4 * np.finfo(np.float32).eps * np.maximum(dt**2, z**2))
    np.testing.assert_allclose(back[dt > 0.5 * z], dt[dt > 0.5 * z], rtol=1e-5)


@pytest.mark.parametrize("order", [1, 2, 3, 4])
def test_polyfit_matches_numpy(order):
    rng = np.random.default_rng(order)
    x = np.sort(rng.uniform(0.5, 9.0, 6))
    y = rng.normal(size=6)
    ours = polyfit(jnp.asarray(x, jnp.float32), jnp.asarray(y, jnp.float32), order)
    ref = np.polyfit(x, y, order - 1)[::-1]
    xs = np.linspace(0, 10, 7)
    np.testing.assert_allclose(polyval(ours, xs), np.polyval(ref[::-1], xs), rtol=2e-3, atol=2e-3)


def test_polyfit_degenerate_abscissae_no_nan():
    c = polyfit(jnp.array([2.0, 2.0, 2.0]), jnp.array([1.0, 2.0, 3.0]), 2)
    assert np.all(np.isfinite(c))
    np.testing.assert_allclose(polyval(c, 5.0), 2.0, rtol=1e-6)


# ------------------------------------------------------------- the map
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


def test_save_load_roundtrip(tmp_path, tmap):
    p = tmp_path / "map.npz"
    sj.save_map(p, tmap)
    back = sj.load_map(p)
    for a, b in zip(tmap, back):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    assert not [f for f in os.listdir(tmp_path) if f.startswith(".tmp-")]


def test_saved_files_get_the_umask_mode_not_mkstemps_0600(tmp_path):
    """A map (and every atomically written result) is readable as open() would have made it."""
    old = os.umask(0o022)
    try:
        sj.save_map(
            tmp_path / "a.npz",
            sj.learn_map(
                *laws.learning_curves(laws.training_objects(2), F_MAX, 8), rows=8, capacity=2
            ),
        )
        os.umask(0o027)
        from stiffjax.io import atomic_write_bytes

        atomic_write_bytes(tmp_path / "b.bin", b"x")
    finally:
        os.umask(old)
    assert (tmp_path / "a.npz").stat().st_mode & 0o777 == 0o644
    assert (tmp_path / "b.bin").stat().st_mode & 0o777 == 0o640


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(noise_std=-0.01), r"sensor.noise_std must be a finite value >= 0 \[N\], got -0.01"),
        (dict(resolution=float("nan")), "sensor.resolution must be a finite value >= 0"),
        (dict(saturation=0.0), "sensor.saturation must be a positive force"),
    ],
)
def test_functions_taking_a_sensor_refuse_bad_concrete_values(kw, match):
    objs = laws.training_objects(2)
    bad = sj.SensorModel(**kw)
    for call in (
        lambda: laws.learning_curves(objs, F_MAX, 8, sensor=bad),
        lambda: laws.force_samples(objs, sj.force_levels(F_MAX, 3), sensor=bad),
        lambda: sj.check_sensor(bad),
    ):
        with pytest.raises(sj.StiffjaxInputError, match=match):
            call()
    with pytest.raises(sj.StiffjaxInputError, match="must be a stiffjax.SensorModel, got tuple"):
        sj.check_sensor((0.01, 0.005, 25.0))


def test_sensor_model_stays_a_plain_pytree_jax_can_rebuild():
    """JAX rebuilds it from arrays, tracers and in_axes placeholders: its constructor checks
    nothing."""
    s = sj.SensorModel(noise_std=0.0, resolution=0.0, saturation=1.0)
    batched = jax.vmap(
        lambda sen: sen.noise_std + sen.saturation, in_axes=(sj.SensorModel(0, None, None),)
    )(sj.SensorModel(jnp.array([0.1, 0.2]), 0.0, 1.0))
    np.testing.assert_allclose(np.asarray(batched), [1.1, 1.2], rtol=1e-6)
    assert jax.tree_util.tree_map(lambda _: 0, s) == sj.SensorModel(0, 0, 0)
    traced = jax.jit(
        lambda a: laws.learning_curves(
            laws.training_objects(2), F_MAX, 8, sensor=sj.SensorModel(a, 0.0, 25.0)
        )[0]
    )(0.0)
    assert traced.shape == (2, 8)  # a traced sensor passes the check (the values are not known)


@pytest.mark.parametrize(
    "args, match",
    [
        ((10.0, 0), r"n \(number of samples\) must be an integer count >= 1, got 0"),
        ((10.0, 3.0), r"must be an integer count >= 1, got 3.0"),
        ((10.0, True), "got the bool True"),
        ((-10.0, 3), "dF_max must be finite and > 0"),
        ((10.0, 3, 0.0), "span must be finite and > 0"),
    ],
)
def test_force_levels_refuses_empty_or_negative_levels(args, match):
    with pytest.raises(sj.StiffjaxInputError, match=match):
        sj.force_levels(*args)


# ------------------------------------------------------------- estimate vs reference
@functools.partial(jax.jit, static_argnums=(1, 3))  # one program per n (not one per operation)
def _random_stream(key, n, sensor=sj.SensorModel(), families=("power", "exponential")):
    ko, ks, kc, kt = jax.random.split(key, 4)
    objs = laws.sample_objects(ko, n, families)
    sdF, sdt = laws.force_samples(objs, sj.force_levels(F_MAX, 3), sensor=sensor, key=ks)
    cdF, cdt = laws.learning_curves(objs, F_MAX, 32, sensor=sensor, key=kc)
    tgt = jax.random.uniform(kt, (n,), minval=1.0, maxval=9.5)
    return objs, sj.Stream(sdF, sdt, cdF, cdt, tgt)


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
    _, st = _random_stream(jax.random.PRNGKey(11), 64)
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


@pytest.mark.parametrize("generator", ["monotone", "paper"])
def test_run_stream_matches_numpy_reference(train, generator):
    _, cdF, cdt = train
    tmap = sj.learn_map(cdF, cdt, rows=64, capacity=30)  # small capacity: overflow is exercised
    _, st = _random_stream(jax.random.PRNGKey(12), 40)
    out = sj.run_stream(tmap, st, 20.0, generator=generator)
    ref = npref.run_stream(
        npref.Map(cdF, cdt, capacity=30),
        *(np.asarray(a, float) for a in st),
        20.0,
        generator=generator,
    )
    np.testing.assert_array_equal(out.novel, ref["novel"])
    np.testing.assert_array_equal(out.added, ref["added"])
    np.testing.assert_array_equal(out.map_size, ref["map_size"])
    np.testing.assert_array_equal(out.column, ref["column"])
    np.testing.assert_allclose(out.dtheta, ref["dtheta"], rtol=2e-3, atol=1e-3)
    full = ~ref["added"] & ref["novel"]
    assert full.any(), "test should overflow the capacity"
    assert np.all(np.asarray(out.status)[full] & sj.Status.CAPACITY_FULL)
    assert int(out.tmap.dropped) == int(full.sum())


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


@pytest.fixture(scope="module")
def sweep(tmap):
    objs, st = _random_stream(jax.random.PRNGKey(21), 120)
    big = sj.learn_map(
        *laws.learning_curves(laws.training_objects(8), F_MAX, 32), rows=64, capacity=140
    )
    umbrals = jnp.array([0.0, 10.0, 30.0, 100.0, 300.0, 1e6])
    out = jax.jit(jax.vmap(sj.run_stream, in_axes=(None, None, 0)))(big, st, umbrals)
    return objs, st, umbrals, out


def test_umbral_zero_adds_every_object(sweep):
    _, st, _, out = sweep
    assert bool(np.all(out.added[0]))
    assert int(out.map_size[0, -1]) == 8 + st.target_dF.shape[0]


def test_large_umbral_adds_none(sweep):
    _, _, _, out = sweep
    assert not bool(np.any(out.novel[-1]))
    assert int(out.map_size[-1, -1]) == 8


def test_map_size_non_increasing_and_error_trend_in_umbral(sweep):
    objs, st, _, out = sweep
    sizes = np.asarray(out.map_size[:, -1])
    assert np.all(np.diff(sizes) <= 0) and sizes[0] > sizes[-1]
    truth = np.asarray(laws.ground_truth(objs, st.target_dF))
    err = np.median(np.abs(np.asarray(out.dtheta) - truth) / truth, axis=1)
    assert err[0] < err[-1]


def test_vmap_over_umbral_and_streams_equals_unbatched(sweep):
    _, st, umbrals, out = sweep
    big = sj.learn_map(
        *laws.learning_curves(laws.training_objects(8), F_MAX, 32), rows=64, capacity=140
    )
    single = sj.run_stream(big, st, umbrals[2])
    np.testing.assert_allclose(out.dtheta[2], single.dtheta, rtol=1e-5, atol=1e-6)
    np.testing.assert_array_equal(out.map_size[2], single.map_size)
    # two independent orderings at once (vmap over streams and U)
    perm = jax.random.permutation(jax.random.PRNGKey(0), st.target_dF.shape[0])
    both = jax.tree_util.tree_map(lambda x: jnp.stack([x, x[perm]]), st)
    f = jax.vmap(jax.vmap(sj.run_stream, in_axes=(None, None, 0)), in_axes=(None, 0, None))
    res = f(big, both, umbrals[2:4])
    np.testing.assert_allclose(res.dtheta[0, 0], single.dtheta, rtol=1e-5, atol=1e-6)
    alone = sj.run_stream(big, jax.tree_util.tree_map(lambda x: x[perm], st), umbrals[3])
    np.testing.assert_allclose(res.dtheta[1, 1], alone.dtheta, rtol=1e-5, atol=1e-6)


def test_per_object_slots_equal_compact(sweep):
    _, st, umbrals, out = sweep
    big = sj.learn_map(
        *laws.learning_curves(laws.training_objects(8), F_MAX, 32), rows=64, capacity=140
    )
    fast = jax.jit(jax.vmap(lambda u: sj.run_stream(big, st, u, slots="per_object")))(umbrals)
    np.testing.assert_allclose(fast.dtheta, out.dtheta, rtol=1e-6, atol=1e-6)
    for name in ("novel", "added", "map_size", "status"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(out, name))
    # same final maps, up to the order of their columns
    k = 2
    zc = np.asarray(out.tmap.z[k])[:, np.asarray(out.tmap.active[k])]
    zp = np.asarray(fast.tmap.z[k])[:, np.asarray(fast.tmap.active[k])]
    np.testing.assert_allclose(zc, zp, rtol=1e-6)
    with pytest.raises(sj.StiffjaxInputError, match="per_object"):
        sj.run_stream(
            sj.learn_map(*laws.learning_curves(laws.training_objects(8), F_MAX, 32), capacity=20),
            st,
            10.0,
            slots="per_object",
        )


def test_jit_and_vmap_estimate_equal_unbatched(tmap):
    _, st = _random_stream(jax.random.PRNGKey(5), 16)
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


# ------------------------------------------------------------- sampling
def test_position_policy_spreads_samples(train):
    _, cdF, cdt = train
    pol = sj.fit_position_policy(cdF, cdt, 3)
    objs = laws.sample_objects(jax.random.PRNGKey(4), 200)
    pdF, pdt = laws.position_samples(objs, pol, 3)
    pdF, pdt = np.asarray(pdF), np.asarray(pdt)
    assert np.all(np.diff(pdt, axis=1) > 0) and np.all(np.diff(pdF, axis=1) > 0)
    # the three samples of a typical object climb through the force range
    med = np.median(pdF, axis=0)
    assert med[0] < 0.25 * F_MAX and 0.25 * F_MAX < med[2] <= F_MAX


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


STIFFENING = (np.array([1.0, 4.0, 5.0]), np.array([0.2, 0.25, 0.26]))  # far stiffer than column 0


def test_paper_eq6_without_real_root_falls_back_and_flags(tmap):
    # falling err: err_T < -Z_T at a high target, so Eq. 6 has no real root
    e = sj.estimate(tmap, *STIFFENING, 9.9, 1e9, generator="paper")
    assert int(e.status) & sj.Status.EQ6_CLIPPED
    assert float(e.dtheta) == pytest.approx(float(e.z_target)) and float(e.dtheta) > 0


def test_stiffening_object_is_monotone_bracketed_and_unflagged(tmap):
    # the paper path on these samples: 0.317 at 3 N, 0.300 at 4 N, 0.205 at 5 N, 0.049 at 5.5 N,
    # then a jump to the column's Z_T with EQ6_CLIPPED: the monotone generator has none of it
    targets = np.array([0.5, 1.0, 3.0, 4.0, 5.0, 5.5, 5.6, 7.0, 9.9])
    d = np.array([float(sj.estimate(tmap, *STIFFENING, t, 1e9).dtheta) for t in targets])
    paper = np.array(
        [float(sj.estimate(tmap, *STIFFENING, t, 1e9, generator="paper").dtheta) for t in targets]
    )
    assert np.any(np.diff(paper) < 0)  # the failure this generator removes
    assert np.all(np.diff(d) >= 0)
    np.testing.assert_allclose(d[[1, 3, 4]], STIFFENING[1], rtol=1e-6)  # through the samples
    assert 0.2 < d[2] < 0.25 and d[5] >= 0.26 and d[0] < 0.2
    assert d[-1] < 0.35  # a stiffening object stays stiff beyond its last sample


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


def test_run_stream_bad_input(tmap):
    _, st = _random_stream(jax.random.PRNGKey(1), 16)  # (test_jit_and_vmap_...'s program)
    with pytest.raises(sj.StiffjaxInputError, match="disagree"):
        sj.run_stream(tmap, st._replace(target_dF=st.target_dF[:3]), 10.0)
    with pytest.raises(sj.StiffjaxInputError, match="target_dF must be > 0"):
        sj.run_stream(tmap, st._replace(target_dF=st.target_dF.at[0].set(0.0)), 10.0)
    with pytest.raises(sj.StiffjaxInputError, match="umbral"):
        sj.run_stream(tmap, st, -5.0)


def test_load_map_errors(tmp_path):
    with pytest.raises(sj.StiffjaxInputError, match="no such map"):
        sj.load_map(tmp_path / "missing.npz")
    p = tmp_path / "other.npz"
    np.savez(p, a=np.zeros(3))
    with pytest.raises(sj.StiffjaxInputError, match="not a stiffjax map"):
        sj.load_map(p)


def test_objects_bad_params():
    with pytest.raises(sj.StiffjaxInputError, match="positive"):
        laws.objects_from_params(0, -1.0, 2.0)
    with pytest.raises(sj.StiffjaxInputError, match="families"):
        laws.sample_objects(jax.random.PRNGKey(0), 4, ("rubberish",))


def test_laws_inverse_exact():
    objs = laws.sample_objects(jax.random.PRNGKey(9), 500, ("power", "exponential", "linear"))
    f = jnp.linspace(0.1, 10.0, 7)
    o = jax.tree_util.tree_map(lambda x: x[:, None], objs)
    there_and_back = jax.jit(lambda o, f: laws.force(o, laws.displacement(o, f)))
    np.testing.assert_allclose(there_and_back(o, f), jnp.broadcast_to(f, (500, 7)), rtol=2e-4)
    # every object pushes back with 10 N somewhere in 2..12 mm
    d = np.asarray(laws.displacement(objs, 10.0))
    assert d.min() >= 2.0 - 1e-3 and d.max() <= 12.0 + 1e-3

"""The model fits of stiffjax.baselines: closed-form recovery, NumPy references, vmap/jit,
degenerate input."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import stiffjax as sj
from stiffjax import baselines, laws

from .npref import Map as NpMap  # the NumPy reference of the map

LEVELS = jnp.asarray([1.0, 2.0, 3.0])
TARGETS = jnp.asarray([0.5, 2.5, 6.0, 10.0, 20.0])  # inside and far beyond the samples


PAD = 16  # every batched call below is padded to [PAD, 3]: one compile for the whole file


@pytest.fixture(scope="module")
def fits():
    """``fits(f, d, t) -> {name: (Δθ_T [N], status [N])}``, every model fit at once, compiled
    once."""
    compiled = jax.jit(
        lambda f, d, t: {
            name: jax.vmap(lambda a, b, c, fn=fn: fn(a, b, c, with_status=True))(f, d, t)
            for name, fn in baselines.MODEL_FITS.items()
        }
    )

    def call(f, d, t):
        f, d, t = (jnp.asarray(x, jnp.float32) for x in (f, d, t))
        m = f.shape[0]
        assert f.shape[1] == 3 and m <= PAD
        pad = lambda x: jnp.concatenate([x, jnp.repeat(x[:1], PAD - m, axis=0)])
        out = compiled(pad(f), pad(d), pad(t))
        return {k: (np.asarray(v[0][:m]), np.asarray(v[1][:m])) for k, v in out.items()}

    return call


def _samples(family, p1, p2, levels=LEVELS):
    objs = laws.objects_from_params(family, p1, p2)
    sdF, sdt = laws.force_samples(objs, levels)
    return objs, sdF, sdt


def _grid(objs, sdF, sdt, targets=TARGETS):
    """Every (object, target) pair as a flat batch."""
    n_obj, n_t = sdF.shape[0], targets.shape[0]
    rep = lambda x: jnp.repeat(x, n_t, axis=0)
    t = jnp.tile(targets, n_obj)
    truth = laws.displacement(jax.tree_util.tree_map(rep, objs), t)
    return rep(sdF), rep(sdt), t, truth


@jax.jit
def _noisy_jit(seed, noise):
    key = jax.random.fold_in(jax.random.PRNGKey(0), seed)
    k1, k2, k3 = jax.random.split(key, 3)
    objs = laws.sample_objects(k1, 8, ("power", "exponential", "linear"))
    sensor = sj.SensorModel(noise_std=noise, resolution=0.0, saturation=float("inf"))
    sdF, sdt = laws.force_samples(objs, jnp.linspace(1.0, 5.0, 3), sensor=sensor, key=k2)
    return objs, sdF, sdt, jax.random.uniform(k3, (8,), minval=1.0, maxval=10.0)


def _noisy(seed=0, noise=0.05):
    """8 objects of every family, 3 noisy force-control samples each, targets in 1..10 N (one
    compile)."""
    return _noisy_jit(seed, noise)


# ---------------------------------------------------------------- closed-form recovery
def test_power_law_object_recovered_exactly(fits):
    objs, sdF, sdt = _samples(0, [0.7, 2.0, 0.05], [1.8, 1.3, 2.5])
    f, d, t, truth = _grid(objs, sdF, sdt)
    for name, tol in [("power_law", 2e-6), ("hunt_crossley", 5e-5), ("rls_power", 5e-5)]:
        np.testing.assert_allclose(fits(f, d, t)[name][0], truth, rtol=tol, err_msg=name)
    # The linear spring is not exact on a curved law (the test can fail).
    assert np.max(np.abs(fits(f, d, t)["linear"][0] / truth - 1)) > 0.3


def test_exponential_object_recovered_exactly(fits):
    objs, sdF, sdt = _samples(1, [0.3, 1.5, 0.02], [0.4, 0.25, 1.1])
    f, d, t, truth = _grid(objs, sdF, sdt)
    np.testing.assert_allclose(fits(f, d, t)["exponential"][0], truth, rtol=2e-5)
    assert np.max(np.abs(fits(f, d, t)["power_law"][0] / truth - 1)) > 0.05


def test_linear_object_recovered_by_every_fit(fits):
    objs, sdF, sdt = _samples(2, [1.5, 0.4], [1.0, 1.0])
    f, d, t, truth = _grid(objs, sdF, sdt)
    np.testing.assert_allclose(fits(f, d, t)["linear"][0], truth, rtol=1e-6)
    np.testing.assert_allclose(fits(f, d, t)["rls_linear"][0], truth, rtol=1e-6)
    # F = k δ is the n = 1 power law and the c -> 0 exponential limit.
    for name in ("power_law", "hunt_crossley", "exponential", "rls_power"):
        np.testing.assert_allclose(fits(f, d, t)[name][0], truth, rtol=5e-5, err_msg=name)


# ---------------------------------------------------------------- NumPy references (noisy data)
def _np_power(f, d, t):
    n, logk = np.polyfit(np.log(d), np.log(f), 1)
    return np.exp((np.log(t) - logk) / n)


def test_power_and_linear_fit_match_numpy(fits):
    _, sdF, sdt, t = _noisy()
    f, d, tt = (np.asarray(x, np.float64) for x in (sdF, sdt, t))
    ref_pow = [_np_power(f[i], d[i], tt[i]) for i in range(len(tt))]
    ref_lin = [
        tt[i] / np.linalg.lstsq(d[i][:, None], f[i], rcond=None)[0][0] for i in range(len(tt))
    ]
    np.testing.assert_allclose(fits(sdF, sdt, t)["power_law"][0], ref_pow, rtol=2e-5)
    np.testing.assert_allclose(fits(sdF, sdt, t)["linear"][0], ref_lin, rtol=2e-6)
    # RLS with λ = 1 is the batch fit, sample by sample.
    np.testing.assert_allclose(fits(sdF, sdt, t)["rls_linear"][0], ref_lin, rtol=2e-6)
    np.testing.assert_allclose(fits(sdF, sdt, t)["rls_power"][0], ref_pow, rtol=1e-4)


def _dense_profile(f, d, t, kind):
    """Brute-force float64 reference: dense 1-D grid, closed-form scale, force-space residual."""
    s = d.max()
    u = d / s
    if kind == "hc":
        p = np.geomspace(0.2, 8.0, 400_001)
        h = u[None, :] ** p[:, None]
    else:
        p = np.linspace(0.0, 20.0, 400_001)
        with np.errstate(invalid="ignore", divide="ignore"):
            h = np.where(
                p[:, None] > 0,
                np.expm1(p[:, None] * u[None, :]) / np.where(p > 0, p, 1)[:, None],
                u,
            )
    k = (h @ f) / np.sum(h * h, axis=1)
    sse = np.sum((f[None, :] - k[:, None] * h) ** 2, axis=1)
    i = int(np.argmin(sse))
    if kind == "hc":
        return s * (t / k[i]) ** (1.0 / p[i])
    x = p[i] * t / k[i]
    return s * t / k[i] * (np.log1p(x) / x if x > 0 else 1.0)


def test_force_space_fits_match_dense_numpy_search(fits):
    _, sdF, sdt, t = _noisy(seed=3)
    f, d, tt = (np.asarray(x, np.float64) for x in (sdF, sdt, t))
    for name, kind in (("hunt_crossley", "hc"), ("exponential", "exp")):
        ref = [_dense_profile(f[i], d[i], tt[i], kind) for i in range(len(tt))]
        np.testing.assert_allclose(fits(sdF, sdt, t)[name][0], ref, rtol=2e-3, err_msg=name)


def test_hunt_crossley_is_a_different_estimator_than_log_log(fits):
    # Same law, other weighting: on noisy data the force-space fit has the
    # smaller force residual (it minimises it), and the estimates differ.
    _, sdF, sdt, t = _noisy(seed=5, noise=0.1)
    hc = np.asarray(fits(sdF, sdt, t)["hunt_crossley"][0])
    pw = np.asarray(fits(sdF, sdt, t)["power_law"][0])
    assert np.max(np.abs(hc / pw - 1)) > 1e-3
    f, d = np.asarray(sdF, np.float64), np.asarray(sdt, np.float64)
    for i in range(len(hc)):
        n_p, logk = np.polyfit(np.log(d[i]), np.log(f[i]), 1)
        res_pow = np.sum((f[i] - np.exp(logk) * d[i] ** n_p) ** 2)
        m = np.geomspace(0.2, 8.0, 20001)
        h = d[i][None, :] ** m[:, None]
        res_hc = np.min(np.sum((f[i] - (h @ f[i] / np.sum(h * h, 1))[:, None] * h) ** 2, 1))
        assert res_hc <= res_pow * (1 + 1e-6)


def test_rls_forgetting_matches_weighted_least_squares():
    _, sdF, sdt, t = _noisy(seed=7)
    lam = 0.7
    f, d, tt = (np.asarray(x, np.float64) for x in (sdF, sdt, t))
    w = lam ** np.arange(f.shape[1] - 1, -1, -1)
    both = jax.jit(
        jax.vmap(
            lambda a, b, c: [
                baselines.rls_fit(a, b, c, m, forgetting=lam) for m in baselines.RLS_MODELS
            ]
        )
    )
    lin, pw = both(sdF, sdt, t)
    np.testing.assert_allclose(lin, tt * np.sum(w * d * d, 1) / np.sum(w * f * d, 1), rtol=1e-5)
    ref = []
    for i in range(len(tt)):
        n_p, logk = np.polyfit(np.log(d[i]), np.log(f[i]), 1, w=np.sqrt(w))
        ref.append(np.exp((np.log(tt[i]) - logk) / n_p))
    np.testing.assert_allclose(pw, ref, rtol=1e-4)


def test_rls_history_is_online(fits):
    f = jnp.asarray([1.0, 2.2, 3.1])
    d = jnp.asarray([0.5, 0.8, 1.0])
    lin, pw = jax.jit(
        lambda a, b: [
            baselines.rls_fit(a, b, 6.0, m, return_history=True) for m in baselines.RLS_MODELS
        ]
    )(f, d)
    batch = fits(f[None], d[None], jnp.asarray([6.0]))
    assert lin.shape == pw.shape == (3,)
    # After one sample the only information is the secant through it.
    assert float(lin[0]) == pytest.approx(3.0, rel=1e-6) and float(pw[0]) == pytest.approx(
        3.0, rel=1e-5
    )
    # After two: the spring's least squares, and the power law through both points.
    assert float(lin[1]) == pytest.approx(6.0 * (0.25 + 0.64) / (0.5 + 2.2 * 0.8), rel=1e-6)
    n_two = np.log(2.2) / np.log(0.8 / 0.5)
    assert float(pw[1]) == pytest.approx(0.5 * 6.0 ** (1 / n_two), rel=1e-4)
    # The last is the final estimate, and the batch fit of all samples.
    assert float(lin[-1]) == pytest.approx(float(batch["rls_linear"][0][0]), rel=1e-6)
    assert float(lin[-1]) == pytest.approx(float(batch["linear"][0][0]), rel=1e-6)
    assert float(pw[-1]) == pytest.approx(float(batch["rls_power"][0][0]), rel=1e-6)
    assert float(pw[-1]) == pytest.approx(float(batch["power_law"][0][0]), rel=1e-4)


# ---------------------------------------------------------------- nearest curve
@pytest.fixture(scope="module")
def small_map():
    train = laws.training_objects(6)
    cdF, cdt = jax.jit(lambda o: laws.learning_curves(o, 10.0, 24))(train)
    tmap = jax.jit(lambda a, b: sj.learn_map(a, b, rows=32, capacity=8))(cdF, cdt)
    return train, cdF, cdt, tmap


def test_nearest_curve_matches_numpy_reference(small_map):
    _, cdF, cdt, tmap = small_map
    ref = NpMap(np.asarray(cdF, float), np.asarray(cdt, float), rows=32, capacity=8)
    _, sdF, sdt, t = _noisy(seed=11, noise=0.02)
    got = jax.jit(jax.vmap(baselines.nearest_curve, in_axes=(None, 0, 0, 0)))(tmap, sdF, sdt, t)
    for i in range(len(t)):
        s_dF, s_dt = np.asarray(sdF[i], float), np.asarray(sdt[i], float)
        sse = [
            sum((s_dt[k] - ref.read(j, s_dF[k])) ** 2 for k in range(3))
            for j in range(len(ref.cols))
        ]
        j = int(np.argmin(sse))
        assert float(got[i]) == pytest.approx(ref.read(j, float(t[i])), rel=1e-5, abs=1e-6)


def test_nearest_curve_is_the_estimator_without_error_interpolation(small_map):
    train, _, _, tmap = small_map
    obj = jax.tree_util.tree_map(lambda x: x[2:3], train)
    sdF, sdt = laws.force_samples(obj, LEVELS)
    both = jax.jit(
        lambda tm, a, b, t: (
            sj.estimate_unchecked(tm, a, b, t, 100.0),
            baselines.nearest_curve(tm, a, b, t, extrapolate=True, with_status=True),
        )
    )
    est, (got, status) = both(tmap, sdF[0], sdt[0], 7.0)
    assert int(est.column) == 2 and int(status) == 0
    assert float(got) == pytest.approx(float(est.z_target), rel=1e-6)
    assert float(got) == pytest.approx(float(laws.displacement(obj, 7.0)[0]), rel=5e-3)
    _, (_, status) = both(tmap, sdF[0], sdt[0], 12.0)
    assert int(status) & sj.Status.TARGET_EXTRAPOLATED
    with pytest.raises(sj.StiffjaxInputError, match="above the learned range"):
        baselines.nearest_curve(tmap, sdF[0], sdt[0], 12.0)


# ---------------------------------------------------------------- vmap, jit
def test_vmap_equals_loop_and_jit_equals_eager(fits, small_map):
    _, sdF, sdt, t = _noisy(seed=13)
    tmap = small_map[3]
    fns = dict(
        baselines.MODEL_FITS,
        nearest_curve=lambda a, b, c: baselines.nearest_curve(tmap, a, b, c, extrapolate=True),
    )
    one = jax.jit(lambda a, b, c: {name: fn(a, b, c) for name, fn in fns.items()})
    loop = [one(sdF[i], sdt[i], t[i]) for i in range(len(t))]
    batched = fits(sdF, sdt, t)
    batched["nearest_curve"] = (jax.vmap(fns["nearest_curve"])(sdF, sdt, t),)
    for name in fns:
        # float32: vmapped and single-object programs fuse differently (~1e-6).
        np.testing.assert_allclose(
            batched[name][0], [x[name] for x in loop], rtol=1e-5, err_msg=name
        )
    for name in ("linear", "power_law"):  # eager (un-jitted) path, cheap ones
        assert float(baselines.MODEL_FITS[name](sdF[0], sdt[0], t[0])) == pytest.approx(
            float(loop[0][name]), rel=1e-6
        )


# ---------------------------------------------------------------- degenerate and bad input
DEGENERATE = [
    # (samples_dF, samples_dtheta, expected Δθ_T at ΔF_T = 5)
    ([0.0, 0.0, 0.0], [0.0, 0.0, 0.0], 0.0),  # nothing happened
    ([1.0, 2.0, 3.0], [0.0, 0.0, 0.0], 0.0),  # force without motion: infinitely stiff
    ([0.0, 0.0, 0.0], [1.0, 2.0, 3.0], 3.0),  # motion without force: the largest Δθ seen
    ([2.0, 2.0, 2.0], [1.0, 1.0, 1.0], 2.5),  # one point thrice: the secant through it
]


def test_degenerate_samples_give_finite_fallbacks(fits):
    f = jnp.asarray([c[0] for c in DEGENERATE])
    d = jnp.asarray([c[1] for c in DEGENERATE])
    expected = np.asarray([c[2] for c in DEGENERATE])
    out = fits(f, d, jnp.full(len(DEGENERATE), 5.0))
    for name, (est, status) in out.items():
        assert np.all(np.isfinite(est)), name
        np.testing.assert_allclose(est, expected, atol=1e-6, err_msg=name)
        flagged = (status & sj.Status.DEGENERATE) != 0
        # The one-parameter spring is determined by one point; nothing else is.
        want = np.array([True, True, True, name not in ("linear", "rls_linear")])
        np.testing.assert_array_equal(flagged, want, err_msg=name)


def test_clean_samples_ok_and_non_finite_flagged_not_silent(fits):
    f = jnp.asarray([[1.0, 2.5, 4.0], [1.0, jnp.nan, 3.0]])
    d = jnp.asarray([[0.5, 0.9, 1.2], [0.5, 1.0, 1.5]])
    for name, (est, status) in fits(f, d, jnp.asarray([5.0, 5.0])).items():
        assert int(status[0]) == 0 and np.isfinite(est[0]), name
        assert np.isnan(est[1]) and int(status[1]) & sj.Status.NONFINITE, name


def test_eager_bad_input_raises_clear_errors(small_map):
    f, d = jnp.asarray([1.0, 2.0]), jnp.asarray([0.5, 0.8])
    E = sj.StiffjaxInputError
    with pytest.raises(E, match="use jax.vmap"):
        baselines.power_law_fit(f[None], d[None], 5.0)
    with pytest.raises(E, match="same shape"):
        baselines.linear_fit(f, d[:1], 5.0)
    with pytest.raises(E, match="negative"):
        baselines.exponential_fit(f, -d, 5.0)
    with pytest.raises(E, match="non-finite"):
        baselines.hunt_crossley_fit(f.at[0].set(jnp.inf), d, 5.0)
    with pytest.raises(E, match="at least 2 samples.*linear_fit"):
        baselines.power_law_fit(f[:1], d[:1], 5.0)
    with pytest.raises(E, match="target_dF must be a positive"):
        baselines.linear_fit(f, d, 0.0)
    with pytest.raises(E, match="unknown rls_fit model"):
        baselines.rls_fit(f, d, 5.0, "cubic")
    with pytest.raises(E, match="forgetting"):
        baselines.rls_fit(f, d, 5.0, forgetting=0.0)
    with pytest.raises(E, match="TopoMap"):
        baselines.nearest_curve("not a map", f, d, 5.0)

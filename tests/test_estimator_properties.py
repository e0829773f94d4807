"""Properties of the estimate on random maps and random samples (hypothesis).

For every map built from increasing curves and every increasing set of samples, the default
(monotone) displacement generator must give a Δθ_T that

1. never falls as the target ΔF_T rises;
2. lies between the two samples around ΔF_T (at least the last sample above them, at most
   the first below it);
3. is continuous in ΔF_T (it meets each sample at that sample's force);
4. carries a status bit whenever a guard changed it, and is never NaN without NONFINITE;

and agrees with the independent NumPy reference (``tests/npref.py``).  Maps vary in rows,
capacity, active columns and the families of their curves; samples in count (2..6), spread
and kind (force levels, position steps, arbitrary increasing pairs).  The same properties are
then checked on the other entry points (batch, fused kernel, real-time path, stream) over one
seeded batch of random cases each, since each of those compiles per map.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import stiffjax as sj

from . import npref

MAP_SHAPES = ((8, 13), (33, 8))  # (rows, capacity): each shape compiles the estimate anew
SAMPLE_COUNTS = (2, 3, 6)
N_CURVES = 8
CURVE_POINTS = 12
N_TARGETS = 160
REL = 2e-6  # float32 rounding allowed in the order and bracket checks


# ------------------------------------------------------------------ strategies
def _curve(kind, top, scale, shape, rng_increments):
    """Δθ of one increasing curve at the curve's force points (NumPy float64)."""
    f = np.linspace(top / CURVE_POINTS, top, CURVE_POINTS)
    if kind == "power":  # F = k δ^n
        return scale * (f / top) ** (1.0 / shape)
    if kind == "exponential":  # F = a (e^{bδ} - 1), b δ_ref = shape
        return scale * np.log1p(np.expm1(shape) * f / top) / shape
    if kind == "linear":
        return scale * f / top
    return scale * np.cumsum(rng_increments) / np.sum(rng_increments)  # arbitrary increasing


@st.composite
def curve_sets(draw):
    """Training curves: families and parameters drawn, one force grid up to ``top``."""
    top = draw(st.floats(0.5, 40.0))
    cols = []
    for _ in range(N_CURVES):
        kind = draw(st.sampled_from(("power", "exponential", "linear", "free")))
        scale = draw(st.floats(0.05, 30.0))
        shape = draw(st.floats(1.0, 4.0))
        inc = np.asarray(
            draw(st.lists(st.floats(0.05, 1.0), min_size=CURVE_POINTS, max_size=CURVE_POINTS))
        )
        cols.append(_curve(kind, top, scale, shape, inc))
    cdF = np.tile(np.linspace(top / CURVE_POINTS, top, CURVE_POINTS), (N_CURVES, 1))
    return cdF.astype(np.float32), np.stack(cols).astype(np.float32)


_learn = jax.jit(sj.learn_map, static_argnames=("rows", "capacity"))


@st.composite
def maps(draw):
    cdF, cdt = draw(curve_sets())
    rows, cap = draw(st.sampled_from(MAP_SHAPES))
    tmap = _learn(cdF, cdt, rows=rows, capacity=cap)
    active = np.zeros(cap, bool)
    on = draw(st.lists(st.integers(0, N_CURVES - 1), min_size=1, max_size=N_CURVES, unique=True))
    active[on] = True
    return tmap._replace(active=jnp.asarray(active), size=jnp.asarray(len(on), jnp.int32))


@st.composite
def increasing_samples(draw, top):
    """``n`` samples with ΔF increasing in (0, top] (the first may be 0) and Δθ increasing."""
    n = draw(st.sampled_from(SAMPLE_COUNTS))
    kind = draw(st.sampled_from(("free", "levels", "object")))
    span = draw(st.floats(0.2, 1.0)) * top
    if kind == "levels":  # force control: equal levels up to span
        dF = span * np.arange(1, n + 1) / n
    else:
        inc = np.asarray(draw(st.lists(st.floats(0.02, 1.0), min_size=n, max_size=n)))
        dF = span * np.cumsum(inc) / np.sum(inc)
        if draw(st.booleans()) and kind == "free":
            dF[0] = 0.0  # a first press below the sensor's threshold
    if kind == "object":  # a power-law object: Δθ = s (ΔF/top)^(1/m)
        s, m = draw(st.floats(0.05, 30.0)), draw(st.floats(0.8, 3.0))
        dtheta = s * (np.maximum(dF, 1e-3 * top) / top) ** (1.0 / m)
        dtheta = np.maximum.accumulate(dtheta + 1e-3 * s * np.arange(n))
    else:
        inc = np.asarray(draw(st.lists(st.floats(0.01, 1.0), min_size=n, max_size=n)))
        dtheta = draw(st.floats(0.05, 30.0)) * np.cumsum(inc) / np.sum(inc)
    return dF.astype(np.float32), dtheta.astype(np.float32)


def _targets(top, s_dF, rng_points):
    """Sorted targets in (0, top]: a spread, each sample's force and points just around it."""
    eps = 1e-4 * top
    pts = [np.asarray(rng_points) * top]
    for f in s_dF:
        pts.append(np.array([f - eps, f, f + eps]))
    t = np.concatenate(pts)
    t = np.clip(t, 1e-5 * top, top)
    t = np.concatenate([t, np.full(N_TARGETS - t.size, top)])
    return np.sort(t).astype(np.float32)


@st.composite
def cases(draw):
    tmap = draw(maps())
    top = float(tmap.row_dF[-1])
    s_dF, s_dt = draw(increasing_samples(top))
    pts = draw(st.lists(st.floats(0.0, 1.0), min_size=100, max_size=100))
    return tmap, s_dF, s_dt, _targets(top, s_dF, pts)


# ------------------------------------------------------------ the estimate
@jax.jit
def _on_targets(tmap, s_dF, s_dt, targets, umbral):
    one = lambda t: sj.estimate_unchecked(tmap, s_dF, s_dt, t, umbral)
    return jax.vmap(one)(targets)


def _check_properties(s_dF, s_dt, t, d, status, rel=REL):
    s_dF, s_dt = np.asarray(s_dF, np.float64), np.asarray(s_dt, np.float64)
    t, d = np.asarray(t, np.float64), np.asarray(d, np.float64)
    status = np.asarray(status)
    # 4. never NaN without NONFINITE (and here, increasing samples: no guard bit at all
    # but EXPONENT_CLIPPED, checked against the reference)
    assert not np.any(np.isnan(d) & ~(status & sj.Status.NONFINITE).astype(bool))
    assert np.all(np.isfinite(d)), "finite samples and targets give a finite estimate"
    assert not np.any(status & sj.Status.SAMPLES_UNORDERED)
    # 1. monotone
    order = np.argsort(t, kind="stable")
    ds = d[order]
    assert np.all(np.diff(ds) >= -rel * np.abs(ds[1:])), "Δθ_T fell as ΔF_T rose"
    # 2. bracketed
    scale = np.max(s_dt)
    tol = rel * scale
    below = t < s_dF[0]
    assert np.all(d[below] >= -tol) and np.all(d[below] <= s_dt[0] + tol)
    for k in range(len(s_dF) - 1):
        inside = (t >= s_dF[k]) & (t <= s_dF[k + 1])
        assert np.all(d[inside] >= s_dt[k] - tol) and np.all(d[inside] <= s_dt[k + 1] + tol)
    assert np.all(d[t >= s_dF[-1]] >= s_dt[-1] - tol)
    # 3. continuous: at a sample's force the estimate is that sample
    for f, th in zip(s_dF, s_dt):
        at = t == np.float32(f)
        np.testing.assert_allclose(d[at], th, rtol=1e-5, atol=tol)


def _reference(tmap, s_dF, s_dt, t, column):
    z = np.asarray(tmap.z, np.float64)[:, int(column)]
    rows = np.asarray(tmap.row_dF, np.float64)
    return np.array([npref.monotone(s_dF, s_dt, lambda f: np.interp(f, rows, z), x) for x in t])


@given(cases())
def test_monotone_generator_properties_and_reference(case):
    tmap, s_dF, s_dt, t = case
    e = _on_targets(tmap, s_dF, s_dt, t, 50.0)
    _check_properties(s_dF, s_dt, t, e.dtheta, e.status)
    col = np.asarray(e.column)
    assert np.all(col == col[0]) and bool(np.asarray(tmap.active)[col[0]])
    ref = _reference(tmap, s_dF.astype(float), s_dt.astype(float), t.astype(float), col[0])
    scale = float(np.max(s_dt))
    np.testing.assert_allclose(np.asarray(e.dtheta), ref, rtol=2e-4, atol=2e-5 * scale)
    # the exponent cap changed the value exactly where its bit is set
    capped = (np.asarray(e.status) & sj.Status.EXPONENT_CLIPPED).astype(bool)
    if capped.any():
        assert np.all(t[capped] > s_dF[-1])


@given(cases())
@settings(max_examples=10)
def test_umbral_zero_is_always_novel_and_huge_umbral_never(case):
    tmap, s_dF, s_dt, t = case
    assert np.all(np.asarray(_on_targets(tmap, s_dF, s_dt, t[:1], 0.0).novel))
    huge = _on_targets(tmap, s_dF, s_dt, t[:1], 1e30)
    assert float(tmap.gap) > 0 and not np.any(np.asarray(huge.novel))


def test_unordered_samples_are_flagged_and_still_monotone():
    cdF, cdt = _fixed_curves()
    tmap = _learn(cdF, cdt, rows=33, capacity=8)
    top = float(tmap.row_dF[-1])
    s_dF = np.array([0.3, 0.25, 0.6], np.float32) * top  # a dip in force along the press
    s_dt = np.array([1.0, 1.2, 1.1], np.float32)  # and in displacement
    t = np.linspace(0.01, 1.0, 64, dtype=np.float32) * top
    e = _on_targets(tmap, s_dF, s_dt, t, 50.0)
    assert np.all(np.asarray(e.status) & sj.Status.SAMPLES_UNORDERED)
    d = np.asarray(e.dtheta)
    assert np.all(np.diff(d) >= -REL * d[1:])
    # the running maxima are the knots: (0.3, 1.0), (0.3, 1.2), (0.6, 1.2)
    assert np.all(d[t > 0.6 * top] >= 1.2 * (1 - REL))


def _fixed_curves():
    f = np.linspace(1.0, 12.0, CURVE_POINTS)
    cdt = np.stack(
        [
            s * (f / 12.0) ** (1 / m)
            for s, m in zip(np.geomspace(1, 8, N_CURVES), np.linspace(1.2, 2.5, N_CURVES))
        ]
    )
    return np.tile(f, (N_CURVES, 1)).astype(np.float32), cdt.astype(np.float32)


@given(cases())
@settings(max_examples=4)
def test_jitted_equals_eager(case):
    tmap, s_dF, s_dt, t = case
    jitted = _on_targets(tmap, s_dF, s_dt, t[[5, 60]], 20.0)
    for k, target in enumerate(t[[5, 60]]):
        e = sj.estimate(tmap, s_dF, s_dt, float(target), 20.0)
        np.testing.assert_allclose(float(e.dtheta), float(jitted.dtheta[k]), rtol=1e-6)
        assert int(e.column) == int(jitted.column[k]) and int(e.status) == int(jitted.status[k])
        assert bool(e.novel) == bool(jitted.novel[k])


@given(maps())
@settings(max_examples=10)
def test_save_load_round_trip(tmp_path_factory, tmap):
    path = tmp_path_factory.mktemp("maps") / "map.npz"
    sj.save_map(path, tmap)
    back = sj.load_map(path)
    for a, b in zip(tmap, back):
        assert np.asarray(a).dtype == np.asarray(b).dtype
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


# --------------------------------------------- the other entry points, one batch each
def _random_batch(seed, tmap, objects=48):
    """Random increasing samples (n = 3) and, per object, a sorted target grid: NumPy."""
    rng = np.random.default_rng(seed)
    top = float(tmap.row_dF[-1])
    span = rng.uniform(0.2, 1.0, (objects, 1)) * top
    inc = rng.uniform(0.02, 1.0, (objects, 3))
    s_dF = span * np.cumsum(inc, 1) / inc.sum(1, keepdims=True)
    inc = rng.uniform(0.01, 1.0, (objects, 3))
    s_dt = rng.uniform(0.2, 12.0, (objects, 1)) * np.cumsum(inc, 1) / inc.sum(1, keepdims=True)
    grid = np.sort(rng.uniform(0.01, 1.0, (objects, 24)) * top, axis=1)
    return s_dF.astype(np.float32), s_dt.astype(np.float32), grid.astype(np.float32)


@pytest.fixture(scope="module")
def batch_case():
    cdF, cdt = _fixed_curves()
    tmap = _learn(cdF, cdt, rows=33, capacity=8)
    return tmap, *_random_batch(3, tmap)


def _flat(s_dF, s_dt, grid):
    g = grid.shape[1]
    return np.repeat(s_dF, g, 0), np.repeat(s_dt, g, 0), grid.reshape(-1)


def _check_batch(s_dF, s_dt, grid, d, status):
    g = grid.shape[1]
    d, status = np.asarray(d).reshape(-1, g), np.asarray(status).reshape(-1, g)
    for i in range(len(s_dF)):
        _check_properties(s_dF[i], s_dt[i], grid[i], d[i], status[i])


def test_estimate_batch_properties_and_equal_to_unbatched(batch_case):
    tmap, s_dF, s_dt, grid = batch_case
    f_dF, f_dt, f_t = _flat(s_dF, s_dt, grid)
    out = jax.jit(lambda a, b, c: sj.estimate_batch(tmap, a, b, c, 30.0))(f_dF, f_dt, f_t)
    _check_batch(s_dF, s_dt, grid, out.dtheta, out.status)
    for i in (0, 17, 47):
        one = _on_targets(tmap, s_dF[i], s_dt[i], grid[i], 30.0)
        sl = slice(i * grid.shape[1], (i + 1) * grid.shape[1])
        np.testing.assert_allclose(np.asarray(out.dtheta)[sl], np.asarray(one.dtheta), rtol=1e-6)
        np.testing.assert_array_equal(np.asarray(out.novel)[sl], np.asarray(one.novel))


def test_estimate_fused_properties(batch_case):
    tmap, s_dF, s_dt, grid = batch_case
    f_dF, f_dt, f_t = _flat(s_dF[:16], s_dt[:16], grid[:16])
    out = sj.estimate_fused(tmap, f_dF, f_dt, f_t, 30.0)
    _check_batch(s_dF[:16], s_dt[:16], grid[:16], out.dtheta, out.status)


def test_realtime_estimator_properties(batch_case):
    tmap, s_dF, s_dt, grid = batch_case
    rt = sj.RealtimeEstimator(tmap, 30.0, n_samples=3)
    d = np.array(
        [[rt(s_dF[i], s_dt[i], float(x)).dtheta for x in grid[i]] for i in range(len(s_dF))]
    )
    st_ = np.array(
        [[rt(s_dF[i], s_dt[i], float(x)).status for x in grid[i]] for i in range(len(s_dF))]
    )
    _check_batch(s_dF, s_dt, grid, d, st_)


def test_stream_properties(batch_case):
    """A stream's map never shrinks; a higher target for every object changes no decision
    (novelty does not depend on the target) and commands no less displacement."""
    tmap, s_dF, s_dt, grid = batch_case
    top = float(tmap.row_dF[-1])
    cdF = np.tile(np.linspace(top / 12, top, 12, dtype=np.float32), (len(s_dF), 1))
    cdt = s_dt[:, -1:] * (cdF / top) ** 0.7  # each object's full press
    empty = tmap._replace(size=jnp.asarray(2, jnp.int32), active=jnp.arange(8) < 2)
    outs = []
    for q in (3, 12, 20):  # three targets of the grid, increasing for every object
        stream = sj.Stream(s_dF, s_dt, cdF, cdt.astype(np.float32), grid[:, q])
        outs.append(sj.run_stream(empty, stream, 5.0))
    for o in outs:
        size = np.asarray(o.map_size)
        assert np.all(np.diff(size) >= 0) and size[0] >= 2
        np.testing.assert_array_equal(np.asarray(o.novel), np.asarray(outs[0].novel))
        np.testing.assert_array_equal(np.asarray(o.added), np.asarray(outs[0].added))
    assert np.asarray(outs[0].added).any() and not np.asarray(outs[0].added).all()
    for lo, hi in zip(outs, outs[1:]):
        assert np.all(np.asarray(hi.dtheta) >= np.asarray(lo.dtheta) * (1 - REL))

"""The fused Pallas kernel (stiffjax.fused) against vmap(estimate) and the NumPy reference.

Off GPU the kernel runs in Pallas' interpreter: same program, same indexing,
so a wrong gather, tile bound or tail clamp shows up here.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import stiffjax as sj
from stiffjax import laws
from stiffjax.fused import estimate_fused

from . import npref

F_MAX = 10.0


@pytest.fixture(scope="module")
def curves():
    cdF, cdt = laws.learning_curves(laws.training_objects(40), F_MAX, 32)
    return np.asarray(cdF), np.asarray(cdt)


@pytest.fixture(scope="module")
def tmap(curves):
    return sj.learn_map(*curves, rows=64, capacity=200)  # 40 active of 200: the tile bound matters


@pytest.fixture(scope="module")
def batch():
    # 333 objects: not a multiple of any block, so the clamped tail is exercised
    objs = laws.sample_objects(jax.random.PRNGKey(7), 333)
    sdF, sdt = laws.force_samples(
        objs, sj.force_levels(F_MAX, 3), sensor=sj.SensorModel(), key=jax.random.PRNGKey(8)
    )
    tgt = jax.random.uniform(jax.random.PRNGKey(9), (333,), minval=0.5, maxval=9.5)
    return np.asarray(sdF), np.asarray(sdt), np.asarray(tgt)


def assert_same(out, ref, good=None):
    good = np.ones(np.shape(ref.dtheta), bool) if good is None else good
    np.testing.assert_array_equal(np.asarray(out.column)[good], np.asarray(ref.column)[good])
    np.testing.assert_array_equal(np.asarray(out.status), np.asarray(ref.status))
    np.testing.assert_array_equal(np.asarray(out.novel), np.asarray(ref.novel))
    for f in ("dtheta", "dp", "err", "z_target", "umbral_abs"):
        a, b = np.asarray(getattr(out, f))[good], np.asarray(getattr(ref, f))[good]
        np.testing.assert_allclose(a, b, rtol=2e-5, atol=2e-5, err_msg=f)
    # err_T = sign(Δθ² - Z²) sqrt|Δθ² - Z²| of the result cancels where Δθ_T ~ Z_T: compare
    # its square, the part of Eq. 6 it carries, against the scale of Z_T²
    sq = lambda e: np.sign(e) * np.asarray(e, np.float64) ** 2
    scale = np.asarray(ref.z_target, np.float64)[good] ** 2 + 1e-6
    a, b = sq(np.asarray(out.err_target)[good]), sq(np.asarray(ref.err_target)[good])
    np.testing.assert_array_less(np.abs(a - b), 1e-4 * scale, err_msg="err_target")


@pytest.fixture(scope="module")
def pos_batch(curves):
    # position control: every object has its own ΔF_n, so the kernel gathers different rows per lane
    objs = laws.sample_objects(jax.random.PRNGKey(17), 333)
    policy = sj.fit_position_policy(*curves, n=3)
    sdF, sdt = laws.position_samples(
        objs, policy, 3, sensor=sj.SensorModel(), key=jax.random.PRNGKey(18)
    )
    tgt = jax.random.uniform(jax.random.PRNGKey(19), (333,), minval=0.5, maxval=9.5)
    sdF = np.asarray(sdF)
    assert len(np.unique(np.floor(sdF[:, 0] / (F_MAX / 63)))) > 5  # the rows really differ
    return sdF, np.asarray(sdt), np.asarray(tgt)


# the per-object default (128, 8, pairs) and the rows layout at a small and a large tile; the
# pairs layout at col_tile 4 and 16 is test_fused_ties_pick_the_first_column_like_argmin's
@pytest.mark.parametrize(
    "kw",
    [
        {},
        dict(block=64, col_tile=4, num_warps=1, layout="rows"),
        dict(block=32, col_tile=16, layout="rows"),
    ],
)
def test_fused_per_object_levels_equal_vmap_estimate(tmap, pos_batch, kw):
    # some stiff objects' last samples lie above the map: flagged, extrapolated, and compared too
    out = estimate_fused(tmap, *pos_batch, 100.0, extrapolate=True, **kw)
    ref = sj.estimate_batch(tmap, *pos_batch, 100.0, extrapolate=True)
    assert 0.05 < float(np.mean(np.asarray(ref.novel))) < 0.95
    assert_same(out, ref)


@pytest.mark.parametrize("layout", ["rows", "pairs"])
def test_fused_traced_map_divergent_and_shared_levels(tmap, pos_batch, batch, layout):
    # a traced map: the column loop's bound is a run-time value (fori_loop), for both input kinds
    f = jax.jit(
        lambda m, *a: estimate_fused(m, *a, 100.0, extrapolate=True, layout=layout, col_tile=8)
    )
    assert_same(f(tmap, *pos_batch), sj.estimate_batch(tmap, *pos_batch, 100.0, extrapolate=True))
    sdF, sdt, tgt = batch
    assert_same(
        f(tmap, sdF[0], sdt, tgt), sj.estimate_batch(tmap, sdF, sdt, tgt, 100.0, extrapolate=True)
    )


@pytest.mark.parametrize("layout", ["rows", "pairs"])
def test_fused_ties_pick_the_first_column_like_argmin(curves, pos_batch, layout):
    # every learned curve stored 4 times, 5 columns apart, the first copies switched off: exact ties
    # within a tile, across lanes and across tiles must resolve to the first active copy
    cdF, cdt = (np.tile(a[:5], (4, 1)) for a in curves)
    m = sj.learn_map(cdF, cdt, rows=64, capacity=24)
    act = np.asarray(m.active).copy()
    act[[0, 1]] = False
    m = m._replace(active=jnp.asarray(act), size=jnp.asarray(int(act.sum()), jnp.int32))
    ref = sj.estimate_batch(m, *pos_batch, 100.0, extrapolate=True)
    col = np.asarray(ref.column)
    assert (
        set(np.unique(col)) <= {2, 3, 4, 5, 6} and len(np.unique(col)) > 1
    )  # later copies never chosen
    for col_tile in (4, 16):
        out = estimate_fused(
            m, *pos_batch, 100.0, extrapolate=True, layout=layout, col_tile=col_tile
        )
        assert_same(out, ref)


def test_fused_shared_levels_equal_per_object_levels(tmap, batch):
    sdF, sdt, tgt = batch
    assert np.all(sdF == sdF[0])  # force control: the same ΔF_n for every object
    out = estimate_fused(tmap, sdF[0], sdt, tgt, 100.0)
    assert_same(
        estimate_fused(tmap, sdF[0], sdt, tgt, 100.0, layout="pairs"), out
    )  # over the paired map
    ref = sj.estimate_batch(tmap, sdF, sdt, tgt, 100.0)
    assert_same(out, ref)
    np.testing.assert_array_equal(
        np.asarray(out.column), np.asarray(estimate_fused(tmap, *batch, 100.0).column)
    )
    bad = sdF[0].copy()
    bad[1] = np.nan  # a bad shared level is bad for every object
    with pytest.raises(sj.StiffjaxInputError, match="non-finite"):
        estimate_fused(tmap, bad, sdt, tgt, 100.0)
    flagged = jax.jit(lambda a: estimate_fused(tmap, a, sdt, tgt, 100.0))(bad)
    assert np.all(np.asarray(flagged.status) & sj.Status.NONFINITE) and np.all(
        np.isnan(np.asarray(flagged.dtheta))
    )
    with pytest.raises(sj.StiffjaxInputError, match=r"shape \[n\]"):
        estimate_fused(tmap, sdF[0, :2], sdt, tgt, 100.0)


# several column tiles with a 13-object tail block; one tile for every column, a 77-object tail
@pytest.mark.parametrize("block,col_tile", [(32, 16), (128, 128)])
def test_fused_equals_vmap_estimate(tmap, batch, block, col_tile):
    out = estimate_fused(tmap, *batch, 100.0, block=block, col_tile=col_tile)
    ref = sj.estimate_batch(tmap, *batch, 100.0)
    assert out.dtheta.shape == (333,) and out.err.shape == (333, 3)
    assert (
        0.05 < float(np.mean(np.asarray(ref.novel))) < 0.95
    )  # the decision is exercised both ways
    assert_same(out, ref)


@pytest.mark.parametrize("layout", ["rows", "pairs"])
def test_fused_paper_generator_equals_vmap_estimate(tmap, pos_batch, batch, layout):
    for b in (pos_batch, batch):
        kw = {"generator": "paper", "extrapolate": True}
        out = estimate_fused(tmap, *b, 30.0, layout=layout, **kw)
        ref = sj.estimate_batch(tmap, *b, 30.0, **kw)
        assert_same(out, ref)
    assert np.any(np.asarray(ref.status) & sj.Status.EQ6_CLIPPED)  # the fallback runs too


def test_fused_equals_numpy_reference(curves, tmap, batch):
    m = npref.Map(*curves, rows=64, capacity=200)
    out = estimate_fused(tmap, *batch, 10.0)
    for i in range(0, 333, 37):
        r = npref.estimate_monotone(
            m, batch[0][i].astype(float), batch[1][i].astype(float), float(batch[2][i]), 10.0
        )
        assert int(out.column[i]) == r["column"]
        assert bool(out.novel[i]) == r["novel"]
        np.testing.assert_allclose(float(out.dtheta[i]), r["dtheta"], rtol=1e-4)
        np.testing.assert_allclose(np.asarray(out.err[i]), r["err"], rtol=1e-3, atol=1e-4)


def test_fused_skips_inactive_columns_anywhere(tmap, pos_batch):
    # holes in the mask (a column switched off mid-map) and active columns past the first tiles;
    # the traced calls are the programs of test_fused_traced_map_divergent_and_shared_levels
    act = np.asarray(tmap.active).copy()
    act[[0, 5, 17]] = False
    m = tmap._replace(active=jnp.asarray(act), size=jnp.asarray(int(act.sum()), jnp.int32))
    kw = dict(extrapolate=True)
    out = estimate_fused(m, *pos_batch, 100.0, col_tile=16, layout="pairs", **kw)  # unrolled
    traced = {
        layout: jax.jit(
            lambda m, *a, layout=layout: estimate_fused(
                m, *a, 100.0, layout=layout, col_tile=8, **kw
            )
        )(m, *pos_batch)  # run-time bound
        for layout in ("rows", "pairs")
    }
    ref = sj.estimate_batch(m, *pos_batch, 100.0, **kw)
    assert not np.isin(np.asarray(out.column), [0, 5, 17]).any()
    assert len(np.unique(np.asarray(ref.column))) > 5  # columns of several tiles are chosen
    assert_same(out, ref)
    assert_same(traced["rows"], ref)
    assert_same(traced["pairs"], ref)


def test_fused_under_jit_flags_bad_input_like_estimate(tmap, batch):
    sdF, sdt, tgt = (a.copy() for a in batch)
    sdF[3, 1] = np.nan
    sdt[10, 0] = -1.0
    tgt[20] = 12.0  # above the learned range: extrapolated, not bad
    f = jax.jit(lambda m, a, b, c: estimate_fused(m, a, b, c, 10.0))
    g = jax.jit(lambda m, a, b, c: sj.estimate_batch(m, a, b, c, 10.0))
    out, ref = f(tmap, sdF, sdt, tgt), g(tmap, sdF, sdt, tgt)
    good = np.ones(333, bool)
    good[[3, 10]] = False
    assert_same(out, ref, good)
    assert np.isnan(float(out.dtheta[3])) and np.isnan(float(out.dtheta[10]))
    assert (
        int(out.status[3]) & sj.Status.NONFINITE
        and int(out.status[20]) & sj.Status.TARGET_EXTRAPOLATED
    )


def test_fused_dtheta_norm(tmap, batch):
    out = estimate_fused(tmap, *batch, 50.0, norm="training_dtheta")
    ref = sj.estimate_batch(tmap, *batch, 50.0, norm="training_dtheta")
    assert_same(out, ref)


@pytest.mark.parametrize(
    "kw,msg",
    [
        ({"norm": "bracket"}, "bracket"),
        ({"block": 48}, "power of two"),
        ({"col_tile": 0}, "power of two"),
        ({"layout": "cols"}, "layout"),
    ],
)
def test_fused_rejects_unsupported_options(tmap, batch, kw, msg):
    with pytest.raises(sj.StiffjaxInputError, match=msg):
        estimate_fused(tmap, *batch, 10.0, **kw)


def test_fused_checks_inputs_like_estimate_batch(tmap, batch):
    with pytest.raises(sj.StiffjaxInputError, match="target_dF"):
        estimate_fused(tmap, batch[0], batch[1], -batch[2], 10.0)
    with pytest.raises(sj.StiffjaxInputError, match="shape"):
        estimate_fused(tmap, batch[0], batch[1][:5], batch[2], 10.0)
    with pytest.raises(
        sj.StiffjaxInputError, match=r"\[objects, n\].*for one object use stiffjax.estimate"
    ):
        estimate_fused(
            tmap, batch[0][0], batch[1][0], batch[2][0], 10.0
        )  # one object's samples, unbatched


def test_fused_takes_a_damaged_column_where_argmin_does(tmap, pos_batch, batch):
    """A learned column holding NaN where an object reads it is that object's column (Eq. 3's
    argmin takes the first NaN, as estimate does), flagged NONFINITE; a switched-off or unused
    column holding NaN is never taken; one +inf cell is a distance of inf, never the nearest."""
    z, act = np.asarray(tmap.z).copy(), np.asarray(tmap.active).copy()
    z[32:, 7] = np.nan  # the upper rows of a learned column (the top force level reads row 32)
    z[20, 11] = np.inf  # one cell of another
    act[5], z[:, 5] = False, np.nan  # a learned column switched off
    z[:, 150] = np.nan  # a column past the learned ones
    m = tmap._replace(
        z=jnp.asarray(z), active=jnp.asarray(act), size=jnp.asarray(int(act.sum()), jnp.int32)
    )
    rows, on = np.asarray(tmap.row_dF, np.float64), np.flatnonzero(act)
    for s_dF, s_dt, tgt in (pos_batch, batch):
        # NumPy: Eq. 3's squared distance to every active column, its argmin (NaN first)
        read = np.stack([[np.interp(f, rows, z[:, j]) for j in on] for f in s_dF.astype(float)])
        sse = np.sum((s_dt.astype(float)[:, None, :] - read) ** 2, axis=2)
        with np.errstate(invalid="ignore"):
            expect = on[np.argmin(sse, axis=1)]
        # flagged: the objects on column 7 that read its NaN rows (at a sample or the target)
        z7 = lambda x: np.interp(x, rows, z[:, 7])
        reads_nan = ~(np.all(np.isfinite(z7(s_dF.astype(float))), 1) & np.isfinite(z7(tgt)))
        damaged = (expect == 7) & reads_nan
        shared = s_dF[0] if np.all(s_dF == s_dF[0]) else s_dF
        # shared levels: every object reads the damaged row; per-object rows: some do
        assert np.all(damaged) if shared.ndim == 1 else 10 < np.sum(damaged) < len(expect) - 10
        kw = dict(extrapolate=True)
        # the damaged columns known when called (row-major map), found at run time (map traced,
        # paired layout)
        out = estimate_fused(m, shared, s_dt, tgt, 100.0, layout="rows", **kw)
        ref = sj.estimate_batch(m, s_dF, s_dt, tgt, 100.0, **kw)
        runs = [out, ref]
        if shared.ndim == 2:
            f = jax.jit(lambda m, *a: estimate_fused(m, *a, 100.0, layout="pairs", **kw))
            runs.append(f(m, *pos_batch))
        for e in runs:
            np.testing.assert_array_equal(np.asarray(e.column), expect)
            flagged = (np.asarray(e.status) & sj.Status.NONFINITE) != 0
            np.testing.assert_array_equal(flagged, damaged)
            assert not np.any(np.asarray(e.novel)[flagged])
        for e in runs[:1] + runs[2:]:
            assert_same(e, ref, good=~damaged)

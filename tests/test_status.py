"""Never a NaN without NONFINITE: random maps and inputs with NaN/inf injected, every entry point.

A map learned under ``jit`` from bad curves or read from a damaged file may hold NaN or inf;
inputs may too (under ``jit`` nothing can refuse them), and values large enough make Eq. 3
overflow float32.  On every entry point that returns an estimate (``estimate``,
``estimate_batch``, ``estimate_fused`` in Pallas' interpreter, ``run_stream``,
``RealtimeEstimator``) an object with any non-finite field carries ``Status.NONFINITE`` and is
not called novel; damage every object reads (U, the umbral unit, its target or samples) flags
every object; an undamaged case flags none and agrees with the NumPy reference
(``tests/npref.py``).  Eager calls refuse what they can check (U, samples, a damaged map for
the real-time estimator).  One map shape, one batch shape: each program compiles once.
"""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import stiffjax as sj

from . import npref

ROWS, CAP, CURVES, POINTS, OBJECTS, N = 17, 8, 6, 10, 8, 3
NONFINITE = int(sj.Status.NONFINITE)
U = 30.0

_learn = jax.jit(functools.partial(sj.learn_map, rows=ROWS, capacity=CAP))
_estimate = jax.jit(jax.vmap(sj.estimate, in_axes=(None, 0, 0, 0, None)))
_batch = jax.jit(sj.estimate_batch)
_batch_chunked = jax.jit(functools.partial(sj.estimate_batch, chunk=4))
_fused = jax.jit(sj.estimate_fused)  # (the map traced: one program for every mask)
_stream = jax.jit(sj.run_stream)


def _curves(rng):
    f = np.linspace(1.0, 12.0, POINTS)
    scale = np.sort(rng.uniform(0.5, 9.0, CURVES))
    shape = rng.uniform(1.1, 2.6, CURVES)
    cdt = np.stack([s * (f / 12.0) ** (1 / m) for s, m in zip(scale, shape)])
    return np.tile(f, (CURVES, 1)).astype(np.float32), cdt.astype(np.float32)


def _samples(rng, top):
    span = rng.uniform(0.3, 1.0, (OBJECTS, 1)) * top
    inc = rng.uniform(0.05, 1.0, (OBJECTS, N))
    s_dF = span * np.cumsum(inc, 1) / inc.sum(1, keepdims=True)
    inc = rng.uniform(0.05, 1.0, (OBJECTS, N))
    s_dt = rng.uniform(0.5, 9.0, (OBJECTS, 1)) * np.cumsum(inc, 1) / inc.sum(1, keepdims=True)
    target = rng.uniform(0.05, 1.0, OBJECTS) * top
    return s_dF.astype(np.float32), s_dt.astype(np.float32), target.astype(np.float32)


# where the damage goes; the first ones reach every object
EVERY = ("umbral", "gap", "target", "samples_dF", "samples_dtheta", "overflow")
SOME = ("z", "z_row", "none")


@st.composite
def cases(draw, where):
    rng = np.random.default_rng(draw(st.integers(0, 2**31 - 1)))
    bad = draw(st.sampled_from((np.nan, np.inf, -np.inf)))
    tmap = _learn(*_curves(rng))
    s_dF, s_dt, target = _samples(rng, float(tmap.row_dF[-1]))
    umbral = U
    if where == "umbral":
        umbral = bad if draw(st.booleans()) else -draw(st.floats(1e-3, 1e3))
    elif where == "gap":
        tmap = tmap._replace(gap=jnp.float32(bad))
    elif where == "target":
        target[:] = bad
    elif where in ("samples_dF", "samples_dtheta"):
        (s_dF if where == "samples_dF" else s_dt)[:, draw(st.integers(0, N - 1))] = bad
    elif where == "overflow":  # finite, but Δθ² overflows float32
        s_dt[:, -1] = draw(st.floats(2e19, 3e38))
    elif where == "z":  # one cell of an active column
        r, c = draw(st.integers(0, ROWS - 1)), draw(st.integers(0, CURVES - 1))
        tmap = tmap._replace(z=tmap.z.at[r, c].set(bad))
    elif where == "z_row":  # a whole row of the learned columns
        r = draw(st.integers(0, ROWS - 1))
        tmap = tmap._replace(z=tmap.z.at[r, :CURVES].set(bad))
    return where, tmap, s_dF, s_dt, target, np.float32(umbral)


def _fields(out):
    names = ("dtheta", "dp", "err", "err_target", "z_target", "umbral_abs")
    return [np.asarray(getattr(out, k)) for k in names if hasattr(out, k)]


def _check(where, out, label):
    """No non-finite field without NONFINITE, no decision with it; returns the flags."""
    status = np.asarray(out.status)
    flagged = (status & NONFINITE) != 0
    nonfinite = np.zeros(status.shape, bool)
    for v in _fields(out):
        nonfinite |= ~np.all(np.isfinite(v.reshape(status.shape + (-1,))), axis=-1)
    assert not np.any(nonfinite & ~flagged), (label, where, status, nonfinite)
    assert not np.any(np.asarray(out.novel) & flagged), (label, where)
    if where in EVERY:
        assert np.all(flagged), (label, where, status)
    if where == "none":
        assert not np.any(flagged), (label, status)
    return flagged


def _reference(tmap, s_dF, s_dt, target, umbral):
    """npref's column choice, DP, novelty and monotone Δθ_T on the map's active columns."""
    z = np.asarray(tmap.z, np.float64)[:, np.asarray(tmap.active)]
    rows = np.asarray(tmap.row_dF, np.float64)
    out = []
    for f, d, t in zip(s_dF.astype(float), s_dt.astype(float), target.astype(float)):
        read = lambda j, x: np.interp(x, rows, z[:, j])
        sse = [sum((d[k] - read(j, f[k])) ** 2 for k in range(N)) for j in range(z.shape[1])]
        j = int(np.argmin(sse))
        dp = max(abs(npref.signed_err(d[k], read(j, f[k]))) for k in range(N))
        novel = dp > umbral / 100.0 * float(tmap.gap)
        out.append((j, dp, novel, npref.monotone(f, d, lambda x: read(j, x), t)))
    return out


@pytest.mark.parametrize("where", EVERY + SOME)
@given(data=st.data())
@settings(max_examples=4)
def test_no_entry_point_returns_nan_without_nonfinite(where, data):
    where, tmap, s_dF, s_dt, target, umbral = data.draw(cases(where))
    outs = {
        "estimate": _estimate(tmap, s_dF, s_dt, target, umbral),
        "estimate_batch": _batch(tmap, s_dF, s_dt, target, umbral),
        "estimate_batch(chunk=4)": _batch_chunked(tmap, s_dF, s_dt, target, umbral),
        "estimate_fused": _fused(tmap, s_dF, s_dt, target, umbral),
    }
    flags = {k: _check(where, o, k) for k, o in outs.items()}
    # (one code path; the fused kernel's column scan takes a NaN distance first, as argmin does)
    for k in ("estimate_batch", "estimate_batch(chunk=4)", "estimate_fused"):
        np.testing.assert_array_equal(flags[k], flags["estimate"], err_msg=k)
    cdF = np.tile(np.linspace(0.5, 12.0, POINTS, dtype=np.float32), (OBJECTS, 1))
    cdt = (s_dt[:, -1:] * (cdF / 12.0) ** 0.7).astype(np.float32)
    streamed = _stream(tmap, sj.Stream(s_dF, s_dt, cdF, cdt, target), umbral)
    _check(where, streamed, "run_stream")
    if where == "none":
        e = outs["estimate"]
        for i, (j, dp, novel, dtheta) in enumerate(_reference(tmap, s_dF, s_dt, target, U)):
            assert int(e.column[i]) == j and bool(e.novel[i]) == novel
            np.testing.assert_allclose(float(e.dp[i]), dp, rtol=1e-4, atol=1e-5)
            np.testing.assert_allclose(float(e.dtheta[i]), dtheta, rtol=2e-4, atol=1e-5)
    _check_realtime(where, tmap, s_dF, s_dt, target, umbral)


def _check_realtime(where, tmap, s_dF, s_dt, target, umbral):
    """The eager one-object path: refuses U, samples and a damaged map; flags the rest."""
    refused = where in ("umbral", "gap", "z", "z_row", "samples_dF", "samples_dtheta", "target")
    try:
        rt = sj.RealtimeEstimator(tmap, float(umbral), n_samples=N, backend="python")
        with np.errstate(all="ignore"):  # (the Python backend computes in NumPy scalars)
            results = [rt(s_dF[i], s_dt[i], float(target[i])) for i in range(OBJECTS)]
    except sj.StiffjaxInputError:
        assert refused, where
        return
    assert not refused, where
    status = np.array([r.status for r in results])
    flagged = (status & NONFINITE) != 0
    finite = np.array([np.isfinite(r.dtheta) and np.isfinite(r.dp) for r in results])
    assert np.all(finite | flagged) and not any(r.novel for r, f in zip(results, flagged) if f)
    if where == "none":
        assert not flagged.any()


def test_realtime_refuses_a_damaged_map_by_name():
    tmap = _learn(*_curves(np.random.default_rng(0)))
    with pytest.raises(sj.StiffjaxInputError, match=r"tmap.z\[3, 2\] \(an active column\)"):
        sj.RealtimeEstimator(tmap._replace(z=tmap.z.at[3, 2].set(np.nan)), backend="python")
    # an inactive column may hold anything: it is room, never read
    sj.RealtimeEstimator(tmap._replace(z=tmap.z.at[3, CAP - 1].set(np.nan)), backend="python")
    with pytest.raises(sj.StiffjaxInputError, match="tmap.gap is inf"):
        sj.RealtimeEstimator(tmap._replace(gap=jnp.float32(np.inf)), backend="python")
    with pytest.raises(sj.StiffjaxInputError, match="size 5 disagrees"):
        sj.RealtimeEstimator(tmap._replace(size=jnp.int32(5)), backend="python")


def test_eager_calls_refuse_a_bad_umbral():
    tmap = _learn(*_curves(np.random.default_rng(1)))
    s_dF, s_dt, target = _samples(np.random.default_rng(1), float(tmap.row_dF[-1]))
    for u, match in ((-1.0, ">= 0"), (np.nan, "finite"), (np.inf, "finite")):
        with pytest.raises(sj.StiffjaxInputError, match=match):
            sj.estimate(tmap, s_dF[0], s_dt[0], float(target[0]), u)
        with pytest.raises(sj.StiffjaxInputError, match=match):
            sj.estimate_batch(tmap, s_dF, s_dt, target, u)
        with pytest.raises(sj.StiffjaxInputError, match=match):
            sj.RealtimeEstimator(tmap, u, backend="python")

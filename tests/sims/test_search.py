"""sims.search: the settled search the slot pool runs, against the host search of
sims.settled (NumPy, float64) on hand-made force curves, and in the press program on the pin
beds of tests/sims/conftest.py."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import sims
from sims import program, settled
from sims import search as S
from stiffjax.sensor import IDEAL

from .support import TARGET, N, acquisition

STROKE = 10.0


class _Curve:
    """Settled force ``a * x**p`` (a pin engaging at ``kink``: ``+ b * (x - kink)``), a reach past
    ``fail_above`` not settling (status 4): NumPy, float64 (the host search's reference)."""

    def __init__(self, a, p, b, kink, fail_above):
        self.a, self.p, self.b, self.kink, self.fail = map(np.asarray, (a, p, b, kink, fail_above))

    def __call__(self, idx, x):
        a, p, b, k, fail = (v[idx] for v in (self.a, self.p, self.b, self.kink, self.fail))
        f = a * np.power(x, p) + b * np.maximum(x - k, 0.0)
        return f, np.where(x > fail, 4, 0).astype(np.int32)


def _device(curve, target, first, rtol, xtol, reaches, bisect_every, offset=0.0):
    """sims.search.update round after round on ``curve`` (the reach a slot would run), jitted."""
    n = len(target)
    spec = S.SearchSpec(
        target=jnp.asarray(target, jnp.float32),
        offset=jnp.full(n, offset, jnp.float32),
        first=jnp.asarray(first, jnp.float32),
        rtol=jnp.full(n, rtol, jnp.float32),
        xtol=jnp.full(n, xtol, jnp.float32),
        reaches=jnp.full(n, reaches, jnp.int32),
        bisect_every=jnp.full(n, bisect_every, jnp.int32),
        order=jnp.full(n, S.ALONE, jnp.int32),
    )
    s = S.init(spec)
    idx = np.arange(n)
    for _ in range(reaches):  # (a round past the search's end leaves its state alone)
        f, status = curve(idx, np.asarray(s.x, np.float64))
        s = jax.jit(S.update)(s, spec, f - offset, status, np.full(n, 7), STROKE)
    return S.result(s)


def _host(curve, target, first, rtol, xtol, reaches, bisect_every):
    class _Plat:
        stroke = STROKE

    n = len(target)
    objs = (np.arange(n),)  # the search only indexes the objects

    def reach_fn(o, x):
        return curve(o[0], x)

    return settled.settled_truth(
        _Plat, objs, np.asarray(target, np.float64), np.asarray(first, np.float64),
        np.ones(n, bool), reaches, reach_fn=reach_fn, rtol=rtol, bisect_every=bisect_every,
        xtol=xtol, return_residual=True,
    )  # fmt: skip


curves = st.lists(
    st.tuples(
        st.floats(0.05, 5.0),  # a
        st.floats(0.8, 3.0),  # p
        st.floats(0.0, 20.0),  # b: a pin engaging
        st.floats(0.1, 9.0),  # where
        st.floats(0.5, 12.0),  # reaches past this do not settle
        st.floats(0.05, 30.0),  # target
        st.floats(0.01, 9.5),  # first reach
    ),
    min_size=1,
    max_size=16,
)


@settings(max_examples=60, deadline=None)
@given(curves, st.sampled_from([(1e-3, 0.0, 8, 0), (5e-3, 1e-4, 24, 2)]))
def test_search_rounds_match_the_host_search(rows, params):
    """Round for round the host's secant search (float64), in float32: the same verdicts (a
    converged answer, a reach that did not settle, a target past the stroke, out of reaches)
    and the same answers to float32 precision."""
    a, p, b, kink, fail, target, first = (np.array(c) for c in zip(*rows))
    rtol, xtol, reaches, every = params
    curve = _Curve(a, p, b, kink, fail)
    x_h, ok_h, res_h = _host(curve, target, first, rtol, xtol, reaches, every)
    dev = _device(curve, target, first, rtol, xtol, reaches, every)
    ok_d = np.asarray(dev.ok)
    # a verdict can flip only where the residual sits on the tolerance to float32 precision
    edge = np.abs(np.abs(res_h) - rtol) < 1e-5
    assert np.all((ok_h == ok_d) | edge), (ok_h, ok_d, res_h)
    both = ok_h & ok_d
    np.testing.assert_allclose(np.asarray(dev.dtheta)[both], x_h[both], rtol=1e-4, atol=1e-5)
    assert np.all(np.isnan(np.asarray(dev.dtheta)[~ok_d]))
    # a converged answer's force is within rtol of the target (or bracketed within xtol)
    f_d, _ = curve(np.arange(len(target)), np.asarray(dev.dtheta, np.float64))
    close = np.abs(f_d - target) <= rtol * target * (1 + 1e-4) + 1e-6
    assert np.all(close[ok_d] | (xtol > 0)), (f_d, target)


def test_search_hand_case():
    """F = x² to 4 N from x = 1: the secant through the contact (0, 0) goes to 4 (16 N,
    above), then 1.6, 1.857, 2.017, ... converging on 2 as the host's search does."""
    curve = _Curve([1.0], [2.0], [0.0], [9.0], [99.0])
    dev = _device(curve, [4.0], [1.0], 1e-3, 0.0, 8, 0)
    assert bool(dev.ok[0]) and abs(float(dev.dtheta[0]) - 2.0) < 1e-3
    x_h, ok_h, _ = _host(curve, [4.0], [1.0], 1e-3, 0.0, 8, 0)
    assert ok_h[0] and int(dev.reaches[0]) >= 3
    assert abs(float(dev.dtheta[0]) - x_h[0]) < 1e-6
    # past the stroke: F = 0.01 x² never reaches 4 N within x <= 10
    far = _device(_Curve([0.01], [2.0], [0.0], [9.0], [99.0]), [4.0], [1.0], 1e-3, 0.0, 8, 0)
    assert not bool(far.ok[0]) and np.isnan(float(far.dtheta[0]))


def test_pool_truth_matches_the_host_search(pressed, phys_plat, beds):
    """sims.ground_truth searches in the pool's slots (one call of the press program); its
    truth matches the host's rounds of reaches (conftest's `pressed`) to the search's
    tolerance, and a settled reach there gives ΔF_T within it."""
    with program.recording() as rec:
        truth, ok = sims.ground_truth(phys_plat, beds, TARGET, batch=N)
    assert np.all(ok) and np.all(pressed["ok"])
    np.testing.assert_allclose(truth, pressed["truth"], rtol=2e-3)
    searches = [c for c in rec.calls if c["search"]]
    assert len(searches) == 1 and searches[0]["calls"] == 1
    reached = sims.reach(phys_plat, beds, truth, batch=N)
    np.testing.assert_allclose(reached, TARGET, rtol=2e-3)


def test_pool_contact_points_match_the_host_search(pressed, phys_plat, beds):
    """The contact points (found in the slots) against the host's rounds on the same reaches."""

    def reach_fn(o, x):
        return acquisition._reach(phys_plat, o, x, None, N, theta0=np.zeros(len(x)))

    host = settled.search_contacts(phys_plat, beds, reach_fn)
    np.testing.assert_allclose(pressed["theta0"], host, rtol=1e-4)


def test_a_press_then_its_truth_in_one_slot_matches_the_host_search(pressed, phys_plat, beds):
    """sims.acquire runs each physics press and then its settled truth in the press's slot
    (sims.search.JOB_FIRST): one call of the press program.  The truth matches the host's
    rounds of reaches (sims.settled, NumPy) started from the same press's crossing (conftest's
    `pressed`: a press's trajectory does not depend on its levels), to the search's tolerance."""
    with program.recording() as rec:
        acq = sims.acquire(
            phys_plat, beds, max_force=TARGET, points=8, target_force=TARGET, sensor=IDEAL,
            batch=N, chain=True,
        )  # fmt: skip
    assert len(rec.calls) == 1 and rec.calls[0]["chained"] == N
    assert np.all(acq.reachable) and np.all(pressed["ok"])
    np.testing.assert_allclose(acq.truth_dtheta, pressed["truth"], rtol=2e-3)


def test_a_contact_search_then_its_press_in_one_slot(pressed, phys_plat, beds, monkeypatch):
    """An object whose contact point is not known searches it in its press's slot first
    (sims.search.SEARCH_FIRST), and ``contacts_for``'s searches run as more jobs of the same
    call: one call.  The points are the pool's search of the same reaches (conftest's
    `pressed`, which the host's rounds check) and the curves those pressed from them."""
    monkeypatch.setattr(acquisition, "_CONTACTS", {})
    first = jax.tree_util.tree_map(lambda a: np.asarray(a)[:3], beds)
    rest = jax.tree_util.tree_map(lambda a: np.asarray(a)[3:], beds)
    with program.recording() as rec:
        _, cdt = sims.learning_curves(
            phys_plat, first, 10.0, 32, sensor=IDEAL, batch=N, contacts_for=rest
        )
        theta0 = acquisition.contact_points(phys_plat, beds, batch=N)  # all known: no call
    assert len(rec.calls) == 1 and rec.calls[0]["chained"] == 3
    np.testing.assert_allclose(theta0, pressed["theta0"], rtol=1e-6)
    np.testing.assert_allclose(cdt, pressed["cdt"][:3], rtol=1e-6)


def test_a_contact_search_its_press_and_its_truth_in_one_slot(
    pressed, phys_plat, beds, monkeypatch
):
    """sims.acquire, chained, on objects whose contact points are not known: each row searches
    its contact point, presses from it and searches its settled truth in one slot
    (sims.search.CONTACT_JOB_TRUTH): one call, no contact call before it.  Against the
    separate calls (the contact search, then the press and its truth, JOB_FIRST): the same
    contact points (conftest's `pressed`), the same acquisition to float32 noise and the same
    steps needed (the contact search's counted with the truth's)."""
    kw = dict(max_force=TARGET, points=8, target_force=TARGET, sensor=IDEAL, batch=N, chain=True)
    monkeypatch.setattr(acquisition, "_CONTACTS", {})
    with program.recording() as apart:
        theta0 = acquisition.contact_points(phys_plat, beds, batch=N)
        known = sims.acquire(phys_plat, beds, **kw)  # every point known: JOB_FIRST rows
    assert len(apart.calls) == 2
    monkeypatch.setattr(acquisition, "_CONTACTS", {})
    with program.recording() as rec:
        acq = sims.acquire(phys_plat, beds, **kw)
        kept = acquisition.contact_points(phys_plat, beds, batch=N)  # all kept: no call
    assert len(rec.calls) == 1 and rec.calls[0]["chained"] == N
    np.testing.assert_allclose(theta0, pressed["theta0"], rtol=1e-6)
    np.testing.assert_allclose(kept, theta0, rtol=1e-6)
    assert rec.calls[0]["steps"] == sum(c["steps"] for c in apart.calls)
    assert np.all(acq.reachable) and np.array_equal(acq.reachable, known.reachable)
    for a, b in zip(acq[:5], known[:5]):  # curves, samples and truth
        np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-6)
    # under a step cap of the caller's the contact search keeps its own call (and budget)
    monkeypatch.setattr(acquisition, "_CONTACTS", {})
    with program.recording() as capped:
        sims.acquire(phys_plat, beds, **kw, max_steps=600)
    assert [c["chained"] for c in capped.calls] == [0, N] and capped.calls[0]["search"]
    np.testing.assert_allclose(acquisition.contact_points(phys_plat, beds, batch=N), theta0)


def test_run_search_refuses_what_it_cannot_run(phys_plat, beds):
    jobs = program.make_jobs(beds, jax.random.PRNGKey(0), theta0=np.zeros(N))
    spec = S.no_search(N)._replace(reaches=np.full(N, 3, np.int32))  # searches of their own
    shared = program.make_shared(None, IDEAL, phys_plat.contact_force)
    with pytest.raises(ValueError, match="reach jobs"):
        program.run_search(phys_plat, jobs, spec, shared, batch=N)
    jobs = program.make_jobs(
        beds, jax.random.PRNGKey(0), mode=program.REACH, target=np.ones(N), theta0=np.zeros(N)
    )
    with pytest.raises(ValueError, match="first reach"):
        program.run_search(phys_plat, jobs, spec, shared, batch=N)
    with pytest.raises(ValueError, match="search.order"):
        program.run_search(phys_plat, jobs, spec._replace(order=np.full(N, 7)), shared, batch=N)

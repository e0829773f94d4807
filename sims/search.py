"""Settled searches inside the press program: one slot runs an object's whole search.

:func:`sims.settled.settled_truth` searches on the host: each round is a call of the press
program that reaches every object not yet converged, and waits for the slowest of them, so
the later rounds step a pool of mostly idle slots (the contact search ran 4.9 slot-steps per
step its reaches needed on an H100, the truth search 3.8).  Here the same safeguarded secant
search is a per-object state machine the slot pool (:func:`sims.pool.run_pool`) advances
whenever a slot's reach is over: :func:`update` takes the settled force, and the slot
either starts its next reach at once (same object, new target) or writes the answer and takes
the next object.  No slot waits for another object's search.

:func:`update` is :func:`sims.settled.settled_truth`'s round, per object and in float32:
the bracket of the reaches below and above the target, a secant step through the last two
reaches (the contact point ``(0, 0)`` first), a bisection when the step leaves the bracket
(or on every ``bisect_every``-th round once bracketed), the answer interpolated in a bracket
narrower than ``xtol``, and a target past the stroke unreachable.  Pure functions over
:class:`SearchSpec` and :class:`SearchState`; no jit here.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

__all__ = [
    "ALONE",
    "CONTACT_JOB_TRUTH",
    "JOB_FIRST",
    "SEARCH_FIRST",
    "SearchResult",
    "SearchSpec",
    "SearchState",
    "first_from",
    "init",
    "no_search",
    "result",
    "update",
]

# SearchSpec.order: how a pool row's search and its job follow each other (sims.pool)
ALONE = 0  # the job is the search's reaches (or a plain job when reaches = 0)
SEARCH_FIRST = 1  # the search's reaches from the job's theta0, then the job from theta0 + answer
JOB_FIRST = 2  # the job, then (if it ended with status 0) the search from its truth crossing
# the search (a contact search) from the job's theta0, the job from theta0 + answer (NaN:
# not found), then (status 0) its settled truth from its first truth crossing, at the job's
# first truth level by sims.settled's rule (TRUTH_RTOL, TRUTH_REACHES): an acquisition whose
# contact point is not known yet, in one slot (its SearchResult: the truth's, with the steps of
# both searches)
CONTACT_JOB_TRUTH = 3


class SearchSpec(NamedTuple):
    """One object's search (add a leading batch axis for a batch).

    Attributes:
      target: the settled force sought [N], in the reach's ΔF plus ``offset``.
      offset: added to a reach's ΔF before it is compared (the contact search: F_0, so that
        it seeks the absolute contact force from the start pose; the truth: 0).
      first: the first reach's Δθ (positive; the caller's guess, within the stroke).
      rtol: converged when ``|F - target| <= rtol * target``.
      xtol: or when the bracket is this narrow (0: never) [API units].
      reaches: at most this many reaches (0: no search, the job is one plain run).
      bisect_every: once bracketed, bisect every k-th round (0: never).
      order: :data:`ALONE`, :data:`SEARCH_FIRST`, :data:`JOB_FIRST` or
        :data:`CONTACT_JOB_TRUTH`: whether the row's job is the search's reaches, follows
        the search (a contact search, then the press from the contact point found),
        precedes it (a press, then its settled truth, whose ``first`` is then the press's
        first truth crossing, :func:`first_from`), or both: the contact search, the press,
        then its settled truth.
    """

    target: jax.Array
    offset: jax.Array
    first: jax.Array
    rtol: jax.Array
    xtol: jax.Array
    reaches: jax.Array
    bisect_every: jax.Array
    order: jax.Array


class SearchState(NamedTuple):
    """Where one object's search stands (the pool's per-slot carry)."""

    x: jax.Array  # the Δθ being reached now
    lo_x: jax.Array  # the bracket: the largest reach below the target (contact: 0, 0)
    lo_f: jax.Array
    hi_x: jax.Array  # the smallest reach above it (+inf until one is)
    hi_f: jax.Array
    prev_x: jax.Array  # the reach before this one (the secant's other point)
    prev_f: jax.Array
    rounds: jax.Array  # reaches done
    answer: jax.Array  # NaN until converged
    ok: jax.Array  # converged
    over: jax.Array  # the search is over (converged, failed or out of reaches)
    resid: jax.Array  # the last reach's (F - target) / target
    steps: jax.Array  # physics steps of all its reaches


class SearchResult(NamedTuple):
    """A finished search: ``dtheta`` (NaN unless ``ok``), the last relative residual, the
    reaches it took and their physics steps."""

    dtheta: jax.Array
    ok: jax.Array
    resid: jax.Array
    reaches: jax.Array
    steps: jax.Array


def no_search(n: int) -> SearchSpec:
    """``n`` specs of plain jobs (``reaches = 0``: a job is over when its run is), NumPy."""
    z, i = np.zeros(n, np.float32), np.zeros(n, np.int32)
    return SearchSpec(z, z, z, z, z, i, i, i)


def first_from(guess, stroke, xp=jnp):
    """A search's first reach from a guess (a press's crossing): the guess where it is
    finite and positive, else a tenth of the stroke; at most the stroke (float32)."""
    g = xp.asarray(guess, xp.float32)
    ok = xp.isfinite(g) & (g > 0)
    return xp.minimum(xp.where(ok, g, xp.float32(0.1 * stroke)), xp.float32(stroke))


def init(spec: SearchSpec) -> SearchState:
    """The state before the first reach (to ``spec.first``)."""
    f32 = lambda v: jnp.full(jnp.shape(spec.target), v, jnp.float32)  # noqa: E731
    zero = f32(0.0)
    return SearchState(
        x=jnp.asarray(spec.first, jnp.float32),
        lo_x=zero,
        lo_f=zero,
        hi_x=f32(jnp.inf),
        hi_f=f32(jnp.nan),
        prev_x=zero,
        prev_f=zero,
        rounds=jnp.zeros(jnp.shape(spec.target), jnp.int32),
        answer=f32(jnp.nan),
        ok=jnp.zeros(jnp.shape(spec.target), bool),
        over=spec.reaches <= 0,
        resid=f32(jnp.nan),
        steps=jnp.zeros(jnp.shape(spec.target), jnp.int32),
    )


def update(s: SearchState, spec: SearchSpec, force, status, steps, stroke) -> SearchState:
    """The state after the reach to ``s.x`` settled at ΔF ``force`` with ``status`` (0: it
    settled) in ``steps`` physics steps; elementwise, so it vmaps or runs on a batch."""
    f = jnp.asarray(force, jnp.float32) + spec.offset
    t = spec.target
    bad = status != 0
    x = s.x
    resid = jnp.where(bad, s.resid, (f - t) / t)
    good = ~bad & (jnp.abs(f - t) <= spec.rtol * t)
    below = f < t
    new_lo = ~bad & below & (x >= s.lo_x)
    lo_x, lo_f = jnp.where(new_lo, x, s.lo_x), jnp.where(new_lo, f, s.lo_f)
    new_hi = ~bad & ~below & (x <= s.hi_x)
    hi_x, hi_f = jnp.where(new_hi, x, s.hi_x), jnp.where(new_hi, f, s.hi_f)
    narrow = ~bad & ~good & (hi_x - lo_x <= spec.xtol)
    w = (t - lo_f) / jnp.maximum(hi_f - lo_f, 1e-30)
    interp = lo_x + jnp.clip(w, 0.0, 1.0) * (hi_x - lo_x)
    answer = jnp.where(good, x, jnp.where(narrow, interp, s.answer))
    ok = good | narrow
    # the secant through this reach and the previous one, inside the bracket; else bisect
    den = jnp.where(jnp.abs(f - s.prev_f) > 1e-12, f - s.prev_f, jnp.nan)
    nxt = x + (t - f) * (x - s.prev_x) / den
    inside = jnp.isfinite(nxt) & (nxt > lo_x) & (nxt < hi_x)
    be = spec.bisect_every
    bisect_round = (be > 0) & (s.rounds % jnp.maximum(be, 1) == be - 1)
    inside &= ~(bisect_round & jnp.isfinite(hi_x))
    mid = jnp.where(jnp.isfinite(hi_x), 0.5 * (lo_x + hi_x), jnp.minimum(2.0 * x, stroke))
    nxt = jnp.where(inside, nxt, mid)
    past = ~bad & ~ok & (nxt > stroke)  # a target past the stroke cannot be held
    rounds = s.rounds + 1
    over = bad | ok | past | (rounds >= spec.reaches)
    keep = s.over  # a search already over keeps its state
    new = SearchState(
        x=jnp.where(over, x, jnp.minimum(nxt, stroke)),
        lo_x=lo_x,
        lo_f=lo_f,
        hi_x=hi_x,
        hi_f=hi_f,
        prev_x=jnp.where(bad, s.prev_x, x),
        prev_f=jnp.where(bad, s.prev_f, f),
        rounds=rounds,
        answer=answer,
        ok=ok,
        over=over,
        resid=resid,
        steps=s.steps + jnp.asarray(steps, jnp.int32),
    )
    return jax.tree_util.tree_map(lambda a, b: jnp.where(keep, a, b), s, new)


def result(s: SearchState) -> SearchResult:
    """What a finished search reports."""
    return SearchResult(
        dtheta=jnp.where(s.ok, s.answer, jnp.nan),
        ok=s.ok,
        resid=s.resid,
        reaches=s.rounds,
        steps=s.steps,
    )

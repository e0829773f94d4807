"""The press program's slot pool: a fixed number of slots step jobs, and a finished slot
takes the next job (the auto-reset pattern of brax's and jumanji's ``AutoResetWrapper``).

A vmapped chunk of jobs (:func:`sims.program.run` with ``schedule="chunks"``) steps until
its slowest job is over, its finished jobs' slots stepping idle: a held press of a
viscoelastic pin bed takes ~4x the steps of a foam one, so a mixed chunk runs ~2.5 slot-steps
per step a job needs.  Here ``S`` slots step the jobs ``[J]`` in blocks of
:data:`sims.press.BLOCK` steps; after each block every slot whose job is over
(:func:`sims.press.finished`) writes its :class:`~sims.types.PressResult` and starts the
next job not yet taken, until every job is over.  Jobs are taken in their order (the caller
puts the longest first, so the last blocks run few idle slots); ``n_jobs`` of the ``J``
are real, the rest padding that never runs, so one compiled program serves every request
of up to ``J`` jobs at no cost for the padding.

A pool may narrow as its queue drains (``slots`` a descending tuple of widths): the first
width steps while jobs are left to take; once none is left and the jobs still running fit the
next width, they move to the first slots of that many (the same program, no host round trip)
and step on there.  A step of Warp's pipeline costs ~0.48 ms at any width plus ~0.29 us a
world (H200: 0.49 ms at 16 worlds, 1.11 ms at 2,048, 5.0 ms at 16,384), so a queue's last
jobs (its tail: the longest search strings, the slowest held presses, a request of 8 jobs
on a wide pool) step ~2x faster on 128 slots than on 2,048, and a wide first width pays
for its tail.

A job's steps are those of :func:`sims.press.run_one` (the same functions, the same budget
checks every block), so every result is the one a chunk gives; only when (and in which
slot) it starts differs.  A reach job may carry a settled search (:mod:`sims.search`): when
its reach is over the slot updates the search and, unless the search is over, starts the
object's next reach itself; the job's results are those of its last reach and the search's
answer.  A row may chain its search to its job (:attr:`sims.search.SearchSpec.order`): the
search first, then the job from the point it found (a contact search, then the press), or
the job first, then the search from the job's first truth crossing (a press, then its
settled truth), or both (:data:`sims.search.CONTACT_JOB_TRUTH`: a contact search, the press
from the point found, then its settled truth).  A later stage starts in the slot the previous
one ended in, so no stage waits for the whole queue's previous stage, and no queue has a tail
of its own for it; the row's results are its job's and its (last) search's.
:func:`run_pool` is pure and un-jitted; :func:`sims.program.compiled` jits it.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp

from . import search as S
from .impl import make_data, state_split
from .platforms import Platform, _import_mjx, widths_of
from .press import BLOCK, advance, finished, result, start
from .settled import TRUTH_REACHES, TRUTH_RTOL
from .types import REACH, PressJob, PressResult, PressShared

__all__ = ["PoolStats", "run_pool"]


class PoolStats(NamedTuple):
    """What a pool run stepped: ``blocks`` loop iterations (each :data:`BLOCK` steps of every
    slot), ``busy`` slot-blocks that stepped a job not yet over and ``slot_blocks`` the
    slot-blocks stepped (each iteration's width: idle slots included)."""

    blocks: jax.Array
    busy: jax.Array
    slot_blocks: jax.Array


def _take(tree, idx):
    return jax.tree_util.tree_map(lambda x: x[idx], tree)


def _where(mask, new, old):
    """Per slot: ``new`` where ``mask`` (leading axis), else ``old``."""

    def sel(a, b):
        return jnp.where(mask.reshape(mask.shape + (1,) * (a.ndim - 1)), a, b)

    return jax.tree_util.tree_map(sel, new, old)


def run_pool(
    plat: Platform,
    shared: PressShared,
    max_blocks: int,
    slots,
    jobs: PressJob,
    n_jobs,
    search: S.SearchSpec | None = None,
) -> tuple[PressResult, S.SearchResult, PoolStats]:
    """Run the first ``n_jobs`` of ``jobs`` (leading axis ``[J]``) on ``slots`` slots.

    Args:
      plat: the platform.
      shared: :class:`PressShared` inputs.
      max_blocks: a job's cap in blocks of :data:`BLOCK` steps (besides its own budget).
      slots: jobs stepped at once (the vmap width), or strictly decreasing widths: the pool
        narrows to the next once no job is left to take and the running ones fit it.
      jobs: :class:`PressJob` ``[J]``, in the order they are to start.
      n_jobs: how many of them to run (an integer scalar, ``<= J``; traced).
      search: :class:`sims.search.SearchSpec` ``[J]`` (reach jobs whose ``target`` is the
        search's ``first``, or any job its search is chained to: ``order``), or ``None``:
        plain jobs.

    Returns:
      ``(PressResult [J], SearchResult [J], PoolStats)``; rows past ``n_jobs`` are
      unspecified, and so are the search results of plain jobs (and of a job first whose
      run did not end with status 0: its search never ran).
    """
    widths = widths_of(slots)
    n_total = int(jobs.mode.shape[0])
    if search is None:
        search = jax.tree_util.tree_map(jnp.asarray, S.no_search(n_total))
    stroke = jnp.float32(plat.stroke)
    reach_budget = jnp.int32(min(int(plat.moving_steps), int(plat.max_steps)))
    n_jobs = jnp.minimum(jnp.asarray(n_jobs, jnp.int32), n_total)
    starts = jax.vmap(functools.partial(start, plat))
    steps = jax.vmap(functools.partial(advance, plat, shared, n=BLOCK))
    over = jax.vmap(functools.partial(finished, max_blocks=max_blocks))
    results_of = jax.vmap(functools.partial(result, shared))

    def reach_of(job, target):  # a reach of the job's object from its theta0 (a search's)
        return job._replace(
            mode=jnp.full_like(job.mode, REACH),
            target=target,
            budget=jnp.full_like(job.budget, reach_budget),
        )

    def truth_of(job, first, order):  # CONTACT_JOB_TRUTH's last search (sims.settled's rule)
        f32 = lambda v: jnp.full_like(first, v)  # noqa: E731
        i32 = lambda v: jnp.full_like(order, v)  # noqa: E731
        return S.SearchSpec(
            target=job.truth[:, 0].astype(first.dtype), offset=f32(0.0), first=first,
            rtol=f32(TRUTH_RTOL), xtol=f32(0.0), reaches=i32(TRUTH_REACHES),
            bisect_every=i32(0), order=order,
        )  # fmt: skip

    def opening(job, spec):  # a row's first stage: its job, or its search's first reach
        leads = (spec.order == S.SEARCH_FIRST) | (spec.order == S.CONTACT_JOB_TRUTH)
        first = leads & (spec.reaches > 0)
        run = _where(first, reach_of(job, spec.first), job)
        # a job first runs as a plain job: its search starts after it (JOB_FIRST)
        sst = S.init(spec._replace(reaches=jnp.where(spec.order == S.JOB_FIRST, 0, spec.reaches)))
        return run, sst

    slot_job = jnp.arange(widths[0], dtype=jnp.int32)  # the job each slot runs
    job = _take(jobs, jnp.minimum(slot_job, n_total - 1))
    spec = _take(search, jnp.minimum(slot_job, n_total - 1))
    job, sst0 = opening(job, spec)
    d, rec = starts(job)

    # the loop carries the slots' per-world state; a Warp Data's contact arrays are shared by
    # the slots (sized for all of them) and rebuilt every step (sims.impl)
    @functools.cache
    def split_join(width):
        if plat.impl != "warp":
            return state_split(d)
        with jax.ensure_compile_time_eval():  # concrete arrays, not the trace's constants
            template = make_data(_import_mjx()[1], plat.mj_model, width)
        return state_split(template)

    split, _ = split_join(widths[0])
    zeros = (
        lambda t: jax.tree_util.tree_map(  # noqa: E731
            lambda s: jnp.zeros((n_total,) + s.shape[1:], s.dtype), t
        )
    )
    out = zeros(jax.eval_shape(results_of, job, rec))
    found = zeros(jax.eval_shape(lambda s: S.result(S.init(s)), spec))
    nan = jnp.full_like(found.dtheta, jnp.nan)
    found = found._replace(dtheta=nan, resid=nan)  # a row whose search never ran
    zero = jnp.zeros((), jnp.int32)
    # per slot: (job, own, rec, spec, search state, job index, active, stage: 0 the row's
    # first, 1 its second, 2 its third (CONTACT_JOB_TRUTH's truth search)); then the
    # queue's next job, the results and the counts
    per_slot = (
        job, split(d), rec, spec, sst0, slot_job, slot_job < n_jobs, jnp.zeros_like(slot_job)
    )  # fmt: skip
    state = (*per_slot, jnp.minimum(n_jobs, widths[0]), out, found, PoolStats(zero, zero, zero))
    K = len(per_slot)

    def body_of(width, split, join):
        def body(state):
            job, own, rec, spec, sst, slot_job, active, stage = state[:K]
            nxt, out, found, stats = state[K:]
            d, rec = steps(job, join(own), rec)
            own = split(d)
            stats = PoolStats(
                stats.blocks + 1,
                stats.busy + jnp.sum(active, dtype=jnp.int32),
                stats.slot_blocks + width,
            )
            done = active & over(job, rec)  # the slot's run (a reach of a search) is over
            res = results_of(job, rec)
            moved = S.update(sst, spec, res.force_end, res.status, res.steps, stroke)
            sst = _where(done, moved, sst)
            retry = done & ~sst.over  # the search goes on: the object's next reach
            ended = done & sst.over  # this stage is over
            first_search = (spec.order == S.SEARCH_FIRST) | (spec.order == S.CONTACT_JOB_TRUTH)
            both = spec.order == S.CONTACT_JOB_TRUTH
            # the stage a slot runs: its row's search, or its row's job
            searching = (spec.reaches > 0) & jnp.where(
                spec.order == S.SEARCH_FIRST,
                stage == 0,
                jnp.where(spec.order == S.JOB_FIRST, stage == 1, jnp.where(both, stage != 1, True)),
            )
            # the row's next stage: the job after its search, the search after its job
            to_job = ended & (stage == 0) & first_search & (spec.reaches > 0)
            to_search = (
                ended & (res.status == 0)
                & (((stage == 0) & (spec.order == S.JOB_FIRST) & (spec.reaches > 0))
                   | ((stage == 1) & both))
            )  # fmt: skip
            onward = to_job | to_search
            free = ended & ~onward  # the row is over: the slot takes the next job
            # the results (the others write past the end): a run's, unless it was a reach of
            # a search chained to a job (the job's are the row's); a search's once it is over
            put_to = lambda m: jnp.where(m, slot_job, n_total)  # noqa: E731
            res_at = put_to(ended & ~(searching & (spec.order != S.ALONE)))
            # (a CONTACT_JOB_TRUTH row's contact point is its job's theta0; its search result
            # the truth's, or, when its job ended without one, its contact search's steps)
            found_at = put_to(
                ended & ((searching & ~(both & (stage == 0))) | (both & (stage == 1) & ~to_search))
            )
            put = lambda at: lambda o, r: o.at[at].set(r, mode="drop")  # noqa: E731
            out = jax.tree_util.tree_map(put(res_at), out, res)
            found = jax.tree_util.tree_map(put(found_at), found, S.result(sst))
            # each free slot takes the next job not yet taken, in slot order
            new_job = nxt + jnp.cumsum(free, dtype=jnp.int32) - 1
            take = free & (new_job < n_jobs)

            def refill(args):
                job, own, rec, spec, sst, slot_job, stage = args
                idx = jnp.clip(new_job, 0, n_total - 1)
                row_job, row_spec = _take(jobs, idx), _take(search, idx)
                opened, sst_t = opening(row_job, row_spec)
                # onward: the row's own job from the contact point found, or its search's
                # first reach from the job's first truth crossing
                row_own = _take(jobs, slot_job)
                answer = S.result(sst).dtheta
                after = row_own._replace(theta0=row_own.theta0 + answer)
                first = S.first_from(res.truth_dtheta[:, 0], plat.stroke)
                spec_s = _where(both, truth_of(job, first, spec.order), spec._replace(first=first))
                onward_job = _where(to_job, after, reach_of(job, first))
                job_n = _where(take, opened, _where(onward, onward_job, job._replace(target=sst.x)))
                spec_n = _where(take, row_spec, _where(to_search, spec_s, spec))
                # a CONTACT_JOB_TRUTH row's search steps carry on: the contact search's
                # through its job into its truth search (the row's SearchResult.steps)
                carried = jnp.where(both, sst.steps, 0)
                plain = S.init(spec._replace(reaches=jnp.zeros_like(spec.reaches)))
                plain = plain._replace(steps=carried)
                truth0 = S.init(spec_s)._replace(steps=carried)
                sst_n = _where(take, sst_t, _where(to_search, truth0, _where(to_job, plain, sst)))
                d_n, rec_n = starts(job_n)
                renew = take | retry | onward
                return (
                    _where(renew, job_n, job),
                    _where(renew, split(d_n), own),
                    _where(renew, rec_n, rec),
                    spec_n,
                    sst_n,
                    jnp.where(take, new_job, slot_job),
                    jnp.where(take, 0, stage + onward.astype(stage.dtype)),
                )

            job, own, rec, spec, sst, slot_job, stage = jax.lax.cond(
                jnp.any(take | retry | onward),
                refill,
                lambda a: a,
                (job, own, rec, spec, sst, slot_job, stage),
            )
            active = (active & ~free) | take
            nxt = nxt + jnp.sum(free, dtype=jnp.int32)
            return job, own, rec, spec, sst, slot_job, active, stage, nxt, out, found, stats

        return body

    for k, width in enumerate(widths):
        if k:  # the running jobs move to the first slots of the narrower pool
            active = state[6]
            keep = jnp.argsort(~active, stable=True)[:width]
            state = (*_take(state[:K], keep), *state[K:])
        split, join = split_join(width)
        after = widths[k + 1] if k + 1 < len(widths) else 0

        def cond(state, after=after):
            running = jnp.sum(state[6], dtype=jnp.int32)
            return (running > 0) & ((state[K] < n_jobs) | (running > after))

        state = jax.lax.while_loop(cond, body_of(width, split, join), state)
    return state[K + 1], state[K + 2], state[K + 3]

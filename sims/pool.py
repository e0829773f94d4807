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

A job's steps are those of :func:`sims.press.run_one` (the same functions, the same budget
checks every block), so every result is the one a chunk gives; only when a slot starts it
differs.  :func:`run_pool` is pure and un-jitted; :func:`sims.program.compiled` jits it.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp

from .impl import make_data, state_split
from .platforms import Platform, _import_mjx
from .press import BLOCK, advance, finished, result, start
from .types import PressJob, PressResult, PressShared

__all__ = ["PoolStats", "run_pool"]


class PoolStats(NamedTuple):
    """What a pool run stepped: ``blocks`` loop iterations (each :data:`BLOCK` steps of every
    slot) and ``busy`` slot-blocks that stepped a job not yet over."""

    blocks: jax.Array
    busy: jax.Array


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
    slots: int,
    jobs: PressJob,
    n_jobs,
) -> tuple[PressResult, PoolStats]:
    """Run the first ``n_jobs`` of ``jobs`` (leading axis ``[J]``) on ``slots`` slots.

    Args:
      plat: the platform.
      shared: :class:`PressShared` inputs.
      max_blocks: a job's cap in blocks of :data:`BLOCK` steps (besides its own budget).
      slots: jobs stepped at once (the vmap width).
      jobs: :class:`PressJob` ``[J]``, in the order they are to start.
      n_jobs: how many of them to run (an integer scalar, ``<= J``; traced).

    Returns:
      ``(PressResult [J], PoolStats)``; rows past ``n_jobs`` are unspecified.
    """
    n_total = int(jobs.mode.shape[0])
    n_jobs = jnp.minimum(jnp.asarray(n_jobs, jnp.int32), n_total)
    starts = jax.vmap(functools.partial(start, plat))
    steps = jax.vmap(functools.partial(advance, plat, shared, n=BLOCK))
    over = jax.vmap(functools.partial(finished, max_blocks=max_blocks))
    results_of = jax.vmap(functools.partial(result, shared))

    slot_job = jnp.arange(slots, dtype=jnp.int32)  # the job each slot runs
    job = _take(jobs, jnp.minimum(slot_job, n_total - 1))
    d, rec = starts(job)
    # the loop carries the slots' per-world state; a Warp Data's contact arrays are shared by
    # the slots (sized for all of them) and rebuilt every step (sims.impl)
    template = make_data(_import_mjx()[1], plat.mj_model, slots) if plat.impl == "warp" else d
    split, join = state_split(template)
    active = slot_job < n_jobs
    out = jax.tree_util.tree_map(
        lambda s: jnp.zeros((n_total,) + s.shape[1:], s.dtype),
        jax.eval_shape(results_of, job, rec),
    )
    state = (
        job,
        split(d),
        rec,
        slot_job,
        active,
        jnp.minimum(n_jobs, slots),
        out,
        PoolStats(jnp.zeros((), jnp.int32), jnp.zeros((), jnp.int32)),
    )

    def cond(state):
        return jnp.any(state[4])

    def body(state):
        job, own, rec, slot_job, active, nxt, out, stats = state
        d, rec = steps(job, join(own), rec)
        own = split(d)
        stats = PoolStats(stats.blocks + 1, stats.busy + jnp.sum(active, dtype=jnp.int32))
        done = active & over(job, rec)
        # the finished slots' results (the others write past the end: dropped)
        where_to = jnp.where(done, slot_job, n_total)
        res = results_of(job, rec)
        out = jax.tree_util.tree_map(lambda o, r: o.at[where_to].set(r, mode="drop"), out, res)
        # each finished slot takes the next job not yet taken, in slot order
        new_job = nxt + jnp.cumsum(done, dtype=jnp.int32) - 1
        take = done & (new_job < n_jobs)

        def refill(args):
            job, own, rec, slot_job = args
            job_n = _take(jobs, jnp.clip(new_job, 0, n_total - 1))
            d_n, rec_n = starts(job_n)
            return (
                _where(take, job_n, job),
                _where(take, split(d_n), own),
                _where(take, rec_n, rec),
                jnp.where(take, new_job, slot_job),
            )

        job, own, rec, slot_job = jax.lax.cond(
            jnp.any(take), refill, lambda a: a, (job, own, rec, slot_job)
        )
        active = (active & ~done) | take
        nxt = nxt + jnp.sum(done, dtype=jnp.int32)
        return job, own, rec, slot_job, active, nxt, out, stats

    state = jax.lax.while_loop(cond, body, state)
    return state[6], state[7]

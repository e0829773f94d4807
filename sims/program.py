"""One compiled "press program" per platform: every acquisition is a run of it.

Every press, reach and acquisition of :mod:`sims` is a batch of
:class:`~sims.types.PressJob` (:func:`make_jobs`, one per object) run through
the platform's program (:func:`run`), one ``jit`` over
:mod:`sims.press`'s steps, in one of two schedules (``plat.schedule``):

* ``"chunks"`` (law objects): ``lax.map(vmap(run_one))`` over chunks of the
  batch, each chunk stepping until its slowest job is over (jobs sorted by
  predicted length so a chunk's jobs are alike);
* ``"pool"`` (physics objects, whose held presses differ ~4x in steps):
  :func:`sims.pool.run_pool`, ``plat.chunk`` slots, a finished slot taking
  the next job; :func:`run_search` runs settled searches (:mod:`sims.search`)
  there, a slot reaching one object until its search is over.

Level vectors are padded to fixed sizes, so a program's only shape is its
batch; with ``run(..., batch=B)`` every call of a platform, whatever its
size, runs the one compiled program of ``B`` jobs (padded, looped over on
the host; the pool never runs its padding).  A physics job's step budget
follows from the job (:func:`bind_jobs`).  :func:`recording` collects what
each call ran (steps needed against slot-steps run; ``benchmarks.physics_speed``).
"""

from __future__ import annotations

import collections
import contextlib
import functools
import time

import jax
import jax.numpy as jnp
import numpy as np

from stiffjax.laws import Objects, displacement
from stiffjax.types import PositionPolicy

from . import physical as PH
from .platforms import Platform, press_speeds
from .pool import PoolStats, run_pool
from .press import (
    BLOCK,
    FORCE_LIMIT,
    NO_CONTACT,
    NONFINITE,
    NOT_SETTLED,
    OK,
    STROKE,
    UNFINISHED,
    run_one,
)
from .scene import HOLD_S
from .search import (
    ALONE,
    CONTACT_JOB_TRUTH,
    JOB_FIRST,
    SEARCH_FIRST,
    SearchResult,
    SearchSpec,
    no_search,
)
from .trace_cache import TracedProgram, platform_key
from .types import (
    HELD,
    MOVING,
    N_LEVELS,
    N_POS,
    N_TRUTH,
    PIN_FIELDS,
    PRESS,
    REACH,
    SENSING,
    PhysicsObjects,
    PressJob,
    PressResult,
    PressShared,
)

__all__ = [
    "BLOCK",
    "FORCE_LIMIT",
    "HELD",
    "MOVING",
    "NONFINITE",
    "NOT_SETTLED",
    "NO_CONTACT",
    "N_LEVELS",
    "N_POS",
    "N_TRUTH",
    "OK",
    "PRESS",
    "REACH",
    "SENSING",
    "STROKE",
    "UNFINISHED",
    "PressJob",
    "PressResult",
    "PressShared",
    "bind_jobs",
    "bucket",
    "call_shape",
    "compiled",
    "job_spec",
    "make_jobs",
    "make_shared",
    "object_keys",
    "pool_widths",
    "precompile",
    "predicted_steps",
    "run",
    "run_search",
    "shared_spec",
]


# What a pool program returns: the results, the searches' (sims.search) and how many blocks
# it ran (pool.PoolStats), flat for sims.trace_cache.
PooledResult = collections.namedtuple(
    "PooledResult",
    PressResult._fields + tuple(f"search_{f}" for f in SearchResult._fields) + PoolStats._fields,
)


@functools.cache
def compiled(plat: Platform, chunk, max_blocks: int, schedule: str = "chunks"):
    """The jitted batch program of a platform (cached; jax.jit caches per shape).

    ``schedule="chunks"``: ``program(shared, jobs)``, ``lax.map`` over vmapped chunks of
    ``chunk`` jobs, each until its slowest job is over.  ``"pool"``: ``program(shared,
    jobs, n_jobs, search)``, :func:`sims.pool.run_pool` on ``chunk`` slots (an integer, or
    the pool's decreasing widths: :func:`pool_widths`; ``search``: a
    :class:`sims.search.SearchSpec` per job, :func:`sims.search.no_search` for plain jobs),
    returning a :data:`PooledResult`."""
    if schedule == "pool":

        def run(shared: PressShared, jobs: PressJob, n_jobs, search: SearchSpec):
            res, found, stats = run_pool(plat, shared, max_blocks, chunk, jobs, n_jobs, search)
            return PooledResult(*res, *found, *stats)

        result_type = PooledResult
    else:

        def run(shared: PressShared, jobs: PressJob) -> PressResult:
            one = functools.partial(run_one, plat, shared, max_blocks)
            return jax.lax.map(one, jobs, batch_size=chunk)

        result_type = PressResult
    # the trace (seconds of Python per process) is kept next to the compile cache
    key = (platform_key(plat), chunk, max_blocks, schedule)
    # a Warp program's FFI calls do not export: it is traced in each process
    store = getattr(plat, "impl", "jax") == "jax"
    return TracedProgram(jax.jit(run), result_type, key, store=store)


class Recorder:
    """Per call of :func:`run` while :func:`recording`: what it ran (a dict per call):
    ``mode``, ``sensing``, ``jobs``, ``schedule``, ``slots``, ``calls`` (compiled calls),
    ``wall_s``, ``steps`` (the jobs' own steps: what they needed), ``slot_steps`` (what the
    slots stepped, idle slots included), ``busy_steps`` (pool: slot-steps of jobs not yet
    over) and ``blocks`` (pool: loop iterations, each :data:`BLOCK` steps of every slot)."""

    def __init__(self):
        self.calls = []


_RECORDERS: list[Recorder] = []


@contextlib.contextmanager
def recording():
    """``with program.recording() as rec:``: every :func:`run` inside appends to ``rec.calls``."""
    rec = Recorder()
    _RECORDERS.append(rec)
    try:
        yield rec
    finally:
        _RECORDERS.remove(rec)


def run(
    plat: Platform,
    jobs: PressJob,
    shared: PressShared,
    chunk=None,
    max_steps=None,
    batch=None,
    schedule=None,
) -> PressResult:
    """Run a batch of jobs: sort, pad, run in calls of one shape, unpad.

    Args:
      plat: the platform.
      jobs: :class:`PressJob` with a leading batch axis ``[n]``.
      shared: :class:`PressShared` inputs.
      chunk: objects per vmap chunk (default ``plat.chunk``, at most ``n``,
        or at most ``batch`` when given).
      max_steps: step budget (default ``plat.max_steps``).
      batch: objects per compiled call.  ``None``: one call for the whole
        batch (padded to a multiple of the chunk), so each distinct ``n``
        compiles its own program.  An integer: every call runs exactly
        ``batch`` jobs (rounded up to a multiple of the chunk) whatever
        ``n`` is: a smaller batch is padded up, a larger one runs as several
        calls.  Every call of a platform with the same ``batch`` then shares
        one compiled program (compiling the MJX press costs ~10 s per shape,
        far more than padding a small batch), and one entry of the persistent
        compilation cache serves them all.
      schedule: ``"chunks"`` (vmapped chunks of ``chunk`` jobs, each until its
        slowest job is over; jobs sorted by predicted length) or ``"pool"``
        (:mod:`sims.pool`: ``chunk`` slots, a finished slot takes the next job,
        longest first; padding jobs never run).  Default ``plat.schedule``.
        Jobs split over several devices always run as chunks.

    Returns:
      :class:`PressResult` with a leading axis ``[n]``, NumPy arrays.
    """
    return _execute(plat, jobs, shared, chunk, max_steps, batch, schedule, None)[0]


def run_search(
    plat: Platform,
    jobs: PressJob,
    search: SearchSpec,
    shared: PressShared,
    chunk=None,
    max_steps=None,
    batch=None,
) -> tuple[PressResult, SearchResult]:
    """Run a batch of settled searches (:mod:`sims.search`) on the slot pool: as :func:`run`,
    each job a reach whose ``target`` is its search's ``first``; a slot runs an object's
    reaches one after another until its search is over, then takes the next object.

    A row whose ``search.order`` is :data:`sims.search.SEARCH_FIRST` or
    :data:`sims.search.JOB_FIRST` chains its search to its job (any job) in one slot: the
    search's reaches from the job's ``theta0``, then the job from ``theta0`` plus the
    answer (a contact search, then the press); or the job, then (if its status is 0) the
    search from the job's first truth crossing (a press, then its settled truth).
    :data:`sims.search.CONTACT_JOB_TRUTH` does both: the search (a contact search), the job,
    then its settled truth (its ``SearchResult`` is the truth's, its ``steps`` those of both
    searches; the contact point found is the job's ``theta0``).  Such a
    row's ``PressResult`` is its job's.

    Returns:
      ``(PressResult, SearchResult)`` ``[n]`` (NumPy): the last reach's results (a chained
      row: its job's) and the searches'.
    """
    n = int(np.shape(jobs.mode)[0])
    if int(np.shape(search.target)[0]) != n:
        raise ValueError(f"{n} jobs but {int(np.shape(search.target)[0])} search specs.")
    order = np.asarray(search.order)
    if not np.all(np.isin(order, (ALONE, SEARCH_FIRST, JOB_FIRST, CONTACT_JOB_TRUTH))):
        raise ValueError(
            "search.order must be sims.search.ALONE, SEARCH_FIRST, JOB_FIRST or "
            f"CONTACT_JOB_TRUTH, got {sorted(set(order.tolist()))}."
        )
    reaches = np.asarray(search.reaches)
    first = np.asarray(search.first, np.float64)
    searching_first = (order == SEARCH_FIRST) | (order == CONTACT_JOB_TRUTH)
    if np.any(searching_first & ((reaches <= 0) | ~(first > 0) | (first > plat.stroke))):
        raise ValueError("a SEARCH_FIRST row needs reaches >= 1 and a first reach in (0, stroke].")
    alone = (order == ALONE) & (reaches > 0)  # a plain job: reaches 0
    if np.any(np.asarray(jobs.mode)[alone] != REACH):
        raise ValueError("run_search runs reach jobs (make_jobs(..., mode=REACH)).")
    if not np.array_equal(
        np.asarray(jobs.target)[alone], np.asarray(search.first, np.float32)[alone]
    ):
        raise ValueError("each search job's target must be its search's first reach.")
    return _execute(plat, jobs, shared, chunk, max_steps, batch, "pool", search)


def _execute(plat, jobs, shared, chunk, max_steps, batch, schedule, search):
    t0 = time.perf_counter()
    n = int(np.shape(jobs.mode)[0])
    if plat.physics:  # make_jobs' -1s: the job's budget and the family's hold
        jobs = bind_jobs(plat, jobs)
    schedule = _schedule(plat, jobs, schedule)
    if search is not None and schedule != "pool":
        raise ValueError("settled searches run on one device's slot pool (schedule='pool').")
    chunk, per_call, max_blocks = call_shape(plat, n, chunk, max_steps, batch)

    def pred():  # the schedule's sort key, computed only where it orders anything
        return np.asarray(predicted_steps(plat, jobs))

    found = None
    if schedule == "pool":
        slots = pool_widths(plat, chunk)
        out, found, info = _run_pool(plat, jobs, shared, slots, per_call, max_blocks, pred, search)
    else:
        out, info = _run_chunks(plat, jobs, shared, chunk, per_call, max_blocks, pred)
    if _RECORDERS:
        info.update(
            mode=int(np.asarray(jobs.mode)[0]) if n else -1,
            sensing=int(np.asarray(jobs.sensing)[0]) if n else -1,
            jobs=n,
            schedule=schedule,
            slots=chunk,
            wall_s=time.perf_counter() - t0,
            search=search is not None,
            chained=0 if search is None else int(np.sum(np.asarray(search.order) != ALONE)),
            steps=_steps_needed(out, found, search),
        )
        for r in _RECORDERS:
            r.calls.append(dict(info))
    return out, (found if search is not None else None)


def _steps_needed(out, found, search) -> int:
    """The steps a call's rows took: their runs', a search's reaches' (its row's last reach
    is one of them) and a chained row's job's and search's."""
    if search is None:
        return int(np.sum(out.steps))
    order, reaches = np.asarray(search.order), np.asarray(search.reaches)
    own_run = ~((order == ALONE) & (reaches > 0))  # not a reach counted by its search
    return int(np.sum(found.steps) + np.sum(np.where(own_run, out.steps, 0)))


SCHEDULES = ("chunks", "pool")


def _schedule(plat: Platform, jobs: PressJob, schedule) -> str:
    schedule = schedule or plat.schedule
    if schedule not in SCHEDULES:
        raise ValueError(f"schedule must be one of {SCHEDULES}, got {schedule!r}.")
    sharded = any(
        isinstance(x, jax.Array) and len(x.sharding.device_set) > 1
        for x in jax.tree_util.tree_leaves(jobs)
    )
    impl = getattr(plat, "impl", "jax")
    if impl == "warp" and (sharded or schedule != "pool"):
        raise ValueError(
            "impl='warp' runs the pool schedule on one device only (sims.impl): "
            + ("gather the jobs onto one device." if sharded else "use schedule='pool'.")
        )
    # jobs split over several devices: each device's chunks (a pool would gather across them)
    return "chunks" if sharded else schedule


def _blocks(steps):
    return -(-np.asarray(steps, np.int64) // BLOCK)


def _run_chunks(plat, jobs, shared, chunk, per_call, max_blocks, pred):
    n = int(np.shape(jobs.mode)[0])
    n_pad = -(-n // per_call) * per_call
    # A chunk steps until its slowest object is done: group objects of
    # similar press length (predicted from their law and press speed; only
    # the schedule depends on it, never a result).
    order = np.arange(n)
    if n > chunk:
        order = np.argsort(pred(), kind="stable")
    # Sorting, padding (copies of the last job) and splitting are host-side
    # NumPy indexing: eager device ops would compile one small program per
    # op and shape.
    take = np.concatenate([order, np.repeat(order[-1:], n_pad - n)])
    jobs = jax.tree_util.tree_map(lambda x: _host(x)[take], jobs)
    program = compiled(plat, chunk, max_blocks)
    # dispatch every call before reading any result back (asynchronous dispatch)
    outs = [
        program(shared, jax.tree_util.tree_map(lambda x: x[i : i + per_call], jobs))
        for i in range(0, n_pad, per_call)
    ]
    out = jax.tree_util.tree_map(lambda *xs: np.concatenate([np.asarray(x) for x in xs]), *outs)
    # every chunk stepped its slowest job's blocks, every slot of it
    slot_blocks = np.max(_blocks(out.steps).reshape(-1, chunk), axis=1).sum() * chunk
    inverse = np.empty(n, np.int64)
    inverse[order] = np.arange(n)
    out = jax.tree_util.tree_map(lambda x: x[inverse], out)
    return out, dict(calls=len(outs), slot_steps=int(slot_blocks) * BLOCK)


def _run_pool(plat, jobs, shared, slots, per_call, max_blocks, pred, search=None):
    n = int(np.shape(jobs.mode)[0])
    n_calls = -(-n // per_call)
    if search is None:
        search = no_search(n)
    # Longest first (the last blocks then run few idle slots); with several calls each
    # takes every n_calls-th job of that order, so every call gets long and short ones.
    # (A search's length is its reaches': the first one's stands for them.)
    order = np.argsort(-pred(), kind="stable") if n > 1 else np.arange(n)
    parts = [order[k::n_calls] for k in range(n_calls)]
    program = compiled(plat, slots, max_blocks, "pool")
    outs = []
    for part in parts:
        take = np.concatenate([part, np.repeat(part[-1:], per_call - part.size)])
        sub = jax.tree_util.tree_map(lambda x: _host(x)[take], jobs)
        spec = jax.tree_util.tree_map(lambda x: np.asarray(x)[take], search)
        outs.append(program(shared, sub, np.int32(part.size), spec))
    k_res, k_found = len(PressResult._fields), len(SearchResult._fields)
    res = [
        (
            PressResult(*(np.asarray(x)[: p.size] for x in o[:k_res])),
            SearchResult(*(np.asarray(x)[: p.size] for x in o[k_res : k_res + k_found])),
            o,
        )
        for o, p in zip(outs, parts)
    ]
    out = jax.tree_util.tree_map(lambda *xs: np.concatenate(xs), *[r for r, _, _ in res])
    found = jax.tree_util.tree_map(lambda *xs: np.concatenate(xs), *[f for _, f, _ in res])
    taken = np.concatenate(parts)
    inverse = np.empty(n, np.int64)
    inverse[taken] = np.arange(n)
    out = jax.tree_util.tree_map(lambda x: x[inverse], out)
    found = jax.tree_util.tree_map(lambda x: x[inverse], found)
    busy = sum(int(o.busy) for _, _, o in res)
    stepped = sum(int(o.slot_blocks) for _, _, o in res)
    blocks = sum(int(o.blocks) for _, _, o in res)
    info = dict(calls=n_calls, slot_steps=stepped * BLOCK, busy_steps=busy * BLOCK, blocks=blocks)
    return out, found, info


# A held press's step budget (held_budget): its stops, each its hold plus SETTLE_S to come to
# rest, times BUDGET_MARGIN.  The stops: the largest level over stop_dF, a quarter more (the
# slope that places the next stop lags a softening curve), the position samples and
# STOP_RAMP more (the first stops grow from a small step by STOP_GROWTH).  On 4,096 beds the
# 99th percentile of the steps held presses took was 0.53-0.61x their budget
# (docs/simulation.md, benchmarks/PHYSICS.md).
SETTLE_S = 0.1
STOP_RAMP = 8
BUDGET_MARGIN = 1.5
# ... and at least this many steps at 1 ms (every held press's budget before it followed from
# the job), so no press that finished within it runs out now.
HELD_BUDGET_MIN = 12000


def held_budget(plat: Platform, jobs: PressJob) -> np.ndarray:
    """Step budgets ``[n]`` of held presses (the rule above; NumPy, host side)."""
    lv, tr = np.asarray(jobs.levels), np.asarray(jobs.truth)
    top = np.max(np.where(np.isfinite(lv), lv, 0.0), axis=1)
    top = np.maximum(top, np.max(np.where(np.isfinite(tr), tr, 0.0), axis=1))
    dF = np.asarray(jobs.stop_dF, np.float64)
    per_gap = np.where(np.isfinite(dF) & (dF > 0), np.ceil(top / np.where(dF > 0, dF, 1.0)), 0)
    stops = np.ceil(1.25 * per_gap) + np.asarray(jobs.n_pos) + STOP_RAMP + 1  # + the seek
    per_stop = np.asarray(jobs.hold) + int(round(SETTLE_S / plat.dt))
    return np.ceil(BUDGET_MARGIN * stops * per_stop).astype(np.int64)


def bind_jobs(plat: Platform, jobs: PressJob) -> PressJob:
    """The jobs as ``plat`` runs them: a physics job's ``-1`` defaults of :func:`make_jobs`
    filled in: the family's hold (:data:`sims.scene.HOLD_S` in steps of ``plat.dt``, the one
    place a hold becomes steps) and the step budget, a held press's from its job
    (:func:`held_budget`, at least :data:`HELD_BUDGET_MIN` steps at 1 ms), a reach's or
    moving press's ``plat.moving_steps``; every budget at most ``plat.max_steps``.  NumPy,
    host side; :func:`run` and :func:`sims.cpress.c_run` call it."""
    budget, hold = np.asarray(jobs.budget), np.asarray(jobs.hold)
    family = np.asarray(jobs.objs.family)
    fam_hold = np.zeros(family.shape, np.int32)
    for code, seconds in HOLD_S.items():
        fam_hold = np.where(family == code, int(round(seconds / plat.dt)), fam_hold)
    jobs = jobs._replace(hold=np.where(hold < 0, fam_hold, hold).astype(np.int32))
    held = (np.asarray(jobs.mode) == PRESS) & (np.asarray(jobs.sensing) == HELD)
    held_steps = np.maximum(held_budget(plat, jobs), HELD_BUDGET_MIN * (1e-3 / plat.dt))
    derived = np.where(held, held_steps, plat.moving_steps)
    budget = np.where(budget < 0, derived, budget)
    return jobs._replace(budget=np.minimum(budget, plat.max_steps).astype(np.int32))


def call_shape(plat: Platform, n: int, chunk, max_steps, batch):
    """(vmap chunk, jobs per compiled call, step blocks) of ``run``."""
    chunk = int(min(chunk or plat.chunk, batch or n))
    per_call = -(-int(batch or n) // chunk) * chunk
    return chunk, per_call, -(-int(max_steps or plat.max_steps) // BLOCK)


def pool_widths(plat: Platform, chunk: int):
    """The slot pool's widths for a call of ``chunk`` slots: ``chunk``, then the platform's
    narrower widths (``plat.narrow``) below it (:func:`sims.pool.run_pool`); an integer when
    the pool does not narrow."""
    later = tuple(int(w) for w in plat.narrow if w < chunk)
    return (int(chunk), *later) if later else int(chunk)


def precompile(plat: Platform, batch: int, chunk=None, max_steps=None):
    """Trace the program ``run(..., batch=batch)`` calls now, and compile it in the background.

    A sweep calls this first and does its other preparations (object
    draws, small compiles) while the press program compiles (3-7 s cold on
    an H100, after a 3-4 s trace); the first ``run`` waits for it instead
    of compiling again (:meth:`sims.trace_cache.TracedProgram.precompile`).

    Args:
      plat: the platform.
      batch: objects per compiled call, as ``run(..., batch=batch)`` (an
        integer >= 1; the call pads and splits to it).
      chunk, max_steps: as in :func:`run`.

    Returns:
      A ``concurrent.futures.Future`` done when the program is compiled.
    """
    if not isinstance(batch, (int, np.integer)) or batch < 1:
        raise ValueError(
            "precompile needs the fixed call size batch >= 1 of run(..., batch=...), got "
            f"{batch!r}."
        )
    chunk, per_call, max_blocks = call_shape(plat, int(batch), chunk, max_steps, batch)
    specs = (shared_spec(), job_spec(per_call, plat))
    if plat.schedule == "pool":
        n_jobs = jax.ShapeDtypeStruct((), np.int32)
        search = jax.tree_util.tree_map(
            lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype), no_search(per_call)
        )
        slots = pool_widths(plat, chunk)
        return compiled(plat, slots, max_blocks, "pool").precompile(*specs, n_jobs, search)
    return compiled(plat, chunk, max_blocks).precompile(*specs)


def job_spec(n: int, plat: Platform | None = None) -> PressJob:
    """Shapes and dtypes of ``n`` jobs as :func:`make_jobs` builds them (for
    ``plat``'s object source; law objects when not given)."""

    def s(*shape, dtype=np.float32):
        return jax.ShapeDtypeStruct(shape, dtype)

    key = jax.eval_shape(
        lambda: jax.random.split(jax.random.PRNGKey(0), n)
    )  # the key layout of this JAX
    if plat is not None and plat.physics:
        pins = plat.layout.pins
        objs = PhysicsObjects(
            **{
                f: s(n, pins) if f in PIN_FIELDS else s(n)
                for f in PhysicsObjects._fields
                if f != "family"
            },
            family=s(n, dtype=np.int32),
        )
    else:
        objs = Objects(family=s(n, dtype=np.int32), p1=s(n), p2=s(n))
    return PressJob(
        objs=objs,
        key=key,
        mode=s(n, dtype=np.int32),
        levels=s(n, N_LEVELS),
        truth=s(n, N_TRUTH),
        n_pos=s(n, dtype=np.int32),
        target=s(n),
        f_safe=s(n),
        hold=s(n, dtype=np.int32),
        theta0=s(n),
        sensing=s(n, dtype=np.int32),
        stop_dF=s(n),
        budget=s(n, dtype=np.int32),
    )


def shared_spec() -> PressShared:
    """Shapes and dtypes of :func:`make_shared`'s result (float32 scalars, ``N_POS``
    coefficients)."""
    scalar = jax.ShapeDtypeStruct((), np.float32)
    policy = PositionPolicy(
        coeffs=jax.ShapeDtypeStruct((N_POS,), np.float32),
        r_max=scalar,
        r0=scalar,
        first_step=scalar,
        min_step=scalar,
        max_step=scalar,
    )
    return PressShared(
        policy=policy, noise_std=scalar, resolution=scalar, saturation=scalar, contact_force=scalar
    )


def _host(x):
    """A job field as a NumPy array, except JAX arrays NumPy cannot stand in for:
    typed PRNG keys, and arrays split over several devices (a sharded sweep:
    the placement is what partitions the program over the devices)."""
    if isinstance(x, jax.Array) and (
        jax.dtypes.issubdtype(x.dtype, jax.dtypes.prng_key) or len(x.sharding.device_set) > 1
    ):
        return x
    x = np.asarray(x)
    return x.astype(jax.dtypes.canonicalize_dtype(x.dtype), copy=False)


@functools.partial(jax.jit, static_argnums=0)
def predicted_steps(plat: Platform, jobs: PressJob):
    """A sort key proportional to each job's steps: the deformation [mm] a
    press goes to (its largest level) or a reach's Δθ target, over the
    job's press speed relative to ``press_speed`` (a key for ordering
    calls of one mode; its units differ between modes on the finger)."""
    top = jnp.max(jnp.where(jnp.isfinite(jobs.levels), jobs.levels, 0.0), axis=1)
    top = jnp.maximum(top, jnp.max(jnp.where(jnp.isfinite(jobs.truth), jobs.truth, 0.0), axis=1))
    top = jnp.where(top > 0, top, 10.0)
    if plat.physics:  # no law: the design indentation scales the press; a hold adds its steps
        press = jobs.objs.delta_nominal * top / 10.0
        reach = jobs.target + jobs.hold * (plat.press_speed * plat.dt)
        held = (press + 10.0) * (1.0 + jobs.hold)  # ~35 stops, each a hold
        return jnp.where(jobs.mode == REACH, reach, jnp.where(jobs.sensing == HELD, held, press))
    travel = jnp.where(jobs.mode == REACH, jobs.target, displacement(jobs.objs, top))
    return travel / (press_speeds(plat, jobs.objs) / plat.press_speed)


def make_shared(policy, sensor, contact_force) -> PressShared:
    if policy is None:  # a placeholder rule, unused when n_pos = 0 (NumPy: no eager device ops)
        one = np.ones((), np.float32)
        policy = PositionPolicy(
            coeffs=np.zeros(1, np.float32),
            r_max=one,
            r0=one,
            first_step=one,
            min_step=one,
            max_step=one,
        )
    # Eq. 1's coefficients padded with zero high powers to one length (Horner's rule gives the same
    # value
    # to the bit for finite slopes), so every sample count runs the same program shape.
    coeffs = np.asarray(policy.coeffs, np.float32)
    if coeffs.shape[-1] > N_POS:
        raise ValueError(f"at most {N_POS} policy coefficients, got {coeffs.shape[-1]}.")
    policy = policy._replace(coeffs=np.pad(coeffs, (0, N_POS - coeffs.shape[-1])))
    policy = jax.tree_util.tree_map(lambda x: jnp.asarray(x, jnp.float32), policy)
    return PressShared(
        policy=policy,
        noise_std=jnp.asarray(sensor.noise_std, jnp.float32),
        resolution=jnp.asarray(sensor.resolution, jnp.float32),
        saturation=jnp.asarray(sensor.saturation, jnp.float32),
        contact_force=jnp.asarray(contact_force, jnp.float32),
    )


# Small per-request programs (key splits, the stiffness check) run at one of a
# few sizes (a power of two, at least this): each distinct size is a small
# compile (0.1-0.2 s on an H100), and a sweep's requests (8 training objects,
# a chunk, the reach pairs) would each have their own.
BUCKET_MIN = 65536


def bucket(n: int) -> int:
    """The size a request of ``n`` runs its small programs at."""
    return max(BUCKET_MIN, 1 << max(int(n) - 1, 0).bit_length())


def _split(key, n: int):
    """``jax.random.split(key, n)`` as host keys, computed at a bucketed size.

    With partitionable threefry (JAX's default since 0.5) key ``i`` of a
    split does not depend on how many keys are drawn, so the first ``n`` of
    a longer split are exactly ``split(key, n)`` (tested).  Otherwise, or
    for a typed key, it splits at ``n``.
    """
    raw = isinstance(key, np.ndarray) or not jax.dtypes.issubdtype(
        jnp.asarray(key).dtype, jax.dtypes.prng_key
    )
    if not (jax.config.jax_threefry_partitionable and raw):
        return _host(jax.random.split(key, n))
    return np.asarray(jax.random.split(key, bucket(n)))[:n]  # host slice: no compile per n


def object_keys(key, n: int):
    """The ``n`` objects' sensor-noise keys of a request keyed by ``key``: ``split(key, n)``
    (:func:`_split`), or ``key`` itself when it already holds one key per object (raw
    ``[n, 2]`` uint32 or typed ``[n]``: several requests acquired in one call, each object
    keeping the key its own request gives it)."""
    raw = not jax.dtypes.issubdtype(jnp.asarray(key).dtype, jax.dtypes.prng_key)
    per_object = np.ndim(key) == (2 if raw else 1)
    if not per_object:
        return _split(key, n)
    if np.shape(key)[0] != n:
        raise ValueError(f"{np.shape(key)[0]} per-object keys for {n} objects.")
    return _host(key) if not raw else np.asarray(key)


def make_jobs(
    objs,
    key,
    *,
    mode=PRESS,
    levels=None,
    truth=None,
    n_pos=0,
    target=None,
    f_safe=None,
    hold=None,
    theta0=None,
    sensing=MOVING,
    stop_dF=None,
    budget=None,
) -> PressJob:
    """Batch of jobs, padding level vectors to the program's fixed sizes.

    ``objs``: :class:`stiffjax.laws.Objects` or
    :class:`sims.types.PhysicsObjects`.  ``hold``: reach steps on target
    before settling (default: a physics object's family hold,
    :data:`sims.scene.HOLD_S` at the platform's step, filled in by
    :func:`run`; 0 for law objects).
    Physics objects only: ``theta0`` ``[n]`` their contact positions (API
    units from the start pose; :func:`sims.acquire.contact_points`; 0 makes
    a reach's target absolute), ``sensing`` :data:`MOVING` or :data:`HELD`,
    ``stop_dF`` a held press's ΔF between stops (default: the smallest gap
    of ``levels``), ``budget`` steps per job (default: a held press's
    :func:`held_budget`, reaches and moving presses ``plat.moving_steps``,
    filled in by :func:`run`).

    Fields are NumPy arrays built on the host (see :func:`_host` for the
    exceptions): :func:`run` sorts, pads and splits them there, and each
    call's inputs go to the device in one transfer.
    """
    n = int(np.shape(objs.family)[0])

    def pad(x, size, what):
        x = np.zeros((n, 0), np.float32) if x is None else np.asarray(x, np.float32)
        x = np.broadcast_to(x, (n, x.shape[-1])) if x.ndim == 1 else x
        if x.shape[-1] > size:
            raise ValueError(f"at most {size} {what} per call, got {x.shape[-1]}.")
        return np.concatenate([x, np.full((n, size - x.shape[-1]), np.inf, np.float32)], axis=1)

    keys = object_keys(key, n)
    target = (
        np.zeros(n, np.float32)
        if target is None
        else np.broadcast_to(np.asarray(target, np.float32), (n,))
    )
    f_safe = np.broadcast_to(np.asarray(np.inf if f_safe is None else f_safe, np.float32), (n,))
    if hold is None:  # physics: -1, the family's hold at the platform's step (run fills it in)
        hold = -1 if PH.is_physics(objs) else 0
    hold = np.broadcast_to(np.asarray(hold, np.int32), (n,))
    physics = PH.is_physics(objs)
    if physics and theta0 is None:
        raise ValueError("physics jobs need theta0, the objects' contact positions.")
    theta0 = np.broadcast_to(np.asarray(np.nan if theta0 is None else theta0, np.float32), (n,))
    lv = pad(levels, N_LEVELS, "force levels")
    if stop_dF is None:
        fin = np.sort(lv[0][np.isfinite(lv[0])])
        gaps = np.diff(np.concatenate([[0.0], fin]))
        stop_dF = float(gaps.min()) if gaps.size else np.inf
    if budget is None:  # physics: -1, the job's own (run fills it in)
        budget = -1 if physics else 2**30
    return PressJob(
        objs=type(objs)(*(_host(x) for x in objs)),
        key=keys,
        mode=np.full((n,), mode, np.int32),
        levels=lv,
        truth=pad(truth, N_TRUTH, "truth levels"),
        n_pos=np.full((n,), n_pos, np.int32),
        target=target,
        f_safe=f_safe,
        hold=hold,
        theta0=theta0,
        sensing=np.full((n,), sensing, np.int32),
        stop_dF=np.full((n,), stop_dF, np.float32),
        budget=np.full((n,), budget, np.int32),
    )

"""The slot pool of the press program (sims.pool) and the held presses' step budgets."""

import jax
import numpy as np
import pytest

sims = pytest.importorskip("sims")
from sims import physical, program  # noqa: E402
from stiffjax.sensor import IDEAL  # noqa: E402

from .support import FC, GRID, N, acquisition  # noqa: E402

CURVE = 10.0 * np.arange(1, 33) / 32  # a 32-point learning press to 10 N


@pytest.fixture(scope="module")
def law_jobs(law_objs):
    # every object twice, so 12 jobs of very different lengths (stiff and soft objects)
    objs = jax.tree_util.tree_map(lambda x: np.tile(np.asarray(x), 2), law_objs)
    return program.make_jobs(objs, jax.random.PRNGKey(5), levels=CURVE)


def _equal(a, b):
    for f in program.PressResult._fields:
        np.testing.assert_array_equal(np.asarray(getattr(a, f)), np.asarray(getattr(b, f)), f)


def test_pool_gives_every_job_the_result_of_the_chunked_program(gripper, law_jobs):
    """12 jobs on 2 slots (each slot runs ~6 jobs one after another) against the vmapped
    chunks of N: the same result for every job, bit for bit; the pool's counts of what it
    stepped match the jobs' own steps (every job a whole number of 5-step blocks) and the
    blocks it ran."""
    shared = program.make_shared(None, IDEAL, FC)
    ref = program.run(gripper, law_jobs, shared, batch=N)
    pool = sims.load("gripper", schedule="pool", chunk=2)
    with program.recording() as rec:
        got = program.run(pool, law_jobs, shared, batch=12)
    _equal(got, ref)
    (call,) = rec.calls
    blocks = -(-np.asarray(ref.steps) // program.BLOCK)
    assert call["schedule"] == "pool" and call["jobs"] == 12 and call["slots"] == 2
    assert call["steps"] == int(np.sum(ref.steps))
    assert call["busy_steps"] == program.BLOCK * int(blocks.sum())
    # two slots: the pool's blocks cover half the work and at most one job more
    assert blocks.sum() / 2 <= call["slot_steps"] / (2 * program.BLOCK)
    assert call["slot_steps"] / (2 * program.BLOCK) <= blocks.sum() / 2 + blocks.max()


def test_pool_padding_never_runs_and_order_does_not_matter(gripper, law_jobs):
    """3 real jobs in a call of 12: the padding steps nothing, and each job's result is the
    one it has in any other batch."""
    shared = program.make_shared(None, IDEAL, FC)
    pool = sims.load("gripper", schedule="pool", chunk=2)
    full = program.run(pool, law_jobs, shared, batch=12)
    idx = np.array([7, 2, 10])
    part = jax.tree_util.tree_map(lambda x: np.asarray(x)[idx], law_jobs)
    with program.recording() as rec:
        got = program.run(pool, part, shared, batch=12)
    _equal(got, jax.tree_util.tree_map(lambda x: np.asarray(x)[idx], full))
    blocks = -(-np.asarray(got.steps) // program.BLOCK)
    assert rec.calls[0]["busy_steps"] == program.BLOCK * int(blocks.sum())


@pytest.mark.slow  # a program of two widths to compile (~25 s on 2 cores)
def test_a_narrowing_pool_gives_every_job_the_same_result(gripper, law_jobs):
    """12 jobs on a pool of 4 slots that narrows to 2 once its queue is empty and two jobs are
    left: every job's result is the chunked program's, bit for bit; the pool stepped its jobs'
    own blocks and fewer slot-steps than 4 slots for every iteration."""
    shared = program.make_shared(None, IDEAL, FC)
    ref = program.run(gripper, law_jobs, shared, batch=N)
    narrow = sims.load("gripper", schedule="pool", chunk=4, narrow=(2,))
    assert program.pool_widths(narrow, 4) == (4, 2)
    assert program.pool_widths(narrow, 2) == 2
    with program.recording() as rec:
        got = program.run(narrow, law_jobs, shared, batch=12)
    _equal(got, ref)
    blocks = -(-np.asarray(ref.steps) // program.BLOCK)
    (call,) = rec.calls
    assert call["busy_steps"] == program.BLOCK * int(blocks.sum())
    assert program.BLOCK * blocks.sum() <= call["slot_steps"] < 4 * program.BLOCK * call["blocks"]


def test_pool_widths_are_checked():
    with pytest.raises(ValueError, match="strictly decreasing"):
        sims.load("finger", objects="physics", grid=GRID, narrow=(128, 512))
    with pytest.raises(ValueError, match="strictly decreasing"):
        sims.load("finger", objects="physics", grid=GRID, narrow=(64, 0))


def test_held_budget_follows_from_the_job_by_hand():
    """A held 32-point press to 10 N (stop_dF = 10/32 N) with 3 position samples, at 1 ms:
    ceil(1.25 * 32) + 3 + 8 + 1 = 52 stops, each its hold plus 100 steps, times 1.5: foam
    and layered (no hold) 7,800 steps, raised to the 12,000 floor, viscoelastic (200 steps)
    23,400; a reach or moving press the platform's moving budget; max_steps caps them all."""
    plat = sims.load("finger", objects="physics", chunk=N, grid=GRID)
    beds = physical.training_objects(3, grid=GRID)  # foam, layered, viscoelastic
    held = program.make_jobs(
        beds, jax.random.PRNGKey(0), levels=CURVE, n_pos=3, theta0=np.zeros(3),
        sensing=program.HELD,
    )  # fmt: skip
    np.testing.assert_array_equal(program.bind_jobs(plat, held).budget, [12000, 12000, 23400])
    bound = program.bind_jobs(plat, held)
    np.testing.assert_array_equal(program.held_budget(plat, bound), [7800, 7800, 23400])
    moving = program.make_jobs(beds, jax.random.PRNGKey(0), levels=CURVE, theta0=np.zeros(3))
    np.testing.assert_array_equal(program.bind_jobs(plat, moving).budget, plat.moving_steps)
    capped = sims.load("finger", objects="physics", chunk=N, grid=GRID, max_steps=9000)
    np.testing.assert_array_equal(program.bind_jobs(capped, held).budget, [9000, 9000, 9000])


def test_held_presses_finish_well_inside_their_budget(phys_plat, beds):
    """Held presses of the six training beds to 5 N in 8 rows (9-10 stops each) take at most
    half of their budgets."""
    theta0 = acquisition.contact_points(phys_plat, beds, batch=N)
    jobs = program.make_jobs(
        beds, jax.random.PRNGKey(0), levels=np.linspace(5.0 / 8, 5.0, 8), theta0=theta0,
        sensing=program.HELD,
    )  # fmt: skip
    shared = program.make_shared(None, IDEAL, phys_plat.contact_force)
    res = program.run(phys_plat, jobs, shared, batch=N)
    budget = program.bind_jobs(phys_plat, jobs).budget
    assert np.all(res.status == 0), res.status
    assert np.all(res.steps <= 0.5 * budget), (res.steps, budget)

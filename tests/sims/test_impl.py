"""sims.impl: the press program stepped by MJX's Warp implementation gives the JAX program's held
curves, samples and ground truth on the same pin beds, and MuJoCo C (float64) reaches its ground
truth's force.  Needs warp-lang (``pip install warp-lang``; MuJoCo Warp runs on Warp's CPU
device): skipped without it."""

import jax
import numpy as np
import pytest

import sims
from sims import cpress, physical
from stiffjax.sensor import IDEAL

from .support import GRID, TARGET

warp = pytest.importorskip("warp")

# A held press to 6 N in 16 rows, 3 force samples, truth at TARGET.  (In 8 rows the first stop
# of the gripper's layered bed 0, sized from the slope up to contact, lies at 1.25 mm, ~3.5 N
# settled, and the approach overshoots to the press's safe force, 7.75 N: whether a float32 run
# stops there at FORCE_LIMIT turned on 1e-6 of its contact point.)
TOP, ROWS = 6.0, 16


def _acquire(plat, objs):
    return sims.acquire(
        plat, objs, max_force=TOP, points=ROWS, sensor=IDEAL, sensing="held",
        batch=len(objs.family),
    )  # fmt: skip


@pytest.mark.parametrize("name", ["finger", "gripper"])
def test_warp_press_program_matches_jax_and_mujoco_c(name):
    """Six beds of the three families (the gripper's pads of different radii: Warp's
    broadphase box follows each object's pad, sims.impl.pad_aabb).  Both programs float32:
    every Δθ within 0.5 % of the curve's span (measured: 3e-4 finger, 9e-4 gripper), the same
    statuses; the C reach of Warp's truth settles at the target force within 1 %."""
    objs = physical.sample_beds(jax.random.PRNGKey(3), 6, grid=GRID)
    ref_plat = sims.load(name, objects="physics", grid=GRID, chunk=3)
    warp_plat = sims.load(name, objects="physics", grid=GRID, chunk=3, impl="warp")
    ref, got = _acquire(ref_plat, objs), _acquire(warp_plat, objs)
    np.testing.assert_array_equal(got.status, ref.status)
    assert np.all(ref.status == 0), ref.status
    span = ref.curves_dtheta[:, -1:]
    for field in ("curves_dtheta", "samples_dtheta", "truth_dtheta"):
        a, b = getattr(got, field), getattr(ref, field)
        rel = np.abs(a - b) / (span if a.ndim == 2 else span[:, 0])
        assert np.max(rel) < 5e-3, (field, rel)
    np.testing.assert_array_equal(got.curves_dF, ref.curves_dF)
    eng = cpress.Engine(ref_plat, 6, nthread=1)
    force, status = cpress.c_reach(eng, objs, got.truth_dtheta)
    assert np.all(status == 0), status
    np.testing.assert_allclose(force, TARGET, rtol=0.01)


def test_warp_pool_program_holds_no_constant_sized_by_its_slots():
    """The pool's Warp Data template (its shared contact scratch, ~3.9 kB a world) is made
    inside the program, not captured: the traced pool program's constants are the same set
    whatever its width (every captured array is a constant compiled, hashed and cached with
    the program: 16 MB of them at 4,096 slots), for one width and for a narrowing pool."""
    from sims import pool, program

    def consts(slots, narrow=()):
        p = sims.load("finger", objects="physics", grid=GRID, impl="warp", narrow=narrow)
        per_call = 2 * (slots if isinstance(slots, int) else slots[0])
        _, _, blocks = program.call_shape(p, per_call, None, None, per_call)
        spec = lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype)  # noqa: E731
        traced = jax.jit(
            lambda sh, jobs, n, search: pool.run_pool(p, sh, blocks, slots, jobs, n, search)
        ).trace(
            program.shared_spec(),
            program.job_spec(per_call, p),
            jax.ShapeDtypeStruct((), np.int32),
            jax.tree_util.tree_map(spec, program.no_search(per_call)),
        )
        return sorted(np.shape(c) for c in traced.jaxpr.consts)

    assert consts(16) == consts(2)
    assert consts((32, 8)) == consts((16, 4))

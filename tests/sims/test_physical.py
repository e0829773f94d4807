"""sims.physical: pin beds whose stiffness comes from MuJoCo's physics.

The finger's and the gripper's pin-bed programs (tests/sims/conftest.py) press every family with
``stiffjax.laws`` unusable; the references are independent of the MJX program: MuJoCo C stepping
the same MJCF and parameters (``sims.cpress``, float64, ``mj_step``), the same bed without its
viscoelastic arms, and the design choices of each family (what its elements must do to a curve).
"""

import jax
import numpy as np
import pytest

import sims
from sims import cpress, physical, trace_cache
from stiffjax import laws

from .support import TARGET, N, with_fields


def test_physics_press_never_calls_a_force_law(pressed):
    """The finger presses all three families with stiffjax.laws raising on every call: its
    program traced in this process (a stored trace written, unless they are off) and run."""
    assert pressed["trace_calls"] == [] and pressed["calls"] == []
    assert len(pressed["stored"]) == 1 or trace_cache._folder() is None
    assert np.all(np.isfinite(pressed["cdt"])) and np.all(pressed["ok"])
    assert set(np.asarray(pressed["drawn"].family).tolist()) <= set(physical.CODES.values())
    # three families, each a different curve (the batched model fields are per object)
    assert len({tuple(np.round(r, 4)) for r in pressed["cdt"]}) == N


def test_gripper_presses_every_family_without_a_law(gripper_pressed):
    """The gripper's pin bed (a floating object squeezed by both fingers): no force law on its
    path, every family pressed, and a reach to its ground truth settles at ΔF_T (the search's
    0.1 % plus float32 jitter)."""
    g = gripper_pressed
    assert len(g["stored"]) == 1 or trace_cache._folder() is None
    assert (
        g["trace_calls"] == []
        and g["calls"] == []
        and np.all(g["ok"])
        and np.all(np.isfinite(g["cdt"]))
    )
    assert sorted(np.asarray(g["objs"].family).tolist()) == sorted(physical.CODES.values())
    np.testing.assert_allclose(g["reached"], TARGET, rtol=2e-3)


def test_viscoelastic_objects_relax_towards_their_equilibrium_springs(phys_plat, beds, pressed):
    """During the hold a standard linear solid relaxes: at the truth's displacement the
    press read well above ΔF_T, and the settled force comes down to what the same bed
    without its arms settles at, short of it by at most the load static friction locks
    in on the pad's tilted contacts (history-dependent; 2.6-5.8 % measured, 0 without
    friction would be exact)."""
    visco = np.asarray(beds.family) == physical.VISCOELASTIC
    bare = with_fields(beds, k_arm=np.where(visco[:, None], 0.0, beds.k_arm))
    f_bare = sims.reach(phys_plat, bare, pressed["truth"], batch=N)[visco]
    assert np.all(f_bare <= TARGET / 0.9) and np.all(f_bare >= TARGET * 0.99), f_bare
    # the press crossed ΔF_T well before the truth's displacement
    assert np.all(pressed["press_truth"][visco] < 0.95 * pressed["truth"][visco])


def test_family_curves_stiffen_and_viscoelastic_ones_depend_on_speed():
    """The default 5 x 5 training beds, pressed by MuJoCo C (whose curves the pin-bed program's
    match, test_cpress.py): on the fixtures' 3 x 3 beds the pad engages too few pins for a soft
    foam bed to pass 0.53."""
    plat = sims.load("finger", objects="physics", chunk=N)
    beds = physical.training_objects(N)
    _, cdt = cpress.c_learning_curves(cpress.Engine(plat, N, nthread=1), beds, 10.0, 32)
    fam = np.asarray(beds.family)
    # a rounded pad engages more pins as it sinks (foam), a stiffer layer
    # closes its gaps (layered): both stiffen, so half the force comes after
    # more than half the displacement (a linear spring: exactly half)
    half = cdt[:, 15] / cdt[:, -1]
    assert np.all(half[fam != physical.VISCOELASTIC] > 0.53), half
    # the layer makes the late stiffness rise more than the pad's geometry alone
    late = (cdt[:, -1] - cdt[:, -5]) / (cdt[:, 7] - cdt[:, 3])  # Δθ per 1.25 N, top / low
    assert np.all(late[fam == physical.LAYERED] < 0.8), late
    # pressed twice as fast (MuJoCo C, same parameters), a viscoelastic bed
    # reads stiffer than the same bed without its arms does (the press's other
    # dynamics, the same in both, cancel)
    visco = fam == physical.VISCOELASTIC
    bare = with_fields(beds, k_arm=np.where(visco[:, None], 0.0, beds.k_arm))
    fast = sims.load(plat.name, objects="physics", chunk=N, press_speed=2 * plat.press_speed)
    # (the viscoelastic beds and their bare twins in one batch of MuJoCo C per speed)
    vi = np.flatnonzero(visco)
    pair = jax.tree_util.tree_map(
        lambda x, y: np.concatenate([np.asarray(x)[vi], np.asarray(y)[vi]]), beds, bare
    )
    m = 2 * len(vi)
    _, slow_dt = cpress.c_learning_curves(cpress.Engine(plat, m, nthread=1), pair, 10.0, 32)
    _, fast_dt = cpress.c_learning_curves(cpress.Engine(fast, m, nthread=1), pair, 10.0, 32)
    change = fast_dt[:, 15] / slow_dt[:, 15] - 1.0
    assert np.all(change[: len(vi)] < change[len(vi) :] - 0.01), change


def test_viscoelastic_unloading_shows_hysteresis(phys_plat, beds, pressed):
    """Load, hold and unload (MuJoCo C): the unloading branch of a viscoelastic bed lies
    below its loading branch at the same displacement, further than a foam bed's."""
    eng = cpress.Engine(phys_plat, N, nthread=1)
    depth = pressed["cdt"][:, 23]  # ~7.5 N on loading
    theta, force = cpress.cycle(eng, beds, depth, hold_s=0.02)
    gaps = []
    for i in range(N):
        th, f = theta[i], force[i]
        k_top = int(np.argmax(th))
        probe = 0.6 * th[k_top]
        up = np.interp(probe, th[:k_top], f[:k_top])
        down_th, down_f = th[k_top:][::-1], f[k_top:][::-1]
        down = np.interp(probe, down_th, down_f)
        gaps.append((up - down) / up)
    gaps = np.array(gaps)
    fam = np.asarray(beds.family)
    # (friction gives the elastic beds a loop too; the arms widen it)
    assert np.all(gaps[fam == physical.VISCOELASTIC] > 0.2), gaps
    assert np.all(gaps[fam == physical.VISCOELASTIC] > 1.5 * gaps[fam == physical.FOAM]), gaps


def test_bad_physics_inputs_raise_clear_value_errors(beds):
    key = jax.random.PRNGKey(0)
    with pytest.raises(ValueError, match="odd integers"):
        sims.make_objects(key, 2, ("foam",), grid=(4, 5))
    with pytest.raises(ValueError, match="odd integers"):
        sims.make_objects(key, 2, ("foam",), grid=(11, 11))
    with pytest.raises(ValueError, match="unknown object families"):
        sims.make_objects(key, 2, ("jelly",))
    with pytest.raises(ValueError, match="mix law and physics"):
        sims.make_objects(key, 2, ("foam", "power"))
    with pytest.raises(ValueError, match="delta_range"):
        sims.make_objects(key, 2, ("foam",), delta_range=(5.0, 1.0))
    with pytest.raises(ValueError, match="unknown physics-object range"):
        sims.make_objects(key, 2, ("foam",), stiffness=(1.0, 2.0))
    pin3 = np.arange(beds.k_pin.shape[1]) == 3
    with pytest.raises(ValueError, match="pin stiffness must be > 0"):
        physical.check_beds(with_fields(beds, k_pin=np.where(pin3, 0.0, beds.k_pin)))
    with pytest.raises(ValueError, match="unstable"):
        physical.check_beds(with_fields(beds, k_layer=beds.k_layer + 1e4))
    with pytest.raises(ValueError, match="pad radius"):
        physical.check_beds(with_fields(beds, pad_radius=np.full(N, 0.1)))
    with pytest.raises(ValueError, match="grid=\\(5, 5\\)"):
        physical.check_beds(beds, grid=(5, 5))
    law_plat = sims.load("finger")
    with pytest.raises(ValueError, match="objects='physics'"):
        sims.learning_curves(law_plat, beds)
    phys_plat = sims.load("finger", objects="physics", chunk=N)
    with pytest.raises(ValueError, match="physics objects"):
        sims.learning_curves(phys_plat, laws.training_objects(4))


def test_sweep_family_names_match_sims():
    from sweeps import common

    assert common.PHYSICS_FAMILIES is physical.FAMILIES  # one definition, read from sims
    assert sims.ALL_FAMILIES == laws.FAMILIES + physical.FAMILIES


def test_every_default_draw_is_a_bed_the_step_keeps_stable():
    """A GPU-sized draw (4,096 objects x 25 pins) passes check_beds: the lognormal tail's
    rare spring above K_MAX is held at K_MAX, every other spring keeps its drawn value."""
    objs = physical.sample_beds(jax.random.fold_in(jax.random.PRNGKey(0), 0), 4096)
    assert physical.check_beds(objs) == 4096
    for f in ("k_pin", "k_layer", "k_arm"):
        assert float(np.max(getattr(objs, f))) <= physical.K_MAX
    # this key's draw has exactly one layer spring in the tail (ratio x pin above 4,000 N/m);
    # the layer ratio of every other layered pin stays within its drawn range
    lay = np.asarray(objs.family) == physical.LAYERED
    ratio = np.asarray(objs.k_layer)[lay] / np.asarray(objs.k_pin)[lay]
    held = np.isclose(np.asarray(objs.k_layer)[lay], physical.K_MAX)
    assert held.sum() == 1
    lo, hi = physical.DEFAULT_RANGES["layer_ratio"]
    assert np.all((ratio[~held] >= lo * (1 - 1e-6)) & (ratio[~held] <= hi * (1 + 1e-6)))
    assert np.all(ratio[held] < hi)
